"""``dlonid robustness`` (issue #12): hostile sweep names, paths and values are exit 2 with
nothing written outside the work directory; a good one-run sweep writes only there."""

from __future__ import annotations

from probes.cases.common import altered, dump, load, setter
from probes.cases.names import BAD
from probes.checks import cli
from probes.harness import Probe, Sandbox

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
        cli("robust-one-run-ok", "robustness", "a one-run sweep writes its runs and tables "
            "under the work directory only", RUN, 0, setup=_sweep(_one_run),
            allow=["cwd/work"]),
    ]
    return out
