"""Work-directory and ``--out`` paths: URL-special and unusual characters must work and keep
every file (the Optuna databases included) inside the work dir; a work dir or ``--out`` under
a regular file, in /proc or /sys, or an output folder occupied by a file is exit 2; a missing
work dir is exit 2 naming the command to run (with the ``--workdir`` that was given)."""

from __future__ import annotations

from probes.cases.common import S
from probes.checks import cli
from probes.harness import Probe, Sandbox, failed
from probes.refs import seed

ODD = [("q", "w?x", "a '?'"), ("pct", "w%25x", "a '%'"), ("hash", "w#x", "a '#'"),
       ("space", "w x", "a space"), ("unicode", "wörk-ü", "unicode"),
       ("amp", "w&mode=ro", "'&' and '='"), ("quote", "w'\"x", "quotes")]
STAGE_ARGS = {
    "collect": ["collect", "--study", "probe", "--n-trajectories", "3"],
    "fit-maps": ["fit-maps", "--study", "probe", "--trials", "1"],
    "fit-sindy": ["fit-sindy", "--study", "probe", "--trials", "2"],
    "eval-composite": ["eval-composite", "--study", "probe"],
    "run-install": ["run-install", "--study", "probe", "--set", "install.N_bar=5",
                    "--set", "install.max_tms=1"],
    "report": ["report", "--study", "probe", "--no-gifs"],
    "config-hash": ["config-hash", "--study", "probe", "--write-stamps"],
}


def _odd(sfx: str, wd: str, what: str, stage: str) -> Probe:
    def setup(sb: Sandbox) -> None:
        seed(sb, "collect", into=sb.cwd / wd)

    def extra(sb: Sandbox, p):
        db = {"fit-sindy": "sindy", "fit-maps": "maps"}[stage]
        if not (sb.cwd / wd / db / "optuna.db").is_file():
            return failed(f"no {db}/optuna.db inside the work dir")
        return None
    return cli(f"paths-{stage}-{sfx}", "paths", f"{stage} --workdir with {what}: exit 0, the "
               "Optuna db inside it", [*STAGE_ARGS[stage], "--workdir", wd], 0,
               setup=setup, allow=[f"cwd/{wd}"], extra=extra)


def _under_file(stage: str) -> Probe:
    def setup(sb: Sandbox) -> None:
        sb.write("afile", "a regular file\n")
    extra = ["--out", "afile/r/index.html"] if stage == "report" else []
    return cli(f"paths-{stage}-under-file", "paths", f"{stage}: a work dir under a regular "
               "file is exit 2", [*STAGE_ARGS[stage], "--workdir", "afile/work", *extra], 2,
               mention=["afile"], setup=setup)


def _proc(stage: str, root: str = "/proc") -> Probe:
    wd = f"{root}/dlonid-probe-work"
    extra = ["--out", f"{root}/dlonid-probe/index.html"] if stage == "report" else []
    return cli(f"paths-{stage}-{root.strip('/')}", "paths", f"{stage}: a work dir in {root} "
               "(unwritable) is exit 2", [*STAGE_ARGS[stage], "--workdir", wd, *extra], 2,
               mention=[root])


def _occupied(stage: str, sub: str, need: tuple[str, ...]) -> Probe:
    def setup(sb: Sandbox) -> None:
        seed(sb, *need)
        sb.write(f"work/{sub}", "in the way\n")
    return cli(f"paths-{stage}-occupied", "paths", f"{stage}: its output folder work/{sub} "
               "is a regular file: exit 2 naming it", [*STAGE_ARGS[stage], "--workdir", "work"],
               2, mention=[sub], setup=setup)


def _missing(stage: str) -> Probe:
    return cli(f"paths-{stage}-missing-workdir", "paths", f"{stage}: a work dir that does not "
               "exist: exit 2, the hint repeats --workdir", [*STAGE_ARGS[stage], "--workdir",
                                                             "nowhere/work"],
               2, mention=["dlonid collect", "--workdir"])


def _outs() -> list[Probe]:
    def file_setup(sb: Sandbox) -> None:
        sb.write("afile", "x\n")
    return [
        cli("paths-report-out-under-file", "paths", "report --out under a regular file: "
            "exit 2", ["report", *S, "--no-gifs", "--out", "afile/index.html"], 2,
            mention=["afile"], setup=file_setup),
        cli("paths-show-out-under-file", "paths", "show --out under a regular file: exit 2",
            ["show", "--dlon", "paper3", "--out", "afile/x.png"], 2, mention=["afile"],
            setup=file_setup),
        cli("paths-show-out-proc", "paths", "show --out in /proc: exit 2",
            ["show", "--dlon", "paper3", "--out", "/proc/dlonid-probe/x.png"], 2,
            mention=["/proc"]),
        cli("paths-report-out-dir", "paths", "report --out an existing directory: exit 2",
            ["report", *S, "--no-gifs", "--out", "work"], 2),
        cli("paths-report-out-deep", "paths", "report --out in folders that do not exist yet: "
            "exit 0, made there", ["report", *S, "--no-gifs", "--out", "out/a/b/index.html"],
            0, allow=["cwd/out"]),
        cli("paths-report-out-odd", "paths", "report --out with '?', '%' and '#': exit 0",
            ["report", *S, "--no-gifs", "--out", "out/r?%23#x/index.html"], 0,
            allow=["cwd/out"]),
        cli("paths-workdir-is-file", "paths", "--workdir naming a regular file: exit 2",
            ["fit-sindy", "--study", "probe", "--workdir", "afile"], 2, setup=file_setup),
        cli("paths-dataset-is-dir", "paths", "fit-sindy: work/dataset.h5 is a directory: "
            "exit 2", ["fit-sindy", *S, "--trials", "2"], 2, mention=["dataset.h5"],
            setup=lambda sb: (sb.work / "dataset.h5").mkdir()),
        cli("paths-metrics-is-dir", "paths", "fit-sindy: work/sindy/metrics.json is a "
            "directory: a clear error (1 or 2), nothing half-written",
            ["fit-sindy", *S, "--trials", "2"], (1, 2), mention=["metrics.json"],
            setup=lambda sb: (seed(sb, "collect"),
                              (sb.work / "sindy" / "metrics.json").mkdir(parents=True))),
    ]


def probes() -> list[Probe]:
    """The paths group."""
    out = [_odd(s, w, what, st) for st in ("fit-sindy", "fit-maps") for s, w, what in ODD
           if st == "fit-sindy" or s in {"q", "pct", "hash"}]
    out += [_under_file(st) for st in STAGE_ARGS]
    out += [_proc(st) for st in ("collect", "run-install", "config-hash", "report")]
    out.append(_proc("collect", "/sys"))
    out += [_occupied("fit-sindy", "sindy", ("collect",)),
            _occupied("fit-maps", "maps", ("collect",)),
            _occupied("eval-composite", "composite", ("collect", "sindy")),
            _occupied("run-install", "install", ()),
            _occupied("collect", ".collect-partial", ()),
            _occupied("config-hash", ".stamps", ())]
    out += [_missing(st) for st in ("fit-maps", "fit-sindy", "eval-composite")]
    out += _outs()
    return out
