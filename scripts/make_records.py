"""Make every stored record behind the docs tables (results/<kind>/), then the tables, in one command.

Runs, for both synthetic datasets and with one shared folder of single-image submissions
(``--runs``, each written once): ``record_counts.py`` (all splits on disk), ``fit_temporal.py``
(fit on train, measure val and test), ``measure_temporal.py`` and ``power_splits.py`` (val),
``ablate_drm.py`` and ``sweep_drm.py`` (val, tasks yaw and tracking), then ``docs_tables.py``.
Usage::

    python scripts/make_records.py --data-root DIR [--only fit_temporal ablate_drm ...] [--resamples N]

Every split the steps need must be on disk (train, val, test of both datasets). Hours of CPU on
two cores (the ablation's bootstrap dominates; ``--resamples 2000`` is about five times faster).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
DATASETS = ("synth-uav", "synth-usv")
STEPS = ("record_counts", "fit_temporal", "measure_temporal", "power_splits", "ablate_drm", "sweep_drm")


def _val_runs(data_root, runs: Path) -> list[str]:
    """``runs/<dataset>-val`` with ``hyperposepdf`` on both tasks (the ablation's and sweep's input)."""
    from boatbench.baselines.run import run_methods

    out = []
    for ds in DATASETS:
        folder = runs / f"{ds}-val"
        if not all((folder / t / "hyperposepdf.json").exists() for t in ("yaw", "tracking")):
            run_methods(["hyperposepdf"], ds, "val", "all", folder, data_root=data_root)
        out.append(str(folder))
    return out


def main(argv=None) -> int:
    import ablate_drm
    import docs_tables
    import fit_temporal
    import measure_temporal
    import power_splits
    import record_counts
    import sweep_drm

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-root", required=True)
    ap.add_argument("--runs", type=Path, default=Path("runs/records"))
    ap.add_argument("--store", default=str(REPO / "results"))
    ap.add_argument("--only", nargs="+", choices=STEPS, default=list(STEPS))
    ap.add_argument("--resamples", type=int, default=10_000, help="bootstrap resamples of the ablation")
    args = ap.parse_args(argv)
    root, runs, store = args.data_root, args.runs, args.store
    steps = {
        "record_counts": lambda: record_counts.main(["--data-root", root, "--store", store]),
        "fit_temporal": lambda: fit_temporal.main(["--data-root", root, "--runs", str(runs), "--store", store]),
        "measure_temporal": lambda: measure_temporal.main(["--data-root", root, "--runs", str(runs), "--store", store]),
        "power_splits": lambda: power_splits.main(["--data-root", root, "--runs", str(runs), "--store", store]),
        "ablate_drm": lambda: ablate_drm.main([*_val_runs(root, runs), "--data-root", root, "--store", store,
                                               "--resamples", str(args.resamples)]),
        "sweep_drm": lambda: sweep_drm.main([*_val_runs(root, runs), "--data-root", root, "--store", store]),
    }
    for name in STEPS:
        if name in args.only:
            print(f"== {name}", flush=True)
            rc = steps[name]()
            if rc:
                return rc
    docs_tables.regenerate(store)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
