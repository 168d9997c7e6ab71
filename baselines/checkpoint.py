"""Checkpoints of the single-image models: a small torch file (fp16 weights) plus a JSON sidecar.

``<name>.pt`` holds ``{"format": "boatbench-baseline/2", "method", "config", "state_dict"}``;
``<name>.json`` beside it records the config, the data version (sha256 of the train annotation
file), training time and the validation metrics, so ``boatbench baseline list`` can show them
without torch.
"""

from __future__ import annotations

import json
from pathlib import Path

from boatbench.errors import InputError

#: /2: the models predict the ray-relative rotation (:mod:`boatbench.baselines.viewpoint`);
#: /1 checkpoints (camera-relative labels) are refused with a hint to retrain.
FORMAT = "boatbench-baseline/2"
CHECKPOINT_DIR = Path(__file__).resolve().parent / "checkpoints"


def default_checkpoint(method: str, dataset: str) -> Path:
    """The shipped checkpoint of a method for a dataset: ``checkpoints/<method>-<dataset>.pt``."""
    return CHECKPOINT_DIR / f"{method}-{dataset}.pt"


def seed_checkpoint(method: str, dataset: str, seed: int) -> Path:
    """The checkpoint of training seed ``seed``: the shipped one for 0, else
    ``checkpoints/seeds/<method>-<dataset>-seed<k>.pt`` (results.md's seed spread; not in the wheel)."""
    if seed == 0:
        return default_checkpoint(method, dataset)
    return CHECKPOINT_DIR / "seeds" / f"{method}-{dataset}-seed{seed}.pt"


def sidecar_path(path) -> Path:
    return Path(path).with_suffix(".json")


def save_checkpoint(path, model, method: str, config: dict, record: dict) -> Path:
    """Write the weights (fp16 floats) and the sidecar JSON; returns the .pt path."""
    import torch

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {k: (v.half() if v.is_floating_point() else v) for k, v in model.state_dict().items()}
    torch.save({"format": FORMAT, "method": method, "config": config, "state_dict": state}, path)
    side = dict(record, method=method, config=config, checkpoint=path.name,
                size_bytes=path.stat().st_size)
    sidecar_path(path).write_text(json.dumps(side, indent=2, sort_keys=True) + "\n")
    return path


def read_sidecar(path) -> dict | None:
    p = sidecar_path(path)
    if not p.exists():
        return None
    return json.loads(p.read_text())


def load_checkpoint(path, expect_method: str | None = None):
    """Load a checkpoint -> (model in eval mode, its config dict, method name).

    Raises InputError for a missing or foreign file, or one for another method.
    """
    import torch

    from boatbench.baselines.models import build_model

    path = Path(path)
    if not path.exists():
        raise InputError("checkpoint not found", file=str(path))
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # a corrupt or non-torch file is the user's input
        raise InputError(f"not a readable torch checkpoint ({type(exc).__name__}: {exc})", file=str(path)) from None
    if isinstance(blob, dict) and blob.get("format") == "boatbench-baseline/1":
        raise InputError("a checkpoint of format 'boatbench-baseline/1' (camera-relative labels) cannot be "
                         "used any more: retrain it with `boatbench baseline train`", file=str(path),
                         pointer="/format")
    if not isinstance(blob, dict) or blob.get("format") != FORMAT:
        raise InputError(f"expected a boatbench baseline checkpoint (format {FORMAT!r}), "
                         f"got {describe(blob)}", file=str(path), pointer="/format")
    method = blob["method"]
    if expect_method is not None and method != expect_method:
        raise InputError(f"expected a checkpoint of {expect_method!r}, got one of {method!r}",
                         file=str(path), pointer="/method")
    config = blob["config"]
    try:
        model = build_model(method, config.get("model", {}))
    except ValueError as exc:
        raise InputError(str(exc), file=str(path), pointer="/config/model") from None
    model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in blob["state_dict"].items()})
    model.eval()
    return model, config, method


def describe(blob) -> str:
    if isinstance(blob, dict):
        return f"format {blob.get('format')!r}"
    return type(blob).__name__
