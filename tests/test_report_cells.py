"""Every number the report shows, cell by cell, against the artifact it comes from.

The page and its CSVs are those of the tiny study that tests/test_report.py builds with the
stages' own commands (its ``pipeline`` and ``page`` fixtures). The expected value of each cell is
read here straight from the stage's files (``maps/metrics.json``, ``sindy/metrics.json``,
``sindy/coefficients.csv``, ``composite/metrics.json``, ``install/metrics.json``, the dataset's
attributes, ``collect.json``), not through the report's own loader; the report's formatting
functions (:func:`~dlonid.report.tables.sci`, ``fixed``, ...) are used only to render that value,
and the paper's values are written out here from docs/methods.md#paper-values rather than imported.
So a cell that
shows another cell's number, a wrong key, a lost sign or a swapped row fails.

The last tests prove that: they mutate the page (two "ours" cells swapped) or the artifacts (a
Table III sign flipped, two models swapped) and require :func:`check_report` to fail.
"""

from __future__ import annotations

import copy
import csv
import io
import json
import math
import shutil
from html.parser import HTMLParser
from pathlib import Path

import h5py
import pytest

from dlonid.report import tables as T

from .test_report import page, pipeline  # noqa: F401  (fixtures)

# The paper's values (docs/methods.md#paper-values), written out independently of
# dlonid.report.tables.
PAPER_T1 = [("‖ĥ(x) − y‖", "5631", "1.50e-3", "1.53e-3"),
            ("‖Ĥ(y) − x‖", "9939", "N/A", "5.19e-2"),
            ("‖ĥ(Ĥ(y)) − y‖", "N/A", "2.08e-3", "5.28e-3"),
            ("‖f_s(y_k, u_k) − y_{k+1}‖", "110", "3.57e-4", "1.09e-3")]
PAPER_T2 = {"rigid": ("0.065 ± 0.102", "0.278 ± 0.532"),
            "least_squares": ("0.043 ± 0.037", "0.174 ± 0.202"),
            "composite": ("0.036 ± 0.049", "0.156 ± 0.293")}
#: Table II labels of our additions the reader must recognise (the registry's table_label).
LABELS_T2 = {"persistence": "Persistence (free terminals at rest)"}
PAPER_T3 = {"easy": {"rigid": ("-0.210", "-0.302"), "composite": ("-0.210", "-0.305")},
            "rotated": {"rigid": ("-0.136", "-0.264"), "composite": ("-0.143", "-0.290")},
            "obstacles": {"rigid": ("did not finish", "did not finish"),
                          "composite": ("0.031", "-0.015")},
            "wall": {"rigid": ("0.012", "-0.049"), "composite": ("0.017", "-0.115")}}
PAPER_SINDY = {"n_terms": "110", "lambda": "0.957", "threshold": "0.108",
               "one_step.trans_err_m": "3.57e-4", "one_step.rot_err_rad": "1.09e-3",
               "rigid_body.r2_trans": "0.972", "rigid_body.r2_rot": "0.477"}


# ----------------------------------------------------------------------------- reading
class _Tables(HTMLParser):
    """Body cells of every ``<table id=...>`` of a page: {id: [[(text, class, title), ...]]}."""

    def __init__(self) -> None:
        super().__init__(convert_charrefs=True)
        self.tables: dict[str, list[list[tuple[str, str, str]]]] = {}
        self._id: str | None = None
        self._body = False
        self._cell: list[str] | None = None
        self._attrs: dict[str, str] = {}

    def handle_starttag(self, tag: str, attrs: list) -> None:
        a = {k: v or "" for k, v in attrs}
        if tag == "table":
            self._id = a.get("id")
            self.tables[self._id] = []
        elif tag == "tbody":
            self._body = True
        elif tag == "tr" and self._body:
            self.tables[self._id].append([])
        elif tag == "td" and self._body:
            self._cell, self._attrs = [], a

    def handle_endtag(self, tag: str) -> None:
        if tag == "td" and self._cell is not None:
            self.tables[self._id][-1].append(("".join(self._cell),
                                              self._attrs.get("class", ""),
                                              self._attrs.get("title", "")))
            self._cell = None
        elif tag == "tbody":
            self._body = False
        elif tag == "table":
            self._id = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)


def page_tables(html: str) -> dict[str, list[list[tuple[str, str, str]]]]:
    """The body cells of each table of a report page.

    Parameters
    ----------
    html : the page.

    Returns
    -------
    dict : table id -> rows -> (text, class, title) per ``<td>``.
    """
    p = _Tables()
    p.feed(html)
    return p.tables


def read_csv_rows(path: Path) -> list[dict[str, str]]:
    """A CSV written beside the page, as one dict per body row."""
    return list(csv.DictReader(io.StringIO(path.read_text(encoding="utf-8"))))


def stage_files(w: Path) -> dict:
    """Each stage's artifacts as the stages wrote them (plain JSON / CSV / HDF5 reads).

    Parameters
    ----------
    w : the work directory.

    Returns
    -------
    dict : ``maps``, ``sindy``, ``composite``, ``install`` (metrics.json), ``collect``
        (collect.json), ``attrs`` (the dataset's root attributes), ``coefficients`` (rows of
        sindy/coefficients.csv).
    """
    out = {k: json.loads((w / k / "metrics.json").read_text())
           for k in ("maps", "sindy", "composite", "install")}
    out["collect"] = json.loads((w / "collect.json").read_text())
    with h5py.File(w / "dataset.h5", "r") as f:
        out["attrs"] = {k: (v.decode() if isinstance(v, bytes) else v)
                        for k, v in f.attrs.items()}
    out["coefficients"] = read_csv_rows(w / "sindy" / "coefficients.csv")
    return out


def _dig(d: dict, dotted: str):
    for k in dotted.split("."):
        d = d[k]
    return d


def _num_eq(csv_value: str, want) -> bool:
    """A CSV cell holds the artifact's number at full precision ('' for a missing one)."""
    if want is None or (isinstance(want, float) and not math.isfinite(want)):
        return csv_value == ""
    return float(csv_value) == float(want)


# ----------------------------------------------------------------------------- the check
def check_report(out: Path, art: dict) -> None:
    """Assert that every table of the page ``out/index.html`` and its CSVs shows the numbers of
    ``art`` (see :func:`stage_files`), cell by cell.

    Parameters
    ----------
    out : the folder of the page and its CSVs.
    art : the stage artifacts.

    Raises
    ------
    AssertionError : naming the first cell that differs.
    """
    tables = page_tables((out / "index.html").read_text(encoding="utf-8"))
    _check_table1(tables["table-1"], read_csv_rows(out / "table-1.csv"), art)
    _check_table2(tables["table-2"], read_csv_rows(out / "table-2.csv"), art["composite"])
    _check_table3(tables["table-3"], read_csv_rows(out / "table-3.csv"), art["install"])
    _check_sindy(tables, out, art)
    _check_provenance(tables, out, art)


def _check_table1(html, rows, art) -> None:
    m, s = art["maps"], art["sindy"]
    ours = [(m["h"]["params"], m["h"]["trans_err_m"], m["h"]["rot_err_rad"]),
            (m["H"]["params"], None, m["H"]["rot_err_rad"]),
            (None, m["hH"]["trans_err_m"], m["hH"]["rot_err_rad"]),
            (s["n_terms"], s["one_step"]["trans_err_m"], s["one_step"]["rot_err_rad"])]
    assert len(html) == len(rows) == 4
    for i, ((label, *paper), (n, tr, rot)) in enumerate(zip(PAPER_T1, ours, strict=True)):
        want_ours = [str(n) if n is not None else "N/A", T.sci(tr) if tr is not None else "N/A",
                     T.sci(rot)]
        got = [c[0] for c in html[i]]
        assert got == [label, want_ours[0], paper[0], want_ours[1], paper[1], want_ours[2],
                       paper[2]], f"Table I row {i}: {got}"
        for key, v in zip(("params_ours", "trans_ours", "rot_ours"), (n, tr, rot), strict=True):
            assert _num_eq(rows[i][key], v), f"table-1.csv row {i} {key}: {rows[i][key]} != {v}"


def _check_table2(html, rows, m) -> None:
    names = [k for k in ("rigid", "least_squares", "composite", "composite_decay",
                         "composite_residual", "sindy", "persistence") if k in m]
    assert "persistence" in names, "eval-composite writes the persistence baseline's row"
    names += sorted(k for k, v in m.items() if isinstance(v, dict) and "trans_mean_m" in v
                    and k not in names)
    assert [r["model"] for r in rows] == names and len(html) == len(names)
    for i, name in enumerate(names):
        r = m[name]
        trans = f"{r['trans_mean_m']:.3f} ± {r['trans_std_m']:.3f}"
        rot = f"{r['rot_mean_rad']:.3f} ± {r['rot_std_rad']:.3f}"
        paper = PAPER_T2.get(name, ("—", "—"))
        got = [c[0] for c in html[i]]
        assert got[1:5] == [trans, paper[0], rot, paper[1]], f"Table II {name}: {got}"
        if name in LABELS_T2:
            assert got[0] == LABELS_T2[name], f"Table II label of {name}: {got[0]}"
        assert rows[i]["trans_ours"] == trans and rows[i]["rot_ours"] == rot, name
        for k in ("trans_mean_m", "trans_std_m", "rot_mean_rad", "rot_std_rad"):
            assert _num_eq(rows[i][k], r[k]), f"table-2.csv {name} {k}"


def _install_entries(m: dict) -> list[tuple[str, str, dict]]:
    """(problem, model, metrics) in the report's order: the paper's problems first, in the
    paper's order, then the others as listed; within a problem the paper's models first."""
    probs = [p for p, v in m.items() if isinstance(v, dict) and p not in ("provenance",
                                                                          "paper_table3")
             and any(isinstance(e, dict) and "finished" in e for e in v.values())]
    probs = [p for p in PAPER_T3 if p in probs] + [p for p in probs if p not in PAPER_T3]
    out = []
    for p in probs:
        models = [k for k in ("rigid", "composite") if k in m[p]]
        models += [k for k in m[p] if k not in models and isinstance(m[p][k], dict)]
        out += [(p, k, m[p][k]) for k in models]
    return out


def _c_text(v) -> tuple[str, bool]:
    return ("—", False) if v is None else (f"{v:.3f}", v > 0)


def _check_table3(html, rows, m) -> None:
    entries = _install_entries(m)
    assert [(r["problem"], r["model"]) for r in rows] == [(p, k) for p, k, _ in entries]
    assert len(html) == len(entries)
    for i, (prob, model, e) in enumerate(entries):
        cells = html[i]
        paper = PAPER_T3.get(prob, {}).get(model, ("—", "—"))
        where = f"Table III {prob}.{model}"
        assert cells[0][0] == prob, where
        for j, (key, col) in enumerate((("max_c_between", 2), ("final_c", 4))):
            txt, viol = _c_text(e[key])
            assert cells[col][0] == txt, f"{where} {key}: {cells[col][0]} != {txt}"
            assert ("viol" in cells[col][1]) == viol, f"{where} {key}: red iff positive"
            assert cells[col + 1][0] == paper[j], f"{where} paper {key}"
            assert _num_eq(rows[i][f"{key}_ours"], e[key]), f"table-3.csv {where} {key}"
        assert cells[6][0] == ("installed" if e["finished"] else "did not finish"), where
        assert rows[i]["finished"] == str(bool(e["finished"])).lower(), where
        txt, viol = _c_text(e["max_c_all"])
        assert cells[7][0] == txt and ("viol" in cells[7][1]) == viol, f"{where} max_c_all"
        want = [str(e["n_tms"]), f"{e['time_s']:.1f}", f"{e['solve_ms_median']:.1f}",
                f"{e['solve_ms_p95']:.1f}", str(e["solver_failures"])]
        assert [c[0] for c in cells[8:13]] == want, f"{where}: {cells[8:13]} != {want}"
        for key in ("max_c_all", "n_tms", "time_s", "solve_ms_median", "solve_ms_p95",
                    "solver_failures"):
            assert _num_eq(rows[i][key], e[key]), f"table-3.csv {where} {key}"
        want = [e["planner"], e["verdict"], str(e["n_stalls"]), str(e["n_skips"])]
        assert [c[0] for c in cells[13:17]] == want, f"{where}: {cells[13:17]} != {want}"


def _check_sindy(tables, out: Path, art) -> None:
    s = art["sindy"]
    html = tables["table-sindy"]
    rows = read_csv_rows(out / "table-sindy.csv")
    spec = [("n_terms", T.integer), ("lambda", T.general), ("threshold", T.general),
            ("one_step.trans_err_m", T.sci), ("one_step.rot_err_rad", T.sci),
            ("rigid_body.r2_trans", T.fixed), ("rigid_body.r2_rot", T.fixed),
            ("model_r2.trans", T.fixed), ("model_r2.rot", T.fixed)]
    for i, (key, fmt) in enumerate(spec):
        v = _dig(s, key)
        assert html[i][1][0] == fmt(v), f"SINDy table {key}: {html[i][1][0]} != {fmt(v)}"
        assert html[i][2][0] == PAPER_SINDY.get(key, "—"), f"SINDy table paper {key}"
        assert _num_eq(rows[i]["ours"], v), f"table-sindy.csv {key}"
    assert html[9][1][0] == f"{s['optimizer']}, {s['degree']}"
    at = s["at_paper_params"]
    assert html[10][1][0] == (f"{at['n_terms']} / {T.sci(at['one_step']['trans_err_m'])} / "
                              f"{T.sci(at['one_step']['rot_err_rad'])}")
    # C estimates: one row per output, six estimates and the R² of f_rb
    rb = s["rigid_body"]
    html_c = tables["table-sindy-c"]
    rows_c = read_csv_rows(out / "table-sindy-c.csv")
    outputs = [k for k in art["coefficients"][0] if k != "feature"]
    assert len(html_c) == len(rows_c) == len(outputs)
    for i, o in enumerate(outputs):
        held = i // 3 == rb["held_terminal"]
        assert html_c[i][0][0] == (f"{o} (held)" if held else o)
        for j, k in enumerate(("input", "bilinear", "pattern", "centred", "per_terminal",
                               "projection")):
            v = rb["C_estimates"][k][i]
            assert html_c[i][1 + j][0] == T.fixed(v), f"C {k} of {o}"
            assert _num_eq(rows_c[i][f"C_{k}"], v), f"table-sindy-c.csv C {k} of {o}"
        assert html_c[i][7][0] == T.fixed(rb["r2_per_output"][i]), f"R² of {o}"
        assert _num_eq(rows_c[i]["r2_f_rb"], rb["r2_per_output"][i])
    # Xi: every non-zero coefficient of coefficients.csv, in its row and column
    html_x = {r[0][0]: r for r in tables["table-sindy-coefficients"]}
    rows_x = {r["feature"]: r for r in read_csv_rows(out / "table-sindy-coefficients.csv")}
    n_nonzero = 0
    for r in art["coefficients"]:
        vals = [float(r[o]) for o in outputs]
        if not any(vals):
            assert r["feature"] not in html_x or all(
                c[0] in ("", "0") for c in html_x[r["feature"]][1:]), r["feature"]
            continue
        row = html_x[r["feature"]]
        for j, (o, v) in enumerate(zip(outputs, vals, strict=True)):
            want = "" if v == 0 else f"{v:.3g}"
            assert row[1 + j][0] in ((want, "0") if v == 0 else (want,)), \
                f"Xi[{r['feature']}, {o}]: {row[1 + j][0]} != {want}"
            assert float(rows_x[r["feature"]][o]) == v
            n_nonzero += v != 0
    assert n_nonzero == s["n_terms"]  # the table holds exactly the model's terms
    # the rigid-body cells are highlighted, one per ideal term the CSV lists for the row
    for feat, row in html_x.items():
        ideal = rows_x[feat]["rigid_body_ideal"].split()
        assert sum(c[1] == "rb" for c in row) == len(ideal), f"rigid-body cells of {feat}"
    assert sum(len(r["rigid_body_ideal"].split()) for r in rows_x.values()) >= 9


def _check_provenance(tables, out: Path, art) -> None:
    html = {r[0][0]: r for r in tables["table-provenance"]}
    rows = {r["stage"]: r for r in read_csv_rows(out / "table-provenance.csv")}
    prov = {"collect": {**art["attrs"], "wall_time_s": art["collect"]["wall_time_s"]}}
    for stage, key, wall in (("fit-maps", "maps", "wall_time_s"),
                             ("fit-sindy", "sindy", "time_s.total"),
                             ("eval-composite", "composite", "provenance.wall_time_s"),
                             ("run-install", "install", "provenance.wall_time_s")):
        prov[stage] = {**art[key]["provenance"], "wall_time_s": _dig(art[key], wall)}
    assert list(html) == list(prov)
    versions = {}
    for stage, p in prov.items():
        cells = [c[0] for c in html[stage]]
        assert cells[1] == "ran"
        assert cells[2:6] == [p["created_utc"], p["dlonid_version"], p["git_commit"] or "—",
                              str(p["seed"])], f"provenance of {stage}: {cells}"
        assert cells[6] == p["config_sha256"][:12] and \
            rows[stage]["config_sha256"] == p["config_sha256"], stage
        assert cells[9] == f"{p['wall_time_s']:.1f}", f"wall time of {stage}"
        assert _num_eq(rows[stage]["wall_time_s"], p["wall_time_s"])
        pv = p["package_versions"]
        versions[stage] = json.loads(pv) if isinstance(pv, str) else pv
    pk = tables["table-packages"]
    stages = list(versions)
    names = sorted({k for v in versions.values() for k in v})
    assert [r[0][0] for r in pk] == names
    for r in pk:
        assert [c[0] for c in r[1:]] == [str(versions[s].get(r[0][0], "—")) for s in stages]


# ----------------------------------------------------------------------------- tests
@pytest.fixture(scope="module")
def smoke_report(smoke_dataset, tmp_path_factory) -> tuple[Path, Path]:
    """(work directory, page folder) of the smoke study (dlonid/configs/study/smoke.yaml) run
    stage by stage by the CLI on the session's smoke dataset, as `make smoke` does but with one
    fit-maps trial per network (~25 s): its runs finish, its windows differ (std > 0) and its C
    estimates are not all zero, which the tiny study of tests/test_report.py does not show."""
    from click.testing import CliRunner

    from dlonid.cli import cli

    w = tmp_path_factory.mktemp("smoke-report")
    (w / "dataset.h5").write_bytes(smoke_dataset.read_bytes())
    (w / "collect.json").write_bytes((smoke_dataset.parent / "collect.json").read_bytes())
    for cmd, extra in (("fit-maps", ["--trials", "1"]), ("fit-sindy", []),
                       ("eval-composite", []), ("run-install", [])):
        r = CliRunner().invoke(cli, ["-q", cmd, "--study", "smoke", "--workdir", str(w), *extra])
        assert r.exit_code == 0, f"{cmd}: {r.output}"
    out = w / "report"
    r = CliRunner().invoke(cli, ["-q", "report", "--study", "smoke", "--workdir", str(w),
                                 "--out", str(out / "index.html")])
    assert r.exit_code == 0, r.output
    return w, out


def test_every_cell_matches_its_artifact(pipeline, page):  # noqa: F811
    _, w = pipeline
    check_report(page.parent, stage_files(w))


def test_every_cell_of_the_smoke_report_matches_its_artifact(smoke_report):
    w, out = smoke_report
    art = stage_files(w)
    assert all(art["install"]["tiny"][k]["finished"] for k in ("rigid", "composite"))
    check_report(out, art)
    # the swap of two installed runs' rows, or of a mean and its std, is caught too
    html = (out / "index.html").read_text(encoding="utf-8")
    bad = out.parent / "bad"
    last = len(page_tables(html)["table-2"]) - 1  # the persistence baseline's row
    assert page_tables(html)["table-2"][last][0][0] == LABELS_T2["persistence"]
    for table, a, b in (("table-2", (0, 1), (1, 1)), ("table-2", (last, 1), (0, 1)),
                        ("table-2", (last, 0), (0, 0)), ("table-sindy-c", (2, 1), (2, 6)),
                        ("table-3", (0, 7), (0, 4))):
        if bad.exists():
            shutil.rmtree(bad)
        _copy_page(out / "index.html", bad)
        (bad / "index.html").write_text(_swap_html_cells(html, table, a, b), encoding="utf-8")
        with pytest.raises(AssertionError):
            check_report(bad, art)


def _copy_page(src: Path, dst: Path) -> Path:
    dst.mkdir()
    for f in src.parent.iterdir():
        (dst / f.name).write_bytes(f.read_bytes())
    return dst


def _swap_html_cells(html: str, table: str, a: tuple[int, int], b: tuple[int, int]) -> str:
    """The page with the text of two body cells (row, column) of one table swapped."""
    cells = page_tables(html)[table]
    ta, tb = cells[a[0]][a[1]][0], cells[b[0]][b[1]][0]
    assert ta != tb, "swapping equal cells proves nothing"
    head, body = html.split(f'<table id="{table}">', 1)
    body, tail = body.split("</table>", 1)
    rows = body.split("<tr>")
    for (r, c), new in ((a, tb), (b, ta)):
        k = 1 + sum(1 for x in rows[1:] if "<th" in x) + r  # rows[0] precedes the first <tr>
        tds = rows[k].split("<td")
        pre, rest = tds[1 + c].split(">", 1)
        old, post = rest.split("</td>", 1)
        tds[1 + c] = f"{pre}>{new}</td>{post}"
        rows[k] = "<td".join(tds)
    return f'{head}<table id="{table}">' + "<tr>".join(rows) + "</table>" + tail


@pytest.mark.parametrize("table, a, b", [
    ("table-1", (0, 3), (2, 3)),    # ĥ's and ĥ(Ĥ(y))'s translational errors
    ("table-1", (1, 1), (0, 1)),    # Ĥ's and ĥ's parameter counts
    ("table-2", (0, 1), (2, 1)),    # rigid's and composite's translational errors
    ("table-3", (0, 2), (0, 4)),    # max c between TMs and final c
    ("table-sindy", (3, 1), (4, 1)),  # one-step translational and rotational errors
    ("table-sindy-c", (3, 6), (4, 6)),  # two projection C estimates
])
def test_a_page_with_two_ours_cells_swapped_fails_the_check(pipeline, page, tmp_path,  # noqa: F811
                                                            table, a, b):
    _, w = pipeline
    out = _copy_page(page, tmp_path / "swapped")
    html = (out / "index.html").read_text(encoding="utf-8")
    (out / "index.html").write_text(_swap_html_cells(html, table, a, b), encoding="utf-8")
    with pytest.raises(AssertionError):
        check_report(out, stage_files(w))


def test_artifacts_with_a_flipped_table3_sign_or_swapped_models_fail_the_check(pipeline, page):  # noqa: F811
    _, w = pipeline
    art = stage_files(w)
    check_report(page.parent, art)
    flipped = copy.deepcopy(art)
    e = flipped["install"]["tinyp"]["composite"]
    e["max_c_all"] = -e["max_c_all"]
    with pytest.raises(AssertionError, match="max_c_all"):
        check_report(page.parent, flipped)
    swapped = copy.deepcopy(art)
    m = swapped["composite"]
    m["rigid"], m["composite"] = m["composite"], m["rigid"]
    with pytest.raises(AssertionError, match="Table II"):
        check_report(page.parent, swapped)
