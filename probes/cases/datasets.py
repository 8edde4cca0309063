"""Datasets: truncated, foreign or other-version files, attributes of the wrong type or value,
arrays of the wrong kind, shape or values. Every stage that reads the dataset must refuse each
with exit 2 and one message naming the file, before writing any output."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np

from probes.checks import cli
from probes.harness import Probe, Sandbox
from probes.refs import seed

STAGES = {
    "inspect": lambda: ["inspect", "work/dataset.h5"],
    "fit-maps": lambda: ["fit-maps", "--study", "probe", "--workdir", "work", "--trials", "1"],
    "fit-sindy": lambda: ["fit-sindy", "--study", "probe", "--workdir", "work", "--trials",
                          "2"],
    "eval-composite": lambda: ["eval-composite", "--study", "probe", "--workdir", "work"],
}


def _attr(name: str, value) -> Callable[[Path], None]:
    def m(p: Path) -> None:
        with h5py.File(p, "r+") as f:
            if value is None:
                del f.attrs[name]
            else:
                f.attrs[name] = value
    return m


def _replace(name: str, make: Callable[[h5py.File, np.ndarray], None]) -> Callable[[Path], None]:
    def m(p: Path) -> None:
        with h5py.File(p, "r+") as f:
            old = f[name][()]
            del f[name]
            make(f, old)
    return m


def _truncate(frac: float) -> Callable[[Path], None]:
    def m(p: Path) -> None:
        data = p.read_bytes()
        p.write_bytes(data[:int(len(data) * frac)])
    return m


def _bytes(data: bytes) -> Callable[[Path], None]:
    return lambda p: p.write_bytes(data)


def _edit(name: str, fn: Callable[[np.ndarray], np.ndarray]) -> Callable[[Path], None]:
    return _replace(name, lambda f, old: f.create_dataset(name, data=fn(old.copy())))


def _nan_at(a: np.ndarray) -> np.ndarray:
    a[0, 3, 0] = np.nan
    return a


def _inf_at(a: np.ndarray) -> np.ndarray:
    a[1, 2, 1] = np.inf
    return a


#: (id, mutation, what the message must name, stages it is tried on).
ALL = tuple(STAGES)
MUTATIONS = [
    ("truncated", _truncate(0.5), "dataset.h5", ALL),
    ("truncated-tiny", _truncate(0.02), "dataset.h5", ("inspect", "fit-sindy")),
    ("empty-file", _bytes(b""), "dataset.h5", ("inspect", "fit-sindy")),
    ("text-file", _bytes(b"y,ydot,u\n1,2,3\n"), "dataset.h5", ("inspect", "eval-composite")),
    ("schema-foreign", _attr("schema", "other.dataset"), "schema", ("inspect", "fit-sindy")),
    ("schema-version-2", _attr("schema_version", "2.0"), "version", ("inspect", "fit-maps")),
    ("schema-version-missing", _attr("schema_version", None), "version", ("inspect",)),
    ("held-str", _attr("held_terminal", "zero"), "held_terminal", ALL),
    ("held-float", _attr("held_terminal", 0.5), "held_terminal", ALL),
    ("held-range", _attr("held_terminal", 7), "held_terminal", ("inspect", "fit-sindy")),
    ("held-negative", _attr("held_terminal", -1), "held_terminal", ("inspect", "fit-maps")),
    ("rate-zero", _attr("sample_rate_hz", 0.0), "sample_rate_hz", ALL),
    ("rate-negative", _attr("sample_rate_hz", -30.0), "sample_rate_hz", ("inspect", "fit-sindy")),
    ("rate-nan", _attr("sample_rate_hz", np.nan), "sample_rate_hz", ALL),
    ("rate-inf", _attr("sample_rate_hz", np.inf), "sample_rate_hz", ("inspect",
                                                                     "eval-composite")),
    ("rate-str", _attr("sample_rate_hz", "thirty"), "sample_rate_hz", ("inspect", "fit-sindy")),
    ("nterm-str", _attr("n_terminals", "three"), "n_terminals", ("inspect", "fit-sindy")),
    ("nterm-zero", _attr("n_terminals", 0), "dataset.h5", ("inspect",)),
    ("nterm-wrong", _attr("n_terminals", 2), "dataset.h5", ("inspect", "fit-maps")),
    ("names-count", _attr("output_names", ["x0", "y0"]), "output_names", ("inspect",)),
    ("y-group", _replace("y", lambda f, o: f.create_group("y")), "/y", ALL),
    ("t-strings", _replace("t", lambda f, o: f.create_dataset(
        "t", data=np.array([b"t%d" % i for i in range(len(o))]))), "/t", ALL),
    ("t-length", _edit("t", lambda a: a[:-1]), "/t", ("inspect", "fit-sindy")),
    ("t-2d", _edit("t", lambda a: a[:, None]), "/t", ("inspect",)),
    ("y-nan", _edit("y", _nan_at), "/y", ("inspect", "fit-sindy", "eval-composite")),
    ("u-inf", _edit("u", _inf_at), "/u", ("inspect", "fit-maps")),
    ("y-complex", _edit("y", lambda a: a.astype(np.complex128)), "/y", ("inspect",
                                                                        "fit-sindy")),
    ("ydot-shape", _edit("ydot", lambda a: a[:, :, :3]), "/ydot", ("inspect", "fit-sindy")),
    ("y-2d", _edit("y", lambda a: a[0]), "/y", ("inspect",)),
    ("split-values", _edit("split", lambda a: a * 0 + 5), "split", ("inspect",)),
    ("split-one-class", _edit("split", lambda a: a * 0), "split", ("fit-maps", "fit-sindy",
                                                                  "eval-composite")),
    ("x-missing", _replace("x", lambda f, o: None), "/x", ("fit-maps",)),
    ("x-shape", _edit("x", lambda a: a[:, :-1]), "/x", ("inspect", "fit-maps")),
    ("state-names-missing", _attr("state_names", None), "state_names", ("fit-maps",)),
    ("y-huge", _replace("y", lambda f, o: f.create_dataset("y", shape=(10**6, 10**4, 9),
                                                           chunks=(1, 100, 9))),
     "/y", ("inspect", "fit-sindy")),
    ("short-trajectories", lambda p: _shorten(p, 10), "horizon", ("eval-composite",)),
]


def _shorten(p: Path, n: int) -> None:
    with h5py.File(p, "r+") as f:
        for k in ("y", "ydot", "u", "x"):
            a = f[k][()][:, :n]
            del f[k]
            f.create_dataset(k, data=a)
        t = f["t"][()][:n]
        del f["t"]
        f.create_dataset("t", data=t)


def _probe(pid: str, mutate, mention: str, stage: str) -> Probe:
    def setup(sb: Sandbox) -> None:
        seed(sb, "collect")
        if stage == "eval-composite":
            seed(sb, "sindy")
        mutate(sb.work / "dataset.h5")
    return cli(f"data-{pid}-{stage}", "datasets", f"{stage}: a dataset with {pid} is exit 2 "
               f"naming {mention}", STAGES[stage](), 2, mention=[mention], setup=setup)


def _good() -> list[Probe]:
    def no_x(sb: Sandbox) -> None:
        seed(sb, "collect")
        _replace("x", lambda f, o: None)(sb.work / "dataset.h5")
    return [
        cli("data-no-x-fit-sindy", "datasets", "fit-sindy on a dataset without /x (a real "
            "harness's) works: exit 0", STAGES["fit-sindy"](), 0, setup=no_x),
        cli("data-good-inspect", "datasets", "inspect on the reference dataset: exit 0",
            STAGES["inspect"](), 0, setup=lambda sb: seed(sb, "collect")),
        cli("data-missing-fit-maps", "datasets", "fit-maps with no dataset: exit 2 naming "
            "`dlonid collect` with the --workdir given", STAGES["fit-maps"](), 2,
            mention=["dlonid collect", "--workdir work"]),
    ]


def probes() -> list[Probe]:
    """The datasets group."""
    return [_probe(pid, m, mention, st) for pid, m, mention, stages in MUTATIONS
            for st in stages] + _good()
