"""Scoring: submissions in, the results object of DESIGN.md section 4 out.

``evaluate(submission, ...)`` scores, ``validate(submission, ...)`` only checks (both raise
:class:`boatbench.errors.InputError` for a bad submission). Metric names, units and directions
live in :mod:`boatbench.scoring.registry`.

Note: the names ``evaluate``/``validate`` here are the functions; the module that defines them is
``importlib.import_module("boatbench.scoring.evaluate")``.
"""

from __future__ import annotations

from boatbench.scoring.evaluate import evaluate, validate  # noqa: E402  (rebinds the name to the function)

__all__ = ["evaluate", "validate"]
