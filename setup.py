"""Build of the optional C fast paths; everything else is in pyproject.toml.

- ``boatbench._rowjson``: the submission / ground-truth row decoder;
- ``boatbench._boxpairs``: the per-frame overlapping box pairs of the tracking engine.

``optional=True``: where no compiler is present the install goes on without them and boatbench
takes its pure-Python / numpy paths (the same results and messages, bit for bit).
``-ffp-contract=off``: no fused multiply-add, so the IoU arithmetic rounds as numpy's does.
"""

from setuptools import Extension, setup

_FLAGS = ["-O2", "-std=c11", "-ffp-contract=off"]

setup(ext_modules=[Extension("boatbench._rowjson", ["boatbench/_rowjson.c"], optional=True, extra_compile_args=_FLAGS),
                   Extension("boatbench._boxpairs", ["boatbench/_boxpairs.c"], optional=True, extra_compile_args=_FLAGS)])
