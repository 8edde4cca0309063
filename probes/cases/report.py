"""The report with hostile text: a study description, a work-dir name, problem keys and
descriptions, SINDy feature names, hyper-parameters and notes carrying HTML. The page must
show none of it as markup (only escaped)."""

from __future__ import annotations

import json

import h5py

from probes.cases.common import setter, write_study
from probes.checks import cli
from probes.harness import Probe, Sandbox, failed
from probes.refs import seed

MARK = '<img src=x onerror=alert("pwn")>'
SCRIPT = "<script>alert('pwn')</script>"
EVERY = ("collect", "maps", "sindy", "composite", "install")


def _escaped(path: str = "work/report/index.html"):
    def extra(sb: Sandbox, p):
        if p.rc == 2:
            return None  # refused with a message: also safe
        f = sb.cwd / path
        if not f.is_file():
            return failed(f"no {path}")
        html = f.read_text(errors="replace")
        for raw in (MARK, SCRIPT, "<img src=x", "<script>alert"):
            if raw in html:
                return failed(f"the page holds raw {raw!r}")
        return None
    return extra


def _edit_json(rel: str, change):
    def setup(sb: Sandbox) -> None:
        seed(sb, *EVERY)
        p = sb.work / rel
        m = json.loads(p.read_text())
        change(m)
        p.write_text(json.dumps(m))
    return setup


def _hostile_key(m: dict) -> None:
    m[f"evil{MARK}"] = {"rigid": dict(m["tiny"]["rigid"], reason=SCRIPT)}


def _hostile_features(sb: Sandbox) -> None:
    seed(sb, *EVERY)
    for name in ("coefficients.csv", "residual_coefficients.csv"):
        p = sb.work / "sindy" / name
        lines = p.read_text().splitlines(keepends=True)
        lines[1] = lines[1].replace(lines[1].split(",")[0], f'"{MARK}"', 1)
        p.write_text("".join(lines))


def _hostile_run(sb: Sandbox) -> None:
    seed(sb, *EVERY)
    with h5py.File(sb.work / "install" / "tiny.rigid.h5", "r+") as f:
        pc = json.loads(f.attrs["problem_config"])
        pc["description"] = SCRIPT
        f.attrs["problem_config"] = json.dumps(pc)
        f.attrs["reason"] = MARK


REPORT = ["report", "--study", "probe", "--workdir", "work", "--no-gifs", "--out",
          "work/report/index.html"]


def _hostile_bench(sb: Sandbox) -> None:
    """A bench result (docs/formats.md#bench) with HTML in every text it shows."""
    seed(sb, *EVERY)
    d = sb.cwd / "bench" / "results"
    d.mkdir(parents=True, exist_ok=True)
    doc = {"format": "dlonid-bench/1", "name": "evil", "title": SCRIPT, "command": MARK,
           "commit": MARK, "created": SCRIPT, "notes": [SCRIPT],
           "rows": [{MARK: SCRIPT, "x": 1.0}],
           "ratios": [{"name": MARK, "value": 2.0, "target": 1.0, "note": SCRIPT}]}
    (d / "evil.json").write_text(json.dumps(doc))


def _bench_section(sb: Sandbox, p):
    bad = _escaped()(sb, p)
    if bad is not None:
        return bad
    if '<section id="bench">' not in (sb.cwd / "work/report/index.html").read_text():
        return failed("the bench results in bench/results/ are not in the page")
    return None


def probes() -> list[Probe]:
    """The report group."""
    wd = f"w{MARK.replace('/', '')}"
    return [
        cli("report-description", "report", "a study description with <script>: escaped",
            ["report", "--study", "evil", "--workdir", "work", "--no-gifs", "--out",
             "work/report/index.html"], 0, extra=_escaped(),
            setup=lambda sb: (seed(sb, *EVERY), write_study(
                sb, setter("description", SCRIPT + MARK), "evil"))),
        cli("report-workdir-name", "report", "a --workdir named with HTML: escaped in the "
            "page's commands", ["report", "--study", "probe", "--workdir", wd, "--no-gifs",
                                "--out", f"{wd}/index.html"], 0,
            extra=lambda sb, p: _escaped(f"{wd}/index.html")(sb, p),
            setup=lambda sb: seed(sb, *EVERY, into=sb.cwd / wd), allow=[f"cwd/{wd}"]),
        cli("report-problem-key", "report", "install/metrics.json with an HTML problem key "
            "and reason: escaped (or refused with exit 2)", REPORT, (0, 2), extra=_escaped(),
            setup=_edit_json("install/metrics.json", _hostile_key)),
        cli("report-sindy-features", "report", "SINDy coefficient CSVs with HTML feature "
            "names: escaped", REPORT, 0, extra=_escaped(), setup=_hostile_features),
        cli("report-hyperparameters", "report", "maps/metrics.json with an HTML activation "
            "name: escaped", REPORT, 0, extra=_escaped(),
            setup=_edit_json("maps/metrics.json",
                             lambda m: m["h"]["hyperparameters"].update(activation=MARK))),
        cli("report-composite-notes", "report", "composite/metrics.json notes with HTML: "
            "escaped", REPORT, 0, extra=_escaped(),
            setup=_edit_json("composite/metrics.json", lambda m: m.update(notes=[SCRIPT]))),
        cli("report-run-file-text", "report", "a run file whose problem description and "
            "reason hold HTML: escaped", ["report", "--study", "probe", "--workdir", "work",
                                          "--out", "work/report/index.html"], 0,
            extra=_escaped(), setup=_hostile_run),
        cli("report-collect-json", "report", "collect.json with an HTML dataset path: escaped",
            REPORT, 0, extra=_escaped(),
            setup=_edit_json("collect.json", lambda m: m.update(dataset=SCRIPT))),
        cli("report-bench-result", "report", "a bench result with HTML in its title, "
            "ratio names, rows and notes: in the page, escaped", REPORT, 0,
            extra=_bench_section, setup=_hostile_bench),
        cli("report-bench-file", "report", "--bench naming a file, not a folder: exit 2",
            [*REPORT, "--bench", "work/collect.json"], 2, mention=["--bench"],
            setup=lambda sb: seed(sb, *EVERY)),
    ]
