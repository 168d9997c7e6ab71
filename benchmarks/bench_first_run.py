"""Whole-process timings of the two commands a new user runs first.

* ``readme``: the README's first command from scratch: a fresh venv in ``--work``, ``pip install
  '.[baselines]'`` of this checkout, ``boatbench baseline run --dataset synth-uav --split val`` with
  an empty data cache (``XDG_CACHE_HOME`` in ``--work``: the split is rendered on first use), then
  ``boatbench evaluate``; wall seconds of each stage and the CPU seconds of the children.
* ``baseline-run``: ``boatbench baseline run`` of every method and both tasks on one split of a
  rendered data root (default synth-usv val), with an empty crop cache (a data root of links to the
  dataset folders, so that the crops are cut afresh), in the running interpreter's environment.

Usage::

    python benchmarks/bench_first_run.py readme --work /tmp/first-run
    python benchmarks/bench_first_run.py baseline-run --data-root DIR [--dataset synth-usv --split val] --work /tmp/br

Read the figures with the load average printed beside them: on a shared machine they are upper
bounds. Results go to stdout as one JSON object.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _stage(name: str, cmd: list[str], env: dict, cwd: Path, out: dict) -> None:
    cpu0, t0 = _children_cpu(), time.perf_counter()
    subprocess.run(cmd, env=env, cwd=cwd, check=True, stdout=subprocess.DEVNULL)
    out[name] = {"wall_s": round(time.perf_counter() - t0, 1), "cpu_s": round(_children_cpu() - cpu0, 1)}


def readme(work: Path) -> dict:
    if work.exists():
        shutil.rmtree(work)
    src, venv, cache = work / "checkout", work / "venv", work / "cache"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", str(src), "HEAD"], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    env = {**os.environ, "XDG_CACHE_HOME": str(cache)}
    env.pop("BOATBENCH_DATA", None)
    bb = str(venv / "bin" / "boatbench")
    out: dict = {"load_before": os.getloadavg()}
    try:
        _stage("venv_and_install", ["bash", "-c", f"python3 -m venv {venv} && {venv}/bin/pip install -q '.[baselines]'"],
               env, src, out)
        _stage("render_and_baselines", [bb, "baseline", "run", "--dataset", "synth-uav", "--split", "val",
                                        "--out", "runs", "--no-progress"], env, src, out)
        _stage("evaluate", [bb, "evaluate", "runs/yaw/distribution-running-mean.json", "--format", "markdown"],
               env, src, out)
    finally:
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(src)], check=False)
    out["total_wall_s"] = round(sum(v["wall_s"] for v in out.values() if isinstance(v, dict)), 1)
    out["load_after"] = os.getloadavg()
    return out


def baseline_run(data_root: Path, dataset: str, split: str, work: Path) -> dict:
    if work.exists():
        shutil.rmtree(work)
    root = work / "root"
    root.mkdir(parents=True)
    (root / dataset).symlink_to(Path(data_root).resolve() / dataset)
    out: dict = {"dataset": dataset, "split": split, "load_before": os.getloadavg()}
    _stage("baseline_run", [sys.executable, "-m", "boatbench", "baseline", "run", "--dataset", dataset, "--split", split,
                            "--data-root", str(root), "--out", str(work / "runs"), "--no-progress"],
           dict(os.environ), REPO, out)
    info = json.loads((work / "runs" / "run_info.json").read_text())
    out["boxes"] = info.get("boxes")
    out["method_seconds"] = info.get("methods")
    out["load_after"] = os.getloadavg()
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("readme", "baseline-run"))
    ap.add_argument("--work", type=Path, required=True, help="scratch folder (emptied first)")
    ap.add_argument("--data-root", type=Path)
    ap.add_argument("--dataset", default="synth-usv")
    ap.add_argument("--split", default="val")
    args = ap.parse_args(argv)
    if args.what == "readme":
        res = readme(args.work)
    else:
        if args.data_root is None:
            print("error: --data-root: needed for baseline-run", file=sys.stderr)
            return 2
        res = baseline_run(args.data_root, args.dataset, args.split, args.work)
    print(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
