"""dlonid.paper holds the numbers the paper's LaTeX source prints.

The tests read ``tests/data/paper_excerpt.tex``: the paper's three tables and its two SINDy
sentences, cut verbatim from ../shared/reference/paper.tex (beside the repository as the project
lays it out) by :func:`excerpt`, so that they run where the paper is not (CI's clean checkout).
Where the paper is present, ``test_the_excerpt_is_the_papers_text`` requires the stored excerpt
to equal a fresh cut, so the excerpt cannot drift from the source. To re-cut it:
``python -c "from tests.test_paper import write_excerpt; write_excerpt()"``.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from dlonid import paper

HERE = Path(__file__).resolve().parent
TEX = HERE.parent.parent / "shared" / "reference" / "paper.tex"
EXCERPT = HERE / "data" / "paper_excerpt.tex"

TABLE_LABELS = ("table: network errors", "table: ensemble model prediction error",
                "table: simulated model constraints")
# the sentences of the paper's SINDy result (section IV), found by their opening words
SENTENCE_PATTERNS = (r"only \d+ terms was found using",
                     r"translational and rotational \$R\^2\$ values were found to be")

_NUM = re.compile(r"(-?\d+(?:\.\d+)?)(?:\s*\\times\s*10\^\{(-?\d+)\})?")


def excerpt(tex: str) -> str:
    """The paper's tables (each ``table`` environment verbatim) and SINDy sentences (whitespace
    collapsed), one per paragraph, from the paper's LaTeX ``tex``."""
    tables = re.findall(r"\\begin\{table\}.*?\\end\{table\}", tex, flags=re.S)
    parts = []
    for label in TABLE_LABELS:
        (table,) = [t for t in tables if f"\\label{{{label}}}" in t]
        parts.append(table)
    flat = " ".join(tex.split())
    for pattern in SENTENCE_PATTERNS:
        m = re.search(pattern, flat)
        if m is None:
            raise LookupError(f"no sentence matching {pattern!r} in the paper")
        start = flat.rfind(". ", 0, m.start()) + 2
        parts.append(flat[start:flat.find(". ", m.start()) + 1])
    return "\n\n".join(parts) + "\n"


def write_excerpt() -> None:
    """Re-cut tests/data/paper_excerpt.tex from the paper (a maintainer's command)."""
    EXCERPT.write_text(excerpt(TEX.read_text(encoding="utf-8")), encoding="utf-8")


def source() -> str:
    return EXCERPT.read_text(encoding="utf-8")


@pytest.mark.skipif(not TEX.is_file(), reason=f"no paper source at {TEX}")
def test_the_excerpt_is_the_papers_text():
    assert source() == excerpt(TEX.read_text(encoding="utf-8"))


def table_rows(label: str) -> list[list[str]]:
    """The body rows of the tabular in the table environment with ``\\label{label}``, each as
    its cells' LaTeX."""
    tables = re.findall(r"\\begin\{table\}.*?\\end\{table\}", source(), flags=re.S)
    (body,) = [t for t in tables if f"\\label{{{label}}}" in t]
    # the header row stands between the first two \hline, the body after them
    body = body.split("\\end{tabular}")[0].split("\\hline", 2)[2]
    rows = []
    for line in body.split("\\\\"):
        line = line.replace("\\hline", "").strip()
        if "&" in line:
            rows.append([c.strip() for c in line.split("&")])
    return rows


def numbers(cells: list[str]) -> list[float | None]:
    """Each cell's numbers as floats (``a \\times 10^{b}`` read as a·10^b); a cell without one
    (N/A, a label) as None."""
    out: list[float | None] = []
    for c in cells:
        found = [float(m) * 10 ** int(e or 0) for m, e in _NUM.findall(c.replace("$", ""))]
        out += found if found else [None]
    return out


def test_table1_matches_the_paper():
    rows = table_rows("table: network errors")
    assert len(rows) == 4
    for key, row in zip(("h", "H", "hH", "f_s"), rows, strict=True):
        got, want = numbers(row[1:]), list(paper.TABLE1[key])
        assert [g is None for g in got] == [w is None for w in want], key
        assert [g for g in got if g is not None] == pytest.approx(
            [w for w in want if w is not None], rel=1e-9), key


def test_table2_matches_the_paper():
    rows = table_rows("table: ensemble model prediction error")
    for key, row in zip(("rigid", "least_squares", "composite"), rows, strict=True):
        assert numbers(row[1:]) == pytest.approx(list(paper.TABLE2[key])), key


def test_table3_matches_the_paper():
    rows = table_rows("table: simulated model constraints")
    problems = [p for p in paper.TABLE3 for _ in (0, 1)]
    models = ["rigid", "composite"] * len(paper.TABLE3)
    assert len(rows) == len(problems)
    for prob, model, row in zip(problems, models, rows, strict=True):
        want = paper.TABLE3[prob][model]
        if want is None:
            assert "Did not finish" in row[-1], (prob, model)
        else:
            assert numbers(row[-2:]) == pytest.approx(list(want)), (prob, model)
        if model == "rigid":
            assert f"{{{prob}}}" in row[0]


def test_sindy_text_matches_the_paper():
    text = " ".join(source().split())
    assert (f"only {paper.SINDY['n_terms']} terms was found using $\\lambda = "
            f"{paper.SINDY['lambda']}$, $T = {paper.SINDY['threshold']}$") in text
    assert (f"translational and rotational $R^2$ values were found to be "
            f"{paper.SINDY['r2_trans']} and {paper.SINDY['r2_rot']}") in text
    assert (paper.SINDY["trans_err_m"], paper.SINDY["rot_err_rad"]) == paper.TABLE1["f_s"][1:]


def test_a_wrong_value_is_caught():
    rows = table_rows("table: network errors")
    assert numbers(rows[0][1:]) != pytest.approx([5631, 1.51e-3, 1.53e-3])
