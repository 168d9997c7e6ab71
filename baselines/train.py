"""Training of the single-image models (HyperPosePDF, Implicit-PDF) on a dataset's train split.

A config (``configs/<method>-<dataset>.json``) fixes everything: seed, model sizes, optimiser,
epochs, crop settings. Training maximises the log density of the true relative rotation
``viewpoint.label_rotations(yaw, view)`` (boat -> the camera looking through the box, see
:mod:`boatbench.baselines.viewpoint`) on a
randomly rotated coarse grid containing it; validation evaluates the fixed finer grid. The result
is ``checkpoints/<method>-<dataset>.pt`` (fp16 weights) with a JSON sidecar holding the config,
the data version (sha256 of the train annotations), the training time and the val metrics.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import os
import time
from pathlib import Path

import numpy as np

from boatbench.angles import yaw_error_deg
from boatbench.baselines.viewpoint import label_rotations
from boatbench.errors import InputError

CONFIG_DIR = Path(__file__).resolve().parent / "configs"
VAL_SUBSET = 48          # labelled small-preset val crops whose predictions the sidecar records (tests)

DEFAULT_CONFIG = {
    "seed": 0,
    "model": {"backbone": "small", "pretrained": None, "widths": [16, 32, 64, 128], "n_freq": 3,
              "train_level": 1, "eval_level": 2},
    "train": {"epochs": 10, "steps": None, "batch_size": 64, "optimizer": "adamw", "lr": 2e-3,
              "weight_decay": 1e-4, "schedule": "cosine", "warmup_steps": 100, "grad_clip": None,
              "jitter": 0.25, "shift": 4, "flip": True, "box_jitter": 0.0, "threads": None,
              "max_train_crops": None, "num_workers": 0, "amp": True, "save_every": None},
    "data": {"crop_size": 64, "margin": 0.25, "default_pitch": 30.0, "source": "cache"},
    "eval": {"yaw_bins": 72, "refine_steps": 10, "val_max_crops": None},
}

#: Config sections whose keys are fixed (the model section depends on the method).
CHECKED_SECTIONS = ("train", "data", "eval")
#: Allowed values of the settings that are names.
CHOICES = {("train", "optimizer"): ("adam", "adamw"), ("train", "schedule"): ("cosine", "constant"),
           ("data", "source"): ("cache", "frames")}
TRAIN_STATE_FORMAT = "boatbench-train-state/1"
#: Numeric and boolean settings: (kind, smallest allowed value, null allowed). kind "int" | "num" | "bool".
VALUE_RULES = {
    ("seed",): ("int", 0, False),
    ("train", "epochs"): ("int", 1, False), ("train", "steps"): ("int", 1, True),
    ("train", "batch_size"): ("int", 1, False), ("train", "lr"): ("num", 0, False),
    ("train", "weight_decay"): ("num", 0, False), ("train", "warmup_steps"): ("int", 0, False),
    ("train", "grad_clip"): ("num", 0, True), ("train", "jitter"): ("num", 0, False),
    ("train", "shift"): ("int", 0, False), ("train", "flip"): ("bool", None, False),
    ("train", "box_jitter"): ("num", 0, False), ("train", "threads"): ("int", 1, True),
    ("train", "max_train_crops"): ("int", 1, True), ("train", "num_workers"): ("int", 0, False),
    ("train", "amp"): ("bool", None, False), ("train", "save_every"): ("int", 1, True),
    ("data", "crop_size"): ("int", 8, False), ("data", "margin"): ("num", 0, False),
    ("data", "default_pitch"): ("num", -90, False),
    ("eval", "yaw_bins"): ("int", 1, False), ("eval", "refine_steps"): ("int", 0, False),
    ("eval", "val_max_crops"): ("int", 1, True),
}
#: Keys allowed besides the defaults' and absent unless given (so a config written before the key stays as trained):
#: data.box_jitter_copies, jittered copies of the training boxes (box_noise.add_jittered_copies; 0 = none).
OPTIONAL_KEYS = {"data": ("box_jitter_copies",)}


def _value_problem(value, kind: str, lowest, nullable: bool) -> str | None:
    if value is None:
        return None if nullable else "expected a value, got null"
    if kind == "bool":
        return None if isinstance(value, bool) else f"expected true or false, got {value!r}"
    number = isinstance(value, (int, float)) and not isinstance(value, bool)
    if kind == "int" and not (number and float(value).is_integer()):
        return f"expected an integer, got {value!r}"
    if not number or not math.isfinite(value):
        return f"expected a number, got {value!r}"
    if value < lowest:
        return f"expected at least {lowest}, got {value!r}"
    return None


def complete_config(cfg: dict) -> dict:
    """``cfg`` over the defaults: a config recorded before a setting existed gets the setting's
    default, which is the behaviour it was trained with (new settings default to the old behaviour)."""
    out = copy.deepcopy(DEFAULT_CONFIG)
    for k, v in cfg.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k].update(copy.deepcopy(v))
        else:
            out[k] = copy.deepcopy(v)
    return out


SCALES = ("cpu", "paper")


def config_path(method: str, dataset: str, scale: str = "cpu") -> Path:
    """Shipped config: ``<method>-<dataset>.json`` (CPU scale) or ``<method>-<dataset>-paper.json``."""
    return CONFIG_DIR / (f"{method}-{dataset}.json" if scale == "cpu" else f"{method}-{dataset}-{scale}.json")


def load_config(path=None, *, method: str | None = None, dataset: str | None = None, scale: str = "cpu") -> dict:
    """A training config: the file ``path``, else the shipped one of (method, dataset, scale), over the defaults."""
    if path is None:
        if method is None or dataset is None:
            raise InputError("give --config FILE, or --method and --dataset")
        path = config_path(method, dataset, scale)
        if not path.exists():
            raise InputError(f"no shipped config for method {method!r} on dataset {dataset!r} at {scale} scale "
                             f"(expected {path.name} in {CONFIG_DIR})")
    path = Path(path)
    try:
        user = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise InputError("config file not found", file=str(path)) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"expected JSON, got a syntax error at line {exc.lineno} column {exc.colno}",
                         file=str(path)) from None
    if not isinstance(user, dict):
        raise InputError("expected a JSON object", file=str(path), pointer="")
    cfg = copy.deepcopy(DEFAULT_CONFIG)
    for k, v in user.items():
        if isinstance(v, dict) and isinstance(cfg.get(k), dict):
            if k in CHECKED_SECTIONS:
                for sub in v:
                    if sub not in DEFAULT_CONFIG[k] and sub not in OPTIONAL_KEYS.get(k, ()):
                        hint = " (renamed to default_pitch)" if sub == "default_elevation" else ""
                        raise InputError(f"unknown key {sub!r}{hint}; expected one of "
                                         f"{', '.join([*DEFAULT_CONFIG[k], *OPTIONAL_KEYS.get(k, ())])}",
                                         file=str(path), pointer=f"/{k}/{sub}")
            cfg[k].update(v)
        else:
            cfg[k] = v
    if method is not None:
        cfg["method"] = method
    if dataset is not None:
        cfg["dataset"] = dataset
    for key in ("method", "dataset"):
        if not isinstance(cfg.get(key), str):
            raise InputError(f'expected a string "{key}"', file=str(path), pointer=f"/{key}")
    from boatbench.baselines.models import MODEL_CLASSES, model_keys

    if cfg["method"] not in MODEL_CLASSES:
        raise InputError(f"unknown method {cfg['method']!r}; expected one of {', '.join(sorted(MODEL_CLASSES))}",
                         file=str(path), pointer="/method")
    if isinstance(cfg.get("model"), dict):
        allowed = model_keys(cfg["method"])
        for sub in cfg["model"]:
            if sub not in allowed:
                raise InputError(f"unknown key {sub!r} for {cfg['method']}; expected one of {', '.join(allowed)}",
                                 file=str(path), pointer=f"/model/{sub}")
    for keys, rule in VALUE_RULES.items():
        value = cfg
        for k in keys:
            value = value[k]
        problem = _value_problem(value, *rule)
        if problem:
            raise InputError(problem, file=str(path), pointer="/" + "/".join(keys))
    for (sec, key), allowed in CHOICES.items():
        if cfg[sec][key] not in allowed:
            raise InputError(f"expected one of {', '.join(allowed)}, got {cfg[sec][key]!r}", file=str(path),
                             pointer=f"/{sec}/{key}")
    if float(cfg["train"]["box_jitter"] or 0) > 0 and cfg["data"]["source"] != "frames":
        raise InputError('box jitter cuts crops from the frames: set data.source to "frames"', file=str(path),
                         pointer="/train/box_jitter")
    return cfg


def data_version(dataset) -> str:
    """sha256 of the annotation file(s) a split was loaded from (all ``gt/gt.txt`` of a sequence layout)."""
    src = Path(dataset.source) if dataset.source else None
    h = hashlib.sha256()
    if src is not None and src.is_file():
        h.update(src.read_bytes())
    elif src is not None and src.is_dir():
        for p in sorted(src.glob("*/gt/gt.txt")):
            h.update(p.parent.parent.name.encode())
            h.update(p.read_bytes())
    else:
        for v in dataset:
            h.update(v.name.encode())
            h.update(np.ascontiguousarray(v.boxes.bbox).tobytes())
            h.update(np.ascontiguousarray(v.boxes.yaw).tobytes())
    return h.hexdigest()


def yaw_metrics(pred, truth) -> dict:
    """acc30/acc15 (%, inclusive), median/mean error (degrees) of point predictions."""
    e = yaw_error_deg(np.asarray(pred), np.asarray(truth))
    if e.size == 0:
        return {"n": 0}
    return {"n": int(e.size), "acc30": float(np.mean(e <= 30.0) * 100), "acc15": float(np.mean(e <= 15.0) * 100),
            "median_error": float(np.median(e)), "mean_error": float(np.mean(e))}


def load_crops(dataset_id: str, split: str, cfg: dict, data_root=None, progress: bool = False):
    """Load a split and its (cached) crops -> (Dataset, CropSet)."""
    from boatbench.baselines.crops import cache_folder, crop_dataset
    from boatbench.dataset.registry import load_split
    from boatbench.dataset.root import data_root_for

    root = data_root_for(dataset_id, data_root)
    ds = load_split(dataset_id, split, data_root=root)
    d = cfg["data"]
    cs = crop_dataset(ds, size=d["crop_size"], margin=d["margin"], cache_dir=cache_folder(root),
                      default_pitch=d["default_pitch"], progress=progress)
    if split == "train" and d.get("box_jitter_copies"):     # detector-box noise (box_noise.py)
        from boatbench.baselines.box_noise import add_jittered_copies

        cs = add_jittered_copies(ds, cs, d["box_jitter_copies"], data_root=root, size=d["crop_size"],
                                 margin=d["margin"], default_pitch=d["default_pitch"],
                                 cache_dir=cache_folder(root), seed=int(cfg.get("seed", 0)), progress=progress)
    return ds, cs


def load_train_boxes(dataset_id: str, cfg: dict, data_root=None, progress: bool = False):
    """The train split's boxes as a torch dataset -> (Dataset, CropSet of the kept rows, torch dataset).

    ``data.source = "cache"``: the cached crops (:class:`crops.CachedCrops`); ``"frames"``: crops cut
    from the images on access, with ``train.box_jitter`` (:class:`crops.FrameCrops`). Rows: the
    labelled boxes, at most ``train.max_train_crops`` of them (a seeded random subset).
    """
    from boatbench.baselines.crops import CachedCrops, FrameCrops, box_set
    from boatbench.dataset.registry import load_split
    from boatbench.dataset.root import resolve_data_root

    d, tc = cfg["data"], cfg["train"]
    rng = np.random.default_rng(int(cfg["seed"]))
    if d["source"] == "cache":
        train_ds, tr = load_crops(dataset_id, "train", cfg, data_root, progress)
        paths = None
    else:
        train_ds = load_split(dataset_id, "train", data_root=resolve_data_root(data_root))
        tr, paths = box_set(train_ds, default_pitch=d["default_pitch"])
    keep = np.flatnonzero(tr.labelled)
    if tc.get("max_train_crops"):
        keep = rng.permutation(keep)[: int(tc["max_train_crops"])]
    tr = tr.take(keep)
    if len(tr) == 0:
        raise InputError(f"no labelled boxes in {dataset_id}/train")
    if paths is None:
        items = CachedCrops(tr.crops, label_rotations(tr.yaw, tr.view))
    else:
        items = FrameCrops(train_ds, tr, paths[keep], size=d["crop_size"], margin=d["margin"],
                           default_pitch=d["default_pitch"], box_jitter=float(tc["box_jitter"] or 0),
                           seed=int(cfg["seed"]))
    return train_ds, tr, items, rng


def train_state_path(checkpoint_path) -> Path:
    """Where the resumable training state of a checkpoint goes: ``<name>.train.ckpt`` beside it."""
    p = Path(checkpoint_path)
    return p.with_name(p.stem + ".train.ckpt")


def read_train_state(path) -> dict:
    """A training state written by :func:`train` (``--resume``). InputError for a missing or foreign file."""
    import torch

    path = Path(path)
    if not path.is_file():
        raise InputError("training state not found", file=str(path))
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)   # no pickled code from a user's file
    except Exception as exc:
        raise InputError(f"not a readable training state ({type(exc).__name__})", file=str(path)) from None
    if not isinstance(blob, dict) or blob.get("format") != TRAIN_STATE_FORMAT:
        raise InputError(f"expected a training state of format {TRAIN_STATE_FORMAT!r} (written beside the "
                         f"checkpoint as <name>.train.ckpt)", file=str(path), pointer="/format")
    return blob


def train(cfg: dict | None, *, data_root=None, out=None, epochs: int | None = None, steps: int | None = None,
          progress: bool = False, log=None, subset_root=None, device: str = "auto", weights=None,
          resume=None, stop_after: int | None = None, save_every: int | None = None) -> dict:
    """Train one model from a config; write the checkpoint and sidecar; return the sidecar record.

    ``device``: auto | cpu | cuda | mps (under ``torchrun`` each process takes GPU ``LOCAL_RANK``,
    see :mod:`boatbench.baselines.distributed`); ``weights``: the backbone's initial weights
    ("imagenet" or a torchvision state_dict file; default ``model.pretrained``); ``resume``: a
    training state (``<name>.train.ckpt``) to continue from, its config replacing ``cfg``;
    ``save_every`` (default ``train.save_every``): write that state every so many steps and at the
    end; ``stop_after``: stop after that many steps (the schedule stays the full one), write the
    state and return ``{"stopped_at", "state"}``.
    ``subset_root``: a data root with the small synthetic preset (seed 0); the predictions on its
    first labelled val crops are recorded, so tests can check that a shipped checkpoint reproduces.
    """
    import torch
    from torch.utils.data import DataLoader
    from tqdm import tqdm

    from boatbench.baselines import distributed
    from boatbench.baselines.checkpoint import default_checkpoint, save_checkpoint
    from boatbench.baselines.crops import EpochBatches, augment, batch_as_is
    from boatbench.baselines.models import build_model, flushed_denormals, set_threads

    state = read_train_state(resume) if resume is not None else None
    if state is not None:
        cfg = state["config"]
    cfg = copy.deepcopy(cfg)
    method, dataset_id = cfg["method"], cfg["dataset"]
    tc = cfg["train"]
    if epochs is not None:
        tc["epochs"], tc["steps"] = int(epochs), None
    if steps is not None:
        tc["steps"] = int(steps)
    try:
        ctx = distributed.setup(device)
    except ValueError as exc:
        raise InputError(str(exc), pointer="device") from None
    dev = ctx.device
    if dev.type == "cpu":
        set_threads(tc.get("threads"))
    use_amp = bool(tc["amp"]) and dev.type == "cuda"
    amp_dtype = torch.bfloat16 if use_amp and torch.cuda.is_bf16_supported() else torch.float16
    seed = int(cfg["seed"])
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed + 1_000_003 * ctx.rank)
    # built first (a bad model setting is reported before the data is read); nothing between the
    # seeding and here draws from torch's generator, so the initial weights are as before
    init = weights if weights is not None else cfg["model"].get("pretrained")
    try:
        model = build_model(method, cfg["model"], init_weights=None if state is not None else init)
    except ValueError as exc:
        raise InputError(str(exc), pointer="/model" if weights is None else "--weights") from None
    weights_source = getattr(model, "weights_source", None) if state is None else state["record"].get("weights_source")

    t0 = time.time()
    train_ds, tr, items, rng = load_train_boxes(dataset_id, cfg, data_root, progress)
    t_data = time.time() - t0

    bs = int(tc["batch_size"])
    if bs % ctx.world_size:
        raise InputError(f"train.batch_size {bs} is not divisible by the {ctx.world_size} processes",
                         pointer="/train/batch_size")
    steps_per_epoch = max(1, len(tr) // bs)
    total = int(tc["steps"]) if tc.get("steps") else steps_per_epoch * int(tc["epochs"])
    n_epochs = math.ceil(total / steps_per_epoch)
    warm = int(tc["warmup_steps"])

    def lr_factor(step):
        if step < warm:
            return (step + 1) / warm
        if tc["schedule"] == "constant":
            return 1.0
        return 0.5 * (1 + math.cos(math.pi * (step - warm) / max(1, total - warm)))

    model.to(dev)
    net = model
    if ctx.distributed:
        from torch.nn.parallel import DistributedDataParallel

        net = DistributedDataParallel(model, device_ids=[dev.index] if dev.type == "cuda" else None)
    opt_cls = torch.optim.AdamW if tc["optimizer"] == "adamw" else torch.optim.Adam
    opt = opt_cls(model.parameters(), lr=tc["lr"], weight_decay=tc["weight_decay"])
    sched = torch.optim.lr_scheduler.LambdaLR(opt, lr_factor)
    fp16 = use_amp and amp_dtype == torch.float16
    scaler = (torch.amp.GradScaler(dev.type, enabled=fp16) if hasattr(torch.amp, "GradScaler")
              else torch.cuda.amp.GradScaler(enabled=fp16))          # torch < 2.3

    if out is None and resume is not None and Path(resume).name.endswith(".train.ckpt"):
        out = Path(resume).with_name(Path(resume).name[: -len(".train.ckpt")] + ".pt")   # beside its state
    path = Path(out) if out else default_checkpoint(method, dataset_id)
    if path.suffix != ".pt":
        path = path / f"{method}-{dataset_id}.pt"
    state_file = train_state_path(path)
    save_every = save_every if save_every is not None else tc.get("save_every")

    step, losses, epoch_rng_state, start_epoch, skip = 0, [], None, 0, 0
    if state is not None:
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        scaler.load_state_dict(state["scaler"])
        step, losses = int(state["step"]), list(state["losses"])
        start_epoch, skip = divmod(step, steps_per_epoch)
        rng.bit_generator.state = state["epoch_rng_state"]
        gen.set_state(state["generator"][ctx.rank] if ctx.rank < len(state["generator"]) else state["generator"][0])
        torch.set_rng_state(state["torch_rng"])
    start_step = step

    def write_state():
        gens = [g.encode("latin-1") for g in distributed.gather_strings(ctx, gen.get_state().numpy().tobytes().decode("latin-1"))]
        if ctx.is_main:
            blob = {"format": TRAIN_STATE_FORMAT, "config": cfg, "step": step, "losses": losses,
                    "model": model.state_dict(), "optimizer": opt.state_dict(), "scheduler": sched.state_dict(),
                    "scaler": scaler.state_dict(),
                    # at an epoch boundary the numpy generator already stands at the next epoch's start
                    "epoch_rng_state": (rng.bit_generator.state if step % steps_per_epoch == 0
                                        else epoch_rng_state),
                    "generator": [torch.frombuffer(bytearray(g), dtype=torch.uint8) for g in gens],
                    "torch_rng": torch.get_rng_state(), "record": {"weights_source": weights_source}}
            state_file.parent.mkdir(parents=True, exist_ok=True)
            tmp = state_file.with_name(state_file.name + f".{os.getpid()}.tmp")
            torch.save(blob, tmp)
            os.replace(tmp, state_file)

    def epoch_batches(ep):
        if not ctx.distributed:
            perm = rng.permutation(len(tr))
            return [perm[i * bs:(i + 1) * bs] for i in range(steps_per_epoch)]
        from torch.utils.data import DistributedSampler

        sampler = DistributedSampler(range(len(tr)), num_replicas=ctx.world_size, rank=ctx.rank, shuffle=True,
                                     seed=seed, drop_last=True)
        sampler.set_epoch(ep)
        idx = np.fromiter(iter(sampler), dtype=np.int64)
        per = bs // ctx.world_size
        return [idx[i * per:(i + 1) * per] for i in range(min(steps_per_epoch, len(idx) // per))]

    model.train()
    t1 = time.time()
    bar = tqdm(total=total, initial=step, desc=f"train {method}/{dataset_id}", unit="step",
               disable=not (progress and ctx.is_main))
    stop = min(total, int(stop_after)) if stop_after is not None else total
    workers = int(tc["num_workers"] or 0)
    schedule = EpochBatches()
    loader = DataLoader(items, batch_sampler=schedule, collate_fn=batch_as_is, num_workers=workers,
                        persistent_workers=workers > 0, pin_memory=dev.type == "cuda",
                        generator=torch.Generator().manual_seed(seed))
    for ep in range(start_epoch, n_epochs):
        if step >= stop:
            break
        epoch_rng_state = rng.bit_generator.state
        batches = epoch_batches(ep)
        if ep == start_epoch:
            batches = batches[skip:]
        schedule.batches = [[(ep, int(i)) for i in b] for b in batches]
        for images, labels in loader:
            if step >= stop:
                break
            x, R = augment(images, labels, gen, jitter=tc["jitter"], shift=tc["shift"], flip=tc["flip"])
            x, R = x.to(dev, non_blocking=True), R.float().to(dev, non_blocking=True)
            with flushed_denormals():
                with torch.autocast(dev.type, dtype=amp_dtype, enabled=use_amp):
                    loss = net(x, R, generator=gen)
                opt.zero_grad(set_to_none=True)
                scaler.scale(loss).backward()
                if tc.get("grad_clip"):
                    scaler.unscale_(opt)
                    torch.nn.utils.clip_grad_norm_(model.parameters(), float(tc["grad_clip"]))
                scaler.step(opt)
                scaler.update()
                sched.step()
            losses.append(loss.item())
            step += 1
            bar.update(1)
            if step % 20 == 0:
                bar.set_postfix(loss=f"{np.mean(losses[-20:]):.3f}", epoch=ep)
            if save_every and step % int(save_every) == 0 and step < stop:
                write_state()
        if log is not None and ctx.is_main:
            log(f"epoch {ep}: loss {np.mean(losses[-steps_per_epoch:]):.4f}")
    bar.close()
    t_train = time.time() - t1
    if step < total:                              # stopped early: the state is the result
        write_state()
        distributed.teardown(ctx)
        return {"stopped_at": step, "state": str(state_file), "total_steps": total}
    if save_every:
        write_state()
    digests = distributed.gather_strings(ctx, distributed.parameters_digest(model))
    distributed.teardown(ctx)                     # the last collective; rank 0 validates alone
    if not ctx.is_main:
        return {"rank": ctx.rank, "parameters_sha256": digests[ctx.rank]}

    record = {
        "dataset": dataset_id,
        "data_version": data_version(train_ds),
        "train_boxes": int(len(tr)),
        "steps": step,
        "epochs": int(tc["epochs"]) if not tc.get("steps") else n_epochs,
        "train_seconds": round(t_train, 1),
        "data_seconds": round(t_data, 1),
        "train_crops_per_second": round((step - start_step) * bs / max(t_train, 1e-9), 1),
        "first_loss": float(np.mean(losses[:20])),
        "final_loss": float(np.mean(losses[-max(1, steps_per_epoch):])),
        "torch": torch.__version__,
        "generator_version": _generator_version(),
        "device": str(dev.type),
        "world_size": ctx.world_size,
        "amp": str(amp_dtype).replace("torch.", "") if use_amp else None,
        "weights_source": weights_source,
    }
    if start_step:
        record["resumed_at_step"] = start_step
    if ctx.distributed:
        record["rank_parameters_sha256"] = digests
    save_checkpoint(path, model, method, cfg, record)
    # Validate the model as shipped (fp16 weights reloaded), so the recorded numbers reproduce.
    from boatbench.baselines.checkpoint import load_checkpoint

    shipped, _, _ = load_checkpoint(path)
    shipped.to(dev)
    val = evaluate_checkpointless(shipped, cfg, data_root, progress)
    record.update({"val": val["metrics"], "val_seconds": val["seconds"],
                   "val_crops_per_second": val["crops_per_second"]})
    if subset_root is not None:
        record["subset_generator_version"] = _generator_version()
        record["small_val_subset"] = evaluate_checkpointless(shipped, cfg, subset_root, False,
                                                             max_crops=VAL_SUBSET, keep_yaw=True)["metrics"]
    save_checkpoint(path, model, method, cfg, record)
    record["checkpoint"] = str(path)
    return record


def evaluate_checkpointless(model, cfg: dict, data_root=None, progress: bool = False,
                            max_crops: int | None = None, keep_yaw: bool = False) -> dict:
    """Val metrics of a model on the labelled val crops (point estimate = refined SO(3) mode).

    ``max_crops``: only the first so many labelled crops (in file order); ``keep_yaw``: also
    return the predicted yaws (rounded to 1e-3 degrees) in the metrics.
    """
    from boatbench.baselines.models import predict

    _, va = load_crops(cfg["dataset"], "val", cfg, data_root, progress)
    va = va.take(np.flatnonzero(va.labelled))
    ev = cfg["eval"]
    limit = max_crops or ev.get("val_max_crops")
    if limit:
        va = va.take(np.arange(min(len(va), int(limit))))
    t = time.time()
    out = predict(model, va.crops, views=va.view, yaw_bins=ev["yaw_bins"], refine_steps=ev["refine_steps"])
    dt = time.time() - t
    metrics = yaw_metrics(out["yaw"], va.yaw)
    if keep_yaw:
        metrics["yaw"] = [round(float(y), 3) for y in out["yaw"]]
    return {"metrics": metrics, "seconds": round(dt, 1), "crops_per_second": round(len(va) / max(dt, 1e-9), 1)}


def _generator_version():
    try:
        from boatbench.synth import GENERATOR_VERSION

        return GENERATOR_VERSION
    except ImportError:  # pragma: no cover
        return None
