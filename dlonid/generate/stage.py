"""The generate stage (:mod:`dlonid.stages`): draw a suite's cases on the executor and write
them to ``<workdir>/cases/`` (:mod:`dlonid.generate.suite`).

Each case is kept, as it is drawn, in ``cases/.partial/<case>.json`` (with the suite hash), so
an interrupted generate continues where it stopped; the config files and the manifest
``suite.yaml`` (last) are written when every case is drawn. Already generated with the same
suite hash: nothing is redrawn.
"""

from __future__ import annotations

import json
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

from dlonid.atomic import write_json, write_text
from dlonid.config import DlonConfig, Study, load_dlon
from dlonid.config.suite import SuiteConfig
from dlonid.executor import describe, open_executor
from dlonid.generate.suite import (
    MANIFEST,
    Case,
    case_name,
    case_texts,
    generate_case,
    manifest_text,
    read_manifest,
    suite_sha256,
)
from dlonid.locks import exclusive
from dlonid.paths import check_final_paths, check_output_dir, make_dir, safe_child
from dlonid.progress import progress
from dlonid.stages import PoolOptions

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class GenerateOptions(PoolOptions):
    """What ``dlonid generate`` takes besides the study (whose ``sim`` the stiff-DLO check
    uses).

    Attributes
    ----------
    suite : the suite config (None: refused; the command always gives one).
    (jobs, executor, scheduler: :class:`~dlonid.stages.PoolOptions`: where the cases are
    drawn; they do not depend on it.)
    """

    suite: SuiteConfig | None = None


@dataclass
class GenerateResult:
    """The suite's cases and their files' texts."""

    suite: SuiteConfig
    sha: str
    cases: list[Case]
    drawn: int
    wall_s: float
    files: dict[str, str] = field(default_factory=dict)
    path: Path | None = None

    def write(self, workdir: Path) -> Path:
        """Write every case's two files, then the manifest ``cases/suite.yaml``."""
        out = Path(workdir) / "cases"
        for name, text in self.files.items():
            if name != MANIFEST:
                write_text(safe_child(out, name), text)
        self.path = out / MANIFEST
        write_text(self.path, self.files[MANIFEST])
        return self.path

    def summary(self) -> str:
        n_obs = sum(c.info["obstacles"] != "none" for c in self.cases)
        return (f"wrote {self.path}: {len(self.cases)} case(s), {n_obs} with obstacles "
                f"({self.drawn} drawn now, {self.wall_s:.0f} s)")


def base_dlon(suite: SuiteConfig) -> DlonConfig:
    """The suite's base DLON (a name, or a path: relative, against the current directory,
    else the suite file's folder, :attr:`SuiteConfig.origin`)."""
    return load_dlon(suite.dlon.base, base=suite.origin)[0]


def run_generate(study: Study, workdir: Path, options: GenerateOptions) -> GenerateResult:
    """Draw the suite's cases (resuming from ``cases/.partial/``) and write them."""
    suite = options.suite
    if suite is None:
        raise ValueError("run_generate needs options.suite")
    wd = check_output_dir(Path(workdir))
    base = base_dlon(suite)  # a bad base is refused before any write
    sha = suite_sha256(suite, base, study.config.sim)
    check_final_paths([wd / "cases" / MANIFEST])
    out = make_dir(wd / "cases", "cases folder")
    partial = out / ".partial"
    with exclusive(out / ".generate.lock", "generate"):
        t0 = time.monotonic()
        old = read_manifest(out)
        cases = _load_partial(partial, sha, suite.n_cases)
        todo = [i for i in range(suite.n_cases) if case_name(i) not in cases]
        if old is not None and old.get("suite_sha256") == sha and not todo:
            log.info("generate: %s already holds suite %s (same hash); nothing redrawn", out,
                     suite.name)
        log.info("generate: %d case(s) to draw of %d on %s", len(todo), suite.n_cases,
                 describe(options.executor, options.jobs, options.scheduler))
        with progress("generate", quiet=options.quiet) as update, \
                open_executor(options.executor, options.jobs, options.scheduler,
                              n_tasks=len(todo)) as ex:
            update(0, len(todo))
            args = ((suite, base, study.config.sim, i) for i in todo)
            for k, case in enumerate(ex.imap_unordered(generate_case, args)):
                make_dir(partial, "partial cases folder")
                write_json(safe_child(partial, f"{case.name}.json"), {
                    "suite_sha256": sha, "name": case.name, "dlon": case.dlon,
                    "problem": case.problem, "info": case.info}, sort_keys=False)
                cases[case.name] = case
                update(k + 1, len(todo))
        ordered = [cases[case_name(i)] for i in range(suite.n_cases)]
        files: dict[str, str] = {}
        for c in ordered:
            files.update(case_texts(c, sha))
        files[MANIFEST] = manifest_text(suite, sha, ordered)
        result = GenerateResult(suite, sha, ordered, len(todo), time.monotonic() - t0, files)
        result.write(wd)
    return result


def _load_partial(partial: Path, sha: str, n: int) -> dict[str, Case]:
    """The cases kept in ``partial`` with hash ``sha`` (others are redrawn)."""
    cases: dict[str, Case] = {}
    for i in range(n):
        path = partial / f"{case_name(i)}.json"
        try:
            d = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError):
            continue
        if isinstance(d, dict) and d.get("suite_sha256") == sha and d.get("name") == \
                case_name(i):
            cases[d["name"]] = Case(d["name"], d["dlon"], d["problem"], d["info"])
    return cases


__all__ = ["GenerateOptions", "GenerateResult", "base_dlon", "run_generate"]
