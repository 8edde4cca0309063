"""Reading the stages' artifacts for the report: metrics.json and the files beside it.

Nothing here fits or re-runs a stage. A stage whose finished marker (the file it writes last,
:data:`dlonid.stamps.STAGES`) is absent has *not run*: its field is None and the
report says so. A marker that exists but cannot be read is bad input (:class:`DataError`, exit
2) naming the file and the command that remakes it.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dlonid.errors import DataError, command_hint
from dlonid.models import registry
from dlonid.paths import safe_child

INSTALL_SCHEMA = "dlonid.install"


def read_json(path: Path, command: str) -> dict[str, Any]:
    """A JSON object from ``path``; DataError (naming ``command``) if unreadable."""
    try:
        obj = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataError(f"{path}: not a readable JSON file ({exc}); re-create it with "
                        f"`{command}`") from exc
    if not isinstance(obj, dict):
        raise DataError(f"{path}: expected a JSON object; re-create it with `{command}`")
    return obj


def read_csv(path: Path, command: str) -> dict[str, np.ndarray]:
    """A CSV file as columns: float arrays where every value parses (empty: NaN), else str."""
    try:
        with open(path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise DataError(f"{path}: not a readable CSV file ({exc}); re-create it with "
                        f"`{command}`") from exc
    if not rows:
        raise DataError(f"{path}: empty CSV file; re-create it with `{command}`")
    head, body = rows[0], [r for r in rows[1:] if r]
    if any(len(r) != len(head) for r in body):
        raise DataError(f"{path}: rows of unequal length (truncated?); re-create it with "
                        f"`{command}`")
    cols: dict[str, np.ndarray] = {}
    for j, name in enumerate(head):
        vals = [r[j] for r in body]
        try:
            cols[name] = np.array([float(v) if v != "" else np.nan for v in vals], dtype=float)
        except ValueError:
            cols[name] = np.array(vals, dtype=object)
    return cols


def get(d: Any, dotted: str, default: Any = None) -> Any:
    """``d['a']['b']`` for ``'a.b'``, or ``default`` when any level is missing."""
    for key in dotted.split("."):
        if not isinstance(d, dict) or key not in d:
            return default
        d = d[key]
    return d


# ----------------------------------------------------------------------------- per stage
@dataclass(frozen=True)
class CollectArtifacts:
    summary: dict[str, Any]          # collect.json ({} if absent)
    attrs: dict[str, Any]            # the dataset's root attributes (provenance)
    path: Path
    dataset: Any = None              # the Dataset itself (for re-rolling out a trajectory)


@dataclass(frozen=True)
class MapsArtifacts:
    metrics: dict[str, Any]
    trajectory: dict[str, np.ndarray] | None   # trajectory.csv columns


@dataclass(frozen=True)
class SindyArtifacts:
    metrics: dict[str, Any]
    features: list[str]
    outputs: list[str]
    Xi: np.ndarray                   # (n_features, n_outputs)
    rigid_pattern: dict[tuple[str, str], float]   # (feature, output) -> ideal coefficient
    rollout: dict[str, np.ndarray] | None
    equations: str
    dir: Path


@dataclass(frozen=True)
class CompositeArtifacts:
    metrics: dict[str, Any]
    gamma_sweep: dict[str, np.ndarray] | None
    error_vs_time: dict[str, np.ndarray] | None


@dataclass(frozen=True)
class InstallRecord:
    """One run file ``install/<problem>.<model>.h5``: its arrays and attributes."""

    key: str
    problem: str
    model: str
    arrays: dict[str, np.ndarray]
    events: list[dict[str, Any]]
    attrs: dict[str, Any]


@dataclass(frozen=True)
class InstallArtifacts:
    metrics: dict[str, Any]
    runs: dict[str, InstallRecord] = field(default_factory=dict)
    missing_runs: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class Artifacts:
    """Everything the report reads from one work directory (None: that stage has not run)."""

    workdir: Path
    collect: CollectArtifacts | None
    maps: MapsArtifacts | None
    sindy: SindyArtifacts | None
    composite: CompositeArtifacts | None
    install: InstallArtifacts | None


def _optional_csv(path: Path, command: str) -> dict[str, np.ndarray] | None:
    return read_csv(path, command) if path.is_file() else None


def load_collect(workdir: Path, command: str) -> CollectArtifacts | None:
    from dlonid.dataset import read_dataset

    path = workdir / "dataset.h5"
    if not path.exists():
        return None
    ds = read_dataset(path, made_by=command)
    js = workdir / "collect.json"
    summary = read_json(js, command) if js.is_file() else {}
    return CollectArtifacts(summary=summary, attrs=dict(ds.attrs), path=path, dataset=ds)


def load_maps(workdir: Path, command: str) -> MapsArtifacts | None:
    d = workdir / "maps"
    if not (d / "metrics.json").is_file():
        return None
    return MapsArtifacts(metrics=read_json(d / "metrics.json", command),
                         trajectory=_optional_csv(d / "trajectory.csv", command))


def load_sindy(workdir: Path, command: str) -> SindyArtifacts | None:
    d = workdir / "sindy"
    if not (d / "metrics.json").is_file():
        return None
    metrics = read_json(d / "metrics.json", command)
    coef = read_csv(d / "coefficients.csv", command) if (d / "coefficients.csv").is_file() \
        else None
    features: list[str] = []
    outputs: list[str] = []
    Xi = np.zeros((0, 0))
    if coef is not None:
        features = [str(f) for f in coef["feature"]]
        outputs = [c for c in coef if c != "feature"]
        Xi = np.column_stack([np.asarray(coef[c], float) for c in outputs]) if outputs \
            else np.zeros((len(features), 0))
    pattern: dict[tuple[str, str], float] = {}
    rb = d / "rigid_body.csv"
    if rb.is_file():
        with open(rb, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))
        for row in rows[1:]:
            if not row:  # the second block (C estimates) follows a blank line
                break
            try:
                pattern[(row[1], row[0])] = float(row[3])
            except (IndexError, ValueError) as exc:
                raise DataError(f"{rb}: malformed rigid-body row {row}; re-create it with "
                                f"`{command}`") from exc
    eq = d / "equations.txt"
    return SindyArtifacts(metrics=metrics, features=features, outputs=outputs, Xi=Xi,
                          rigid_pattern=pattern,
                          rollout=_optional_csv(d / "rollout.csv", command),
                          equations=eq.read_text(encoding="utf-8") if eq.is_file() else "",
                          dir=d)


def load_composite(workdir: Path, command: str) -> CompositeArtifacts | None:
    d = workdir / "composite"
    if not (d / "metrics.json").is_file():
        return None
    return CompositeArtifacts(metrics=read_json(d / "metrics.json", command),
                              gamma_sweep=_optional_csv(d / "gamma_sweep.csv", command),
                              error_vs_time=_optional_csv(d / "error_vs_time.csv", command))


def json_dict(v: Any) -> dict[str, Any] | None:
    """An HDF5 attribute that holds a JSON object (a dict as written, or its JSON text) as a
    dict, else None."""
    v = _attr(v)
    return v if isinstance(v, dict) else None


def _attr(v: Any) -> Any:
    if isinstance(v, bytes):
        v = v.decode()
    if isinstance(v, np.generic):
        v = v.item()
    if isinstance(v, str) and v[:1] in "{[":
        try:
            return json.loads(v)
        except json.JSONDecodeError:
            return v
    return v


def read_install_run(path: Path, command: str) -> InstallRecord:
    """One run file of ``run-install`` (schema ``dlonid.install`` v1)."""
    import h5py

    from dlonid.dataset.schema import open_hdf5

    with open_hdf5(path, command) as f:
        attrs = {k: _attr(v) for k, v in f.attrs.items()}
        if attrs.get("schema") != INSTALL_SCHEMA:
            raise DataError(f"{path}: not a {INSTALL_SCHEMA} file (schema attribute: "
                            f"{attrs.get('schema')!r}); re-create it with `{command}`")
        if str(attrs.get("schema_version")).split(".")[0] != "1":
            raise DataError(f"{path}: install schema version {attrs.get('schema_version')}, "
                            f"this dlonid reads 1; re-create it with `{command}`")
        try:
            arrays = {k: np.asarray(v[()]) for k, v in f.items() if isinstance(v, h5py.Dataset)}
            events: list[dict[str, Any]] = []
            if "events" in f:
                ev = {k: v[()] for k, v in f["events"].items()}
                n = len(ev.get("k", []))
                for i in range(n):
                    events.append({k: _attr(ev[k][i]) for k in ev})
        except (OSError, KeyError) as exc:
            raise DataError(f"{path}: corrupt run file ({exc}); re-create it with "
                            f"`{command}`") from exc
    for need in ("t", "y"):
        if need not in arrays:
            raise DataError(f"{path}: run file without /{need}; re-create it with `{command}`")
    problem, model = str(attrs.get("problem", "")), str(attrs.get("model", ""))
    return InstallRecord(key=f"{problem}.{model}", problem=problem, model=model, arrays=arrays,
                         events=events, attrs=attrs)


PROBLEM_ORDER = ("easy", "rotated", "obstacles", "wall")  # the paper's Table III order
MODEL_ORDER = registry.names()  # Table III lists the models in registry order


def install_entries(metrics: dict[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    """(problem, model, run metrics): the paper's problems and models first in its order, then
    the others in metrics.json order; meta keys skipped."""
    out = []
    for p, d in metrics.items():
        if p in {"provenance", "paper_table3", "install_config_sha256"} or not isinstance(d,
                                                                                     dict):
            continue
        for m, v in d.items():
            if isinstance(v, dict) and "finished" in v:
                out.append((p, m, v))

    def rank(order: tuple[str, ...], x: str) -> int:
        return order.index(x) if x in order else len(order)

    first = {p: i for i, (p, _, _) in reversed(list(enumerate(out)))}
    return sorted(out, key=lambda e: (rank(PROBLEM_ORDER, e[0]), first[e[0]],
                                      rank(MODEL_ORDER, e[1])))


def load_install(workdir: Path, command: str) -> InstallArtifacts | None:
    d = workdir / "install"
    if not (d / "metrics.json").is_file():
        return None
    metrics = read_json(d / "metrics.json", command)
    runs: dict[str, InstallRecord] = {}
    missing: list[str] = []
    for p, m, _ in install_entries(metrics):
        path = safe_child(d, f"{p}.{m}.h5")
        if path.is_file():
            runs[f"{p}.{m}"] = read_install_run(path, command)
        else:
            missing.append(f"{p}.{m}")
    return InstallArtifacts(metrics=metrics, runs=runs, missing_runs=missing)


def load_artifacts(workdir: Path, study: str, workdir_option: str | None = None) -> Artifacts:
    """Read every stage's artifacts in ``workdir`` (``study`` and the ``--workdir`` given,
    ``workdir_option``, name the commands in messages)."""
    workdir = Path(workdir)

    def cmd(c: str) -> str:
        return command_hint(c, study, workdir_option)

    return Artifacts(workdir=workdir,
                     collect=load_collect(workdir, cmd("collect")),
                     maps=load_maps(workdir, cmd("fit-maps")),
                     sindy=load_sindy(workdir, cmd("fit-sindy")),
                     composite=load_composite(workdir, cmd("eval-composite")),
                     install=load_install(workdir, cmd("run-install")))


__all__ = ["Artifacts", "CollectArtifacts", "CompositeArtifacts", "InstallArtifacts",
           "InstallRecord", "MapsArtifacts", "SindyArtifacts", "get", "install_entries",
           "load_artifacts", "read_csv", "read_install_run", "read_json"]
