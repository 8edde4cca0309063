"""Hostile inputs (issue #17), property-based: whatever a config, a ``--set``, a name, a work
directory or a dataset holds, a command exits 0 or 2 (never a traceback), writes no file outside
the folders it was given (the work directory, ``--out``, or the documented defaults under the
current directory), and on a refusal leaves every file already there byte-identical.

Each case runs the real CLI (click's CliRunner) in a fresh sandbox: ``ROOT/a/b/c/box`` is the
current directory, so a path escaping the box by up to four levels still lands in ``ROOT``,
which is snapshotted before and after. The commands are the fast ones (config-hash, show,
inspect, eval-composite, fit-sindy with one trial); ``max_examples`` is small to keep
``make test`` quick (``DLONID_HOSTILE_EXAMPLES=300 pytest --timeout=0 tests/test_hostile.py``
runs a longer hunt; pytest-timeout would stop a long property at 300 s).
"""

from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import h5py
import numpy as np
import yaml
from click.testing import CliRunner
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from dlonid.cli import cli
from dlonid.paths import NAME_PATTERN

from .conftest import CONFIGS

SMOKE = CONFIGS / "study" / "smoke.yaml"
#: Examples per property; DLONID_HOSTILE_EXAMPLES=300 (with --timeout=0) for a longer, random
#: hunt. Without it the examples are derandomized: ``make test`` runs the same cases each time.
_HUNT = os.environ.get("DLONID_HOSTILE_EXAMPLES")
HOSTILE = settings(max_examples=int(_HUNT or 12), derandomize=_HUNT is None,
                   deadline=None, database=None,
                   suppress_health_check=[HealthCheck.too_slow,
                                          HealthCheck.function_scoped_fixture])


# ----------------------------------------------------------------------------- the sandbox
@contextmanager
def sandbox() -> Iterator[tuple[Path, Path]]:
    """(root, box): a fresh folder tree with ``box`` (4 levels below ``root``) as the cwd."""
    old, env = os.getcwd(), os.environ.get("DLONID_CONFIGS")
    with tempfile.TemporaryDirectory(prefix="hostile-") as d:
        root = Path(d)
        box = root / "a" / "b" / "c" / "box"
        box.mkdir(parents=True)
        os.chdir(box)
        os.environ["DLONID_CONFIGS"] = str(CONFIGS)  # the shipped configs, explicitly
        try:
            yield root, box
        finally:
            os.chdir(old)
            if env is None:
                os.environ.pop("DLONID_CONFIGS")
            else:
                os.environ["DLONID_CONFIGS"] = env


def snapshot(root: Path) -> dict[Path, str]:
    """Every file under ``root`` (symlinks not followed) -> SHA-256 of its bytes."""
    out = {}
    for dirpath, _, names in os.walk(root):
        for n in names:
            p = Path(dirpath) / n
            if p.is_file() and not p.is_symlink():
                out[p] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def under(path: Path, folders: list[Path]) -> bool:
    return any(path == f or f in path.parents for f in folders)


def invoke(root: Path, args: list, allowed: list[Path]) -> object:
    """Run ``dlonid ARGS``; check exit 0/2 without a traceback, no file outside ``allowed``
    created or changed, and on exit 2 no file changed at all."""
    before = snapshot(root)
    r = CliRunner().invoke(cli, [str(a) for a in args])
    after = snapshot(root)
    assert r.exit_code in (0, 2), (args, r.exit_code, r.output, r.exception)
    assert r.exception is None or isinstance(r.exception, SystemExit), (args, r.exception)
    assert "Traceback" not in r.output, r.output
    changed = {p for p, h in after.items() if before.get(p) != h}
    outside = {p for p in changed if not under(p, allowed)}
    assert not outside, (args, outside, r.output)
    if r.exit_code == 2:
        assert not changed, (args, changed, r.output)
        assert {p: before[p] for p in before if p in after} == before, (args, r.output)
    return r


def tiny_study(folder: Path, **top) -> dict:
    """The smoke study, shortened (as a dict), with ``top`` keys replaced."""
    d = yaml.safe_load(SMOKE.read_text())
    d["collect"].update(n_trajectories=4, duration_s=2.0, trim_s=[0.2, 0.5], end_margin_s=0.25)
    d.update(top)
    return d


def write_yaml(path: Path, data: object) -> Path:
    path.write_text(yaml.safe_dump(data, allow_unicode=True), encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- strategies
SCALARS = st.one_of(
    st.none(), st.booleans(), st.integers(-10**15, 10**15),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12),
)
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=4),
                   st.dictionaries(st.text(max_size=6), SCALARS, max_size=3))
FIELDS = [
    "name", "seed", "dlon", "description", "sim", "sim.rate_hz", "sim.hold_lead",
    "collect", "collect.n_trajectories", "collect.duration_s", "collect.sample_rate_hz",
    "collect.held_terminal", "collect.u_low", "collect.trim_s", "collect.splits",
    "collect.filter.order", "collect.jobs", "maps.n_trials", "maps.search.width",
    "maps.search.activations", "maps.timeout_s", "sindy.degree", "sindy.lam_range",
    "composite.gamma_grid", "composite.horizon_s", "install.problems", "install.models",
    "install.mpc.N", "install.mpc.u_low", "install.control_rate_hz", "nonsense",
    "collect.nonsense", "install.mpc.nonsense",
]
NAMES = st.one_of(
    st.text(max_size=20),
    st.sampled_from(["../x", "../../../../escaped", "..", ".", "/abs/x", "a/b", "", "ny.rigid",
                     "a" * 64, "a" * 300, "é", "-x", "x y", "ok_name-1", "a\\b", "~"]),
    st.builds(lambda a, b: f"{a}/{b}", st.sampled_from(["..", ".", ""]), st.text(max_size=6)),
)
# Any character a POSIX file name may hold (no "/" or NUL), the awkward ones weighted in.
PATH_CHARS = st.one_of(st.sampled_from(list("?%#&' \"*:;[]{}$!\\~=+,@^`|<>ü日\t")),
                       st.characters(blacklist_characters="/\0",
                                     blacklist_categories=("Cs",)))
WORKDIR_NAMES = st.text(PATH_CHARS, min_size=1, max_size=16).filter(
    lambda s: s not in {".", ".."} and len(s.encode()) < 200)


def set_dotted(d: dict, dotted: str, value: object) -> None:
    node = d
    *parents, leaf = dotted.split(".")
    for k in parents:
        if not isinstance(node.get(k), dict):
            node[k] = {}
        node = node[k]
    node[leaf] = value


# ----------------------------------------------------------------------------- configs
@HOSTILE
@given(changes=st.lists(st.tuples(st.sampled_from(FIELDS), VALUES), min_size=1, max_size=3))
def test_hostile_config_values(changes):
    with sandbox() as (root, box):
        d = tiny_study(box)
        for dotted, value in changes:
            set_dotted(d, dotted, value)
        try:
            study = write_yaml(box / "s.yaml", d)
        except (yaml.YAMLError, UnicodeEncodeError):
            assume(False)
        w = box / "w"
        invoke(root, ["config-hash", "--study", study, "--workdir", w, "--write-stamps"], [w])
        invoke(root, ["show", "--study", study, "-o", box / "out" / "s.png"], [box / "out"])


@HOSTILE
@given(sets=st.lists(st.one_of(
    st.builds(lambda k, v: f"{k}={v}", st.sampled_from(FIELDS + ["seed.x", "a..b", ".x", "x."]),
              st.one_of(st.sampled_from(["null", "~", "[]", "{}", "1e12", "-1", "[1, 2",
                                         "{a: 1}", "'x'", ".nan", "true", ""]),
                        st.text(max_size=10))),
    st.text(max_size=15)), min_size=1, max_size=3))
def test_hostile_set_strings(sets):
    with sandbox() as (root, box):
        study = write_yaml(box / "s.yaml", tiny_study(box))
        w = box / "w"
        args = ["config-hash", "--study", study, "--workdir", w, "--write-stamps"]
        for s in sets:
            args += ["--set", s]
        invoke(root, args, [w])


# ----------------------------------------------------------------------------- names
@HOSTILE
@given(name=NAMES, kind=st.sampled_from(["study", "dlon", "problem"]))
def test_hostile_names(name, kind):
    """A study, DLON or problem name: refused unless it matches the safe pattern; the default
    outputs built from it (data/<study>/, reports/show/<name>.png) stay where they belong."""
    with sandbox() as (root, box):
        data = yaml.safe_load((CONFIGS / {"study": "study/smoke.yaml", "dlon": "dlon/paper3.yaml",
                                          "problem": "problems/tiny.yaml"}[kind]).read_text())
        data["name"] = name
        if kind == "study":
            data = tiny_study(box, name=name)
        try:
            path = write_yaml(box / "c.yaml", data)
        except UnicodeEncodeError:
            assume(False)
        show = box / "reports" / "show"
        if kind == "study":
            r = invoke(root, ["config-hash", "--study", path, "--write-stamps"],
                       [box / "data"])
            invoke(root, ["show", "--study", path], [show])
        else:
            r = invoke(root, ["show", f"--{kind}", path], [show])
        ok = re.fullmatch(NAME_PATTERN, name) is not None
        assert (r.exit_code == 0) == ok, (name, r.output)
        if not ok:
            assert "name" in r.output and str(path) in r.output, r.output


# ----------------------------------------------------------------------------- work directories
@settings(HOSTILE, max_examples=int(_HUNT or 6))  # each example fits SINDy (~1 s)
@given(name=WORKDIR_NAMES)
def test_hostile_workdirs_work(name, smoke_dataset):
    """Any legal folder name works as a work directory, and the Optuna storage stays in it."""
    with sandbox() as (root, box):
        w = box / name
        try:
            w.mkdir()
        except OSError:
            assume(False)
        shutil.copy(smoke_dataset, w / "dataset.h5")
        r = invoke(root, ["-q", "fit-sindy", "--study", SMOKE, "--workdir", w, "--trials", 1],
                   [w])
        assert r.exit_code == 0, r.output
        assert (w / "sindy" / "optuna.db").is_file()
        r = invoke(root, ["config-hash", "--study", SMOKE, "--workdir", w, "--write-stamps"],
                   [w])
        assert r.exit_code == 0, r.output


# ----------------------------------------------------------------------------- datasets
ARRAYS = ["y", "ydot", "u", "t", "x", "split", "traj_seed", "trim_s"]
ATTRS = ["schema", "schema_version", "n_terminals", "held_terminal", "sample_rate_hz",
         "output_names", "input_names", "state_names"]
ATTR_VALUES = st.one_of(
    st.booleans(), st.integers(-2**40, 2**40), st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=8), st.lists(st.integers(-5, 5), min_size=1, max_size=4),
    st.lists(st.text(max_size=4), min_size=1, max_size=4))
OPS = st.one_of(
    st.tuples(st.just("truncate"), st.floats(0.0, 0.99)),
    st.tuples(st.just("attr"), st.sampled_from(ATTRS), ATTR_VALUES),
    st.tuples(st.just("delete"), st.sampled_from(ARRAYS + ATTRS)),
    st.tuples(st.just("dtype"), st.sampled_from(ARRAYS),
              st.sampled_from(["int64", "bool", "complex128", "S4", "float32", "uint8"])),
    st.tuples(st.just("shape"), st.sampled_from(ARRAYS),
              st.sampled_from(["flat", "drop-last", "extra-axis", "empty", "group"])),
    st.tuples(st.just("scale"), st.sampled_from(ARRAYS),
              st.sampled_from([0.0, -1.0, 1e-300, 1e8, 1e300])),
)


def _reshape(a: np.ndarray, how: str) -> np.ndarray:
    return {"flat": a.reshape(-1), "drop-last": a[..., :-1] if a.ndim else a,
            "extra-axis": a[..., None], "empty": a[:0]}[how]


def corrupt(path: Path, op: tuple) -> None:
    """Apply one corruption to the dataset at ``path`` (in place)."""
    kind = op[0]
    if kind == "truncate":
        data = path.read_bytes()
        path.write_bytes(data[:int(len(data) * op[1])])
        return
    with h5py.File(path, "r+") as f:
        if kind == "attr":
            f.attrs[op[1]] = op[2]
        elif kind == "delete":
            if op[1] in f:
                del f[op[1]]
            elif op[1] in f.attrs:
                del f.attrs[op[1]]
        elif op[1] in f and isinstance(f[op[1]], h5py.Dataset):
            a = f[op[1]][()]
            del f[op[1]]
            if kind == "dtype":
                f.create_dataset(op[1], data=a.astype(op[2]))
            elif kind == "scale":
                f.create_dataset(op[1], data=a * op[2])
            elif op[2] == "group":
                f.create_group(op[1])
            else:
                f.create_dataset(op[1], data=_reshape(a, op[2]))


@HOSTILE
@given(ops=st.lists(OPS, min_size=1, max_size=3))
def test_hostile_datasets(ops, smoke_dataset):
    """A corrupted dataset: inspect, eval-composite and fit-sindy exit 0 or 2, and on a
    refusal nothing in the work directory (the dataset, an earlier stage's output) changes."""
    with sandbox() as (root, box):
        w = box / "w"
        (w / "composite").mkdir(parents=True)
        (w / "composite" / "metrics.json").write_text('{"earlier": "output"}\n')
        shutil.copy(smoke_dataset, w / "dataset.h5")
        for op in ops:
            try:
                corrupt(w / "dataset.h5", op)
            except (OSError, TypeError, ValueError):
                break  # h5py refused to write this corruption (or the file is gone): as is
        invoke(root, ["inspect", w / "dataset.h5"], [])
        invoke(root, ["eval-composite", "--study", SMOKE, "--workdir", w], [w])
        invoke(root, ["-q", "fit-sindy", "--study", SMOKE, "--workdir", w, "--trials", 1], [w])
