"""Dataset schema v1: round trip, files from other tools, and refusal of bad files."""

import h5py
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dlonid.dataset import (
    SCHEMA,
    Dataset,
    assign_splits,
    output_names,
    read_dataset,
    write_dataset,
)
from dlonid.errors import DataError, MissingArtifactError


def _dataset(n=6, k=10, nt=3, held=1, with_x=True) -> Dataset:
    rng = np.random.default_rng(0)
    return Dataset(
        y=rng.normal(size=(n, k, 3 * nt)), ydot=rng.normal(size=(n, k, 3 * nt)),
        u=rng.normal(size=(n, k, 3)), t=np.arange(k) / 30.0,
        split=assign_splits(n, (0.7, 0.15, 0.15), 0), n_terminals=nt, held_terminal=held,
        sample_rate_hz=30.0, output_names=output_names(nt),
        x=rng.normal(size=(n, k, 5)) if with_x else None,
        state_names=("x1", "y1", "theta1", "q0", "q1") if with_x else None,
        traj_seed=np.arange(n, dtype=np.uint64), trim_s=np.linspace(1, 2, n),
        attrs={"config": {"a": 1}, "seed": 4, "dlonid_version": "0.1.0"},
    )


def test_round_trip(tmp_path):
    ds = _dataset()
    write_dataset(tmp_path / "d.h5", ds)
    back = read_dataset(tmp_path / "d.h5")
    for name in ("y", "ydot", "u", "t", "split", "x", "traj_seed", "trim_s"):
        assert np.array_equal(getattr(back, name), getattr(ds, name)), name
    assert back.output_names == ds.output_names and back.state_names == ds.state_names
    assert back.held_terminal == 1 and back.n_terminals == 3
    assert back.attrs["seed"] == 4 and '"a": 1' in back.attrs["config"]
    assert not list(tmp_path.glob(".*tmp*"))  # no temporary left behind


def test_same_content_same_array_bytes(tmp_path):
    ds = _dataset()
    write_dataset(tmp_path / "a.h5", ds)
    write_dataset(tmp_path / "b.h5", ds)
    assert (tmp_path / "a.h5").read_bytes() == (tmp_path / "b.h5").read_bytes()


def test_file_from_another_tool(tmp_path):
    """A real-harness logger writes only the required parts, with h5py and its own names."""
    p = tmp_path / "harness.h5"
    rng = np.random.default_rng(1)
    with h5py.File(p, "w") as f:
        f["y"] = rng.normal(size=(8, 20, 6))
        f["ydot"] = rng.normal(size=(8, 20, 6))
        f["u"] = rng.normal(size=(8, 20, 3))
        f["t"] = np.arange(20) / 30.0
        f.attrs.update(schema=SCHEMA, schema_version="1.2", n_terminals=2, held_terminal=1,
                       sample_rate_hz=30, output_names=["xa", "ya", "ta", "xb", "yb", "tb"],
                       input_names=["vx", "vy", "wz"], operator="lab robot")
    ds = read_dataset(p)
    assert ds.x is None and ds.n_trajectories == 8 and ds.output_names[3] == "xb"
    assert set(np.unique(ds.split)) == {0, 1, 2} and "split_note" in ds.attrs
    assert ds.attrs["operator"] == "lab robot"


def test_missing_file_names_command(tmp_path):
    with pytest.raises(MissingArtifactError, match="dlonid collect"):
        read_dataset(tmp_path / "none.h5")


def test_truncated_file(tmp_path):
    write_dataset(tmp_path / "d.h5", _dataset())
    data = (tmp_path / "d.h5").read_bytes()
    (tmp_path / "t.h5").write_bytes(data[: len(data) // 2])
    with pytest.raises(DataError, match="truncated or corrupt"):
        read_dataset(tmp_path / "t.h5")


def test_other_major_version_refused(tmp_path):
    write_dataset(tmp_path / "d.h5", _dataset())
    with h5py.File(tmp_path / "d.h5", "a") as f:
        f.attrs["schema_version"] = "2.0"
    with pytest.raises(DataError, match="schema version 2.0.*reads version 1"):
        read_dataset(tmp_path / "d.h5")


def test_other_schema_refused(tmp_path):
    with h5py.File(tmp_path / "o.h5", "w") as f:
        f["y"] = np.zeros(3)
    with pytest.raises(DataError, match="not a dlonid.dataset file"):
        read_dataset(tmp_path / "o.h5")


def test_inconsistent_shapes_refused(tmp_path):
    write_dataset(tmp_path / "d.h5", _dataset())
    with h5py.File(tmp_path / "d.h5", "a") as f:
        del f["u"]
        f["u"] = np.zeros((6, 10, 2))
    with pytest.raises(DataError, match="/u has shape"):
        read_dataset(tmp_path / "d.h5")


def test_nonfinite_refused(tmp_path):
    ds = _dataset()
    ds.y[0, 0, 0] = np.nan
    with pytest.raises(DataError, match="non-finite"):
        write_dataset(tmp_path / "d.h5", ds)


def test_subset_by_split():
    ds = _dataset(n=20)
    test = ds.subset("test")
    assert test.n_trajectories == int((ds.split == 2).sum())
    assert np.array_equal(test.y, ds.y[ds.split == 2])


@settings(max_examples=50)
@given(st.integers(3, 400), st.integers(0, 2**32 - 1))
def test_splits_by_trajectory(n, seed):
    s = assign_splits(n, (0.7, 0.15, 0.15), seed)
    counts = np.bincount(s, minlength=3)
    assert counts.sum() == n and counts.min() >= 1
    assert abs(counts[2] - 0.15 * n) <= 1 and abs(counts[1] - 0.15 * n) <= 1
    assert np.array_equal(s, assign_splits(n, (0.7, 0.15, 0.15), seed))


def test_too_few_to_split():
    with pytest.raises(DataError, match="too few"):
        assign_splits(2, (0.7, 0.15, 0.15), 0)


def test_static_terminals_round_trip_and_old_files(tmp_path):
    """/static (per trajectory, which terminals are fixed) is optional: written and read back
    when given; a file without it (every simulated dataset) reads as no static terminals."""
    from dataclasses import replace

    ds = _dataset()
    write_dataset(tmp_path / "old.h5", ds)
    assert read_dataset(tmp_path / "old.h5").static is None
    assert read_dataset(tmp_path / "old.h5").static_terminals(0) == frozenset()
    static = np.zeros((6, 3), bool)
    static[:3, 2] = True
    write_dataset(tmp_path / "s.h5", replace(ds, static=static))
    back = read_dataset(tmp_path / "s.h5")
    assert np.array_equal(back.static, static) and back.static_terminals(0) == {2}
    assert back.subset("train").static.shape[1] == 3
    bad = static.copy()
    bad[0, 1] = True  # the held terminal
    with pytest.raises(DataError, match="static"):
        write_dataset(tmp_path / "b.h5", replace(ds, static=bad))
    with h5py.File(tmp_path / "s.h5", "a") as f:
        f["static"][0, 0] = 5
    with pytest.raises(DataError, match="/static holds values other than 0 and 1"):
        read_dataset(tmp_path / "s.h5")
