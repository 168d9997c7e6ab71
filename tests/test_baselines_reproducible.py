"""Bit-reproducible runs: the same commit, data and checkpoint write byte-identical submissions,
whatever the thread count and however the crops are split into parts."""

import hashlib

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from boatbench.cli import main  # noqa: E402


def _digests(folder) -> dict:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*.json")) if p.name != "run_info.json"}


def test_baseline_run_is_byte_identical_across_thread_counts(synth_root, tmp_path, monkeypatch, capsys):
    methods = ("hyperposepdf", "distribution-running-mean", "hmm-smoother", "hmm-filter-trajectory")
    args = [*sum((["--method", m] for m in methods), []), "--dataset", "synth-uav", "--split", "val",
            "--task", "all", "--data-root", str(synth_root), "--no-progress"]
    assert main(["baseline", "run", *args, "--out", str(tmp_path / "a")]) == 0
    monkeypatch.setenv("BOATBENCH_TORCH_THREADS", "2")       # the model is loaded again with 2 threads
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert main(["baseline", "run", *args, "--out", str(tmp_path / "b")]) == 0
    finally:
        torch.set_num_threads(before)
    capsys.readouterr()
    a, b = _digests(tmp_path / "a"), _digests(tmp_path / "b")
    assert len(a) == 2 * len(methods) and a == b


def test_predict_in_parts_at_batch_bounds_equals_one_call(synth_root):
    from boatbench.baselines.crops import crop_dataset
    from boatbench.baselines.models import PREDICT_BATCH, batch_bounds, predict
    from boatbench.baselines.run import _Models
    from boatbench.dataset.registry import load_split

    ds = load_split("synth-uav", "val", data_root=synth_root)
    model, cfg, _ = _Models("synth-uav", {}, False).get("hyperposepdf")
    c = cfg["data"]
    cs = crop_dataset(ds, size=c["crop_size"], margin=c["margin"], cache_dir=None, default_pitch=c["default_pitch"])
    assert len(cs) > 2 * PREDICT_BATCH            # at least three batches, the last one partial
    whole = predict(model, cs.crops, views=cs.view)
    for parts in (2, 3):
        bounds = batch_bounds(len(cs), parts)
        assert bounds[0][0] == 0 and bounds[-1][1] == len(cs) and all(a % PREDICT_BATCH == 0 for a, _ in bounds)
        pieces = [predict(model, cs.crops[a:b], views=cs.view[a:b]) for a, b in bounds]
        for key in whole:
            joined = np.concatenate([p[key] for p in pieces])
            assert joined.tobytes() == whole[key].tobytes(), key


def test_batch_bounds():
    from boatbench.baselines.models import batch_bounds

    assert batch_bounds(229, 2, 64) == [(0, 128), (128, 229)]
    assert batch_bounds(229, 4, 64) == [(0, 64), (64, 128), (128, 192), (192, 229)]
    assert batch_bounds(100, 8, 64) == [(0, 64), (64, 100)]     # no more parts than batches
    assert batch_bounds(0, 2, 64) == []
