"""``scipy.optimize.linear_sum_assignment``, without importing all of ``scipy.optimize``.

Importing ``scipy.optimize`` takes about 0.35 s (it pulls in ``scipy.linalg``, ``scipy.sparse``
and the rest of the optimisers), a tenth of a large evaluation. The assignment solver itself is
one self-contained compiled module, which is loaded on its own when it can be (found through
scipy's import spec, so not even ``scipy/__init__`` runs); otherwise (and
when ``scipy.optimize`` is imported already) the public import is used. Either way it is the very
same compiled function, so results and tie-breaking are the same.
"""

from __future__ import annotations

import sys


def _load():
    if "scipy.optimize" not in sys.modules:
        try:
            import importlib.machinery
            import importlib.util
            from pathlib import Path

            # where scipy lies, without running its __init__ (10-20 ms of imports, _pep440 and
            # sysconfig among them, that the compiled solver does not need)
            spec = importlib.util.find_spec("scipy")
            folder = Path(spec.origin).parent / "optimize"
            for suffix in importlib.machinery.EXTENSION_SUFFIXES:
                path = folder / f"_lsap{suffix}"
                if path.is_file():
                    loader = importlib.machinery.ExtensionFileLoader("scipy.optimize._lsap", str(path))
                    spec = importlib.util.spec_from_file_location("scipy.optimize._lsap", str(path), loader=loader)
                    module = importlib.util.module_from_spec(spec)
                    loader.exec_module(module)
                    fn = getattr(module, "linear_sum_assignment", None)
                    if callable(fn):
                        return fn
                    break
        except Exception:  # noqa: BLE001  (any surprise: fall back to the public import)
            pass
    from scipy.optimize import linear_sum_assignment

    return linear_sum_assignment


linear_sum_assignment = _load()
