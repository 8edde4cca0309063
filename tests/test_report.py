"""`dlonid report` on small real stage outputs: the page, its CSVs, determinism, "not run yet"
sections, and refusals of unreadable artifacts.

The stage outputs are made once per session by the stages' own CLI commands on a tiny study
(:func:`pipeline_workdir`, shared with tests/test_edges.py).
"""

from __future__ import annotations

import base64
import io
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from click.testing import CliRunner
from PIL import Image

from dlonid.cli import cli
from dlonid.report import tables as T
from dlonid.report.artifacts import load_artifacts

STUDY = {
    "name": "rtiny", "seed": 2, "dlon": "paper3",
    # the paper's protocol: with 8 short trajectories from spread start poses the tuned SINDy
    # model is the constant one, which would leave the report checks little to check
    "collect": {"n_trajectories": 8, "duration_s": 6.0, "trim_s": [0.5, 1.5],
                "end_margin_s": 0.5, "jobs": 1, "initial_pose_spread": [0.0, 0.0, 0.0]},
    "maps": {"n_trials": 1, "max_epochs": 6, "patience": 3, "n_startup_trials": 1,
             "pruner_startup_trials": 1, "pruner_warmup_epochs": 2},
    "sindy": {"n_trials": 2},
    "composite": {"horizon_s": 2.5, "gamma_grid": [0.9, 0.95, 0.98]},
    "install": {"problems": ["tinyp.yaml"], "models": ["rigid", "composite"], "N_bar": 45,
                "max_tms": 2, "settle_max_s": 1.0},
}
PROBLEM = {
    "name": "tinyp", "dlon": "paper3", "initial_pose": [0.0, 0.0, 0.0],
    "workspace": {"x_min": -0.6, "x_max": 0.6, "y_min": -0.4, "y_max": 0.5},
    "r_t": 0.032, "r_eps": 0.01,
    "receptacles": [{"terminal": 1, "pose": [0.40, -0.04, 0.0], "r": 0.02,
                     "offset": [-0.07, 0.0, 0.0]},
                    {"terminal": 2, "pose": [-0.02, 0.34, 1.5708], "r": 0.02,
                     "offset": [-0.07, 0.0, 0.0]}],
    "obstacles": [{"x": 0.15, "y": -0.2, "r": 0.03}],
}
STAGE_CMDS = ("collect", "fit-maps", "fit-sindy", "eval-composite", "run-install")
_CACHE: dict[str, Path] = {}


def run(*args):
    return CliRunner().invoke(cli, [str(a) for a in args], catch_exceptions=False)


def write_study(folder: Path, **changes) -> Path:
    """The tiny study (and its problem) in ``folder``; ``changes`` maps 'section.key' to a
    value (None deletes)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "tinyp.yaml").write_text(yaml.safe_dump(PROBLEM))
    d = json.loads(json.dumps(STUDY))
    for dotted, v in changes.items():
        node = d
        *parents, leaf = dotted.split(".")
        for k in parents:
            node = node.setdefault(k, {})
        if v is None:
            node.pop(leaf, None)
        else:
            node[leaf] = v
    path = folder / "rtiny.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


def pipeline_workdir(tmp_path_factory) -> tuple[Path, Path]:
    """(study file, work directory) with every stage's outputs, made once per session by the
    stages' CLI commands (~20 s)."""
    if "w" not in _CACHE:
        root = tmp_path_factory.mktemp("pipeline")
        study = write_study(root / "study")
        w = root / "work"
        for cmd in STAGE_CMDS:
            r = run("-q", cmd, "--study", study, "--workdir", w)
            assert r.exit_code == 0, f"{cmd}: {r.output}"
        _CACHE["study"], _CACHE["w"] = study, w
    return _CACHE["study"], _CACHE["w"]


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    return pipeline_workdir(tmp_path_factory)


@pytest.fixture(scope="module")
def page(pipeline, tmp_path_factory):
    study, w = pipeline
    out = tmp_path_factory.mktemp("report") / "index.html"
    r = run("report", "--study", study, "--workdir", w, "--out", out)
    assert r.exit_code == 0, r.output
    return out


def data_uris(html: str, mime: str) -> list[bytes]:
    return [base64.b64decode(m) for m in re.findall(rf'src="data:{mime};base64,([^"]+)"',
                                                      html)]


# ----------------------------------------------------------------------------- the page
def test_page_has_every_table_figure_and_csv(page):
    html = page.read_text(encoding="utf-8")
    for tid in ("table-1", "table-2", "table-3", "table-sindy", "table-sindy-c",
                "table-sindy-coefficients", "table-provenance", "table-packages"):
        assert f'<table id="{tid}">' in html, tid
        csv = (page.parent / f"{tid}.csv").read_text()
        n_rows = html.split(f'<table id="{tid}">')[1].split("</tbody>")[0].count("<tr>")
        head = 2 if tid in ("table-1", "table-2", "table-3") else 1
        assert csv.count("\n") == n_rows - head + 1, tid  # header + one line per body row
    for fid in ("fig-trajectory", "fig-gamma-sweep", "fig-error-horizon", "fig-install-tinyp",
                "fig-install-c-tinyp", "anim-install-tinyp-rigid",
                "anim-install-tinyp-composite"):
        assert f'<figure id="{fid}">' in html, fid
    pngs, gifs = data_uris(html, "image/png"), data_uris(html, "image/gif")
    assert len(pngs) == 5 and len(gifs) == 2
    for png in pngs:
        im = Image.open(io.BytesIO(png))
        assert im.format == "PNG" and im.size[0] > 300 and "Software" not in im.info
    for gif in gifs:
        im = Image.open(io.BytesIO(gif))
        assert im.format == "GIF" and im.n_frames > 10
    assert "not run yet" not in html
    # Self-contained: nothing is fetched (the only links are the CSVs and in-page anchors).
    assert not re.search(r'(src|href)="(https?:)?//', html)
    assert sorted(re.findall(r'href="([^"#][^"]*)"', html)) == sorted(
        p.name for p in page.parent.glob("*.csv"))


def test_report_is_deterministic(pipeline, page, tmp_path):
    study, w = pipeline
    out = tmp_path / "again" / "index.html"
    assert run("report", "--study", study, "--workdir", w, "--out", out).exit_code == 0
    assert out.read_bytes() == page.read_bytes()
    for csv in page.parent.glob("*.csv"):
        assert (out.parent / csv.name).read_bytes() == csv.read_bytes()


def test_not_run_sections(pipeline, tmp_path):
    study, w = pipeline
    empty = tmp_path / "empty"
    out = tmp_path / "r" / "index.html"
    r = run("report", "--study", study, "--workdir", empty, "--out", out)
    assert r.exit_code == 0, r.output
    html = out.read_text(encoding="utf-8")
    for cmd in STAGE_CMDS:
        assert f"<code>dlonid {cmd} --study {study} --workdir {empty}</code>" in html, cmd
    assert "<img" not in html
    # Partly run: the dataset and SINDy only.
    part = tmp_path / "part"
    part.mkdir()
    shutil.copy(w / "dataset.h5", part)
    shutil.copytree(w / "sindy", part / "sindy")
    r = run("report", "--study", study, "--workdir", part, "--out", out)
    assert r.exit_code == 0, r.output
    html = out.read_text(encoding="utf-8")
    assert '<table id="table-1">' in html and "not run yet" in html
    assert '<figure id="fig-trajectory">' in html  # recorded y and the SINDy rollout
    assert "ĥ(Ĥ(y)) is missing: not run yet" in html
    assert 'id="install-notrun"' in html and 'id="composite-notrun"' in html
    assert not (out.parent / "table-2.csv").exists() and (out.parent / "table-1.csv").exists()


def test_unreadable_artifact_is_exit_2_and_keeps_the_page(pipeline, tmp_path):
    study, w = pipeline
    bad = tmp_path / "w"
    shutil.copytree(w, bad)
    out = tmp_path / "r" / "index.html"
    assert run("report", "--study", study, "--workdir", bad, "--out", out).exit_code == 0
    before = out.read_bytes()
    (bad / "maps" / "metrics.json").write_text('{"h": ')
    r = run("report", "--study", study, "--workdir", bad, "--out", out)
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert "maps/metrics.json" in r.output and "dlonid fit-maps" in r.output
    assert out.read_bytes() == before


def test_a_truncated_run_file_is_exit_2_naming_run_install(pipeline, tmp_path):
    study, w = pipeline
    bad = tmp_path / "w"
    shutil.copytree(w, bad)
    run_file = next((bad / "install").glob("*.h5"))
    run_file.write_bytes(run_file.read_bytes()[:1000])
    r = run("report", "--study", study, "--workdir", bad, "--out", tmp_path / "r" / "i.html")
    assert r.exit_code == 2 and "Traceback" not in r.output
    assert run_file.name in r.output and "not a readable HDF5 file" in r.output
    assert "dlonid run-install" in r.output


# ----------------------------------------------------------------------------- the figure data
def test_sindy_rollout_on_the_maps_trajectory_matches_the_stage(pipeline):
    """The report's own rollout (saved model, no re-fit) of the trajectory fit-sindy rolled out
    reproduces rollout.csv, so a rollout on another trajectory is the same computation."""
    from dlonid.report.build import _sindy_frame_rollout
    from dlonid.sindy import load_model

    _, w = pipeline
    a = load_artifacts(w, "rtiny")
    idx = int(a.sindy.metrics["rollout"]["trajectory"])
    t_csv, pred_csv = _sindy_frame_rollout(a, idx, 1)
    other = (idx + 1) % a.collect.dataset.n_trajectories
    t_lib, pred_lib = _sindy_frame_rollout(a, other, 1)
    ds = a.collect.dataset
    model = load_model(w / "sindy")
    k = t_lib.size
    assert np.allclose(pred_lib, model.rollout(ds.y[other, 0], ds.u[other, :k])[:, 3:6],
                       equal_nan=True)
    # the saved model on the stage's own trajectory gives the stage's numbers (rollout.csv)
    re_pred = model.rollout(ds.y[idx, 0], ds.u[idx, :t_csv.size])[:, 3:6]
    assert np.allclose(re_pred, pred_csv, rtol=1e-12, atol=1e-12, equal_nan=True)


def test_install_start_shape_is_the_first_measurement(pipeline):
    """The DLON drawn at the start (rest shape at the problem's initial pose) is where the run
    file's first measured terminal poses are."""
    from dlonid.report.install import _problem_and_dlon
    from dlonid.sim.model import build_model, terminal_poses

    _, w = pipeline
    a = load_artifacts(w, "rtiny")
    run_ = a.install.runs["tinyp.rigid"]
    problem, dlon, _ = _problem_and_dlon(run_, None)
    model = build_model(dlon, 1 / 240)
    start = terminal_poses(model, np.array(problem.initial_pose), model.rest_q)
    y0 = run_.arrays["y"][0]
    # measured 9.5e-9 m (PyBullet's float32 link positions); ~10x that
    assert np.abs(start[:, :2] - y0[:, :2]).max() < 1e-7


# ----------------------------------------------------------------------------- table pieces
@pytest.mark.parametrize("v, s", [(1.5e-3, "1.50e-3"), (9.999e-3, "1.00e-2"), (0.0, "0"),
                                  (-2.08e-3, "-2.08e-3"), (None, "—"), (float("nan"), "—"),
                                  (123456.0, "1.23e5")])
def test_sci(v, s):
    assert T.sci(v) == s


def test_grouped_header_spans():
    cols = [T.Column("A", "a"), T.Column("ours", "b1", "B"), T.Column("paper", "b2", "B"),
            T.Column("x", "x", csv_only=True), T.Column("ours", "c1", "C")]
    t = T.Table("t", "cap", cols, [[T.text(str(i)) for i in range(5)]])
    top, sub = t.header_rows()
    assert top == [("A", 1, 2, ""), ("B", 2, 1, "group"), ("C", 1, 1, "group")]
    assert [s[0] for s in sub] == ["ours", "paper", "ours"]
    assert [c.text for c in t.html_rows[0]] == ["0", "1", "2", "4"]
    assert t.csv_text().splitlines() == ["a,b1,b2,x,c1", "0,1,2,3,4"]


def test_table3_paper_did_not_finish(pipeline):
    _, w = pipeline
    a = load_artifacts(w, "rtiny")
    m = json.loads(json.dumps(a.install.metrics))
    m["obstacles"] = {"rigid": m["tinyp"]["rigid"], "composite": m["tinyp"]["composite"]}
    a2 = type(a)(**{**a.__dict__, "install": type(a.install)(metrics=m)})
    rows = {(r[0].text, r[1].value): r for r in T.table3(a2).rows}
    assert rows[("obstacles", "rigid")][3].text == "did not finish"
    assert rows[("obstacles", "composite")][3].text == "0.031"
    assert "viol" in rows[("obstacles", "composite")][3].cls
    assert rows[("tinyp", "rigid")][3].text == "—"
    assert list(rows)[:2] == [("obstacles", "rigid"), ("obstacles", "composite")]


def test_install_run_with_recorded_shape_draws_the_cable(pipeline):
    """run-install records /base_pose and /q, so the cable is drawn (no 'not recorded' note);
    a run file without them (an older one) is drawn from its terminal poses and the page says
    so."""
    from dataclasses import replace

    from dlonid.report.install import install_section

    _, w = pipeline
    a = load_artifacts(w, "rtiny")
    for r in a.install.runs.values():
        assert r.arrays["base_pose"].shape == (len(r.arrays["t"]), 3)
    sec = install_section(a, "rtiny", None, None, gifs=True)
    assert not any("record terminal poses only" in n for n in sec.notes)
    figs = {b.id: b for b in sec.blocks if hasattr(b, "mime")}
    assert figs["anim-install-tinyp-rigid"].mime == "image/gif"
    runs = {k: replace(r, arrays={n: v for n, v in r.arrays.items() if n not in ("base_pose", "q")})
            for k, r in a.install.runs.items()}
    a2 = replace(a, install=replace(a.install, runs=runs))
    sec2 = install_section(a2, "rtiny", None, None, gifs=False)
    assert any("record terminal poses only" in n for n in sec2.notes)
    drawn = [b for b in sec2.blocks if getattr(b, "id", "") == "fig-install-tinyp"][0]
    assert figs["fig-install-tinyp"].data != drawn.data  # the cable is in the picture
