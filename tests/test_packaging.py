"""The distribution: every package folder is listed, the wheel carries schemas and checkpoints,
and it installs no generic top-level import names."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAPPED = {"boatbench.baselines": "baselines", "boatbench.leaderboard": "leaderboard",
          "boatbench.schemas": "schemas"}


def _package_folders() -> set[str]:
    found = set()
    for root_name, folder in [("boatbench", "boatbench"), *MAPPED.items()]:
        base = REPO / folder
        for init in base.rglob("__init__.py"):
            rel = init.parent.relative_to(base)
            found.add(".".join([root_name, *rel.parts]) if rel.parts else root_name)
    return found


def test_every_package_folder_is_listed_in_pyproject():
    cfg = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]
    assert set(cfg["packages"]) == _package_folders()
    for name, folder in MAPPED.items():
        assert cfg["package-dir"][name] == folder


def test_wheel_contents(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(tmp_path), str(REPO)], check=True, cwd=tmp_path)
    (wheel,) = tmp_path.glob("boatbench-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names}
    assert tops <= {"boatbench", next(t for t in tops if t.endswith(".dist-info"))}
    schemas = {Path(n).name for n in names if n.startswith("boatbench/schemas/") and n.endswith(".json")}
    assert {"submission.schema.json", "results.schema.json", "annotations.schema.json"} <= schemas
    assert any(n.startswith("boatbench/baselines/checkpoints/") and n.endswith(".pt") for n in names)
    assert any(n.startswith("boatbench/leaderboard/templates/") for n in names)
    assert "boatbench/records/__init__.py" in names


def test_wheel_is_pure_python(tmp_path):
    """No compiled module: the wheel is built without a C compiler (CC=false) and is for any platform."""
    src = tmp_path / "src"              # the sources alone: no build folder to reuse
    shutil.copytree(REPO, src, ignore=shutil.ignore_patterns(".git", ".venv*", "build", "dist", "runs",
                                                             "data", "tmp", "__pycache__", "*.egg-info"))
    env = dict(os.environ, CC="false")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                    "-w", str(tmp_path), str(src)], check=True, cwd=tmp_path, env=env, capture_output=True)
    (wheel,) = tmp_path.glob("boatbench-*.whl")
    assert wheel.name.endswith("-py3-none-any.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert not any(n.endswith((".so", ".pyd", ".c")) for n in names)
    assert not list(REPO.glob("boatbench/*.c")) and not (REPO / "setup.py").exists()
