"""``dlonid generate`` and ``dlonid benchmark`` (issue #13): hostile suite names, paths and
settings are exit 2 with nothing written outside the work directory; a good tiny generate
writes only there."""

from __future__ import annotations

from probes.cases.common import altered, dump, load, setter
from probes.cases.names import BAD
from probes.checks import cli
from probes.harness import Probe, Sandbox, failed

W = ["--workdir", "work"]


def _suite(change, name: str = "evil"):
    """A setup writing configs/suite/<name>.yaml: the tiny suite after ``change``."""
    def setup(sb: Sandbox) -> None:
        sb.write(f"configs/suite/{name}.yaml", dump(altered(load("suite/tiny.yaml"), change)))
    return setup


def _cheap(d: dict) -> None:
    """One case, no stiff-DLO simulation: generate takes a second."""
    d.update(n_cases=1, stdlo=None)


def probes() -> list[Probe]:
    out = [cli(f"suite-name-{sfx}", "suite", f"generate: a suite name with {what} is "
               "refused (exit 2), nothing written", ["generate", "--suite", "evil", *W], 2,
               mention=["name"], setup=_suite(setter("name", name)))
           for sfx, name, what in BAD]
    out += [
        cli("suite-ref-dotdot", "suite", "generate --suite ../../x.yaml (missing, outside): "
            "exit 2", ["generate", "--suite", "../../x.yaml", *W], 2, mention=["not found"]),
        cli("suite-ref-name-dotdot", "suite", "generate --suite ../x (a name with ../): "
            "exit 2", ["generate", "--suite", "../x", *W], 2),
        cli("suite-unknown-key", "suite", "an unknown suite key is exit 2 naming it",
            ["generate", "--suite", "evil", *W], 2, mention=["n_casez"],
            setup=_suite(setter("n_casez", 3))),
        cli("suite-zero-cases", "suite", "n_cases 0 is exit 2",
            ["generate", "--suite", "evil", *W], 2, mention=["n_cases"],
            setup=_suite(setter("n_cases", 0))),
        cli("suite-reversed-range", "suite", "a reversed length range is exit 2",
            ["generate", "--suite", "evil", *W], 2, mention=["length_m"],
            setup=_suite(setter("dlon.length_m", [0.4, 0.1]))),
        cli("suite-study-missing", "suite", "a suite naming a missing study is exit 2",
            ["generate", "--suite", "evil", *W], 2, mention=["not found"],
            setup=_suite(setter("study", "../../nowhere.yaml"))),
        cli("suite-base-missing", "suite", "a suite whose base DLON is missing: exit 2 "
            "naming it, nothing written (not even cases/)", ["generate", "--suite", "evil", *W],
            2, mention=["nosuchdlon"], setup=_suite(setter("dlon.base", "nosuchdlon")),
            extra=lambda sb, p: failed("made work/cases/") if (sb.work / "cases").exists()
            else None),
        cli("suite-base-foreign", "suite", "a suite whose base DLON is /etc/passwd: exit 2",
            ["generate", "--suite", "evil", *W], 2, mention=["passwd"],
            setup=_suite(setter("dlon.base", "/etc/passwd"))),
        cli("suite-model-missing", "suite", "a suite naming an unknown model: exit 2 naming "
            "it", ["benchmark", "--suite", "evil", *W], 2, mention=["nosuchmodel"],
            setup=_suite(setter("models", ["nosuchmodel"]))),
        cli("suite-base-beside-suite", "suite", "a relative dlon.base beside a suite file "
            "given by path is found (README naming rule)", ["generate", "--suite",
                                                            "mine/mine.yaml", *W], 0,
            setup=lambda sb: (sb.write("mine/mybase.yaml", dump({**load("dlon/paper3.yaml"),
                                                                 "name": "mybase"})),
                              sb.write("mine/mine.yaml", dump(altered(load("suite/tiny.yaml"),
                                       lambda d: (_cheap(d), d["dlon"].update(
                                           base="mybase.yaml")))))),
            allow=["cwd/work"]),
        cli("suite-workdir-under-file", "suite", "benchmark --workdir under a regular file: "
            "exit 2, nothing written", ["benchmark", "--suite", "tiny", "--workdir",
                                         "afile/sub"], 2, mention=["afile"],
            setup=lambda sb: sb.write("afile", "x")),
        cli("suite-bench-sindy", "suite", "benchmark --model sindy (an artifact of one DLON) "
            "is exit 2", ["benchmark", "--suite", "tiny", "--model", "sindy", *W], 2,
            mention=["sindy"]),
        cli("suite-bench-scheduler-local", "suite", "benchmark --scheduler without "
            "--executor dask is exit 2", ["benchmark", "--suite", "tiny", "--scheduler",
                                          "tcp://127.0.0.1:1", *W], 2),
        cli("suite-generate-ok", "suite", "a one-case generate writes its cases under the "
            "work directory only", ["generate", "--suite", "evil", *W], 0,
            setup=_suite(_cheap), allow=["cwd/work"]),
    ]
    return out
