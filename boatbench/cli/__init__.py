"""The ``boatbench`` command line: a thin layer that parses flags, calls the library, prints.

Each command family lives in its own module with a ``register(subparsers)`` function; heavy
imports (torch, the web stack) happen inside the command functions, so ``boatbench --help`` and
the scorer stay fast. Exit codes: 0 done, 2 bad input or usage (``error: <where>: <what>`` on
stderr), 1 an internal fault.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from boatbench import __version__
from boatbench.dataset.root import SYNTH_DATASETS, SyntheticNotGenerated
from boatbench.errors import InputError

COMMAND_MODULES = (
    "boatbench.cli.evaluate",     # evaluate, validate
    "boatbench.cli.compare",      # compare
    "boatbench.cli.data",         # data synth | info | convert | interpolate
    "boatbench.cli.baseline",     # baseline list | run | train
    "boatbench.cli.leaderboard",  # leaderboard ...
    "boatbench.cli.export",       # export geo
    "boatbench.cli.challenge",    # challenge export --to codabench|evalai
    "boatbench.cli.annotate",     # annotate serve | box
)

EPILOG = """examples:
  boatbench data synth --preset small --out /tmp/bb
  boatbench baseline run --dataset synth-uav --split val --out runs
  boatbench evaluate runs/yaw/distribution-running-mean.json --format markdown
  boatbench compare runs/yaw/hyperposepdf.json runs/yaw/distribution-running-mean.json
  boatbench validate my_submission.json --split val
"""


class _Parser(argparse.ArgumentParser):
    """argparse with boatbench's error line and exit code 2."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.print_usage(sys.stderr)
        sys.stderr.write(f"error: {self.prog}: {message}\n")
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="boatbench", description="Benchmark and challenge toolkit for boat yaw estimation.",
                     epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"boatbench {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        return int(_run_generating_on_first_use(func, args) or 0)
    except InputError as exc:
        for line in exc.lines():
            sys.stderr.write(f"error: {line}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("error: interrupted\n")
        return 130
    except BrokenPipeError:
        return 0


def _run_generating_on_first_use(func, args):
    """Run a command; each time it needs a synth-* split the default cache lacks, render just that
    split there (saying so on stderr, with a progress bar) and run the command again."""
    seen = set()
    while True:
        try:
            return func(args)
        except SyntheticNotGenerated as missing:
            want = (missing.dataset, missing.splits)
            if want in seen:            # rendered, yet still missing: do not loop
                raise
            seen.add(want)
            # the generator is imported only here: it is not needed to parse flags or to score
            from boatbench.synth.cache import ensure_synthetic

            datasets = (missing.dataset,) if missing.dataset else SYNTH_DATASETS
            ensure_synthetic(missing.root, datasets=datasets, splits=missing.splits, progress=True,
                             announce=lambda text: sys.stderr.write(f"boatbench: {text}\n"))
