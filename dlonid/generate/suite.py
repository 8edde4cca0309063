"""``dlonid generate``: a suite's cases, drawn from its seed, as ordinary config files.

Case ``i`` is drawn from ``numpy.random.default_rng([seed, i])`` alone, so a case does not
depend on the others, on ``--jobs`` or on the executor, and the same suite config gives the
same files byte for byte. A case's DLON is redrawn until it is a valid :class:`DlonConfig`,
keeps ``min_gap_m`` between its branches at rest, and passes the stiff-DLO check
(:func:`dlonid.stiffness.check_stiff_dlo` with the suite's ``stdlo`` settings, when set); its
problem is then redrawn until it passes every problem check of run-install
(:func:`dlonid.control.run.load_problem`: the config, the start clear of every cylinder and
inside the workspace, receptacles and goals inside it and clear of each other). A case that
finds none in ``max_attempts`` draws is an error naming it.

Files (``<workdir>/cases/``): ``<case>.dlon.yaml``, ``<case>.problem.yaml`` (its ``dlon:``
names the DLON file beside it) and ``suite.yaml``, the manifest, written last.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from dlonid.config import DlonConfig, ProblemConfig, SimConfig, config_sha256
from dlonid.config.suite import SuiteConfig
from dlonid.errors import ConfigError, RunError
from dlonid.generate.dlon import draw_dlon, rest_shape_gap
from dlonid.generate.problem import RULES, draw_problem
from dlonid.sim.model import sim_model
from dlonid.sim.scene import check_problem

MANIFEST = "suite.yaml"
SCHEMA = "dlonid.suite"
SCHEMA_VERSION = 1


@dataclass(frozen=True)
class Case:
    """One generated case: its DLON and problem (config mappings, already validated) and how
    they were found."""

    name: str
    dlon: dict[str, Any]
    problem: dict[str, Any]
    info: dict[str, Any]

    @property
    def dlon_file(self) -> str:
        return f"{self.name}.dlon.yaml"

    @property
    def problem_file(self) -> str:
        return f"{self.name}.problem.yaml"


def case_name(i: int) -> str:
    """``c000``, ``c001``, ...: the name of case ``i`` (its files and metrics keys)."""
    return f"c{i:03d}"


#: The code a case depends on, as paths under the ``dlonid`` package: the generator, and the
#: simulator that its stiff-DLO check and problem checks run (folders: every ``.py`` in them).
CODE_PATHS = ("generate", "sim", "stiffness.py")


def code_sha256() -> str:
    """SHA-256 of the source of :data:`CODE_PATHS` (file by file, in name order) and of the
    installed PyBullet's version: a change of the simulator or the generator changes it."""
    from importlib import metadata

    root = Path(__file__).resolve().parent.parent
    h = hashlib.sha256()
    for rel in CODE_PATHS:
        p = root / rel
        for f in sorted(p.glob("*.py")) if p.is_dir() else [p]:
            h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    try:
        h.update(metadata.version("pybullet").encode())
    except metadata.PackageNotFoundError:
        h.update(b"no pybullet")
    return h.hexdigest()


def suite_sha256(cfg: SuiteConfig, base: DlonConfig, sim: SimConfig) -> str:
    """What the cases depend on: the suite's generation settings, the base DLON, the study's
    physics ``sim`` (the stiff-DLO check simulates with it) and the generator's and
    simulator's code (:func:`code_sha256`), not the study's install settings nor the models,
    which only the benchmark reads. Stale cases (made by another simulator) have another
    hash, so the benchmark regenerates them."""
    gen = cfg.model_dump(mode="json", exclude={"study", "models", "description"})
    return config_sha256({"suite": gen, "base": base.model_dump(mode="json"),
                          "sim": sim.model_dump(mode="json"), "code": code_sha256(),
                          "schema_version": SCHEMA_VERSION})


def _stiff(dlon: DlonConfig, cfg: SuiteConfig, sim: SimConfig) -> dict[str, Any] | None:
    """The stiff-DLO check's summary (None: skipped); ``passed`` False means redraw."""
    if cfg.stdlo is None:
        return None
    from dlonid.stiffness import check_stiff_dlo  # imports PyBullet

    res = check_stiff_dlo(dlon, sim, **cfg.stdlo.model_dump())
    return {"passed": res.passed, "worst_m": round(res.worst_m, 6), "reason": res.reason}


def generate_case(cfg: SuiteConfig, base: DlonConfig, sim: SimConfig, i: int) -> Case:
    """Case ``i`` of the suite (module docstring); RunError when no draw passes."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    name = case_name(i)
    rng = np.random.default_rng([cfg.seed, i])
    dlon, stiff, tries = None, None, 0
    for attempt in range(1, cfg.max_attempts + 1):
        data = draw_dlon(rng, cfg.dlon, base, name)
        try:
            cand = DlonConfig.model_validate(data)
        except ValueError:
            continue
        if rest_shape_gap(cand) < cfg.dlon.min_gap_m:
            continue
        stiff = _stiff(cand, cfg, sim)
        if stiff is None or stiff["passed"]:
            dlon, tries = (cand, data), attempt
            break
    if dlon is None:
        raise RunError(f"suite {cfg.name}: case {name}: no DLON drawn in {cfg.max_attempts} "
                       "attempts passed the checks; widen the suite's dlon ranges or raise "
                       "max_attempts")
    with_obstacles = bool(rng.random() < cfg.problem.obstacle_fraction)
    model = sim_model(dlon[0], sim)
    rejected = dict.fromkeys(RULES, 0)
    for p_tries in range(1, cfg.max_problem_attempts + 1):
        draw = draw_problem(rng, cfg.problem, dlon[0], name, f"{name}.dlon.yaml",
                            with_obstacles)
        prob = draw.problem
        if prob is None:
            rejected[draw.rejected] += 1
            continue
        try:
            check_problem(ProblemConfig.model_validate(prob), model, name)
        except (ValueError, ConfigError):
            rejected["problem checks"] += 1
            continue
        info = {"n_terminals": dlon[0].n_terminals, "obstacles": _kind(prob),
                "dlon_attempts": tries, "problem_attempts": p_tries,
                "problem_rejected": {k: v for k, v in rejected.items() if v},
                "stdlo": stiff}
        # as plain JSON values, so a case read back from .partial/ is the same mapping
        return Case(name, *json.loads(json.dumps([dlon[1], prob, info])))
    raise RunError(f"suite {cfg.name}: case {name}: no problem drawn in "
                   f"{cfg.max_problem_attempts} attempts passed the problem checks; widen the "
                   "suite's problem ranges or raise max_problem_attempts")


def _kind(problem: dict[str, Any]) -> str:
    return problem["description"].rsplit("obstacles: ", 1)[-1]


def dump_yaml(header: str, data: dict[str, Any]) -> str:
    """A config file's text: ``# `` comment lines, then the mapping in its key order."""
    lines = "".join(f"# {ln}\n" for ln in header.splitlines())
    return lines + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)


def case_texts(case: Case, sha: str) -> dict[str, str]:
    """The case's two files, ``{file name: text}``; the header names the suite hash."""
    head = f"generated by `dlonid generate` (suite hash {sha}); do not edit: re-generate"
    return {case.dlon_file: dump_yaml(head, case.dlon),
            case.problem_file: dump_yaml(head, case.problem)}


def manifest_text(cfg: SuiteConfig, sha: str, cases: list[Case]) -> str:
    """The manifest: the suite, its hash, and every case's files and summary."""
    data = {"schema": SCHEMA, "schema_version": SCHEMA_VERSION, "suite": cfg.name,
            "seed": cfg.seed, "suite_sha256": sha, "n_cases": len(cases),
            "cases": [{"name": c.name, "dlon": c.dlon_file, "problem": c.problem_file,
                       **c.info} for c in cases]}
    return dump_yaml(f"suite {cfg.name}: the cases of `dlonid generate`", data)


def text_sha256(text: str) -> str:
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def read_manifest(cases_dir: Path) -> dict[str, Any] | None:
    """The manifest in ``cases_dir`` (None when missing or not one)."""
    path = cases_dir / MANIFEST
    if not path.is_file():
        return None
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, yaml.YAMLError):
        return None
    if not isinstance(data, dict) or data.get("schema") != SCHEMA:
        return None
    return data


__all__ = ["MANIFEST", "Case", "case_name", "case_texts", "generate_case", "manifest_text",
           "read_manifest", "suite_sha256"]
