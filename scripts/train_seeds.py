"""Train the shipped CPU-scale baselines over several seeds.

    python scripts/train_seeds.py --data-root DIR --subset-root SMALL_DIR \
        [--methods hyperposepdf implicitpdf] [--datasets synth-uav synth-usv] [--seeds 0 1 2]

Seed 0 is the shipped checkpoint (``baselines/checkpoints/<method>-<dataset>.pt``); seed k > 0
goes to ``baselines/checkpoints/seeds/<method>-<dataset>-seed<k>.pt``. Each is trained from the
shipped config (``baselines/configs/<method>-<dataset>.json``) with only ``seed`` changed, so the
seed spread in docs/results.md is the spread of one recipe. ``--subset-root``: a data root with the
small preset (its first val crops' predictions are recorded for the tests). Trainings run one
after another (``--skip-existing`` leaves finished ones), so the script can be restarted.
"""
from __future__ import annotations

import argparse
import sys
import time

from boatbench.baselines.checkpoint import seed_checkpoint
from boatbench.baselines.train import load_config, train


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data-root", required=True)
    ap.add_argument("--subset-root", default=None)
    ap.add_argument("--methods", nargs="+", default=["hyperposepdf", "implicitpdf"])
    ap.add_argument("--datasets", nargs="+", default=["synth-uav", "synth-usv"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--skip-existing", action="store_true")
    args = ap.parse_args(argv)
    for seed in args.seeds:
        for method in args.methods:
            for dataset in args.datasets:
                out = seed_checkpoint(method, dataset, seed)
                if args.skip_existing and out.exists():
                    continue
                out.parent.mkdir(parents=True, exist_ok=True)
                cfg = load_config(method=method, dataset=dataset)
                cfg["seed"] = int(seed)
                t0 = time.time()
                rec = train(cfg, data_root=args.data_root, out=out, subset_root=args.subset_root,
                            device="cpu", log=lambda s: sys.stderr.write(s + "\n"))
                v = rec.get("val", {})
                sys.stdout.write(f"{out.name}: {rec['steps']} steps in {time.time() - t0:.0f} s; "
                                 f"val acc30 {v.get('acc30', float('nan')):.1f} on {v.get('n', 0)} crops\n")
                sys.stdout.flush()
    return 0


if __name__ == "__main__":
    from boatbench.errors import exit_code_of

    sys.exit(exit_code_of(main))
