"""The paper's Tables I–III with our value beside the paper's in every cell. Pure: artifacts
in, :class:`~dlonid.report.cells.Table` out. The table model and the number formats are in
:mod:`dlonid.report.cells` (re-exported here, as the tables' users know them), the SINDy
tables in :mod:`dlonid.report.sindy_tables`.

Paper values come from :mod:`dlonid.paper` (the paper's Tables I–III and §III-C text).
"""

from __future__ import annotations

from typing import Any

from dlonid import paper as _paper
from dlonid.models import registry
from dlonid.report.artifacts import Artifacts, get, install_entries
from dlonid.report.cells import (
    MISSING,
    NA,
    NOT_RUN,
    Cell,
    Column,
    Table,
    cell,
    finite_number,
    fixed,
    general,
    integer,
    paper_cell,
    sci,
    text,
)

# ----------------------------------------------------------------------------- paper values
PAPER_TABLE1 = _paper.TABLE1  # rows: (parameters, translational m, rotational rad); None: N/A
PAPER_TABLE2 = _paper.TABLE2  # (trans mean, trans std, rot mean, rot std)
PAPER_TABLE3 = _paper.TABLE3  # (max c between TMs, final c); None: did not finish
#: Table II rows: registered models and their variants, in registry order.
MODEL_LABELS = registry.table_labels()
INSTALL_MODEL_LABELS = registry.labels()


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
    if "persistence" in m:
        notes.append(f"{MODEL_LABELS['persistence']}: no model, every free terminal predicted "
                     "where it was at the window's start (docs/methods.md#persistence): a "
                     "model predicts better than doing nothing only where its errors are "
                     "below this row's.")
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
             Column("solver failures", "solver_failures"),
             Column("planner", "planner"), Column("verdict", "verdict"),
             Column("stalls", "n_stalls"), Column("skips", "n_skips")]
    rows = []
    for prob, model, r in install_entries(a.install.metrics):
        paper_prob = PAPER_TABLE3.get(prob, {})
        has_paper = model in paper_prob
        paper = paper_prob.get(model)

        def c_cell(v: Any) -> Cell:
            f = finite_number(v)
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
        # the planner's columns (docs/methods.md#planners); runs made before them show "—"
        verdict = r.get("verdict")
        row += [text(str(r.get("planner", MISSING)), cls="mono"),
                Cell(str(verdict) if verdict else MISSING, value=verdict or "",
                     cls="" if ok or not verdict else "dnf", title=reason),
                cell(r.get("n_stalls"), integer), cell(r.get("n_skips"), integer)]
        rows.append(row)
    notes = ["c(y) = max over free terminals t and obstacles o of r_t,o − ‖p_t − p_o‖ (m); "
             "positive (red) is a violation. Between TMs: sampled at every SELECT; final: the "
             "last of those. Time to install is simulated time; solve times are wall time of "
             "the TM-MPC on this machine.",
             "Paper '—': a problem or model the paper did not run.",
             "Planner: paper is the paper's SELECT (Algorithm 1, stateless); stall_aware ends "
             "a TM whose held terminal stops following the command (a stall) and does not "
             "retry a terminal that failed from the same state; verdict 'infeasible order': "
             "every graspable terminal failed from the state the run ended in "
             "(docs/methods.md#planners)."]
    return Table("table-3", "Table III. Simulation problem constraint c(y) satisfaction", cols,
                 rows, notes)


__all__ = ["MISSING", "NA", "NOT_RUN", "Cell", "Column", "INSTALL_MODEL_LABELS", "MODEL_LABELS",
           "PAPER_TABLE1", "PAPER_TABLE2", "PAPER_TABLE3", "Table", "cell", "fixed", "general",
           "integer", "paper_cell", "sci", "table1", "table2", "table3", "text"]
