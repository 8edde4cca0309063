"""Config files: unknown keys at every level, wrong types, NaN/inf, negative/zero/absurd
sizes, YAML bombs and tags, binary/empty/non-mapping files, missing or foreign DLON files, bad
trees. Each must be exit 2 with one message naming the file or field, quickly (absurd sizes
are refused, not attempted)."""

from __future__ import annotations

from probes.cases.common import dump, setter, study_data, write_dlon, write_problem, write_study
from probes.checks import cli
from probes.harness import Probe, Sandbox

HASH = ["config-hash", "--study", "bad"]
#: (id, dotted key in the study, value, what the message must name).
STUDY_VALUES = [
    ("unknown-top", "colect", {"n_trajectories": 3}, "colect"),
    ("unknown-collect", "collect.n_trajectoriez", 3, "n_trajectoriez"),
    ("unknown-search", "maps.search.depth", [1, 2], "depth"),
    ("unknown-mpc", "install.mpc.horizon", 5, "horizon"),
    ("unknown-sindy", "sindy.lambda", 0.1, "lambda"),
    ("unknown-composite", "composite.window", 2, "window"),
    ("unknown-filter", "collect.filter.kind", "bessel", "kind"),
    ("type-seed", "seed", "abc", "seed"),
    ("type-ntraj", "collect.n_trajectories", "many", "n_trajectories"),
    ("type-ulow-scalar", "collect.u_low", 0.1, "u_low"),
    ("type-ulow-short", "collect.u_low", [0.1, 0.2], "u_low"),
    ("type-section-list", "maps", [1, 2], "maps"),
    ("type-models", "install.models", "rigid", "models"),
    ("type-bool-str", "sindy.unbias", "perhaps", "unbias"),
    ("nan-duration", "collect.duration_s", float("nan"), "duration_s"),
    ("inf-duration", "collect.duration_s", float("inf"), "duration_s"),
    ("nan-gamma", "install.gamma", float("nan"), "gamma"),
    ("inf-timeout", "maps.timeout_s", float("inf"), "timeout_s"),
    ("neg-ntraj", "collect.n_trajectories", -5, "n_trajectories"),
    ("zero-rate", "collect.sample_rate_hz", 0, "sample_rate_hz"),
    ("zero-trials", "maps.n_trials", 0, "n_trials"),
    ("neg-epochs", "maps.max_epochs", -1, "max_epochs"),
    ("huge-seed", "seed", 2**70, "seed"),
    ("held-range", "collect.held_terminal", 7, "held_terminal"),
    ("trim-order", "collect.trim_s", [2.0, 1.0], "trim_s"),
    ("splits-sum", "collect.splits", [0.5, 0.5, 0.5], "splits"),
    ("ulow-gt-uhigh", "collect.u_low", [0.1, 0.1, 0.1], "u_low"),
    ("empty-models", "install.models", [], "models"),
    ("unknown-planner", "install.planner", "greedy", "planner"),
    ("stall-ratio", "install.stall.ratio", 1.5, "ratio"),
    ("unknown-stall", "install.stall.window", 2, "window"),
    ("name-empty", "name", "", "name"),
    ("dlon-empty", "dlon", "", "dlon"),
    ("sim-friction", "sim.joint_friction", "coulomb", "joint_friction"),
    ("sim-mate-factor", "sim.mate_force_factor", 0.5, "mate_force_factor"),
    ("sim-lag-neg", "sim.hold_max_lag_m", -0.01, "hold_max_lag_m"),
    ("sim-lag-nan", "sim.hold_max_lag_rad", float("nan"), "hold_max_lag_rad"),
    ("spread-neg", "collect.initial_pose_spread", [0.1, -0.1, 0.0], "initial_pose_spread"),
    ("spread-nan", "collect.initial_pose_spread", [0.1, 0.1, float("nan")],
     "initial_pose_spread"),
    ("spread-huge", "collect.initial_pose_spread", [1e9, 0.0, 0.0], "initial_pose_spread"),
    ("segment-neg", "collect.u_segment_s", -1.0, "u_segment_s"),
    ("segment-short", "collect.u_segment_s", 0.01, "u_segment_s"),
    ("c-estimate", "sindy.c_estimate", "bilinear", "c_estimate"),
    ("c-estimate-type", "sindy.c_estimate", 3, "c_estimate"),
    ("segment-inf", "collect.u_segment_s", float("inf"), "u_segment_s"),
    ("spread-short", "collect.initial_pose_spread", [0.1, 0.1], "initial_pose_spread"),
    ("dlon-from", "install.dlon_from", "both", "dlon_from"),
    ("stall-window-nan", "install.stall.window_s", float("nan"), "window_s"),
    ("stall-failures-zero", "install.stall.max_failures", 0, "max_failures"),
    ("stall-give-ups-type", "install.stall.max_give_ups", "two", "max_give_ups"),
    ("detour-neg", "install.stall.detour_m", -0.08, "detour_m"),
    ("detour-via-zero", "install.stall.via_tol_m", 0.0, "via_tol_m"),
]
#: absurd sizes that must be refused by collect before it allocates or simulates anything.
ABSURD = [
    ("absurd-duration", "collect.duration_s", 1e12, "duration_s"),
    ("absurd-rate", "collect.sample_rate_hz", 10**9, "sample_rate_hz"),
    ("absurd-ntraj", "collect.n_trajectories", 10**12, "n_trajectories"),
]


def _value(pid: str, key: str, value, field: str) -> Probe:
    return cli(f"configs-{pid}", "configs", f"study {key}: {str(value)[:30]!r} is exit 2 "
               f"naming {field}", HASH, 2, mention=[field],
               setup=lambda sb: write_study(sb, setter(key, value)))


def _absurd(pid: str, key: str, value, field: str) -> Probe:
    return cli(f"configs-{pid}", "configs", f"collect with {key}: {value:g} is refused "
               "quickly (exit 2), not a MemoryError or a run of years",
               ["collect", "--study", "bad", "--workdir", "work"], 2, mention=[field],
               setup=lambda sb: write_study(sb, setter(key, value)), timeout=20)


def _raw(pid: str, desc: str, text: str | bytes, codes=2, mention=("bad.yaml",)) -> Probe:
    return cli(f"configs-{pid}", "configs", desc, HASH, codes, mention=list(mention),
               setup=lambda sb: sb.write("configs/study/bad.yaml", text), timeout=60)


BOMB = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefgh", "bcdefghi",
                                                                 strict=True)) + \
    "name: probe\ndlon: paper3\ninstall: {problems: *i}\n"


def _files() -> list[Probe]:
    ok = dump(study_data())
    return [
        _raw("yaml-bomb", "a billion-laughs YAML (anchors 10^9 wide) is exit 2 in seconds",
             BOMB),
        _raw("yaml-anchor-ok", "YAML anchors and merge keys in a valid study are accepted",
             ok.replace("maps:\n", "maps:\n  <<: &m {n_trials: 2}\n", 1)
             .replace("sindy:\n", "sindy:\n  <<: *m\n", 1).replace("  n_trials: 40\n", ""),
             codes=0, mention=()),
        _raw("yaml-python-tag", "a !!python/object tag is refused (exit 2), nothing runs",
             "name: !!python/object/apply:os.system ['touch pwned']\n"),
        _raw("yaml-deep", "100 000 nested lists are exit 2, not a RecursionError",
             "name: probe\nx: " + "[" * 100000 + "]" * 100000 + "\n"),
        _raw("yaml-syntax", "a YAML syntax error is exit 2 naming the file",
             "name: probe\ncollect: {n_trajectories: 3\n"),
        _raw("yaml-tab", "a tab indentation is exit 2", "name: probe\ncollect:\n\tjobs: 1\n"),
        _raw("binary", "a binary study file is exit 2 naming it",
             bytes(range(256)) * 4),
        _raw("latin1", "a non-UTF-8 (latin-1) study file is exit 2 naming it",
             "name: probe\ndescription: caf\xe9\n".encode("latin-1")),
        _raw("empty", "an empty study file is exit 2 naming it", ""),
        _raw("list-top", "a top-level list is exit 2", "- name: probe\n"),
        _raw("scalar-top", "a top-level scalar is exit 2", "just a string\n"),
        cli("configs-study-missing", "configs", "--study naming no file: exit 2 naming it",
            ["config-hash", "--study", "nosuch"], 2, mention=["nosuch"]),
        cli("configs-study-dir", "configs", "--study naming a directory: exit 2",
            ["config-hash", "--study", "configs/study.yaml"], 2, mention=["study.yaml"],
            setup=lambda sb: (sb.cwd / "configs" / "study.yaml").mkdir()),
        cli("configs-study-fifo", "configs", "--study naming a FIFO: exit 2 (does not hang)",
            ["config-hash", "--study", "configs/fifo.yaml"], 2, timeout=30,
            setup=lambda sb: __import__("os").mkfifo(sb.cwd / "configs" / "fifo.yaml")),
    ]


def _dlon_probe(pid: str, desc: str, change, mention: str, codes=2) -> Probe:
    def setup(sb: Sandbox) -> None:
        path = write_dlon(sb, change)
        assert path.endswith("dlon/bad.yaml")
        write_study(sb, setter("dlon", "../dlon/bad.yaml"))
    return cli(f"configs-dlon-{pid}", "configs", desc, HASH, codes, mention=[mention],
               setup=setup)


def _dlons() -> list[Probe]:
    def del_key(k):
        return lambda d: d.pop(k)
    return [
        cli("configs-dlon-missing", "configs", "a study naming a DLON that does not exist: "
            "exit 2 naming it", HASH, 2, mention=["nosuchdlon"],
            setup=lambda sb: write_study(sb, setter("dlon", "nosuchdlon"))),
        cli("configs-dlon-is-study", "configs", "a study whose DLON file is a study file: "
            "exit 2", HASH, 2, mention=["smoke.yaml"],
            setup=lambda sb: write_study(sb, setter("dlon", "smoke.yaml"))),
        _dlon_probe("unknown-top", "DLON with an unknown top-level key: exit 2",
                    setter("colour", "red"), "colour"),
        _dlon_probe("unknown-branch", "DLON branch with an unknown key: exit 2",
                    setter("branches.0.stiffnes", 1.0), "stiffnes"),
        _dlon_probe("unknown-default", "DLON defaults with an unknown key: exit 2",
                    setter("defaults.colour", "red"), "colour"),
        _dlon_probe("one-branch", "DLON with one branch: exit 2",
                    lambda d: d.update(branches=d["branches"][:1]), "branches"),
        _dlon_probe("dup-branch", "DLON with two branches named a: exit 2",
                    setter("branches.1.name", "a"), "duplicate"),
        _dlon_probe("parent-later", "DLON branch whose parent is listed after it: exit 2",
                    lambda d: d["branches"][0].update(parent="c", at=0.5), "parent"),
        _dlon_probe("nan-ei", "DLON bending_stiffness NaN: exit 2",
                    setter("defaults.bending_stiffness", float("nan")), "bending_stiffness"),
        _dlon_probe("links-absurd", "DLON with 10^6 links per branch: exit 2",
                    setter("defaults.links", 10**6), "links"),
        _dlon_probe("no-terminal", "DLON without its terminal section: exit 2",
                    del_key("terminal"), "terminal"),
        _dlon_probe("defaults-list", "DLON defaults a list: exit 2",
                    setter("defaults", [1, 2]), "defaults"),
        _dlon_probe("branches-str", "DLON branches a string: exit 2",
                    setter("branches", "a,b,c"), "branches"),
        # the connector levers (2026-12-15, issue #11)
        _dlon_probe("tip-too-long", "DLON soft lead longer than its branch: exit 2",
                    setter("defaults.tip", {"links": 11, "bending_stiffness_scale": 0.1}),
                    "tip.links"),
        _dlon_probe("tip-stiffer", "DLON soft lead stiffer than its branch: exit 2",
                    setter("defaults.tip", {"links": 1, "bending_stiffness_scale": 5.0}),
                    "bending_stiffness_scale"),
        _dlon_probe("swivel-nan", "DLON swivel stiffness NaN: exit 2",
                    setter("branches.1.swivel", {"stiffness": float("nan")}), "stiffness"),
        _dlon_probe("terminal-drag-neg", "DLON negative terminal drag: exit 2",
                    setter("terminal.drag", {"angular": -1.0}), "angular"),
        _dlon_probe("terminal-drag-nan", "DLON terminal drag NaN: exit 2",
                    setter("terminal.drag", {"linear": float("nan")}), "linear"),
        _dlon_probe("terminal-drag-unknown", "DLON terminal drag with an unknown key: exit 2",
                    setter("terminal.drag", {"quadratic": 1.0}), "quadratic"),
        _dlon_probe("tip-zero-links", "DLON soft lead of 0 links: exit 2",
                    setter("defaults.tip", {"links": 0, "bending_stiffness_scale": 0.5}),
                    "links"),
        _dlon_probe("tip-unknown", "DLON soft lead with an unknown key: exit 2",
                    setter("branches.1.tip", {"links": 1, "bending_stiffness_scale": 0.5,
                                              "damping": 1}), "damping"),
        _dlon_probe("swivel-limit-zero", "DLON swivel limit 0 degrees: exit 2",
                    setter("branches.1.swivel", {"stiffness": 1.0, "limit_deg": 0}),
                    "limit_deg"),
        _dlon_probe("swivel-limit-over", "DLON swivel limit 200 degrees: exit 2",
                    setter("branches.1.swivel", {"stiffness": 1.0, "limit_deg": 200}),
                    "limit_deg"),
        _dlon_probe("swivel-no-stiffness", "DLON swivel without its stiffness: exit 2",
                    setter("branches.1.swivel", {"damping": 0.1}), "stiffness"),
        _dlon_probe("swivel-scalar", "DLON swivel a number: exit 2",
                    setter("branches.1.swivel", 3.0), "swivel"),
    ]


def _problems() -> list[Probe]:
    run = ["run-install", "--study", "probe", "--workdir", "work", "--problem",
           "configs/problems/bad.yaml"]

    def prob(pid, desc, change, mention):
        return cli(f"configs-problem-{pid}", "configs", desc, run, 2, mention=[mention],
                   setup=lambda sb: write_problem(sb, change))
    return [
        prob("unknown-key", "problem with an unknown key: exit 2", setter("obstacle", []),
             "obstacle"),
        prob("unknown-receptacle", "problem receptacle with an unknown key: exit 2",
             setter("receptacles.0.depth", 1), "depth"),
        prob("dlon-missing", "problem naming a DLON that does not exist: exit 2",
             setter("dlon", "nosuchdlon"), "nosuchdlon"),
        prob("terminal-range", "problem receptacle for terminal 9 of 3: exit 2",
             setter("receptacles.0.terminal", 9), "terminal"),
        prob("dup-terminal", "two receptacles for one terminal: exit 2",
             setter("receptacles.1.terminal", 0), "receptacles"),
        prob("nan-pose", "problem initial_pose with NaN: exit 2",
             setter("initial_pose", [float("nan"), 0.0, 0.0]), "initial_pose"),
        prob("workspace-inverted", "problem workspace x_min > x_max: exit 2",
             setter("workspace.x_min", 1.0), "workspace"),
        cli("configs-problem-missing", "configs", "run-install --problem nosuch: exit 2 "
            "naming it", ["run-install", "--study", "probe", "--workdir", "work", "--problem",
                          "nosuch"], 2, mention=["nosuch"]),
    ]


def probes() -> list[Probe]:
    """The configs group."""
    out = [_value(*v) for v in STUDY_VALUES] + [_absurd(*v) for v in ABSURD]
    return out + _files() + _dlons() + _problems()
