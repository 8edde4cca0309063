"""The report's tables: the paper's Tables I–III with our value beside the paper's in every cell,
the SINDy coefficients and C estimates, and provenance. Pure: artifacts in, :class:`Table` out.

Paper values come from :mod:`dlonid.paper` (the paper's Tables I–III and §III-C text).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from dlonid import paper as _paper
from dlonid.atomic import frame_csv
from dlonid.models import registry
from dlonid.report.artifacts import Artifacts, SindyArtifacts, get, install_entries

if TYPE_CHECKING:
    import pandas as pd

# ----------------------------------------------------------------------------- paper values
PAPER_TABLE1 = _paper.TABLE1  # rows: (parameters, translational m, rotational rad); None: N/A
PAPER_SINDY = _paper.SINDY
PAPER_TABLE2 = _paper.TABLE2  # (trans mean, trans std, rot mean, rot std)
PAPER_TABLE3 = _paper.TABLE3  # (max c between TMs, final c); None: did not finish
#: Table II rows: registered models and their variants, in registry order.
MODEL_LABELS = registry.table_labels()
INSTALL_MODEL_LABELS = registry.labels()
NA = "N/A"
MISSING = "—"


# ----------------------------------------------------------------------------- table model
@dataclass(frozen=True)
class Cell:
    """One cell: its text, the value written to CSV (None: the text), CSS classes, tooltip."""

    text: str
    value: Any = None
    cls: str = ""
    title: str = ""


@dataclass(frozen=True)
class Column:
    label: str
    key: str          # CSV column name
    group: str = ""   # top header spanning consecutive columns with the same group
    csv_only: bool = False  # full-precision columns of the CSV, not shown in the page


@dataclass(frozen=True)
class Table:
    id: str
    caption: str
    columns: list[Column]
    rows: list[list[Cell]]
    notes: list[str] = field(default_factory=list)

    @property
    def shown(self) -> list[Column]:
        return [c for c in self.columns if not c.csv_only]

    @property
    def html_rows(self) -> list[list[Cell]]:
        """Rows without the CSV-only cells."""
        keep = [i for i, c in enumerate(self.columns) if not c.csv_only]
        return [[row[i] for i in keep] for row in self.rows]

    def header_rows(self) -> list[list[tuple[str, int, int, str]]]:
        """HTML header rows as (label, colspan, rowspan, class) cells."""
        cols = self.shown
        if not any(c.group for c in cols):
            return [[(c.label, 1, 1, "") for c in cols]]
        top: list[tuple[str, int, int, str]] = []
        sub: list[tuple[str, int, int, str]] = []
        i = 0
        while i < len(cols):
            c = cols[i]
            if not c.group:
                top.append((c.label, 1, 2, ""))
                i += 1
                continue
            j = i
            while j < len(cols) and cols[j].group == c.group:
                sub.append((cols[j].label, 1, 1, "sub"))
                j += 1
            top.append((c.group, j - i, 1, "group"))
            i = j
        return [top, sub]

    def frame(self) -> pd.DataFrame:
        """The table as a DataFrame: a column per :class:`Column` (named by its key, CSV-only
        columns included), each cell's value (its text where it has none; booleans as
        ``true``/``false``)."""
        import pandas as pd

        return pd.DataFrame([[_csv_value(c) for c in row] for row in self.rows],
                            columns=[c.key for c in self.columns], dtype=object)

    def csv_text(self) -> str:
        """The CSV of :meth:`frame` (:func:`dlonid.atomic.frame_csv`)."""
        return frame_csv(self.frame())


def _csv_value(c: Cell) -> Any:
    v = c.text if c.value is None else c.value
    return str(v).lower() if isinstance(v, bool) else v


# ----------------------------------------------------------------------------- formatting
def _num(v: Any) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    try:
        f = float(v)
    except (TypeError, ValueError):
        return None
    return f if math.isfinite(f) else None


def sci(v: Any, digits: int = 2) -> str:
    """1.50e-3 style (the paper's a × 10^b), or — when missing."""
    f = _num(v)
    if f is None:
        return MISSING
    if f == 0:
        return "0"
    e = int(math.floor(math.log10(abs(f))))
    m = f / 10 ** e
    if round(abs(m), digits) >= 10:
        m, e = m / 10, e + 1
    return f"{m:.{digits}f}e{e}"


def fixed(v: Any, digits: int = 3) -> str:
    f = _num(v)
    return MISSING if f is None else f"{f:.{digits}f}"


def integer(v: Any) -> str:
    f = _num(v)
    return MISSING if f is None else str(int(round(f)))


def general(v: Any, digits: int = 3) -> str:
    f = _num(v)
    return MISSING if f is None else f"{f:.{digits}g}"


def cell(v: Any, fmt=sci, cls: str = "", title: str = "") -> Cell:  # noqa: ANN001
    f = _num(v)
    if f is not None and fmt is integer:
        f = int(round(f))
    return Cell(fmt(v), value=f if f is not None else "", cls=cls, title=title)


def text(s: str, cls: str = "", title: str = "") -> Cell:
    return Cell(s, cls=cls, title=title)


def paper_cell(v: Any, fmt=sci) -> Cell:  # noqa: ANN001
    if v is None:
        return Cell(NA, value="", cls="paper")
    return Cell(fmt(v), value=v, cls="paper")


NOT_RUN = "not run yet"


# ----------------------------------------------------------------------------- Table I
def table1(a: Artifacts) -> Table:
    """Table I (mean model prediction errors, test split): ĥ, Ĥ, ĥ(Ĥ(y)) from fit-maps and the
    one-step SINDy error from fit-sindy; each cell ours beside the paper's."""
    cols = [Column("Model error metric", "metric")]
    for group, key in (("Number of parameters", "params"), ("Translational error (m)", "trans"),
                       ("Rotational error (rad)", "rot")):
        cols += [Column("ours", f"{key}_ours", group), Column("paper", f"{key}_paper", group)]
    m = a.maps.metrics if a.maps else None
    s = a.sindy.metrics if a.sindy else None
    specs = [
        ("h", "‖ĥ(x) − y‖", m, ("h.params", "h.trans_err_m", "h.rot_err_rad"), "fit-maps"),
        ("H", "‖Ĥ(y) − x‖", m, ("H.params", None, "H.rot_err_rad"), "fit-maps"),
        ("hH", "‖ĥ(Ĥ(y)) − y‖", m, (None, "hH.trans_err_m", "hH.rot_err_rad"), "fit-maps"),
        ("f_s", "‖f_s(y_k, u_k) − y_{k+1}‖", s,
         ("n_terms", "one_step.trans_err_m", "one_step.rot_err_rad"), "fit-sindy"),
    ]
    rows = []
    for key, label, metrics, keys, stage in specs:
        row = [text(label)]
        for k, paper, fmt in zip(keys, PAPER_TABLE1[key], (integer, sci, sci), strict=True):
            if k is None:
                row.append(Cell(NA, value=""))
            elif metrics is None:
                row.append(Cell(NOT_RUN, value="", cls="notrun", title=f"dlonid {stage}"))
            else:
                row.append(cell(get(metrics, k), fmt))
            row.append(paper_cell(paper, fmt))
        rows.append(row)
    notes = ["Test split. Translational: mean Euclidean position error of the free terminals; "
             "rotational: mean absolute wrapped angle error (Ĥ: mean absolute joint-angle "
             "error). Number of parameters of f_s: its non-zero terms."]
    return Table("table-1", "Table I. Mean model prediction errors", cols, rows, notes)


# ----------------------------------------------------------------------------- Table II
def table2(a: Artifacts) -> Table | None:
    """Table II (maximum trajectory prediction error, mean ± std over test windows)."""
    if a.composite is None:
        return None
    m = a.composite.metrics
    cols = [Column("Model", "model")]
    for group, key in (("Translational error (m)", "trans"), ("Rotational error (rad)", "rot")):
        cols += [Column("ours", f"{key}_ours", group), Column("paper", f"{key}_paper", group)]
    cols += [Column(k, k, csv_only=True)
             for k in ("trans_mean_m", "trans_std_m", "rot_mean_rad", "rot_std_rad")]
    names = [k for k in MODEL_LABELS if k in m]
    names += sorted(k for k, v in m.items() if isinstance(v, dict) and "trans_mean_m" in v
                    and k not in names)
    rows = []
    for name in names:
        r = m[name]
        paper = PAPER_TABLE2.get(name)
        bold = "best" if name == "composite" else ""
        row = [Cell(MODEL_LABELS.get(name, name), value=name, cls=bold)]
        for mean_k, std_k, idx in (("trans_mean_m", "trans_std_m", 0),
                                   ("rot_mean_rad", "rot_std_rad", 2)):
            row.append(Cell(f"{fixed(r.get(mean_k))} ± {fixed(r.get(std_k))}",
                            value=f"{fixed(r.get(mean_k))} ± {fixed(r.get(std_k))}"))
            row.append(Cell(f"{paper[idx]:.3f} ± {paper[idx + 1]:.3f}" if paper else MISSING,
                            cls="paper"))
        row += [cell(r.get(k), lambda v: general(v, 6))
                for k in ("trans_mean_m", "trans_std_m", "rot_mean_rad", "rot_std_rad")]
        rows.append(row)
    notes = [f"{m.get('n_windows', MISSING)} test windows: least squares fitted on N_e = "
             f"{m.get('n_e', MISSING)} samples, then {m.get('horizon_steps', MISSING)} steps "
             f"({general(m.get('horizon_s'))} s) predicted with the recorded u; γ = "
             f"{general(m.get('gamma'))} ({m.get('gamma_rule', MISSING)}), α = "
             f"{general(m.get('alpha'))}; per window the maximum over the horizon of the worst "
             f"free terminal's error ({m.get('terminal_reduce', MISSING)}).",
             "Rows without a paper value are our additions (docs/methods.md#eval-composite)."]
    notes += [str(n) for n in m.get("notes", []) if isinstance(n, str)]
    return Table("table-2", "Table II. Maximum trajectory prediction error (mean ± std)", cols,
                 rows, notes)


# ----------------------------------------------------------------------------- Table III
def table3(a: Artifacts) -> Table | None:
    """Table III (constraint satisfaction of Install-DLON) per problem × model, with the
    extra columns of docs/methods.md#table-iii-columns."""
    if a.install is None:
        return None
    cols = [Column("Problem", "problem"), Column("Model", "model")]
    for group, key in (("Maximum c(y) between TMs", "max_c_between"),
                       ("Final c(y)", "final_c")):
        cols += [Column("ours", f"{key}_ours", group), Column("paper", f"{key}_paper", group)]
    cols += [Column("Result", "finished"), Column("max c(y), all steps", "max_c_all"),
             Column("TMs", "n_tms"), Column("time to install (s)", "time_s"),
             Column("MPC solve median (ms)", "solve_ms_median"),
             Column("MPC solve p95 (ms)", "solve_ms_p95"),
             Column("solver failures", "solver_failures")]
    rows = []
    for prob, model, r in install_entries(a.install.metrics):
        paper_prob = PAPER_TABLE3.get(prob, {})
        has_paper = model in paper_prob
        paper = paper_prob.get(model)

        def c_cell(v: Any) -> Cell:
            f = _num(v)
            return cell(v, fixed, cls="viol" if f is not None and f > 0 else "",
                        title="positive: a constraint violation" if f is not None and f > 0
                        else "")

        row = [text(prob, cls="mono"),
               Cell(INSTALL_MODEL_LABELS.get(model, model), value=model)]
        for i, key in enumerate(("max_c_between", "final_c")):
            row.append(c_cell(r.get(key)))
            if not has_paper:
                row.append(Cell(MISSING, value="", cls="paper"))
            elif paper is None:
                row.append(Cell("did not finish", value="did not finish", cls="paper"))
            else:
                f = paper[i]
                row.append(Cell(f"{f:.3f}", value=f,
                                cls="paper viol" if f > 0 else "paper"))
        ok = bool(r.get("finished"))
        reason = str(r.get("reason", ""))
        row.append(Cell("installed" if ok else "did not finish", value=ok,
                        cls="" if ok else "dnf", title=reason))
        row.append(c_cell(r.get("max_c_all")))
        row += [cell(r.get("n_tms"), integer), cell(r.get("time_s"), lambda v: fixed(v, 1)),
                cell(r.get("solve_ms_median"), lambda v: fixed(v, 1)),
                cell(r.get("solve_ms_p95"), lambda v: fixed(v, 1)),
                cell(r.get("solver_failures"), integer)]
        rows.append(row)
    notes = ["c(y) = max over free terminals t and obstacles o of r_t,o − ‖p_t − p_o‖ (m); "
             "positive (red) is a violation. Between TMs: sampled at every SELECT; final: the "
             "last of those. Time to install is simulated time; solve times are wall time of "
             "the TM-MPC on this machine.",
             "Paper '—': a problem or model the paper did not run."]
    return Table("table-3", "Table III. Simulation problem constraint c(y) satisfaction", cols,
                 rows, notes)


# ----------------------------------------------------------------------------- SINDy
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
    cols = [Column("output", "output"), Column("C: input coefficient", "C_input"),
            Column("C: bilinear pair", "C_bilinear"),
            Column("C: pattern least squares (headline)", "C_pattern"),
            Column("C: projection of f_s on f_rb", "C_projection"),
            Column("R² of f_rb", "r2_f_rb")]
    rows = []
    for i, o in enumerate(s.outputs):
        t = i // 3
        label = f"{o} (held)" if held is not None and t == held else o
        row = [text(label, cls="mono")]
        for k in ("input", "bilinear", "pattern", "projection"):
            vals = est.get(k) or []
            row.append(cell(vals[i] if i < len(vals) else None, fixed,
                            cls="best" if k == "pattern" else ""))
        row.append(cell(r2[i] if i < len(r2) else None, fixed))
        rows.append(row)
    notes = ["f_s = C f_rb + f_res with diagonal C > 0 (paper eq. sindy_rb_residual). Three "
             "estimates from Ξ (input: the v_x / v_y / ω_z coefficient; bilinear: half the "
             "difference of the ω_z products; pattern: least squares of the row's rigid-body "
             "coefficients onto their ideal values) and, for comparison, the projection of "
             "the model's rates onto f_rb over the data. '—': undefined (no bilinear pair)."]
    return Table("table-sindy-c", "Rigid-body gains C (one per output)", cols, rows, notes)


__all__ = ["Cell", "Column", "PAPER_SINDY", "PAPER_TABLE1", "PAPER_TABLE2", "PAPER_TABLE3",
           "Table", "fixed", "sci", "sindy_c_estimates", "sindy_coefficients", "sindy_summary",
           "table1", "table2", "table3"]
