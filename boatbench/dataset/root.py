"""Where datasets live: the data root.

Resolution order: the ``--data-root`` argument, else ``$BOATBENCH_DATA``, else the per-user cache
``$XDG_CACHE_HOME/boatbench/data`` (``~/.cache/boatbench/data``). Looking a root up never writes:
in the default cache a synthetic split that is absent or was written by another generator
version raises :class:`SyntheticNotGenerated`; the command line then generates just that
dataset's split there (default preset, seed 0; :func:`boatbench.synth.cache.ensure_synthetic`),
says so and goes on. A marker per split, ``<root>/<dataset>/.synth-<split>``, records the
generator version, preset, seed and video-effects flag; ``<root>/.synth-version`` marks a
whole-benchmark render (roots written before the per-split markers).
"""

from __future__ import annotations

import os
from pathlib import Path

from boatbench import __version__
from boatbench.errors import InputError

SYNTH_DATASETS = ("synth-uav", "synth-usv")
SYNTH_SPLITS = ("train", "val", "test")
MARKER = ".synth-version"
#: Bumped whenever the synthetic generator's files change; cached data roots are regenerated then.
GENERATOR_VERSION = 12
#: Whether a preset renders with the video effects (``synth.generate.PRESETS`` takes it from here);
#: a split whose marker records another setting than its preset's is not current.
PRESET_VIDEO_EFFECTS = {"small": False, "default": True}


class SyntheticNotGenerated(InputError):
    """The default cache lacks (a split of) the current synthetic benchmark.

    ``root``: where it belongs; ``dataset``: the synth-* dataset (None: both); ``splits``: the
    splits of it that are missing or outdated (all three when the command needs every split)."""

    def __init__(self, root: Path, dataset: str | None = None, splits=SYNTH_SPLITS):
        self.root = Path(root)
        self.dataset = dataset
        self.splits = tuple(splits)
        what = "the synthetic benchmark"
        flags = ""
        if dataset is not None:
            what = f"{dataset} {', '.join(self.splits)}"
            flags = f" --dataset {dataset}" + (f" --split {self.splits[0]}" if len(self.splits) == 1 else "")
        super().__init__(f"{what} is not generated yet (or is outdated) here: run "
                         f"`boatbench data synth --out {self.root}{flags}`, or pass --data-root", file=str(self.root))


def default_cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "boatbench" / "data"


def generator_version() -> str:
    """Version stamp of the synthetic generator, as the marker records it."""
    return f"{__version__}+gen{GENERATOR_VERSION}"


def resolve_data_root(arg=None) -> Path:
    """The data root (see module docstring); nothing is generated or written."""
    if arg:
        return Path(arg).expanduser()
    env = os.environ.get("BOATBENCH_DATA")
    if env:
        return Path(env).expanduser()
    return default_cache_root()


def in_default_cache(root: Path) -> bool:
    """Whether ``root`` is the per-user cache that the command line fills with synth-* on first use
    (and ``$BOATBENCH_DATA`` does not name another root)."""
    return not os.environ.get("BOATBENCH_DATA") and Path(root).expanduser() == default_cache_root()


def data_root_for(dataset: str, arg=None, split: str | None = None, *, every_split: bool = False) -> Path:
    """The data root holding ``dataset``.

    In the default cache (see :func:`in_default_cache`) the synth-* split ``split`` (when given
    and one of ``SYNTH_SPLITS``), or every split (``every_split``), must be current there;
    otherwise :class:`SyntheticNotGenerated` names the missing or outdated splits. With neither,
    nothing is checked (the loaders of a split check it). Nothing is generated or written."""
    root = resolve_data_root(arg)
    if dataset not in SYNTH_DATASETS or not in_default_cache(root):
        return root
    if every_split:
        need = SYNTH_SPLITS
    else:
        need = (split,) if split in SYNTH_SPLITS else ()
    stale = tuple(s for s in need if not split_is_current(root, dataset, s))
    if stale:
        raise SyntheticNotGenerated(root, dataset, stale)
    return root


def split_marker(root: Path, dataset: str, split: str) -> Path:
    """The marker of one generated split: ``<root>/<dataset>/.synth-<split>``."""
    return Path(root) / dataset / f".synth-{split}"


def split_on_disk(root: Path, dataset: str, split: str) -> bool:
    """Whether ground truth of a synth-* split is on disk (current or not)."""
    d = Path(root) / dataset
    if dataset == "synth-uav":
        return (d / "annotations" / f"instances_{split}.json").is_file()
    return (d / split).is_dir()


def marker_text(preset: str, seed: int, video_effects: bool | None = None) -> str:
    """What a marker records: the generator version, the preset, the seed and the video effects
    (``None``: the preset's setting)."""
    if video_effects is None:
        video_effects = PRESET_VIDEO_EFFECTS.get(preset, False)
    return f"{generator_version()} preset={preset} seed={int(seed)} video_effects={int(bool(video_effects))}\n"


def _marker_is_current(text: str) -> bool:
    """A marker of the current generator whose video-effects setting is its preset's (a marker
    without the setting predates the effects: off)."""
    words = text.split()
    fields = dict(w.split("=", 1) for w in words[1:] if "=" in w)
    expected = PRESET_VIDEO_EFFECTS.get(fields.get("preset", ""), False)
    return bool(words) and words[0] == generator_version() and fields.get("video_effects", "0") == str(int(expected))


def split_is_current(root: Path, dataset: str, split: str) -> bool:
    """Whether ``dataset``/``split`` in ``root`` was written by the current generator, with the
    default preset's video-effects setting.

    Its own marker decides; a root without per-split markers falls back on the root marker of a
    whole-benchmark render (``.synth-version``)."""
    if not split_on_disk(root, dataset, split):
        return False
    marker = split_marker(root, dataset, split)
    if marker.is_file():
        return _marker_is_current(marker.read_text())
    return _root_marker_current(Path(root))


def _root_marker_current(root: Path) -> bool:
    marker = root / MARKER
    if not (marker.is_file() and all((root / d).is_dir() for d in SYNTH_DATASETS)):
        return False
    return _marker_is_current(marker.read_text())


def synthetic_is_current(root: Path) -> bool:
    """Whether every split of both synth-* datasets in ``root`` is current."""
    root = Path(root)
    if not any(split_marker(root, d, s).is_file() for d in SYNTH_DATASETS for s in SYNTH_SPLITS):
        return _root_marker_current(root)
    return all(split_is_current(root, d, s) for d in SYNTH_DATASETS for s in SYNTH_SPLITS)


def write_split_marker(root: Path, dataset: str, split: str, preset: str, seed: int,
                       video_effects: bool | None = None) -> None:
    """Record (atomically) which generator, preset and seed wrote ``dataset``/``split`` in ``root``."""
    marker = split_marker(root, dataset, split)
    tmp = marker.with_name(f"{marker.name}.{os.getpid()}.tmp")
    tmp.write_text(marker_text(preset, seed, video_effects))
    os.replace(tmp, marker)


def write_marker(root: Path, preset: str, seed: int, video_effects: bool | None = None) -> None:
    """Record which generator (and preset/seed) wrote ALL the synthetic datasets in ``root``: the
    root marker ``.synth-version`` and every split's marker."""
    for d in SYNTH_DATASETS:
        for s in SYNTH_SPLITS:
            if (Path(root) / d).is_dir():
                write_split_marker(root, d, s, preset, seed, video_effects)
    (Path(root) / MARKER).write_text(marker_text(preset, seed, video_effects))
