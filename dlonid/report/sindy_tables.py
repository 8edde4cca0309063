"""The report's SINDy tables (paper §III-C): the model's summary beside the paper's values,
its coefficients Ξ with the rigid-body terms marked, and the rigid-body gains C. Pure:
fit-sindy's artifacts in, :class:`~dlonid.report.cells.Table` out.
"""

from __future__ import annotations

import numpy as np

from dlonid import paper as _paper
from dlonid.report.artifacts import SindyArtifacts, get
from dlonid.report.cells import (
    MISSING,
    Cell,
    Column,
    Table,
    cell,
    fixed,
    general,
    integer,
    paper_cell,
    sci,
    text,
)

PAPER_SINDY = _paper.SINDY


def sindy_summary(s: SindyArtifacts) -> Table:
    m = s.metrics
    cols = [Column("Quantity", "quantity"), Column("ours", "ours"), Column("paper", "paper")]
    spec = [
        ("non-zero terms", "n_terms", integer, PAPER_SINDY["n_terms"]),
        ("λ", "lambda", general, PAPER_SINDY["lambda"]),
        ("T", "threshold", general, PAPER_SINDY["threshold"]),
        ("one-step error, translational (m)", "one_step.trans_err_m", sci,
         PAPER_SINDY["trans_err_m"]),
        ("one-step error, rotational (rad)", "one_step.rot_err_rad", sci,
         PAPER_SINDY["rot_err_rad"]),
        ("R² of f_rb, translational", "rigid_body.r2_trans", fixed, PAPER_SINDY["r2_trans"]),
        ("R² of f_rb, rotational", "rigid_body.r2_rot", fixed, PAPER_SINDY["r2_rot"]),
        ("R² of f_s, translational", "model_r2.trans", fixed, None),
        ("R² of f_s, rotational", "model_r2.rot", fixed, None),
    ]
    rows = [[text(label), cell(get(m, key), fmt),
             paper_cell(p, fmt) if p is not None else Cell(MISSING, value="", cls="paper")]
            for label, key, fmt, p in spec]
    rows.append([text("optimizer, degree"),
                 text(f"{m.get('optimizer', MISSING)}, {m.get('degree', MISSING)}"),
                 Cell("PySINDy, 2", cls="paper")])
    at = m.get("at_paper_params")
    if isinstance(at, dict):
        rows.append([text("our data at the paper's λ, T: terms / one-step m / rad"),
                     text(f"{integer(at.get('n_terms'))} / "
                          f"{sci(get(at, 'one_step.trans_err_m'))} / "
                          f"{sci(get(at, 'one_step.rot_err_rad'))}"),
                     Cell(MISSING, value="", cls="paper")])
    notes = [f"λ units: {m.get('lambda_units', MISSING)}."]
    return Table("table-sindy", "SINDy model and its rigid-body term (paper §III-C)", cols,
                 rows, notes)


def sindy_coefficients(s: SindyArtifacts) -> Table:
    """Ξ: one row per feature with any non-zero coefficient or a rigid-body ideal value; the
    rigid-body cells are marked (class ``rb``), with their ideal value as tooltip."""
    cols = [Column("feature", "feature")] + [Column(o, o) for o in s.outputs] + \
        [Column("rigid-body terms (ideal)", "rigid_body_ideal", csv_only=True)]
    rows = []
    for j, feat in enumerate(s.features):
        coefs = s.Xi[j] if s.Xi.size else np.zeros(len(s.outputs))
        rb = {o: s.rigid_pattern[(feat, o)] for o in s.outputs if (feat, o) in s.rigid_pattern}
        if not rb and not np.any(coefs != 0):
            continue
        row = [text(feat, cls="mono")]
        for i, o in enumerate(s.outputs):
            v = float(coefs[i])
            txt = "" if v == 0 else f"{v:.3g}"
            if o in rb:
                row.append(Cell(txt or "0", value=v, cls="rb",
                                title=f"rigid-body term of {o}: ideal {rb[o]:+g}"))
            else:
                row.append(Cell(txt, value=v))
        row.append(Cell(" ".join(f"{o}:{v:+g}" for o, v in rb.items())))
        rows.append(row)
    notes = ["Ξ of f_s(y, u) = Θ(y, u) Ξ (continuous time; a row per library feature, a column "
             "per output rate). Highlighted: the rigid-body features of each output "
             "(ẋ_t = v_x + (y_h − y_t) ω_z, ẏ_t = v_y + (x_t − x_h) ω_z, θ̇_t = ω_z); hover for "
             "the ideal coefficient. Rows that are zero everywhere are left out."]
    return Table("table-sindy-coefficients", "SINDy coefficients Ξ, rigid-body terms highlighted",
                 cols, rows, notes)


def sindy_c_estimates(s: SindyArtifacts) -> Table:
    m = s.metrics
    est = get(m, "rigid_body.C_estimates", {}) or {}
    r2 = get(m, "rigid_body.r2_per_output", []) or []
    held = get(m, "rigid_body.held_terminal")
    # fit-sindy's metrics before the centred estimate had the pattern one as headline
    head = get(m, "rigid_body.C_headline") or "pattern"
    mark = {k: " (headline)" if k == head else "" for k in ("pattern", "centred",
                                                               "per_terminal")}
    cols = [Column("output", "output"), Column("C: input coefficient", "C_input"),
            Column("C: bilinear pair", "C_bilinear"),
            Column(f"C: pattern least squares{mark['pattern']}", "C_pattern"),
            Column(f"C: pattern, model centred on the mean pose{mark['centred']}",
                   "C_centred"),
            Column(f"C: per-terminal library, centred{mark['per_terminal']}",
                   "C_per_terminal"),
            Column("C: projection of f_s on f_rb", "C_projection"),
            Column("R² of f_rb", "r2_f_rb")]
    rows = []
    for i, o in enumerate(s.outputs):
        t = i // 3
        label = f"{o} (held)" if held is not None and t == held else o
        row = [text(label, cls="mono")]
        for k in ("input", "bilinear", "pattern", "centred", "per_terminal", "projection"):
            vals = est.get(k) or []
            row.append(cell(vals[i] if i < len(vals) else None, fixed,
                            cls="best" if k == head else ""))
        row.append(cell(r2[i] if i < len(r2) else None, fixed))
        rows.append(row)
    notes = ["f_s = C f_rb + f_res with diagonal C > 0 (paper eq. sindy_rb_residual). Five "
             "estimates from Ξ (input: the v_x / v_y / ω_z coefficient; bilinear: half the "
             "difference of the ω_z products; pattern: least squares of the row's rigid-body "
             "coefficients onto their ideal values; centred: the same with the model "
             "re-expanded about the data's mean pose; per-terminal: centred, of a refit in "
             "which each terminal's rows see only its own and the held terminal's features) "
             "and, for comparison, the projection of "
             "the model's rates onto f_rb over the data. '—': undefined (no bilinear pair, "
             "or a model fitted before the estimate existed)."]
    return Table("table-sindy-c", "Rigid-body gains C (one per output)", cols, rows, notes)


__all__ = ["PAPER_SINDY", "sindy_c_estimates", "sindy_coefficients", "sindy_summary"]
