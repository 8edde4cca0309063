"""``--set KEY=VALUE`` strings: malformed pairs, unknown keys, a scalar or list parent, null,
lists, bad YAML. Bad ones are exit 2 naming the key; good ones are applied (the stage's config
hash shows it: it must equal that of a study file with the same value)."""

from __future__ import annotations

from probes.cases.common import setter, write_study
from probes.checks import cli
from probes.harness import Probe, Sandbox, failed

HASH = ["config-hash", "--study", "probe"]
#: (id, the --set string, what the message must name).
BAD = [
    ("no-equals", "collect.jobs", "collect.jobs"),
    ("empty-key", "=3", "=3"),
    ("blank-key", "  =3", "=3"),
    ("scalar-parent", "seed.x=1", "seed"),
    ("scalar-parent-deep", "collect.jobs.n=1", "collect.jobs"),
    ("list-parent", "collect.u_low.0=1", "u_low"),
    ("empty-part", "collect..jobs=1", "collect..jobs"),
    ("trailing-dot", "collect.=1", "collect."),
    ("leading-dot", ".seed=1", ".seed"),
    ("unknown-leaf", "collect.nope=1", "nope"),
    ("unknown-top", "nope=1", "nope"),
    ("unknown-deep", "install.mpc.nope.x=1", "nope"),
    ("bad-yaml", "collect.u_low=[1,", "collect.u_low"),
    ("wrong-type", "seed=abc", "seed"),
    ("wrong-length", "collect.u_low=[0, 0]", "u_low"),
    ("nan", "collect.duration_s=.nan", "duration_s"),
    ("section-scalar", "collect=5", "collect"),
    ("null-required", "collect.n_trajectories=null", "n_trajectories"),
    ("null-section", "maps=null", "maps"),
    ("yaml-tag", "seed=!!python/object/apply:os.getpid []", "seed"),
    ("bad-model", "install.models=[rigid, nosuch]", "install.models"),
    ("bad-backend", "install.mpc.backend=acados", "install.mpc.backend"),
    ("negative-slots", "install.mpc.circle_slots=-1", "install.mpc.circle_slots"),
    ("bad-dropout", "install.sensing.dropout_rate=2", "dropout_rate"),
    ("bad-latency", "install.sensing.latency_periods=-1", "latency_periods"),
    ("bad-estimator", "install.estimator=kalman9", "install.estimator"),
    ("bad-release", "install.release=later", "install.release"),
]


def _bad(pid: str, text: str, mention: str) -> Probe:
    return cli(f"sets-{pid}", "sets", f"--set {text!r} is exit 2 naming {mention!r}",
               [*HASH, "--set", text], 2, mention=[mention])


def _same_as_file(pid: str, desc: str, sets: list[str], key: str, value, stage: str,
                  base: tuple[str, object] = ("description", "base")) -> Probe:
    """``--set`` on study ``base`` (the probe study with ``base`` set) must give the same
    stage hash as the study file edited the same way."""
    def setup(sb: Sandbox) -> None:
        write_study(sb, setter(*base), "base")
        write_study(sb, lambda d: (setter(*base)(d), setter(key, value)(d)), "edited")

    def extra(sb: Sandbox, p):
        q = sb.run("config-hash", "--study", "edited", "--stage", stage)
        if q.rc != 0:
            return failed(f"the edited study file failed: {q.tail()}")
        if p.stdout.strip() != q.stdout.strip():
            return failed(f"--set gave {p.stdout.split()[-1][:12]}, the file "
                          f"{q.stdout.split()[-1][:12]}: the override was not applied")
        return None
    args = ["config-hash", "--study", "base", "--stage", stage]
    for s in sets:
        args += ["--set", s]
    return cli(f"sets-{pid}", "sets", desc, args, 0, extra=extra, setup=setup)


def probes() -> list[Probe]:
    """The sets group."""
    out = [_bad(*b) for b in BAD]
    out += [
        _same_as_file("null-optional", "--set maps.timeout_s=null over a file value clears "
                      "it (not silently dropped)", ["maps.timeout_s=null"], "maps.timeout_s",
                      None, "fit-maps", base=("maps.timeout_s", 10.0)),
        _same_as_file("list", "--set 'install.models=[composite]' is applied",
                      ["install.models=[composite]"], "install.models", ["composite"],
                      "run-install"),
        _same_as_file("nested", "--set install.mpc.N=7 is applied", ["install.mpc.N=7"],
                      "install.mpc.N", 7, "run-install"),
        _same_as_file("backend", "--set install.mpc.backend=rti_hpipm is applied",
                      ["install.mpc.backend=rti_hpipm"], "install.mpc.backend", "rti_hpipm",
                      "run-install"),
        _same_as_file("repeat-last-wins", "two --set of one key: the last wins",
                      ["seed=5", "seed=9"], "seed", 9, "fit-sindy"),
        _same_as_file("new-section", "--set creates a section the file does not have",
                      ["sim.hold_lead=4.0"], "sim.hold_lead", 4.0, "collect"),
    ]
    return out
