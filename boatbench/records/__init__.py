"""One declarative description of each input record, and everything derived from it.

A :class:`Record` lists its :class:`Key` entries: each key's kind (:class:`Int`, :class:`Real`,
:class:`Str`, :class:`Enum`, :class:`Vector`, :class:`Probs`, :class:`Obj`, :class:`Array`,
:class:`Time`, :class:`Value`), whether it is required, its range, unit and other spellings
(:class:`Alias`). From that one description come

* the JSON Schemas shipped in ``schemas/`` (:meth:`Record.json_schema`, :func:`submission_schema`),
* the typed decoder (:func:`decode_typed` with :meth:`Record.struct_of`: msgspec structs built
  from the keys the first rows carry),
* the one column-wise checker (:meth:`Record.check_rows`) that turns rows into columns and produces
  every message about a row's form (``expected a number, got "abc"``, ``missing required key``).

Rows from a general JSON parser (dicts) become per-key value lists with :data:`ABSENT` where a row
lacks the key; rows from the typed decoder become the same lists or, for numbers and boxes, arrays
read straight off the structs (:meth:`Kind.typed_array`); the checker takes either, and each kind
runs the same checks after the conversion, so the fast and the general path are one path after
decoding. Values of ``Int`` keys may be written as integral floats (``3.0``), as JSON Schema's
``integer`` allows; the typed decoder refuses them, and the general path reads such a file.

The package, by concern: :mod:`.kinds` (what a key holds), :mod:`.record` (keys, records, the
checker and the typed decoder), :mod:`.submission` and :mod:`.coco` (the records of a submission
and of COCO-video ground truth), :mod:`.shipped` (the generated schemas as shipped) and
:mod:`.order` (row order of key columns).
"""

from boatbench.errors import InputError
from boatbench.records.coco import (COCO_ANNOTATION, COCO_BOX_NUMBERS, COCO_CATEGORY, COCO_DOCUMENT, COCO_IMAGE,
                                    COCO_META, COCO_ROWS, COCO_VIDEO, annotations_schema)
from boatbench.records.kinds import (ABSENT, Array, Bool, Enum, Int, Label, Obj, Probs, Real, Str, Time, Value, Vector,
                                     parse_time)
from boatbench.records.order import repeated_rows, stable_order
from boatbench.records.record import (FIRST_ROWS_BYTES, Alias, Columns, Key, Record, check_envelope, decode_typed)
from boatbench.records.shipped import GENERATED_SCHEMAS, load_schema, schema_text
from boatbench.records.submission import (METHOD, PREDICTION, SUBMISSION, TASKS, TRACKING_PREDICTION, YAW_PREDICTION,
                                          submission_schema)

__all__ = ["ABSENT", "Alias", "Array", "Bool", "COCO_ANNOTATION", "COCO_BOX_NUMBERS", "COCO_CATEGORY",
           "COCO_DOCUMENT", "COCO_IMAGE", "COCO_META", "COCO_ROWS", "COCO_VIDEO", "Columns", "Enum",
           "FIRST_ROWS_BYTES", "GENERATED_SCHEMAS", "InputError", "Int", "Key", "Label", "METHOD", "Obj", "PREDICTION",
           "Probs", "Real", "Record", "SUBMISSION", "Str", "TASKS", "TRACKING_PREDICTION", "Time", "Value", "Vector",
           "YAW_PREDICTION", "annotations_schema", "check_envelope", "decode_typed", "load_schema", "parse_time",
           "repeated_rows", "schema_text", "stable_order", "submission_schema"]
