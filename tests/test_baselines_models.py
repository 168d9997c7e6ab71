"""HyperPosePDF / Implicit-PDF: normalisation, training lowers the loss, refinement, checkpoints."""

import json

import numpy as np
import pytest

torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from boatbench.baselines import models as M  # noqa: E402
from boatbench.baselines.checkpoint import CHECKPOINT_DIR, load_checkpoint, read_sidecar, save_checkpoint  # noqa: E402
from boatbench.baselines.so3_grid import grid_size, random_rotations  # noqa: E402
from boatbench.rotations import geodesic_distance_deg, viewpoint_to_rotation  # noqa: E402

SMALL = {"widths": [8, 16, 16, 32], "n_freq": 2, "train_level": 1, "eval_level": 2}


def _images(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    return torch.randint(0, 256, (n, 64, 64, 3), generator=g, dtype=torch.uint8)


@pytest.mark.parametrize("method,extra", [("hyperposepdf", {"hidden": 16}), ("implicitpdf", {"mlp": [16, 16]})])
def test_grid_distribution_is_normalised(method, extra):
    torch.manual_seed(0)
    model = M.build_model(method, {**SMALL, **extra}).eval()
    p, feat = model.grid_probs(_images(3), level=2)
    assert p.shape == (3, grid_size(2))
    assert torch.allclose(p.sum(1), torch.ones(3), atol=1e-5)
    # density p * N / pi^2 integrates (times the cell volume pi^2 / N) to 1
    dens = p.double() * p.shape[1] / np.pi ** 2
    assert torch.allclose((dens * np.pi ** 2 / p.shape[1]).sum(1), torch.ones(3, dtype=torch.float64))
    # the training objective at initialisation is near the uniform log density -log(pi^2) = -2.29
    R = torch.from_numpy(random_rotations(3, np.random.default_rng(0))).float()
    ld = model.log_density_of(_images(3), R, generator=torch.Generator().manual_seed(0))
    assert torch.all(ld.abs() < 3 * np.log(np.pi ** 2))


@pytest.mark.parametrize("method,extra", [("hyperposepdf", {"hidden": 16}), ("implicitpdf", {"mlp": [16, 16]})])
def test_a_few_training_steps_lower_the_loss(method, extra):
    torch.manual_seed(0)
    model = M.build_model(method, {**SMALL, **extra})
    x = _images(16)
    R = torch.from_numpy(viewpoint_to_rotation(np.linspace(0, 330, 16), 40.0, 0.0)).float()
    opt = torch.optim.Adam(model.parameters(), 3e-3)
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        model.eval()
        before = model.loss(x, R, generator=torch.Generator().manual_seed(1)).item()
    model.train()
    for _ in range(30):
        loss = model.loss(x, R, generator=g)
        opt.zero_grad()
        loss.backward()
        opt.step()
    model.eval()
    with torch.no_grad():
        after = model.loss(x, R, generator=torch.Generator().manual_seed(1)).item()
    assert after < before - 0.5


def test_refinement_never_lowers_the_score_and_stays_on_so3():
    torch.manual_seed(0)
    model = M.build_model("hyperposepdf", {**SMALL, "hidden": 16}).eval()
    x = _images(4)
    p, feat = model.grid_probs(x, level=2)
    R0 = model.grid(2)[p.argmax(1)]
    R = model.refine(feat, R0, steps=8)
    with torch.no_grad():
        assert torch.all(model.logits_pairwise(feat, R) >= model.logits_pairwise(feat, R0) - 1e-6)
    Rn = R.double().numpy()
    assert np.allclose(Rn @ Rn.transpose(0, 2, 1), np.eye(3), atol=1e-5)
    assert np.allclose(np.linalg.det(Rn), 1.0, atol=1e-5)
    out = M.predict(model, x.numpy(), level=2, refine_steps=3)
    assert out["yaw_probs"].shape == (4, 72) and np.allclose(out["yaw_probs"].sum(1), 1.0)
    assert ((out["yaw"] >= 0) & (out["yaw"] < 360)).all()


def test_denormals_are_flushed_only_inside_the_models():
    """Training and inference flush denormals (speed), but the process gets IEEE-754 back."""
    tiny = np.array([5e-324])
    with M.flushed_denormals():
        assert (tiny * 1.0)[0] == 0.0
    assert (tiny * 1.0)[0] > 0.0
    model = M.build_model("hyperposepdf", {**SMALL, "hidden": 16}).eval()
    M.predict(model, _images(2).numpy(), level=1, refine_steps=1)
    assert (tiny * 1.0)[0] > 0.0


def test_project_to_so3():
    A = torch.randn(5, 3, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    R = M.project_to_so3(A).numpy()
    assert np.allclose(R @ R.transpose(0, 2, 1), np.eye(3)) and np.allclose(np.linalg.det(R), 1.0)
    Q = random_rotations(3, np.random.default_rng(2))
    assert np.allclose(M.project_to_so3(torch.from_numpy(Q)).numpy(), Q)


def test_checkpoint_round_trip(tmp_path):
    torch.manual_seed(0)
    cfg = {"method": "hyperposepdf", "dataset": "synth-uav", "model": {**SMALL, "hidden": 16}}
    model = M.build_model("hyperposepdf", cfg["model"]).eval()
    path = save_checkpoint(tmp_path / "m.pt", model, "hyperposepdf", cfg, {"val": {"acc30": 1.0}})
    loaded, cfg2, method = load_checkpoint(path)
    assert method == "hyperposepdf" and cfg2 == cfg
    assert read_sidecar(path)["val"] == {"acc30": 1.0}
    x = _images(2)
    a, _ = model.grid_probs(x, level=1)
    b, _ = loaded.grid_probs(x, level=1)
    assert torch.allclose(a, b, atol=1e-3)            # fp16 weights
    from boatbench.errors import InputError

    with pytest.raises(InputError, match="expected a checkpoint of 'implicitpdf'"):
        load_checkpoint(path, expect_method="implicitpdf")
    (tmp_path / "bad.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="not a readable torch checkpoint"):
        load_checkpoint(tmp_path / "bad.pt")


SHIPPED = sorted(CHECKPOINT_DIR.glob("*.pt"))
#: Training seeds 1 and 2 of the shipped models (docs/results.md's seed spread); not in the wheel.
SEEDS = sorted((CHECKPOINT_DIR / "seeds").glob("*.pt"))


def test_every_seed_checkpoint_is_a_shipped_model_trained_on_this_world():
    """Seeds 1 and 2 of shipped models only, each trained on the current generator (docs/baselines.md
    lists which are there; a seed of an older world is removed, not kept beside the others)."""
    from boatbench.dataset.root import GENERATOR_VERSION

    names = {p.name for p in SEEDS}
    assert names and names <= {f"{p.stem}-seed{k}.pt" for p in SHIPPED for k in (1, 2)}
    for p in SEEDS:
        side = read_sidecar(p)
        assert side["config"]["seed"] == int(p.stem[-1]) and "val" in side and "small_val_subset" in side
        assert side["generator_version"] == GENERATOR_VERSION, p.name


def test_four_checkpoints_are_shipped():
    names = {p.name for p in SHIPPED}
    for m in ("hyperposepdf", "implicitpdf"):
        for d in ("synth-uav", "synth-usv"):
            assert f"{m}-{d}.pt" in names
    for p in SHIPPED:
        assert p.stat().st_size < 5_000_000
        side = json.loads(p.with_suffix(".json").read_text())
        assert {"config", "data_version", "val", "train_seconds", "small_val_subset"} <= set(side)


@pytest.mark.parametrize("path", SHIPPED + SEEDS, ids=[p.stem for p in SHIPPED + SEEDS])
def test_shipped_checkpoint_was_trained_with_its_shipped_config(path):
    """`boatbench baseline train --method M --dataset D` reruns exactly the shipped training.

    Settings added after a checkpoint was trained are absent from its recorded config; their
    defaults are the behaviour it was trained with (``complete_config``).
    """
    from boatbench.baselines.train import complete_config, load_config

    side = read_sidecar(path)
    want = load_config(method=side["method"], dataset=side["dataset"])
    if path in SEEDS:                         # scripts/train_seeds.py changes the seed alone
        want["seed"] = int(path.stem.rsplit("seed", 1)[1])
    assert complete_config(side["config"]) == want
    _, cfg, _ = load_checkpoint(path)
    assert cfg == side["config"]


@pytest.mark.parametrize("path", SHIPPED + SEEDS, ids=[p.stem for p in SHIPPED + SEEDS])
def test_shipped_checkpoint_reproduces_recorded_numbers(path, synth_root):
    from boatbench.baselines.train import evaluate_checkpointless

    from boatbench.synth import GENERATOR_VERSION

    side = read_sidecar(path)
    assert side.get("subset_generator_version") == GENERATOR_VERSION, (
        "the synthetic generator changed since this checkpoint's subset was recorded: retrain it "
        "(boatbench baseline train), which records the subset again")
    rec = side["small_val_subset"]
    model, cfg, _ = load_checkpoint(path)
    got = evaluate_checkpointless(model, cfg, synth_root, max_crops=rec["n"], keep_yaw=True)["metrics"]
    assert got["n"] == rec["n"]
    err = np.abs((np.array(got["yaw"]) - np.array(rec["yaw"]) + 180) % 360 - 180)
    assert np.median(err) < 0.05 and np.mean(err < 1.0) > 0.95
    assert got["acc30"] == pytest.approx(rec["acc30"], abs=100 / rec["n"] + 1e-9)
    assert got["median_error"] == pytest.approx(rec["median_error"], abs=1.0)


def test_large_grids_are_scored_in_query_blocks_with_the_same_result(monkeypatch):
    torch.manual_seed(0)
    for method, extra in (("hyperposepdf", {"hidden": 16}), ("implicitpdf", {"mlp": [16, 16]})):
        model = M.build_model(method, {**SMALL, **extra}).eval()
        x = _images(3)
        whole, _ = model.grid_probs(x, level=2)
        monkeypatch.setattr(M, "QUERY_CHUNK", 1000)          # 4608 queries in 5 blocks
        blocks, _ = model.grid_probs(x, level=2)
        monkeypatch.undo()
        assert torch.allclose(whole, blocks, atol=1e-7)


@pytest.mark.parametrize("dataset", ["synth-usv", "synth-uav"])
def test_pruned_implicitpdf_grid_equals_the_full_evaluation(dataset, synth_root):
    """The shipped Implicit-PDF on real crops: the pruned grid distribution (branch and bound,
    boatbench.baselines.pruned_grid) equals the one of every rotation evaluated, to 1e-9 (what it
    drops weighs under 4608 e^-30 of the mass; the rest is float32 rounding), with the same mode;
    and the predictions (yaw marginal, refined yaw) agree."""
    from boatbench.baselines.checkpoint import default_checkpoint
    from boatbench.baselines.crops import crop_dataset
    from boatbench.dataset.registry import load_split

    model, cfg, _ = load_checkpoint(default_checkpoint("implicitpdf", dataset))
    model.eval()
    cs = crop_dataset(load_split(dataset, "val", data_root=synth_root), size=cfg["data"]["crop_size"],
                      margin=cfg["data"]["margin"], default_pitch=cfg["data"]["default_pitch"])
    crops = cs.crops[:: max(1, len(cs) // 48)][:48]
    x = torch.from_numpy(crops)
    with M.flushed_denormals():
        pruned, _ = model.grid_probs(x)
        model.prune_nats = None
        full, _ = model.grid_probs(x)
        want = M.predict(model, crops, views=cs.view[:: max(1, len(cs) // 48)][:48])
        model.prune_nats = M.pruned_grid.PRUNE_NATS
    got = M.predict(model, crops, views=cs.view[:: max(1, len(cs) // 48)][:48])
    assert (pruned == 0).float().mean() > 0.5                 # most rotations were not evaluated
    assert (pruned - full).abs().max() < 1e-9
    assert torch.equal(pruned.argmax(1), full.argmax(1))
    assert np.abs(got["yaw_probs"] - want["yaw_probs"]).max() < 1e-9
    assert np.abs((got["yaw"] - want["yaw"] + 180) % 360 - 180).max() < 1e-3


def test_pruned_logits_keep_every_rotation_near_the_best():
    """Untrained heads (flat logits) and a head of three layers: the pruned logits are the full
    ones wherever these are within the margin of the best, -inf elsewhere."""
    from boatbench.baselines import pruned_grid

    torch.manual_seed(0)
    for mlp in ([16, 16], [32, 32, 32]):
        model = M.build_model("implicitpdf", {**SMALL, "mlp": mlp}).eval()
        with torch.no_grad():
            for p in model.head.parameters():
                p.mul_(40.0)                                   # spread the logits over > 30 nats
            feat = model.features(_images(4))
            q = model.prepare(M.encode_rotations(model.grid(2), model.n_freq))
            full = model.score(feat, q)
            got = pruned_grid.pruned_logits(model.head, model.vis(feat), q, pruned_grid.group_grid(q), 30.0)
        near = full >= full.max(1, keepdim=True).values - 30.0
        assert torch.allclose(got[near], full[near], rtol=1e-5, atol=1e-4)
        assert torch.isneginf(got[~near & (full < full.max(1, keepdim=True).values - 30.001)]).all()
        assert (~near).any()


@pytest.mark.parametrize("method", ["implicitpdf", "hyperposepdf"])
def test_predict_gives_the_same_bits_with_any_number_of_threads(method):
    """Batches run side by side in threads: every output bit is that of one thread alone."""
    from boatbench.baselines.checkpoint import default_checkpoint

    model, _, _ = load_checkpoint(default_checkpoint(method, "synth-usv"))
    crops = _images(40, seed=3).numpy()
    views = np.broadcast_to(np.eye(3), (40, 3, 3))
    one = M.predict(model, crops, views=views, batch=16, refine_steps=3, workers=1)
    for workers in (2, 3):
        got = M.predict(model, crops, views=views, batch=16, refine_steps=3, workers=workers)
        for key in one:
            np.testing.assert_array_equal(got[key], one[key])
