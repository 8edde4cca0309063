"""The one JSON/CSV writer (dlonid.atomic): the non-finite rule, exact numbers, and the bytes
the stages wrote before they used pandas (csv.writer with repr'd floats)."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pandas as pd
from hypothesis import given
from hypothesis import strategies as st

from dlonid.atomic import frame_csv, json_safe, records_frame, write_csv, write_json


def old_csv(rows: list[list[object]]) -> str:
    """What the stages wrote before: csv.writer, floats as repr, non-finite and None empty."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for row in rows:
        w.writerow(["" if v is None or (isinstance(v, float) and not math.isfinite(v))
                    else repr(float(v)) if isinstance(v, float) else v for v in row])
    return buf.getvalue()


@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1,
                max_size=20))
def test_float_columns_are_written_as_before(values):
    df = pd.DataFrame({"a": np.asarray(values, dtype=float), "b": list(range(len(values)))})
    assert frame_csv(df) == old_csv([["a", "b"], *([v, i] for i, v in enumerate(values))])


def test_object_columns_keep_ints_and_drop_non_finite():
    df = records_frame([{"n": 3, "v": np.float64(0.1)}, {"n": None, "v": float("inf"),
                                                           "s": "a,b"}])
    assert frame_csv(df) == 'n,v,s\n3,0.1,\n,,"a,b"\n'


def test_float_format_and_files(tmp_path):
    df = pd.DataFrame({"t": [0.0, 1 / 3], "x": [np.nan, -2.5e-7]})
    write_csv(tmp_path / "f.csv", df, float_format="%.9g")
    assert (tmp_path / "f.csv").read_text() == "t,x\n0,\n0.333333333,-2.5e-07\n"
    assert not list(tmp_path.glob(".*tmp*"))


def test_json_non_finite_is_null(tmp_path):
    write_json(tmp_path / "m.json", {"b": np.float32(0.5), "a": [float("nan"), -np.inf, 1]})
    text = (tmp_path / "m.json").read_text()
    assert json.loads(text) == {"a": [None, None, 1], "b": 0.5}
    assert text.index('"a"') < text.index('"b"')
    assert json_safe({1: (np.int64(2),)}) == {"1": [2]}
