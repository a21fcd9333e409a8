"""JSON documents of crane_sim (summary.json, plan.json, sweep.json): one encoder for all of them.

JSON has no infinity and no NaN. A non-finite number reaching a document is written as ``null``
("no finite value": an unbounded margin, a quantity that could not be evaluated), never as the
non-standard ``Infinity`` and never by failing after the work is done. Numpy scalars and arrays
become numbers and lists, tuples lists, paths strings.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["dumps", "jsonable"]


def jsonable(obj: Any) -> Any:
    """``obj`` with every value JSON can hold exactly: non-finite floats become None (recursively)."""
    if isinstance(obj, Mapping):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple | np.ndarray):
        return [jsonable(v) for v in obj]
    if isinstance(obj, bool | np.bool_):
        return bool(obj)
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, float | np.floating):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, Path):
        return str(obj)
    return obj


def dumps(obj: Any, **options: Any) -> str:
    """``obj`` as strict JSON (``allow_nan=False`` holds: :func:`jsonable` removed every NaN/inf)."""
    return json.dumps(jsonable(obj), allow_nan=False, **options)
