"""The bench result format and page (docs/formats.md#bench): any script's results are gathered,
other files skipped, missed targets shown, and a study report gets the section only when
results exist."""

from __future__ import annotations

import json

from click.testing import CliRunner

from dlonid.cli import cli
from dlonid.report.bench import FORMAT, load_results, ratio, write_result
from dlonid.report.stage import write_bench_page

from .conftest import write_study


def _results(d):
    write_result(d, "alpha", "Alpha bench", "bench/alpha.py", [{"case": "a", "ms": 1.5}],
                 [ratio("a: new / old", 0.5, 1.0), ratio("a: reported only", 3.0)])
    write_result(d, "beta", "Beta bench", "bench/beta.py", [{"n": 3, "s": 2.0}],
                 [ratio("b: new / old", 1.25, 1.0, "slower")])
    (d / "other.json").write_text(json.dumps({"not": "a bench result"}))
    (d / "broken.json").write_text("{")


def test_every_result_of_the_format_is_gathered(tmp_path):
    _results(tmp_path)
    docs = load_results(tmp_path)
    assert [d["name"] for d in docs] == ["alpha", "beta"]
    assert all(d["format"] == FORMAT and d["commit"] is not None for d in docs)
    assert (tmp_path / "alpha.csv").read_text().splitlines() == ["case,ms", "a,1.5"]
    assert load_results(tmp_path / "missing") == []


def test_the_page_shows_every_ratio_and_the_missed_targets(tmp_path):
    _results(tmp_path / "res")
    out = tmp_path / "page" / "index.html"
    write_bench_page(tmp_path / "res", out)
    html = out.read_text(encoding="utf-8")
    for text in ("a: new / old", "a: reported only", "b: new / old", "Alpha bench",
                 "Beta bench"):
        assert text in html, text
    assert html.count(">met<") == 1 and html.count(">MISSED<") == 1
    rows = (out.parent / "table-bench-ratios.csv").read_text().splitlines()
    assert len(rows) == 1 + 3


def test_the_study_report_has_the_section_only_with_results(tmp_path):
    study = write_study(tmp_path)
    out = tmp_path / "r" / "index.html"
    args = ["report", "--study", str(study), "--workdir", str(tmp_path / "empty"), "--out",
            str(out), "--no-gifs", "--bench"]
    r = CliRunner().invoke(cli, [*args, str(tmp_path / "none")], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    assert 'id="bench"' not in out.read_text(encoding="utf-8")
    _results(tmp_path / "res")
    r = CliRunner().invoke(cli, [*args, str(tmp_path / "res")], catch_exceptions=False)
    assert r.exit_code == 0, r.output
    html = out.read_text(encoding="utf-8")
    assert '<section id="bench">' in html and "b: new / old" in html
