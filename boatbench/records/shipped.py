"""The JSON Schemas generated from the records, as shipped in ``schemas/`` (``python scripts/make_contract.py``)."""

from __future__ import annotations

import json
from functools import lru_cache

from boatbench.records.coco import annotations_schema
from boatbench.records.submission import submission_schema

#: Schemas generated from records, by the name they are shipped under (``schemas/<name>.schema.json``).
GENERATED_SCHEMAS = {"submission": submission_schema, "annotations": annotations_schema}


def schema_text(schema: dict) -> str:
    """A generated schema as it is shipped (stable, two-space indented, UTF-8)."""
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


@lru_cache(maxsize=None)
def load_schema(name: str) -> dict:
    """A schema shipped in ``boatbench.schemas`` (``submission``, ``results`` or ``annotations``)."""
    from importlib import resources      # lazy: 4 ms of start-up that scoring does not need

    text = resources.files("boatbench.schemas").joinpath(f"{name}.schema.json").read_text("utf-8")
    return json.loads(text)
