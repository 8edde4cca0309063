"""Counts and sizes that loop or allocate: Optuna trials, epochs, solver iterations, control
steps, waits, a problem's obstacles, a DLON's branches, suite ranges at +-inf or 1e308. Each is
refused at once (exit 2 naming the field; an option's value said to come from the command
line), nothing written (docs/notes/2026-12-24-audit2.md)."""

from __future__ import annotations

from probes.cases.common import S, altered, dump, load, setter
from probes.checks import cli
from probes.harness import Probe, Sandbox

BIG = "1000000000"
#: (id, args after the command, the field the message names)
OPTIONS = [
    ("maps-trials", ["fit-maps", *S, "--trials", BIG], "maps.n_trials"),
    ("sindy-trials", ["fit-sindy", *S, "--trials", BIG], "sindy.n_trials"),
    ("cal-trials", ["calibrate", *S, "--targets", "tiny", "--trials", BIG], "n_trials"),
]
#: --set keys bounding a loop, each set to 10^12
SET_KEYS = ["maps.max_epochs", "sindy.max_iter", "sindy.lasso_max_steps", "install.N_bar",
            "install.max_tms", "install.mpc.max_iter", "install.mpc.rti_cold_iters",
            "install.settle_max_s", "install.release_max_s", "install.stall.window_s"]


def _file(rel: str, change, name: str):
    """A setup writing configs/<kind>/<name>.yaml: the shipped ``rel`` after ``change``."""
    kind = rel.split("/")[0]

    def setup(sb: Sandbox) -> None:
        sb.write(f"configs/{kind}/{name}.yaml", dump(altered(load(rel), change)))
    return setup


def _many_obstacles(d: dict) -> None:
    d["obstacles"] = [{"x": 0.3, "y": 0.3, "r": 0.001}] * 100_000


def _many_branches(d: dict) -> None:
    d["branches"] = [{**d["branches"][0], "name": f"b{i}"} for i in range(10_000)]


def _suite(key: str, value):
    def change(d: dict) -> None:
        d.update(n_cases=1, stdlo=None)
        setter(key, value)(d)
    return change


def probes() -> list[Probe]:
    """The limits group."""
    out = [cli(f"limits-{pid}", "limits", f"{a[0]} {' '.join(a[-2:])}: exit 2 naming {m}, "
               "nothing written", a, 2, mention=[m, "set on the command line"],
               timeout=60) for pid, a, m in OPTIONS]
    out += [cli(f"limits-set-{k.replace('.', '-')}", "limits", f"--set {k}=10^12: exit 2 "
                "naming it", ["run-install", *S, "--set", f"{k}=1000000000000"], 2,
                mention=[k, "less than or equal"], timeout=60) for k in SET_KEYS]
    out += [
        cli("limits-problem-obstacles", "limits", "a problem with 100 000 obstacles: exit 2 "
            "at once (show ran for minutes)", ["show", "--problem", "many"], 2,
            mention=["obstacles", "at most 200"], timeout=60,
            setup=_file("problems/tiny.yaml", _many_obstacles, "many")),
        cli("limits-dlon-branches", "limits", "a DLON with 10 000 branches: exit 2 at once "
            "(show took 1 GB and minutes)", ["show", "--dlon", "many"], 2,
            mention=["branches", "at most 64"], timeout=60,
            setup=_file("dlon/paper3.yaml", _many_branches, "many")),
    ]
    for pid, key, value, field in [
            ("turn-inf", "problem.turn_rad", [float("-inf"), 0.2], "problem.turn_rad.0"),
            ("turn-overflow", "problem.turn_rad", [-1e308, 1e308], "problem.turn_rad.0"),
            ("curvature-nan", "dlon.rest_curvature", [float("nan"), 1.0],
             "dlon.rest_curvature.0")]:
        out.append(cli(f"limits-suite-{pid}", "limits", f"generate with {key} {value}: exit 2 "
                       "(an OverflowError traceback before)", ["generate", "--suite", "evil",
                                                               "--workdir", "work"], 2,
                       mention=[field], setup=_file("suite/tiny.yaml", _suite(key, value),
                                                    "evil")))
    return out
