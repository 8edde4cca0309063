"""Stage artifacts: corrupt Optuna databases, metrics, models and run files; missing upstream
outputs; stale state (a lock file, a corrupt partial trajectory). Corrupt input is exit 2 naming
the file and the command that re-creates it (with the ``--workdir`` given); stale state that a
stage owns is recovered from (exit 0, the same result as the reference)."""

from __future__ import annotations

import json
import signal

import h5py

from probes.cases.common import S
from probes.checks import cli
from probes.compare import compare_dirs
from probes.harness import Probe, Sandbox, failed, file_count
from probes.refs import Refs, seed

JUNK = bytes(range(256)) * 64
MAPS = ["fit-maps", *S, "--trials", "1"]
SINDY = ["fit-sindy", *S, "--trials", "2"]
REPORT = ["report", *S, "--no-gifs", "--out", "work/report/index.html"]
INSTALL = ["run-install", *S]


def _put(rel: str, data: bytes | str, *refs: str):
    def setup(sb: Sandbox) -> None:
        seed(sb, *refs)
        sb.write(f"work/{rel}", data)
    return setup


def _same_as(ref: str, only: str):
    """An extra check: the stage's output equals the reference's."""
    def extra(sb: Sandbox, p):
        d = compare_dirs(Refs.work(ref), sb.work, only)
        return failed(f"result differs from the reference: {d}") if d else None
    return extra


def _corrupt() -> list[Probe]:
    every = ("collect", "maps", "sindy", "composite", "install")
    return [
        cli("art-maps-db-junk", "artifacts", "fit-maps: maps/optuna.db is junk: exit 2 "
            "naming it", MAPS, 2, mention=["optuna.db"],
            setup=_put("maps/optuna.db", JUNK, "collect")),
        cli("art-sindy-db-junk", "artifacts", "fit-sindy: sindy/optuna.db is junk: exit 2 "
            "naming it", SINDY, 2, mention=["optuna.db"],
            setup=_put("sindy/optuna.db", JUNK, "collect")),
        cli("art-sindy-db-dir", "artifacts", "fit-sindy: sindy/optuna.db is a directory: "
            "exit 2 naming it", SINDY, 2, mention=["optuna.db"],
            setup=lambda sb: (seed(sb, "collect"),
                              (sb.work / "sindy" / "optuna.db").mkdir(parents=True))),
        cli("art-sindy-db-foreign", "artifacts", "fit-sindy: sindy/optuna.db is another "
            "program's SQLite file: exit 2 naming it, or used", SINDY, (0, 2),
            setup=lambda sb: (seed(sb, "collect"), _foreign_sqlite(sb))),
        cli("art-maps-db-empty", "artifacts", "fit-maps: an empty maps/optuna.db is a new "
            "database: exit 0", MAPS, 0, setup=_put("maps/optuna.db", b"", "collect")),
        cli("art-report-maps-json", "artifacts", "report: corrupt maps/metrics.json is exit 2 "
            "naming it and `fit-maps --workdir work`", REPORT, 2,
            mention=["maps/metrics.json", "fit-maps", "--workdir work"],
            setup=_put("maps/metrics.json", "{\"h\": ", *every)),
        cli("art-report-sindy-json", "artifacts", "report: sindy/metrics.json a JSON list: "
            "exit 2 naming it", REPORT, 2, mention=["sindy/metrics.json"],
            setup=_put("sindy/metrics.json", "[1, 2]", *every)),
        cli("art-report-composite-json", "artifacts", "report: composite/metrics.json binary: "
            "exit 2 naming it", REPORT, 2, mention=["composite/metrics.json"],
            setup=_put("composite/metrics.json", JUNK, *every)),
        cli("art-report-install-json", "artifacts", "report: install/metrics.json truncated: "
            "exit 2 naming it", REPORT, 2, mention=["install/metrics.json"],
            setup=_put("install/metrics.json", "{\"tiny\": {\"rig", *every)),
        cli("art-report-run-h5", "artifacts", "report: a corrupt install run file is exit 2 "
            "naming it and run-install", REPORT, 2, mention=["tiny.rigid.h5", "run-install"],
            setup=_put("install/tiny.rigid.h5", JUNK, *every)),
        cli("art-report-maps-values", "artifacts", "report: maps/metrics.json with strings "
            "where numbers belong: shown or refused (exit 2 naming it), no traceback", REPORT,
            (0, 2),
            mention=["maps/metrics.json"], setup=lambda sb: (seed(sb, *every), _retype(sb))),
        cli("art-report-collect-json", "artifacts", "report: collect.json corrupt: exit 2 "
            "naming it", REPORT, 2, mention=["collect.json"],
            setup=_put("collect.json", "nope", *every)),
        cli("art-composite-sindy-model", "artifacts", "eval-composite: a corrupt "
            "sindy/model.json is exit 2 naming it", ["eval-composite", *S], 2,
            mention=["model.json"], setup=_put("sindy/model.json", "{]", "collect", "sindy")),
        cli("art-composite-sindy-model-keys", "artifacts", "eval-composite: sindy/model.json "
            "without its arrays: exit 2 naming it", ["eval-composite", *S], 2,
            mention=["model.json"],
            setup=_put("sindy/model.json", '{"Xi": "x"}', "collect", "sindy")),
    ]


def _foreign_sqlite(sb: Sandbox) -> None:
    import sqlite3

    (sb.work / "sindy").mkdir(parents=True, exist_ok=True)
    with sqlite3.connect(sb.work / "sindy" / "optuna.db") as c:
        c.execute("create table studies (x text)")
        c.execute("insert into studies values ('not optuna')")


def _retype(sb: Sandbox) -> None:
    p = sb.work / "maps" / "metrics.json"
    m = json.loads(p.read_text())
    m["h"]["trans_err_m"] = "small"
    m["h"]["params"] = {"a": 1}
    p.write_text(json.dumps(m))


def _install_state() -> list[Probe]:
    def list_metrics(sb: Sandbox) -> None:
        sb.write("work/install/metrics.json", "[1, 2, 3]")

    def stale_run(sb: Sandbox) -> None:
        seed(sb, "install")
        sb.write("work/install/tiny.rigid.h5", JUNK)
        (sb.work / "install" / "metrics.json").unlink()

    def other_problem(sb: Sandbox) -> None:
        seed(sb, "install")
        with h5py.File(sb.work / "install" / "tiny.rigid.h5", "r+") as f:
            pc = json.loads(f.attrs["problem_config"])
            pc["r_t"] = 0.05
            f.attrs["problem_config"] = json.dumps(pc)
    return [
        cli("art-install-metrics-list", "artifacts", "run-install: an install/metrics.json "
            "that is a JSON list is replaced (exit 0) or refused (exit 2), no traceback",
            INSTALL, (0, 2), setup=list_metrics),
        cli("art-install-corrupt-run", "artifacts", "run-install: a corrupt run file is "
            "redone: exit 0, the reference's result", INSTALL, 0, setup=stale_run,
            extra=_same_as("install", "install")),
        cli("art-install-other-problem", "artifacts", "run-install: a run file made for an "
            "edited problem is redone, not kept: the reference's result", INSTALL, 0,
            setup=other_problem, extra=_same_as("install", "install")),
    ]


def _stale() -> list[Probe]:
    def stale_lock(sb: Sandbox) -> None:
        seed(sb, "collect")
        sb.write("work/maps/.lock", "")

    def bad_partial(sb: Sandbox) -> None:
        Refs.work("collect")  # made first, so its time is not this probe's
        sb.run_signalled(["collect", *S], signal.SIGKILL,
                         file_count("work/.collect-partial/traj_*.npz", 2))
        done = sorted((sb.work / ".collect-partial").glob("traj_*.npz"))
        if done:
            done[0].write_bytes(JUNK[:100])
    def lock_link(sb: Sandbox) -> None:
        seed(sb, "collect")
        sb.write("victim.txt", "precious\n")
        (sb.work / "maps").mkdir()
        (sb.work / "maps" / ".lock").symlink_to(sb.cwd / "victim.txt")

    def victim_intact(sb: Sandbox, p):
        text = (sb.cwd / "victim.txt").read_text()
        return None if text == "precious\n" else failed(
            f"the file maps/.lock links to (outside the work dir) now holds {text[:20]!r}")
    return [
        cli("art-maps-lock-symlink", "artifacts", "fit-maps: a maps/.lock symlinked to a file "
            "outside the work dir does not truncate that file", ["fit-maps", *S, "--trials",
                                                                "1"], (0, 2),
            setup=lock_link, extra=victim_intact),
        cli("art-maps-stale-lock", "artifacts", "fit-maps: a stale maps/.lock (no process "
            "holds it) does not block: exit 0, the reference's result",
            ["fit-maps", *S], 0, setup=stale_lock, extra=_same_as("maps", "maps")),
        cli("art-collect-bad-partial", "artifacts", "collect: a corrupt trajectory in "
            ".collect-partial is recomputed: the reference's dataset",
            ["collect", *S], 0, setup=bad_partial, extra=_same_as("collect", "dataset.h5")),
        cli("art-upstream-composite", "artifacts", "eval-composite with no dataset: exit 2 "
            "naming `dlonid collect`", ["eval-composite", *S], 2, mention=["dlonid collect"]),
        cli("art-upstream-report-empty", "artifacts", "report on an empty work dir: exit 0, "
            "every stage 'not run yet'", REPORT, 0),
    ]


def probes() -> list[Probe]:
    """The artifacts group."""
    return _corrupt() + _install_state() + _stale()
