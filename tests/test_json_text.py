"""Every JSON the project writes is standard JSON: NaN and infinities are null."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from rasec_opt.config import json_text


def _strict(text: str):
    """Parse as a strict reader would: NaN, Infinity and -Infinity are errors."""
    def refuse(c):
        raise ValueError(f"not JSON: {c}")
    return json.loads(text, parse_constant=refuse)


def test_non_finite_values_are_null_and_numpy_values_plain():
    obj = {"a": float("nan"), "b": [math.inf, -math.inf, 1.5], "c": np.float64("nan"), "d": np.int64(3),
           "e": (np.float32(2.5), None), "f": {"g": np.array([1.0, np.nan])}}
    assert _strict(json_text(obj)) == {"a": None, "b": [None, None, 1.5], "c": None, "d": 3,
                                       "e": [2.5, None], "f": {"g": [1.0, None]}}


def test_every_json_writer_goes_through_json_text():
    """A json.dumps elsewhere would write NaN as NaN (the reproduce JSON of one trial had 105 of
    them); only the state file's own strict dump (allow_nan=False) may bypass json_text."""
    root = Path(__file__).resolve().parents[1] / "rasec_opt"
    not_files = {"config.py", "kit.py"}   # json_text itself; kit shows an option's default in a table
    for path in sorted(root.rglob("*.py")):
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if ("json.dumps(" in line or "json.dump(" in line) and path.name not in not_files:
                assert "allow_nan=False" in line, f"{path.relative_to(root.parent)}:{n}: use config.json_text"


def test_a_strict_reader_refuses_what_json_text_never_writes():
    with pytest.raises(ValueError, match="NaN"):
        _strict(json.dumps({"x": float("nan")}))
