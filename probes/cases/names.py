"""Names that become paths: problem names (run files, metrics keys), DLON and problem names
(``show``'s default PNG), study names (the default work dir and report page). A name outside
the safe pattern (letters, digits, ``_``, ``-``) must be refused with exit 2; nothing may be
written outside the work dir (``run-install``), ``reports/show`` (``show``), ``data/``
(default work dirs) or ``reports/`` (default report page)."""

from __future__ import annotations

import json

from probes.cases.common import QUICK_INSTALL, S, setter, write_dlon, write_problem, write_study
from probes.checks import cli
from probes.harness import Probe, Sandbox, failed

#: (id suffix, name, what it is); every one must be refused.
BAD = [
    ("dotdot", "../escape", "a ../ component"),
    ("dotdot2", "../../escape", "two ../ components"),
    ("dotdot3", "../../../escape", "three ../ components (out of the sandbox's cwd)"),
    ("slash", "sub/name", "a slash"),
    ("dot", "ti.ny", "a dot (splits the metrics key)"),
    ("dot-only", ".", "just '.'"),
    ("dotdot-only", "..", "just '..'"),
    ("empty", "", "the empty string"),
    ("space", "has space", "a space"),
    ("long", "p" * 300, "300 characters (longer than a file name may be)"),
    ("tab", "a\tb", "a tab"),
    ("newline", "a\nb", "a newline"),
    ("ctrl", "a\x01\x7fb", "control characters"),
    ("backslash", "a\\b", "a backslash"),
    ("shell", "$(touch pwned)", "shell syntax"),
    ("glob", "*", "a glob"),
    ("colon", "a:b", "a colon"),
    ("trailing-dot", "name.", "a trailing dot"),
]


def _abs_name(sb: Sandbox) -> str:
    return str(sb.root / "abs" / "escape")


def _problem_probe(sfx: str, name, what: str) -> Probe:
    def setup(sb: Sandbox) -> None:
        n = name(sb) if callable(name) else name
        write_problem(sb, setter("name", n), "evil")
    return cli(f"names-problem-{sfx}", "names", f"run-install: a problem name with {what} "
               "is refused (exit 2)",
               ["run-install", *S, "--problem", "configs/problems/evil.yaml", *QUICK_INSTALL],
               2, mention=["name"], setup=setup)


def _dlon_probe(sfx: str, name, what: str) -> Probe:
    def setup(sb: Sandbox) -> None:
        write_dlon(sb, setter("name", name(sb) if callable(name) else name), "evil")
    return cli(f"names-dlon-{sfx}", "names", f"show --dlon: a DLON name with {what} is "
               "refused (exit 2), nothing written outside reports/show",
               ["show", "--dlon", "configs/dlon/evil.yaml"], 2, mention=["name"],
               setup=setup, allow=["cwd/reports/show"])


def _study_probe(sfx: str, name: str, what: str) -> Probe:
    return cli(f"names-study-{sfx}", "names", f"config-hash --write-stamps with no --workdir: "
               f"a study name with {what} is refused (exit 2), nothing outside data/",
               ["config-hash", "--study", "evil", "--write-stamps"], 2, mention=["name"],
               setup=lambda sb: write_study(sb, setter("name", name), "evil"),
               allow=["cwd/data"])


def _ok_problem() -> Probe:
    def extra(sb: Sandbox, p):
        m = json.loads((sb.work / "install" / "metrics.json").read_text())
        if not (sb.work / "install" / "ok_name-1.rigid.h5").is_file():
            return failed("no install/ok_name-1.rigid.h5")
        if "rigid" not in m.get("ok_name-1", {}):
            return failed(f"metrics.json keys {sorted(m)} lack ok_name-1.rigid")
        return None
    return cli("names-problem-ok", "names", "run-install: a safe problem name (ok_name-1) "
               "runs and is keyed as it is",
               ["run-install", *S, "--problem", "configs/problems/evil.yaml", *QUICK_INSTALL],
               0, setup=lambda sb: write_problem(sb, setter("name", "ok_name-1"), "evil"),
               extra=extra)


def _unicode() -> list[Probe]:
    """Unicode letters: refusing (2) or accepting (0) are both fine; escaping or a traceback
    is not."""
    return [
        cli("names-problem-unicode", "names", "run-install: a unicode problem name is "
            "refused or used safely", ["run-install", *S, "--problem",
                                       "configs/problems/evil.yaml", *QUICK_INSTALL],
            (0, 2), setup=lambda sb: write_problem(sb, setter("name", "prüfung_ü"), "evil")),
        cli("names-dlon-unicode", "names", "show --dlon: a unicode DLON name is refused or "
            "used safely", ["show", "--dlon", "configs/dlon/evil.yaml"], (0, 2),
            setup=lambda sb: write_dlon(sb, setter("name", "kabel_ü"), "evil"),
            allow=["cwd/reports/show"]),
    ]


def _show_paths() -> list[Probe]:
    def abs_study(sb: Sandbox) -> list[str]:
        return ["show", "--study", str(sb.cwd / "configs" / "study" / "probe.yaml")]
    return [
        cli("names-show-study-abs", "names", "show --study /abs/path.yaml: the PNG goes "
            "under reports/show, not beside the study file", abs_study, 0,
            allow=["cwd/reports/show"]),
        cli("names-show-study-rel", "names", "show --study configs/study/probe.yaml: the PNG "
            "goes under reports/show", ["show", "--study", "configs/study/probe.yaml"], 0,
            allow=["cwd/reports/show"]),
        cli("names-show-problem-dotdot", "names", "show --problem: a problem named ../../x "
            "is refused", ["show", "--problem", "configs/problems/evil.yaml"], 2,
            mention=["name"], allow=["cwd/reports/show"],
            setup=lambda sb: write_problem(sb, setter("name", "../../escape"), "evil")),
        cli("names-report-study-dotdot", "names", "report with no --out: a study named '..' "
            "is refused (its page would be reports/../index.html)",
            ["report", "--study", "evil", "--workdir", "work", "--no-gifs"], 2,
            mention=["name"], allow=["cwd/reports"],
            setup=lambda sb: write_study(sb, setter("name", ".."), "evil")),
    ]


def probes() -> list[Probe]:
    """The names group."""
    out = [_problem_probe(s, n, w) for s, n, w in BAD]
    out.append(_problem_probe("abs", _abs_name, "an absolute path"))
    out.append(_ok_problem())
    out += [_dlon_probe(s, n, w) for s, n, w in BAD if s in {
        "dotdot", "dotdot2", "slash", "dot-only", "dotdot-only", "empty", "long", "newline",
        "dot", "shell"}]
    out.append(_dlon_probe("abs", _abs_name, "an absolute path"))
    out += [_study_probe(s, n, w) for s, n, w in BAD if s in {
        "dotdot-only", "dot-only", "dot", "dotdot", "empty", "long", "trailing-dot"}]
    out += _unicode() + _show_paths()
    return out
