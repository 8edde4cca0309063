"""The report's regime section (issue #11 item 6): present, with numbers that match the
definitions written out here from the dataset, on the smoke study's dataset and on the tiny
pipeline (with fit-sindy's C comparison)."""

from __future__ import annotations

import csv
import json
import shutil

import numpy as np
import pytest
from click.testing import CliRunner

from dlonid import paper
from dlonid.cli import cli
from dlonid.dataset import read_dataset
from dlonid.protocol import protocol_summary
from dlonid.regime import regime_stats

from .test_report import pipeline_workdir


def _r2_f_rb(ds) -> tuple[float, float]:
    """Mean over free terminals of R² of f_rb against ẏ, from the paper's equation."""
    h = ds.held_terminal
    y, u, yd = (a.reshape(-1, a.shape[-1]) for a in (ds.y, ds.u, ds.ydot))
    vx, vy, wz = u.T
    trans, rot = [], []
    for t in range(ds.n_terminals):
        if t == h:
            continue
        f = [vx + (y[:, 3 * h + 1] - y[:, 3 * t + 1]) * wz,
             vy + (y[:, 3 * t] - y[:, 3 * h]) * wz, wz]
        r2 = [1 - np.sum((yd[:, 3 * t + c] - f[c]) ** 2)
              / np.sum((yd[:, 3 * t + c] - yd[:, 3 * t + c].mean()) ** 2) for c in range(3)]
        trans += r2[:2]
        rot.append(r2[2])
    return float(np.mean(trans)), float(np.mean(rot))


def _deflection(ds) -> tuple[np.ndarray, np.ndarray]:
    """Worst distance / angle from rigid motion per (trajectory, free terminal), by loops."""
    h = ds.held_terminal
    d, a = [], []
    for i in range(ds.n_trajectories):
        for t in range(ds.n_terminals):
            if t == h:
                continue
            ph0, pt0 = ds.y[i, 0, 3 * h:3 * h + 3], ds.y[i, 0, 3 * t:3 * t + 3]
            c0, s0 = np.cos(ph0[2]), np.sin(ph0[2])
            off = np.array([[c0, s0], [-s0, c0]]) @ (pt0[:2] - ph0[:2])
            worst_d = worst_a = 0.0
            for k in range(ds.n_steps):
                ph, pt = ds.y[i, k, 3 * h:3 * h + 3], ds.y[i, k, 3 * t:3 * t + 3]
                c, s = np.cos(ph[2]), np.sin(ph[2])
                want = ph[:2] + np.array([[c, -s], [s, c]]) @ off
                worst_d = max(worst_d, float(np.hypot(*(pt[:2] - want))))
                da = (pt[2] - ph[2]) - (pt0[2] - ph0[2])
                worst_a = max(worst_a, abs(float(np.angle(np.exp(1j * da)))))
            d.append(worst_d)
            a.append(worst_a)
    return np.array(d), np.array(a)


def _rows(path) -> dict[str, dict[str, str]]:
    with open(path, newline="") as f:
        return {r["quantity"]: r for r in csv.DictReader(f)}


def test_regime_stats_match_the_definitions(smoke_dataset):
    ds = read_dataset(smoke_dataset)
    r = regime_stats(ds)
    assert (r.r2_trans, r.r2_rot) == pytest.approx(_r2_f_rb(ds), rel=1e-10)
    d, a = _deflection(ds)
    assert r.deflection_m["median"] == pytest.approx(np.median(d), rel=1e-9, abs=1e-12)
    assert r.deflection_m["max"] == pytest.approx(d.max(), rel=1e-9)
    assert r.deflection_rad["p90"] == pytest.approx(np.percentile(a, 90), rel=1e-9, abs=1e-12)
    q = ds.x[..., 3:]
    ptp = (q.max(axis=1) - q.min(axis=1)).ravel()
    assert r.joint_ptp_rad["median"] == pytest.approx(np.median(ptp), rel=1e-12)
    assert r.n_joints == q.shape[-1] > 0 and (d > 0).all()
    assert protocol_summary(ds.attrs) == {"initial_pose_spread": [0.0, 0.0, 0.0],
                                          "u_segment_s": 0.0, "paper": True}


def test_smoke_report_has_the_regime_section(smoke_dataset, tmp_path):
    w = tmp_path / "w"
    w.mkdir()
    for name in ("dataset.h5", "collect.json"):
        shutil.copy(smoke_dataset.parent / name, w / name)
    out = tmp_path / "r" / "index.html"
    res = CliRunner().invoke(cli, ["report", "--study", "smoke", "--workdir", str(w), "--out",
                                   str(out)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    html = out.read_text(encoding="utf-8")
    assert '<table id="table-regime">' in html and '<table id="table-regime-stiff">' in html
    assert "(the paper&#39;s protocol)" in html or "(the paper's protocol)" in html
    assert "fit-sindy: not run yet" in html.replace("The C comparison needs ", "")
    ds = read_dataset(w / "dataset.h5")
    rows = _rows(out.parent / "table-regime.csv")
    trans, rot = _r2_f_rb(ds)
    assert float(rows["R² of f_rb against ẏ, translational"]["median"]) == pytest.approx(trans)
    assert float(rows["R² of f_rb against ẏ, rotational"]["median"]) == pytest.approx(rot)
    assert float(rows["R² of f_rb against ẏ, rotational"]["paper"]) == paper.SINDY["r2_rot"]
    d, _ = _deflection(ds)
    assert float(rows["free-terminal deflection from rigid motion (m)"]["max"]) == \
        pytest.approx(d.max(), rel=1e-9)
    stiff = _rows(out.parent / "table-regime-stiff.csv")
    js = json.loads((w / "collect.json").read_text())["stiff_dlo"]
    verdict = stiff["stiff DLO (unique stable state)"]["value"]
    assert verdict == ("yes" if js["passed"] else f"no: {js['reason']}")
    assert float(stiff["worst distance from the equilibrium after the settle time (m)"][
        "value"]) == pytest.approx(js["worst_m"])


def test_pipeline_report_compares_coefficient_and_projection_C(tmp_path_factory, tmp_path):
    study, w = pipeline_workdir(tmp_path_factory)
    out = tmp_path / "index.html"
    res = CliRunner().invoke(cli, ["report", "--study", str(study), "--workdir", str(w),
                                   "--out", str(out)], catch_exceptions=False)
    assert res.exit_code == 0, res.output
    metrics = json.loads((w / "sindy" / "metrics.json").read_text())
    est = metrics["rigid_body"]["C_estimates"]
    with open(out.parent / "table-regime-c.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    free = metrics["rigid_body"]["free_terminals"]
    outputs = metrics.get("output_names") or [f"{c}{t}" for t in range(3)
                                              for c in ("x", "y", "theta")]
    want = [i for i, _ in enumerate(outputs) if i // 3 in free]
    assert [r["output"] for r in rows] == [outputs[i] for i in want]
    head = metrics["rigid_body"]["C_headline"]
    assert head == "per_terminal"
    for r, i in zip(rows, want, strict=True):
        for k in ("pattern", "centred", "per_terminal", "projection"):
            assert float(r[f"C_{k}"]) == pytest.approx(est[k][i]), k
        assert float(r["difference"]) == pytest.approx(est[head][i] - est["projection"][i])
    html = out.read_text(encoding="utf-8")
    assert "one initial junction pose, one constant u per trajectory" in html
