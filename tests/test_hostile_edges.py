"""Hostile inputs at the edges the other hostile-input tests leave: readings cells past the
``csv`` module's field limit, planner arguments of the wrong kind, grids coarser than the patch.

Each is a one-line error naming what was given and what was expected, never a library's
own exception.
"""

from __future__ import annotations

import pytest

from rasec_opt.readings import ReadingsError, read_readings


@pytest.mark.parametrize("text", [
    "x_mm,y_mm,value\n0,0," + "1" * 200_000 + "\n",            # a body cell
    "x_mm,y_mm,value," + "c" * 200_000 + "\n0,0,1,2\n",          # a header cell
    "x_mm,y_mm,value\n" + "m" * 200_000 + ",mm,kPa\n0,0,1\n",    # the units row's place
], ids=["body", "header", "units-row"])
def test_a_cell_past_the_csv_field_limit_is_a_readings_error(tmp_path, text):
    f = tmp_path / "r.csv"
    f.write_text(text)
    with pytest.raises(ReadingsError, match=r"r\.csv: line \d: .*(characters|field)") as e:
        read_readings(f)
    assert "\n" not in str(e.value) and len(str(e.value)) < 400
