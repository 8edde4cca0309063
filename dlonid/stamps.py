"""The config parts the stamped stages read (the stages themselves are listed once, in
:mod:`dlonid.stages`), and the Make stamps keyed by them (``dlonid config-hash``; the report
only reads them, for its provenance table).

``make all`` re-runs a stage when a config part it reads changes, and only then. Each stage's
part is a slice of the resolved study (:func:`config_part`); its SHA-256 is written to
``WORKDIR/.stamps/<stage>.sha256`` by :func:`write_stamps` only when it differs from the file's
content, so an unchanged config leaves the stamp's mtime alone and Make sees nothing to do.

A stamp written for the first time (a fresh clone, or a work directory made by hand with the
stage commands) would make every existing artifact look stale. So when the stamp changes and
the stage's artifact already records a config whose part has the same hash, the stamp is dated
back to the epoch: the artifact is up to date with this config and nothing re-runs.

Which stages run-install waits for depends on the study: a model that reads another stage's
artifact (its registry spec's ``stage``, e.g. the offline SINDy model and fit-sindy) makes
run-install follow that stage, and only a study that runs such a model does.
:func:`write_needs` writes these edges as a Make fragment, ``WORKDIR/.stamps/needs.mk``, that
the Makefile includes (docs/architecture.md#make).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from dlonid.atomic import write_text
from dlonid.config import (
    DlonConfig,
    Study,
    StudyConfig,
    config_sha256,
    load_problem_config,
)
from dlonid.errors import DlonidError
from dlonid.paths import make_dir
from dlonid.stages import STAGES as ALL_STAGES
from dlonid.stages import Stage
from dlonid.stages import get as get_stage

# The stages with a Make stamp, from the one list of stages (dlonid/stages.py).
STAGES: tuple[Stage, ...] = tuple(s for s in ALL_STAGES if s.stamped)
STAGE_NAMES = tuple(s.name for s in STAGES)



def stage(name: str) -> Stage:
    """The stamped stage called ``name`` (KeyError listing them)."""
    if name not in STAGE_NAMES:
        raise KeyError(f"unknown stage {name!r}; stages: {', '.join(STAGE_NAMES)}")
    return get_stage(name)


def _problems_part(names: list[str], base: Path | None) -> list[Any]:
    """The problems run-install reads, each with its DLON inlined. A problem that does not load
    is hashed by its error text, so the stamp still changes when it is fixed and run-install
    reports the error itself."""
    out: list[Any] = []
    for name in names:
        try:
            problem, dlon, _ = load_problem_config(name, base)
        except DlonidError as exc:
            out.append({"name": name, "error": str(exc)})
            continue
        d = problem.model_dump(mode="json")
        d["dlon"] = dlon.model_dump(mode="json")
        out.append(d)
    return out


def _neutral(section: str) -> frozenset[str]:
    """The fields of study section ``section`` that cannot change results (RESULT_NEUTRAL)."""
    from dlonid.config.base import Strict
    from dlonid.config.study import StudyConfig

    field = StudyConfig.model_fields.get(section)
    kind = field.annotation if field is not None else None
    if isinstance(kind, type) and issubclass(kind, Strict):
        return kind.result_neutral_fields()
    return frozenset()


def config_part(resolved: dict[str, Any], name: str, study_dir: Path | None = None
                ) -> dict[str, Any]:
    """The part of a resolved study (:meth:`Study.resolved`: the DLON inlined) that stage
    ``name`` reads. ``study_dir`` resolves relative problem paths (run-install)."""
    def section(key: str) -> Any:
        v = resolved.get(key)
        if isinstance(v, dict):
            v = {k: x for k, x in v.items() if k not in _neutral(key)}
        return v

    if name == "collect":
        return {"seed": resolved.get("seed"), "dlon": resolved.get("dlon"),
                "sim": section("sim"), "collect": section("collect")}
    if name == "fit-maps":
        # maps.jobs is result-neutral: 1 and 2 compute the same trials, more are refused
        return {"seed": resolved.get("seed"), "maps": section("maps")}
    if name == "fit-sindy":
        return {"seed": resolved.get("seed"), "sindy": section("sindy")}
    if name == "eval-composite":
        return {"composite": section("composite")}
    if name == "run-install":
        inst = section("install") or {}
        return {"seed": resolved.get("seed"), "sim": section("sim"), "install": inst,
                "problems": _problems_part(list(inst.get("problems", [])), study_dir)}
    raise KeyError(f"unknown stage {name!r}; stages: {', '.join(STAGE_NAMES)}")


def part_sha256(study: Study, name: str) -> str:
    """SHA-256 of the config part stage ``name`` reads, for the loaded study."""
    return config_sha256(config_part(study.resolved(), name, study.path.parent))


def normalise_resolved(recorded: dict[str, Any]) -> dict[str, Any] | None:
    """A resolved study recorded by an artifact, re-validated by today's config models (so a
    field added since with its default does not count as a change); None if it no longer
    validates."""
    if not isinstance(recorded, dict) or not isinstance(recorded.get("dlon"), dict):
        return None
    d = dict(recorded)
    try:
        dlon = DlonConfig.model_validate(d.pop("dlon"))
        cfg = StudyConfig.model_validate({**d, "dlon": dlon.name})
    except (ValidationError, DlonidError):  # a config today's models refuse: not the same
        return None
    out = cfg.model_dump(mode="json")
    out["dlon"] = dlon.model_dump(mode="json")
    return out


def recorded_config(workdir: Path, name: str) -> dict[str, Any] | None:
    """The resolved study the stage's finished artifact records, or None (absent, unreadable,
    or it records none)."""
    path = Path(workdir) / stage(name).artifact
    if not path.is_file():
        return None
    # A broken artifact is simply not up to date: unreadable (OSError, also h5py's for a
    # damaged file), not UTF-8 or not JSON (ValueError, which both decoding errors are).
    try:
        if path.suffix == ".h5":
            import h5py

            with h5py.File(path, "r") as f:
                text = f.attrs.get("config")
                text = text.decode() if isinstance(text, bytes) else text
            cfg = json.loads(text) if isinstance(text, str) and text else None
        else:
            doc = json.loads(path.read_text(encoding="utf-8"))
            prov = doc.get("provenance") if isinstance(doc, dict) else None
            cfg = prov.get("config") if isinstance(prov, dict) else None
    except (OSError, ValueError):
        return None
    return cfg if isinstance(cfg, dict) else None


def recorded_part_sha256(workdir: Path, name: str, study_dir: Path | None = None
                         ) -> str | None:
    """SHA-256 of stage ``name``'s part of the config its artifact records, or None (also
    for run-install, whose artifacts record the problems' names but not their files)."""
    if name == "run-install":
        return None  # its artifact does not record the problem files' contents
    rec = recorded_config(workdir, name)
    norm = normalise_resolved(rec) if rec is not None else None
    if norm is None:
        return None
    return config_sha256(config_part(norm, name, study_dir))


def stage_needs(study: Study) -> dict[str, tuple[str, ...]]:
    """Stage -> the other stages whose artifacts it reads because of the study's settings
    (not the fixed edges of the Makefile): run-install -> the stages that make its models'
    artifacts, e.g. ``{"run-install": ("fit-sindy",)}`` for a study that runs ``sindy``."""
    # the registry (a domain module) inside the function, as config's validator of
    # install.models does: loading the study has imported the model modules already
    from dlonid.models import registry

    made_by = {registry.get(m).stage for m in study.config.install.models}
    return {"run-install": tuple(s.name for s in STAGES if s.name in made_by)}


def needs_makefile(needs: dict[str, tuple[str, ...]]) -> str:
    """The Make fragment of ``needs``: ``$(WORK)/<artifact>: $(WORK)/<artifact> ...`` per stage
    (``$(WORK)`` is the Makefile's work directory, however it is spelled)."""
    lines = ["# Written by `dlonid config-hash --write-stamps` (dlonid/stamps.py write_needs):",
             "# the stages a stage waits for because of this study's settings. Included by the",
             "# Makefile; do not edit."]
    for name, needed in needs.items():
        if needed:
            deps = " ".join(f"$(WORK)/{stage(n).artifact}" for n in needed)
            lines.append(f"$(WORK)/{stage(name).artifact}: {deps}")
    return "\n".join(lines) + "\n"


def write_needs(study: Study, stamp_dir: Path) -> bool:
    """Write ``<stamp_dir>/needs.mk`` (:func:`needs_makefile` of :func:`stage_needs`) only when
    its text changes, so that Make, which includes it, restarts only then; True if written."""
    path = Path(stamp_dir) / "needs.mk"
    text = needs_makefile(stage_needs(study))
    if path.is_file() and path.read_text(encoding="utf-8") == text:
        return False
    write_text(path, text)
    return True


def write_stamps(study: Study, workdir: Path, stamp_dir: Path | None = None
                 ) -> dict[str, str]:
    """Write ``<stamp_dir>/<stage>.sha256`` for every stage whose hash changed (default
    ``WORKDIR/.stamps``), and ``needs.mk`` (:func:`write_needs`); returns {stage: 'unchanged'
    | 'changed' | 'adopted'} ('adopted': new hash, but the stage's artifact already matches
    it, so the stamp is dated to the epoch)."""
    workdir = Path(workdir)
    stamp_dir = Path(stamp_dir) if stamp_dir is not None else workdir / ".stamps"
    make_dir(stamp_dir)
    write_needs(study, stamp_dir)
    status = {}
    for s in STAGES:
        h = part_sha256(study, s.name)
        path = stamp_dir / f"{s.name}.sha256"
        if path.is_file() and path.read_text().strip() == h:
            status[s.name] = "unchanged"
            continue
        write_text(path, h + "\n")
        if recorded_part_sha256(workdir, s.name, study.path.parent) == h:
            os.utime(path, (0, 0))
            status[s.name] = "adopted"
        else:
            status[s.name] = "changed"
    return status


__all__ = ["STAGES", "STAGE_NAMES", "Stage", "config_part", "normalise_resolved",
           "needs_makefile", "part_sha256", "recorded_config", "recorded_part_sha256", "stage",
           "stage_needs", "write_needs", "write_stamps"]
