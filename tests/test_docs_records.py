"""Every docs table made from stored records (scripts/docs_tables.py) matches the records in results/."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))


def _script(name):
    spec = importlib.util.spec_from_file_location(name, REPO / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_docs_tables_match_the_stored_records():
    tables = _script("docs_tables")
    assert tables.regenerate(write=False) == [], "run python scripts/docs_tables.py"


def test_each_table_has_its_markers_once():
    tables = _script("docs_tables")
    for name, (page, _) in tables.TABLES.items():
        text = (REPO / page).read_text()
        assert text.count(f"<!-- record:{name} -->") == 1 and text.count(f"<!-- /record:{name} -->") == 1, name


def test_a_table_is_made_from_a_record_of_the_current_generator_only(tmp_path):
    from boatbench.baselines import results_store

    tables = _script("docs_tables")
    rec = {**results_store.stamp(), "dataset": "synth-uav", "split": "val", "preset": "default", "videos": 30,
           "frames": 900, "boxes": 6132, "labelled": 5332, "ignored": 521}
    results_store.write_record(tmp_path / "counts", "default-synth-uav-val", rec)
    old = dict(rec, generator="0.0.0+gen1", split="test")
    results_store.write_record(tmp_path / "counts", "default-synth-uav-test", old)
    text = "intro\n<!-- record:counts -->\nstale 20 | 3,946\n<!-- /record:counts -->\nend\n"
    out = tables.render(text, "counts", tmp_path)
    assert "| synth-uav | val | default | 30 | 900 | 6,132 | 5,332 | 521 |" in out
    assert "test" not in out and "stale" not in out and out.endswith("<!-- /record:counts -->\nend\n")
    # no record: the line that says which command makes one
    empty = tables.render(text, "counts", tmp_path / "none")
    assert "python scripts/record_counts.py" in empty
    with pytest.raises(ValueError):
        tables.render("no markers", "counts", tmp_path)


def test_record_counts_of_the_small_preset(synth_root, tmp_path, capsys):
    from boatbench.dataset.registry import load_split

    counts = _script("record_counts")
    assert counts.main(["--data-root", str(synth_root), "--datasets", "synth-uav", "--splits", "val",
                        "--store", str(tmp_path)]) == 0
    rec = json.loads((tmp_path / "counts" / "small-synth-uav-val.json").read_text())
    ds = load_split("synth-uav", "val", data_root=synth_root)
    assert rec["videos"] == len(ds) and rec["labelled"] == ds.num_labelled and rec["boxes"] == ds.num_boxes
    # synth-usv without the video effects does not name its preset: one error line, exit 2
    assert counts.main(["--data-root", str(synth_root), "--datasets", "synth-usv", "--store", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("error: ")
    assert counts.main(["--data-root", str(tmp_path / "empty"), "--store", str(tmp_path)]) == 2
