"""Build of the optional C fast path (boatbench._rowjson); everything else is in pyproject.toml.

``optional=True``: where no compiler is present the install goes on without the extension and
boatbench reads submissions the msgspec way (the same results and messages).
"""

from setuptools import Extension, setup

setup(ext_modules=[Extension("boatbench._rowjson", ["boatbench/_rowjson.c"], optional=True,
                             extra_compile_args=["-O2", "-std=c11"])])
