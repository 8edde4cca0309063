"""The report's "regime" section: how rigid the dataset's DLON is, beside the paper.

The dataset's rigid-body R², joint excursion and free-terminal deflection
(:func:`dlonid.regime.regime_stats`, computed here from the dataset: milliseconds, no
simulation), the collection protocol that produced it, the rigid-body gains C read off the
SINDy coefficients beside the projection estimate (when fit-sindy ran), and the stiff-DLO
check of the study's DLON, which ``collect`` ran and recorded in ``collect.json`` (the report
simulates nothing). Definitions: docs/methods.md#regime.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from dlonid import paper as _paper
from dlonid.protocol import protocol_summary
from dlonid.regime import regime_stats
from dlonid.report.artifacts import Artifacts, get, json_dict
from dlonid.report.cells import (
    MISSING,
    Cell,
    Column,
    Table,
    cell,
    finite_number,
    fixed,
    general,
    paper_cell,
    sci,
    text,
)
from dlonid.report.page import Section, stage_section


def protocol_text(p: dict[str, Any]) -> str:
    """One line naming the collection protocol."""
    s, seg = p["initial_pose_spread"], p["u_segment_s"]
    start = ("one initial junction pose" if not any(s) else
             f"initial junction pose drawn per trajectory within ±[{s[0]:g} m, {s[1]:g} m, "
             f"{s[2]:g} rad]")
    u = ("one constant u per trajectory" if seg == 0 else
         f"u piecewise constant in {seg:g} s segments")
    return f"{start}, {u}" + (" (the paper's protocol)" if p["paper"] else "")


def protocol_line(a: Artifacts) -> str | None:
    """The sentence naming the protocol that collected the dataset, or None without one."""
    if a.collect is None:
        return None
    if a.collect.attrs.get("imported"):
        return "Collection protocol: none (measured data, imported by dlonid import)."
    proto = json_dict(a.collect.summary.get("protocol")) or protocol_summary(a.collect.attrs)
    return f"Collection protocol: {protocol_text(proto)}."


def _stat_row(label: str, st: dict[str, float], fmt: Any) -> list[Cell]:
    return [text(label)] + [cell(st.get(k), fmt) for k in ("median", "p90", "max")] + \
        [Cell(MISSING, value="", cls="paper")]


def regime_table(a: Artifacts) -> Table:
    """Rigid-body R² (ours, paper) and the excursion / deflection statistics."""
    ds = a.collect.dataset  # type: ignore[union-attr]
    r = regime_stats(ds)
    cols = [Column("quantity", "quantity"), Column("ours (median)", "median"),
            Column("p90", "p90"), Column("max", "max"), Column("paper", "paper")]
    p = _paper.SINDY
    rows = [
        [text("R² of f_rb against ẏ, translational"), cell(r.r2_trans, fixed),
         Cell(MISSING, value=""), Cell(MISSING, value=""), paper_cell(p["r2_trans"], fixed)],
        [text("R² of f_rb against ẏ, rotational"), cell(r.r2_rot, fixed),
         Cell(MISSING, value=""), Cell(MISSING, value=""), paper_cell(p["r2_rot"], fixed)],
        _stat_row("joint excursion: peak-to-peak per trajectory and joint (rad)",
                  r.joint_ptp_rad, sci),
        _stat_row("free-terminal deflection from rigid motion (m)", r.deflection_m, sci),
        _stat_row("free-terminal deflection from rigid motion (rad)", r.deflection_rad, sci),
    ]
    notes = [f"{r.n_trajectories} trajectories, {r.n_joints} joints; median, 90th percentile "
             "and maximum over (trajectory, joint) or (trajectory, free terminal). R² is "
             "averaged over the free terminals as fit-sindy reports it. Deflection: the worst "
             "distance between a free terminal and where it would be had the DLON moved "
             "rigidly with the held terminal since the first stored sample "
             "(docs/methods.md#regime)."]
    return Table("table-regime", "Regime: how far the DLON is from a rigid body", cols, rows,
                 notes)


def c_comparison(a: Artifacts) -> Table | None:
    """Per free-terminal output: C read off the coefficients (pattern, centred; the headline
    marked) beside the projection estimate, and headline − projection; None before
    fit-sindy."""
    if a.sindy is None:
        return None
    m = a.sindy.metrics
    est = get(m, "rigid_body.C_estimates", {}) or {}
    free = get(m, "rigid_body.free_terminals", []) or []
    head = get(m, "rigid_body.C_headline") or "pattern"
    names = a.sindy.outputs

    def value(key: str, i: int) -> Any:
        vals = est.get(key) or []
        return vals[i] if i < len(vals) else None

    cols = [Column("output", "output"),
            Column("C: coefficients as fitted (pattern)", "C_pattern"),
            Column("C: coefficients about the mean pose (centred)", "C_centred"),
            Column("C: per-terminal library (per_terminal)", "C_per_terminal"),
            Column("C: projection", "C_projection"),
            Column(f"{head} − projection", "difference")]
    rows = []
    for i, o in enumerate(names):
        if i // 3 not in free:
            continue
        c, pr = finite_number(value(head, i)), finite_number(value("projection", i))
        diff = None if c is None or pr is None else c - pr
        rows.append([text(o, cls="mono"),
                     cell(value("pattern", i), fixed, cls="best" if head == "pattern" else ""),
                     cell(value("centred", i), fixed, cls="best" if head == "centred" else ""),
                     cell(value("per_terminal", i), fixed,
                          cls="best" if head == "per_terminal" else ""),
                     cell(pr, fixed),
                     cell(diff, fixed, cls="dnf" if diff is not None and abs(diff) > 0.1
                          else "")])
    worst = [abs(float(r[5].value)) for r in rows if r[5].value != ""]
    notes = [f"The rigid-body gains of the free terminals (paper eq. sindy_rb_residual) read "
             f"off Ξ, the headline ({head}) marked, beside the projection of the model's rates "
             "onto f_rb. Under the paper's protocol (one initial pose, constant u) "
             "θ_h v_y − y_h ω_z is a combination of v_y and ω_z on every sample and a stiff "
             "DLON's θ_t − θ_h is nearly constant, so the fitted coefficients may carry the "
             "rigid-body motion on substitutes (docs/methods.md#rigid-body-extraction). "
             f"Largest |difference|: {general(max(worst)) if worst else MISSING} (marked above "
             "0.1)."]
    return Table("table-regime-c", "Rigid-body gains: coefficients against projection", cols,
                 rows, notes)


def stiff_table(st: dict[str, Any]) -> Table:
    cols = [Column("quantity", "quantity"), Column("value", "value")]
    dev = np.asarray(st.get("deviations_m") or [], dtype=float)
    times = np.asarray(st.get("settle_times_s") or [], dtype=float)
    rows = [
        [text("stiff DLO (unique stable state)"),
         text("yes" if st.get("passed") else f"no: {st.get('reason', MISSING)}")],
        [text("perturbations (±rad, seed)"),
         text(f"{st.get('n_perturbations', MISSING)} (±{st.get('amplitude_rad', MISSING)}, "
              f"seed {st.get('seed', MISSING)})")],
        [text("worst distance from the equilibrium after the settle time (m)"),
         cell(st.get("worst_m"), sci)],
        [text("tolerance (m) / settle time allowed (s)"),
         text(f"{st.get('tol_m', MISSING)} / {st.get('settle_s', MISSING)}")],
        [text("slowest settle time (s)"),
         cell(float(np.nanmax(times)) if times.size and np.isfinite(times).any() else None,
              fixed)],
        [text("largest initial displacement (m)"),
         cell(max(st.get("initial_deviations_m") or [float("nan")]), sci)],
    ]
    notes = ["dlonid.stiffness.check_stiff_dlo on the study's DLON with the held terminal fixed "
             "(the paper's StDLO definition); run by collect and recorded in collect.json."
             + (f" {dev.size} perturbations." if dev.size else "")]
    return Table("table-regime-stiff", "Stiff-DLO check of the study's DLON", cols, rows, notes)


def regime_section(a: Artifacts, study: str, wd: str | None) -> Section:
    """The section; "not run yet" with the collect command before the dataset exists."""
    sec = stage_section("regime", "Regime of the DLON and the collection protocol",
                        a.collect is not None, ["collect"], study, wd)
    if a.collect is None:
        return sec
    sec.intro.append(protocol_line(a) or "")
    sec.blocks.append(regime_table(a))
    if (t := c_comparison(a)) is not None:
        sec.blocks.append(t)
    else:
        sec.notes.append("The C comparison needs fit-sindy: not run yet.")
    st = json_dict(a.collect.summary.get("stiff_dlo"))
    if st is not None:
        sec.blocks.append(stiff_table(st))
    else:
        sec.notes.append("The stiff-DLO check is not recorded (a dataset collected before "
                         "collect ran it, or an imported one): re-run collect to record it.")
    return sec


__all__ = ["c_comparison", "protocol_line", "protocol_text", "regime_section", "regime_table",
           "stiff_table"]
