"""``dlonid robustness`` (issue #12): hostile sweep names, paths and values are exit 2 with
nothing written outside the work directory; a good one-run sweep writes only there."""

from __future__ import annotations

import signal

from probes.cases.common import altered, dump, load, setter
from probes.cases.names import BAD
from probes.cases.signals import CODES
from probes.checks import cli, expect
from probes.harness import Probe, Result, Sandbox, failed, file_count, passed

W = ["--workdir", "work"]
RUN = ["robustness", "--sweep", "evil", *W]


def _sweep(change, name: str = "evil"):
    """A setup writing configs/robustness/<name>.yaml: the tiny sweep after ``change``."""
    def setup(sb: Sandbox) -> None:
        sb.write(f"configs/robustness/{name}.yaml",
                 dump(altered(load("robustness/tiny.yaml"), change)))
    return setup


def _one_run(d: dict) -> None:
    """One short run of the probe study: a second or two."""
    d.update(study="probe", models=["rigid"], estimators=["raw"], seeds=[0],
             noise=[{"pos_std_m": 0.0005, "rot_std_rad": 0.005}],
             install={"N_bar": 30, "max_tms": 1})


def _four_runs(d: dict) -> None:
    """Four short runs of the probe study (two seeds x two noise levels): seconds each."""
    _one_run(d)
    d.update(seeds=[0, 1], noise=[{"pos_std_m": 0.0, "rot_std_rad": 0.0},
                                  {"pos_std_m": 0.0005, "rot_std_rad": 0.005}])


def _huge(d: dict) -> None:
    """10^9 runs: 1000 noise levels x 1000 dropout rates x 1000 seeds, one model."""
    _one_run(d)
    d.update(seeds=list(range(1000)),
             noise=[{"pos_std_m": i * 1e-5, "rot_std_rad": 0.0} for i in range(1000)],
             dropout_rates=[i * 4e-4 for i in range(1000)])


#: what a resumed sweep must reproduce byte for byte (the plots carry no clock either)
TABLES = ("runs.csv", "results.csv")


def _interrupt(sig: int) -> Probe:
    name = {signal.SIGINT: "sigint", signal.SIGTERM: "sigterm"}[sig]

    def fn(sb: Sandbox) -> Result:
        _sweep(_four_runs)(sb)
        sb.allow("cwd/work")
        sb.rebase()
        ref = sb.run("robustness", "--sweep", "evil", "--workdir", "work/ref")
        r = expect(ref, 0, sb)
        if not r.ok:
            return failed(f"uninterrupted run: {r.reason}")
        args = ["robustness", "--sweep", "evil", "--workdir", "work/run"]
        p = sb.run_signalled(args, sig, file_count("work/run/runs/*.h5", 1))
        if not p.signalled:
            return failed(f"finished (exit {p.rc}) before the signal could be sent")
        if p.rc not in CODES[sig]:
            return failed(f"{p.signalled} gave exit {p.rc}: {p.tail()[:160]}")
        if "Traceback (most recent call last)" in p.stderr:
            return failed(f"{p.signalled}: a traceback: {p.error_line()}")
        if (sb.work / "run/metrics.json").exists():
            return failed(f"{p.signalled} but metrics.json was written")
        done = len(list((sb.work / "run/runs").glob("*.h5")))
        q = sb.run(*args)
        r = expect(q, 0, sb)
        if not r.ok:
            return failed(f"rerun: {r.reason}")
        if f"keeping {done} finished run(s)" not in q.stderr:
            return failed(f"the rerun did not keep the {done} finished run(s)")
        for t in TABLES:
            if (sb.work / "ref" / t).read_bytes() != (sb.work / "run" / t).read_bytes():
                return failed(f"rerun's {t} differs from an uninterrupted run's")
        return passed(f"interrupted after {done} run(s), resumed, same tables")
    return Probe(f"robust-{name}", "robustness", f"{signal.Signals(sig).name} during a "
                 "four-run sweep: clean exit, rerun keeps the finished runs and gives the "
                 "uninterrupted tables", fn, heavy=True)


def probes() -> list[Probe]:
    out = [cli(f"robust-name-{sfx}", "robustness", f"robustness: a sweep name with {what} "
               "is refused (exit 2), nothing written", RUN, 2, mention=["name"],
               setup=_sweep(setter("name", name)))
           for sfx, name, what in BAD]
    bad_values = [
        ("unknown-key", "colour", "red", "colour"),
        ("noise-negative", "noise", [{"pos_std_m": -0.001, "rot_std_rad": 0.0}], "pos_std_m"),
        ("noise-nan", "noise", [{"pos_std_m": float("nan"), "rot_std_rad": 0.0}], "pos_std_m"),
        ("noise-absurd", "noise", [{"pos_std_m": 1e9, "rot_std_rad": 0.0}], "pos_std_m"),
        ("noise-empty", "noise", [], "noise"),
        ("seeds-twice", "seeds", [1, 1], "seeds"),
        ("seed-negative", "seeds", [-1], "seeds"),
        ("latency-huge", "latency_periods", [10**9], "latency_periods"),
        ("dropout-one", "dropout_rates", [1.0], "dropout_rates"),
        ("estimator-unknown", "estimators", ["kalman9"], "estimators"),
        ("install-grid-key", "install", {"noise.pos_std_m": 0.1}, "install"),
        ("install-unknown", "install", {"gammma": 0.9}, "gammma"),
        ("install-list-parent", "install", {"problems.x": 1}, "install"),
        ("study-missing", "study", "../../nowhere.yaml", "not found"),
        ("problem-dotdot", "problems", ["../../../etc/passwd"], "passwd"),
        ("model-sindy", "models", ["sindy"], "sindy"),
    ]
    out += [cli(f"robust-{pid}", "robustness", f"robustness: {key} = {value!r} is exit 2 "
                f"naming {word}", RUN, 2, mention=[word], setup=_sweep(setter(key, value)))
            for pid, key, value, word in bad_values]
    out += [
        cli("robust-ref-dotdot", "robustness", "robustness --sweep ../../x.yaml (missing, "
            "outside): exit 2", ["robustness", "--sweep", "../../x.yaml", *W], 2,
            mention=["not found"]),
        cli("robust-ref-name-dotdot", "robustness", "robustness --sweep ../x (a name with "
            "../): exit 2", ["robustness", "--sweep", "../x", *W], 2),
        cli("robust-workdir-under-file", "robustness", "robustness --workdir under a regular "
            "file: exit 2, nothing written", ["robustness", "--sweep", "tiny", "--workdir",
                                               "afile/sub"], 2, mention=["afile"],
            setup=lambda sb: sb.write("afile", "x")),
        cli("robust-noise-option-garbage", "robustness", "robustness --noise a,b is exit 2",
            ["robustness", "--sweep", "tiny", "--noise", "a,b", *W], 2,
            mention=["POS_M,ROT_RAD"]),
        cli("robust-noise-option-inf", "robustness", "robustness --noise inf,0 is exit 2",
            ["robustness", "--sweep", "tiny", "--noise", "inf,0", *W], 2,
            mention=["pos_std_m"]),
        cli("robust-problem-option-dotdot", "robustness", "robustness --problem ../../x is "
            "exit 2", ["robustness", "--sweep", "tiny", "--problem", "../../x", *W], 2),
        cli("robust-scheduler-local", "robustness", "robustness --scheduler without "
            "--executor dask is exit 2", ["robustness", "--sweep", "tiny", "--scheduler",
                                          "tcp://127.0.0.1:1", *W], 2),
        cli("robust-grid-billion", "robustness", "a sweep of 10^9 runs is refused before any "
            "is planned (exit 2), not planned until memory runs out", RUN, 2,
            mention=["more than the 100000"], setup=_sweep(_huge), timeout=60),
        cli("robust-problem-missing", "robustness", "a sweep naming a missing problem is "
            "exit 2 naming it", RUN, 2, mention=["nosuchproblem"],
            setup=_sweep(setter("problems", ["nosuchproblem"]))),
        cli("robust-model-missing", "robustness", "a sweep naming an unknown model is exit 2 "
            "naming it", RUN, 2, mention=["nosuchmodel"],
            setup=_sweep(setter("models", ["nosuchmodel"]))),
        cli("robust-study-clash", "robustness", "sweep install settings valid alone but not "
            "over the study's: one config message (exit 2)", RUN, 2, mention=["u_low"],
            setup=lambda sb: (sb.write("configs/study/clash.yaml", dump(altered(
                load("study/smoke.yaml"), lambda d: d["install"].setdefault("mpc", {}).update(
                    u_high=[0.0, 0.05, 0.15]))).replace("name: smoke", "name: clash")),
                _sweep(lambda d: d.update(study="clash",
                                          install={"mpc.u_low": [0.0, -0.05, -0.15]}))(sb)),
            extra=lambda sb, p: failed("pydantic's raw text") if "pydantic.dev" in p.stderr
            else None),
        cli("robust-control-rate", "robustness", "a sweep install.control_rate_hz that does "
            "not divide the study's sim rate: exit 2 before any run is claimed", RUN, 2,
            mention=["control_rate_hz"], setup=_sweep(setter("install", {"control_rate_hz": 7})),
            extra=lambda sb, p: failed("made work/runs/") if (sb.work / "runs").exists()
            else None),
        cli("robust-one-run-ok", "robustness", "a one-run sweep writes its runs and tables "
            "under the work directory only", RUN, 0, setup=_sweep(_one_run),
            allow=["cwd/work"]),
    ]
    return out + [_interrupt(s) for s in (signal.SIGINT, signal.SIGTERM)]
