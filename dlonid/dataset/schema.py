"""The dataset: HDF5 schema ``dlonid.dataset`` version 1 (docs/formats.md#dataset), its only writer
and reader.

The reader needs nothing but the file: a file written by another tool from a real harness is
read if it has the required parts. Required: ``/y``, ``/ydot``, ``/u``, ``/t`` and the root
attributes ``schema``, ``schema_version``, ``n_terminals``, ``held_terminal``, ``sample_rate_hz``,
``output_names``, ``input_names``. Optional: ``/x`` with ``state_names`` (a real harness has no
joint angles), ``/split`` (absent: a seeded 70/15/15 split by trajectory is made on reading),
``/traj_seed``, ``/trim_s``, ``/static`` (per trajectory, the terminals fixed to the world:
mated or clamped; absent = none, as in every simulated dataset) and the provenance attributes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from dlonid.atomic import atomic_path
from dlonid.errors import DataError, MissingArtifactError

SCHEMA = "dlonid.dataset"
SCHEMA_VERSION = "1.0"
SPLIT_NAMES = ("train", "validation", "test")
#: The largest magnitude a value of /y, /ydot, /u, /x or /t may have (m, rad, m/s, rad/s, s):
#: far beyond any DLON, it keeps the fits' polynomials and squares finite.
MAX_ABS_VALUE = 1e6
_REQUIRED_ATTRS = ("schema", "schema_version", "n_terminals", "held_terminal", "sample_rate_hz",
                   "output_names", "input_names")


def output_names(n_terminals: int) -> tuple[str, ...]:
    """``x0, y0, theta0, x1, ...``: the names of y's columns."""
    return tuple(f"{c}{i}" for i in range(n_terminals) for c in ("x", "y", "theta"))


INPUT_NAMES = ("vx", "vy", "wz")


def assign_splits(n: int, fractions: tuple[float, float, float], seed: int) -> np.ndarray:
    """Split ``n`` trajectories into train/validation/test (0/1/2) by a seeded permutation.

    Validation and test get ``round(f * n)`` trajectories each (at least one), train the rest.
    """
    n_val = max(1, round(fractions[1] * n))
    n_test = max(1, round(fractions[2] * n))
    if n - n_val - n_test < 1:
        raise DataError(f"{n} trajectories are too few to split into train/validation/test; "
                        "collect at least 3")
    split = np.zeros(n, dtype=np.int8)
    perm = np.random.default_rng(np.random.SeedSequence([seed, 0x5917])).permutation(n)
    split[perm[:n_val]] = 1
    split[perm[n_val:n_val + n_test]] = 2
    return split


@dataclass(frozen=True)
class Dataset:
    """Uniform-length trajectories of a DLON (arrays are (n_traj, n_steps, ...)).

    Attributes
    ----------
    y : (n_traj, n_steps, 3 n_t) terminal poses [x, y, theta] per terminal, m and rad, theta
        unwrapped within each trajectory.
    ydot : same shape, velocities of y, m/s and rad/s.
    u : (n_traj, n_steps, 3) commanded held-terminal velocity [vx, vy, wz], world frame.
    t : (n_steps,) time from the first stored sample, s.
    split : (n_traj,) 0 train, 1 validation, 2 test.
    x : (n_traj, n_steps, 3 + n_joints) held-terminal pose and joint angles, or None.
    static : (n_traj, n_t) bool, True where a terminal is static (mated or fixed to the world)
        in that trajectory; None: no static terminals (simulated datasets).
    attrs : the remaining root attributes (provenance), JSON-compatible.
    """

    y: np.ndarray
    ydot: np.ndarray
    u: np.ndarray
    t: np.ndarray
    split: np.ndarray
    n_terminals: int
    held_terminal: int
    sample_rate_hz: float
    output_names: tuple[str, ...]
    input_names: tuple[str, ...] = INPUT_NAMES
    x: np.ndarray | None = None
    state_names: tuple[str, ...] | None = None
    traj_seed: np.ndarray | None = None
    trim_s: np.ndarray | None = None
    static: np.ndarray | None = None
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def n_trajectories(self) -> int:
        return int(self.y.shape[0])

    @property
    def n_steps(self) -> int:
        return int(self.y.shape[1])

    @property
    def dt(self) -> float:
        return 1.0 / self.sample_rate_hz

    def static_terminals(self, i: int) -> frozenset[int]:
        """The static terminals of trajectory ``i`` (the models' mated rows)."""
        return frozenset() if self.static is None else frozenset(
            int(t) for t in np.flatnonzero(self.static[i]))

    def indices(self, split: str | int) -> np.ndarray:
        """Trajectory indices of a split (``'train'``, ``'validation'``, ``'test'`` or 0/1/2)."""
        code = SPLIT_NAMES.index(split) if isinstance(split, str) else int(split)
        return np.flatnonzero(self.split == code)

    def subset(self, split: str | int) -> Dataset:
        """The trajectories of one split, as a Dataset of their own."""
        idx = self.indices(split)

        def take(a: np.ndarray | None) -> np.ndarray | None:
            return None if a is None else a[idx]

        return replace(self, y=self.y[idx], ydot=self.ydot[idx], u=self.u[idx],
                       split=self.split[idx], x=take(self.x), traj_seed=take(self.traj_seed),
                       trim_s=take(self.trim_s), static=take(self.static))

    def validate(self, where: str = "dataset") -> None:
        """Check shapes, names and values; raise DataError saying what is wrong."""
        nt = self.n_terminals
        n, k = self.y.shape[:2] if self.y.ndim == 3 else (None, None)
        problems = []
        if self.y.ndim != 3 or self.y.shape[2] != 3 * nt:
            problems.append(f"/y has shape {self.y.shape}, expected (n_traj, n_steps, {3 * nt})")
        for name, arr, width in (("ydot", self.ydot, 3 * nt), ("u", self.u, 3)):
            if arr.shape != (n, k, width):
                problems.append(f"/{name} has shape {arr.shape}, expected ({n}, {k}, {width})")
        if self.t.shape != (k,):
            problems.append(f"/t has shape {self.t.shape}, expected ({k},)")
        if self.split.shape != (n,) or not np.isin(self.split, (0, 1, 2)).all():
            problems.append("/split must be (n_traj,) with values 0, 1, 2")
        for name in ("traj_seed", "trim_s"):
            arr = getattr(self, name)
            if arr is not None and arr.shape != (n,):
                problems.append(f"/{name} has shape {arr.shape}, expected ({n},)")
        if self.static is not None and (self.static.shape != (n, nt)
                                        or 0 <= self.held_terminal < nt
                                        and self.static[:, self.held_terminal].any()):
            problems.append(f"/static must be ({n}, {nt}) and never mark the held terminal "
                            f"{self.held_terminal} static, got shape {self.static.shape}")
        if len(self.output_names) != 3 * nt:
            problems.append(f"output_names has {len(self.output_names)} names, "
                            f"expected {3 * nt}")
        if len(self.input_names) != 3:
            problems.append("input_names must name 3 inputs")
        if not 0 <= self.held_terminal < nt:
            problems.append(f"held_terminal {self.held_terminal} is not a terminal (0..{nt - 1})")
        if self.x is not None:
            if self.x.ndim != 3 or self.x.shape[:2] != (n, k):
                problems.append(f"/x has shape {self.x.shape}, expected ({n}, {k}, n_state)")
            elif self.state_names is None or len(self.state_names) != self.x.shape[2]:
                problems.append("state_names must name every column of /x")
        if not problems:
            for name in ("y", "ydot", "u", "x", "t"):
                arr = getattr(self, name)
                if arr is not None and not np.all(np.isfinite(arr)):
                    problems.append(f"/{name} holds non-finite values")
                elif arr is not None and arr.size and np.abs(arr).max() > MAX_ABS_VALUE:
                    problems.append(f"/{name} holds values beyond ±{MAX_ABS_VALUE:g} (not "
                                    "poses in m and rad, velocities or times in s)")
            if self.t.size > 1 and not np.all(np.diff(self.t) > 0):
                problems.append("/t is not strictly increasing")
        if problems:
            raise DataError(f"{where}: not a valid {SCHEMA} v1 dataset: " + "; ".join(problems))


def _attr(v: Any) -> Any:
    if isinstance(v, (dict, list, tuple)) and not (
        isinstance(v, (list, tuple)) and v and all(isinstance(x, str) for x in v)
    ):
        return json.dumps(v, sort_keys=True)
    return v


def write_dataset(path: Path, ds: Dataset) -> None:
    """Write ``ds`` to ``path`` atomically (a temporary file in the same folder, renamed).

    Datasets are stored without timestamps so equal content gives equal array bytes."""
    ds.validate(str(path))
    with atomic_path(path) as tmp, h5py.File(tmp, "w", track_order=True) as f:
        opts = {"track_times": False}
        f.create_dataset("y", data=ds.y.astype(np.float64), **opts)
        f.create_dataset("ydot", data=ds.ydot.astype(np.float64), **opts)
        f.create_dataset("u", data=ds.u.astype(np.float64), **opts)
        f.create_dataset("t", data=ds.t.astype(np.float64), **opts)
        f.create_dataset("split", data=ds.split.astype(np.int8), **opts)
        if ds.x is not None:
            f.create_dataset("x", data=ds.x.astype(np.float64), **opts)
        if ds.traj_seed is not None:
            f.create_dataset("traj_seed", data=ds.traj_seed.astype(np.uint64), **opts)
        if ds.trim_s is not None:
            f.create_dataset("trim_s", data=ds.trim_s.astype(np.float64), **opts)
        if ds.static is not None:
            f.create_dataset("static", data=ds.static.astype(np.int8), **opts)
        a = f.attrs
        a["schema"] = SCHEMA
        a["schema_version"] = SCHEMA_VERSION
        a["n_terminals"] = ds.n_terminals
        a["held_terminal"] = ds.held_terminal
        a["sample_rate_hz"] = float(ds.sample_rate_hz)
        a["output_names"] = list(ds.output_names)
        a["input_names"] = list(ds.input_names)
        if ds.state_names is not None:
            a["state_names"] = list(ds.state_names)
        for key, value in ds.attrs.items():
            a[key] = _attr(value)


def _names(a: Any) -> tuple[str, ...]:
    return tuple(x.decode(errors="replace") if isinstance(x, bytes) else str(x)
                 for x in np.atleast_1d(a))


#: The largest dataset read into memory (bytes of its arrays); a bigger file is refused before
#: anything is allocated (every stage holds the whole dataset in memory as float64).
MAX_DATASET_BYTES = 8 * 2**30
#: The arrays of the file and the dtype kinds each may have (f float, i/u integer).
_ARRAYS = {"y": "f", "ydot": "f", "u": "f", "x": "f", "t": "fiu", "split": "iu",
           "traj_seed": "iu", "trim_s": "fiu", "static": "biu"}
_NDIM = {"y": 3, "ydot": 3, "u": 3, "x": 3, "static": 2}  # the others are 1-D


def _text(v: Any) -> str | None:
    """A scalar string attribute as str, anything else None."""
    if isinstance(v, bytes):
        return v.decode(errors="replace")
    return v if isinstance(v, str) else None


def _real(v: Any) -> float | None:
    """A real-number attribute (a scalar, or an array of one number as some tools write it)
    as float, anything else (text, bool, several values) None."""
    if isinstance(v, np.ndarray) and v.size == 1:
        v = v.reshape(()).item()
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer,
                                                             np.floating)):
        return None
    return float(v)


def _integer(v: Any) -> int | None:
    """An integer attribute (an int, or a real number with an integral value), else None."""
    x = _real(v)
    return int(x) if x is not None and np.isfinite(x) and x == int(x) else None


def _check_attrs(attrs: dict[str, Any]) -> list[str]:
    """What is wrong with the required root attributes' types and values
    (docs/formats.md#dataset)."""
    problems = []
    n_t = _integer(attrs["n_terminals"])
    if n_t is None or n_t < 1:
        problems.append(f"attribute n_terminals is {attrs['n_terminals']!r}, expected a "
                        "positive integer")
    held = _integer(attrs["held_terminal"])
    if held is None or (n_t is not None and not 0 <= held < n_t):
        problems.append(f"attribute held_terminal is {attrs['held_terminal']!r}, expected an "
                        f"integer terminal index (0..{(n_t or 1) - 1})")
    rate = _real(attrs["sample_rate_hz"])
    if rate is None or not np.isfinite(rate) or rate <= 0:
        problems.append(f"attribute sample_rate_hz is {attrs['sample_rate_hz']!r}, expected a "
                        "finite number > 0")
    for key in ("output_names", "input_names", "state_names"):
        v = attrs.get(key, [])
        if not (isinstance(v, (str, bytes)) or (isinstance(v, (np.ndarray, list, tuple))
                and all(isinstance(x, (str, bytes)) for x in np.ravel(v)))):
            problems.append(f"attribute {key} is {v!r}, expected a list of strings")
    return problems


def _check_arrays(f: h5py.File) -> list[str]:
    """What is wrong with the arrays' kinds (datasets, of numbers) and total size, before
    any of them is read."""
    problems, total, sizes = [], 0, []
    for name, kinds in _ARRAYS.items():
        if name not in f:
            continue
        obj = f.get(name, getlink=False)
        if not isinstance(obj, h5py.Dataset):
            problems.append(f"/{name} is a {type(obj).__name__}, expected a dataset (array)")
            continue
        if obj.dtype.kind not in kinds:
            want = "floats" if kinds == "f" else "integers" if kinds == "iu" else "numbers"
            problems.append(f"/{name} holds {obj.dtype} values, expected {want}")
        if obj.ndim != _NDIM.get(name, 1):
            problems.append(f"/{name} has shape {obj.shape}, expected {_NDIM.get(name, 1)} "
                            "dimension(s)")
        size = int(np.prod(obj.shape, dtype=np.float64)) * 8
        total += size
        sizes.append((size, name, obj.shape))
    if total > MAX_DATASET_BYTES:
        largest = ", ".join(f"/{name} {shape} {size / 2**30:.3g} GiB" for size, name, shape
                            in sorted(sizes, reverse=True)[:2] if size > 0)
        problems.append(f"its arrays would take {total / 2**30:.3g} GiB in memory (largest: "
                        f"{largest}), above the limit of {MAX_DATASET_BYTES / 2**30:.3g} GiB")
    return problems


def _read_file(f: h5py.File, path: Path, made_by: str) -> tuple[dict[str, Any], dict]:
    """The root attributes and arrays of an open file, after checking the schema, the required
    parts and their types (DataError naming the file, what is wrong and what to do)."""
    try:
        attrs = dict(f.attrs)
    except (OSError, TypeError, ValueError) as exc:
        raise DataError(f"{path}: could not read its attributes (corrupt?): {exc}; re-create "
                        f"it with `{made_by}`") from exc
    schema = _text(attrs.get("schema"))
    if schema != SCHEMA:
        raise DataError(f"{path}: not a {SCHEMA} file (schema attribute: "
                        f"{attrs.get('schema')!r})")
    version = _text(attrs.get("schema_version")) or str(attrs.get("schema_version"))
    if version.split(".")[0] != SCHEMA_VERSION.split(".")[0]:
        raise DataError(f"{path}: schema version {version}, but this dlonid reads version "
                        f"{SCHEMA_VERSION.split('.')[0]}.x; convert the file or use a "
                        "matching dlonid")
    missing = [k for k in _REQUIRED_ATTRS if k not in attrs]
    missing += [f"/{k}" for k in ("y", "ydot", "u", "t") if k not in f]
    if missing:
        raise DataError(f"{path}: incomplete {SCHEMA} v1 file, missing {', '.join(missing)}")
    problems = _check_attrs(attrs) + _check_arrays(f)
    if problems:
        raise DataError(f"{path}: not a valid {SCHEMA} v1 dataset: " + "; ".join(problems)
                        + f"; re-create it with `{made_by}`")
    try:
        arrays = {k: f[k][()] for k in _ARRAYS if k in f}
    except (OSError, KeyError, ValueError, TypeError) as exc:
        raise DataError(f"{path}: could not read its arrays (truncated or corrupt?): {exc}; "
                        f"re-create it with `{made_by}`") from exc
    return attrs, arrays


def open_hdf5(path: Path, made_by: str) -> h5py.File:
    """``path`` opened read-only; a file HDF5 cannot open (truncated, corrupt, not HDF5) is a
    DataError naming the command ``made_by`` that re-creates it (every reader of our HDF5
    artifacts: datasets, run-install's run files)."""
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        raise DataError(f"{path}: not a readable HDF5 file (truncated or corrupt?): {exc}; "
                        f"re-create it with `{made_by}`") from exc


def read_dataset(path: Path, *, made_by: str = "dlonid collect") -> Dataset:
    """Read and validate a schema-v1 dataset.

    Every required part is checked before anything is computed from it: the attributes'
    types and values (``held_terminal`` an integer terminal index, ``sample_rate_hz`` finite
    and > 0, ...), the arrays' kinds (datasets of floats; ``/t`` numeric) and shapes, and the
    arrays' total size (at most :data:`MAX_DATASET_BYTES`).

    Raises
    ------
    MissingArtifactError : the file does not exist (the message names ``made_by``).
    DataError : the file is truncated, corrupt, of another schema or version, or inconsistent.
    """
    path = Path(path)
    if not path.exists():
        raise MissingArtifactError(f"{path}: dataset not found; make it with `{made_by}`")
    if path.is_dir():
        raise DataError(f"{path}: is a folder, not a dataset file; remove it and make the "
                        f"dataset with `{made_by}`")
    with open_hdf5(path, made_by) as f:
        attrs, arrays = _read_file(f, path, made_by)
    n_t = _integer(attrs.pop("n_terminals"))
    held, rate = _integer(attrs["held_terminal"]), _real(attrs["sample_rate_hz"])
    if n_t is None or held is None or rate is None:  # _read_file refused such files already
        raise DataError(f"{path}: n_terminals, held_terminal or sample_rate_hz is not a "
                        f"number; re-create it with `{made_by}`")
    extra = {k: (v.decode(errors="replace") if isinstance(v, bytes) else v)
             for k, v in attrs.items() if k not in _REQUIRED_ATTRS and k != "state_names"}
    extra = {k: (v.item() if isinstance(v, np.generic) else v) for k, v in extra.items()}
    extra = {k: (list(_names(v)) if isinstance(v, np.ndarray) else v) for k, v in extra.items()}
    split = arrays.get("split")
    if split is not None and not np.isin(split, (0, 1, 2)).all():
        raise DataError(f"{path}: /split holds values other than 0, 1, 2 (train, validation, "
                        f"test); re-create it with `{made_by}`")
    static = arrays.get("static")
    if static is not None and not np.isin(static, (0, 1)).all():
        raise DataError(f"{path}: /static holds values other than 0 and 1; re-create it with "
                        f"`{made_by}`")
    if split is None:
        split = assign_splits(arrays["y"].shape[0], (0.7, 0.15, 0.15), seed=0)
        extra["split_note"] = "no /split in the file: seeded 70/15/15 split made on reading"
    ds = Dataset(
        y=arrays["y"], ydot=arrays["ydot"], u=arrays["u"], t=arrays["t"],
        split=np.asarray(split, dtype=np.int8), n_terminals=n_t,
        held_terminal=held, sample_rate_hz=rate,
        output_names=_names(attrs["output_names"]), input_names=_names(attrs["input_names"]),
        x=arrays.get("x"),
        state_names=_names(attrs["state_names"]) if "state_names" in attrs else None,
        traj_seed=arrays.get("traj_seed"), trim_s=arrays.get("trim_s"),
        static=None if static is None else static.astype(bool), attrs=extra,
    )
    try:
        ds.validate(str(path))
    except DataError as exc:
        raise DataError(f"{exc}; re-create it with `{made_by}`") from exc
    return ds
