"""Assemble the report: artifacts -> sections of tables and figures -> one HTML page + CSVs.

:func:`build_report` reads the work directory (:mod:`dlonid.report.artifacts`) and computes
every table and figure; :func:`write_report` renders the page (jinja2, autoescaped) and writes
it and one CSV per table, each atomically. The same artifacts give the same bytes: nothing here
reads a clock, ids are fixed, PNGs carry no metadata and GIFs no timestamps.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from dlonid.atomic import write_bytes, write_csv
from dlonid.paths import check_final_paths
from dlonid.report import cells as C
from dlonid.report import sindy_tables, tables
from dlonid.report.artifacts import Artifacts, get, json_dict, load_artifacts
from dlonid.report.bench import bench_section
from dlonid.report.benchmark import benchmark_section, find_benchmarks
from dlonid.report.install import install_section
from dlonid.report.page import Figure, Report, Section, Text, stage_section
from dlonid.report.page import stage_command as _cmd
from dlonid.report.regime import protocol_line, regime_section
from dlonid.report.robustness import find_sweeps, robustness_section
from dlonid.stamps import STAGES, config_part, normalise_resolved, recorded_config

log = logging.getLogger("dlonid")


# ----------------------------------------------------------------------------- helpers
def _sindy_frame_rollout(a: Artifacts, index: int, terminal: int
                         ) -> tuple[np.ndarray, np.ndarray] | None:
    """SINDy's open-loop rollout of dataset trajectory ``index`` for ``terminal``: from
    rollout.csv when fit-sindy rolled out that trajectory, else with the saved model
    (:meth:`SindyModel.rollout`, no re-fit) on the dataset's recorded y_0 and u."""
    s = a.sindy
    if s is None:
        return None
    names = s.metrics.get("output_names") or s.outputs
    cols = [f"{c}{terminal}" for c in ("x", "y", "theta")]
    if get(s.metrics, "rollout.trajectory") == index and s.rollout is not None \
            and all(f"{c}_pred" in s.rollout for c in cols):
        return s.rollout["t"], np.column_stack([s.rollout[f"{c}_pred"] for c in cols])
    if a.collect is None or a.collect.dataset is None:
        return None
    from dlonid.sindy import load_model

    ds = a.collect.dataset
    model = load_model(s.dir)
    if tuple(model.output_names) != tuple(ds.output_names) or not 0 <= index < \
            ds.n_trajectories:
        log.warning("report: the SINDy model does not fit the dataset; no rollout drawn")
        return None
    k = int(get(s.metrics, "rollout.n_samples") or ds.n_steps)
    k = max(2, min(k, ds.n_steps))
    pred = model.rollout(ds.y[index, 0], ds.u[index, :k])
    j = [list(names).index(c) for c in cols] if all(c in names for c in cols) else \
        [3 * terminal, 3 * terminal + 1, 3 * terminal + 2]
    return np.asarray(ds.t[:k], float), pred[:, j]


def trajectory_section(a: Artifacts, study: str, wd: str | None) -> Section:
    from dlonid.report.figures import first_exit, plot_window, png_bytes, trajectory_figure

    sec = stage_section("trajectory", "Trajectory of one free terminal (paper Fig. 2)",
                        a.maps is not None or a.sindy is not None, ["fit-maps", "fit-sindy"],
                        study, wd)
    if sec.commands:
        return sec
    if a.maps is not None and a.maps.trajectory is not None:
        tr = a.maps.trajectory
        index = int(get(a.maps.metrics, "trajectory.dataset_index", -1))
        terminal = int(get(a.maps.metrics, "trajectory.terminal", 1))
        t = tr["t"]
        rec = np.column_stack([tr["x"], tr["y"], tr["theta"]])
        recon = np.column_stack([tr["x_hH"], tr["y_hH"], tr["theta_hH"]]) \
            if "x_hH" in tr else None
        roll = _sindy_frame_rollout(a, index, terminal)
        src = "fit-maps' representative test trajectory (median ĥ(Ĥ(y)) error)"
    elif a.sindy is None or a.sindy.rollout is None:
        sec.notes.append("Not drawn: maps/trajectory.csv and sindy/rollout.csv are missing; "
                         f"re-run `{_cmd('fit-maps', study, wd)}`.")
        return sec
    else:
        s, ro = a.sindy, a.sindy.rollout
        index = int(get(s.metrics, "rollout.trajectory", -1))
        free = get(s.metrics, "rigid_body.free_terminals") or [1]
        terminal = int(free[0])
        t = ro["t"]
        rec = np.column_stack([ro[f"{c}{terminal}"] for c in ("x", "y", "theta")])
        recon, roll = None, _sindy_frame_rollout(a, index, terminal)
        src = "fit-sindy's rollout trajectory"
        sec.notes.append("ĥ(Ĥ(y)) is missing: not run yet: `"
                         + _cmd("fit-maps", study, wd) + "`")
    if a.sindy is None:
        sec.notes.append("The SINDy rollout is missing: not run yet: `"
                         + _cmd("fit-sindy", study, wd) + "`")
    fig = trajectory_figure(t, rec, recon, roll[0] if roll else None,
                            roll[1] if roll else None,
                            title=f"dataset trajectory {index}, terminal t{terminal}")
    caption = (f"Pose ρ = [x, y, θ] of free terminal t{terminal} on test trajectory {index} "
               f"({src}): recorded (solid), ĥ(Ĥ(y)) (dashed), SINDy open-loop rollout from "
               "the first sample with the recorded u (dotted).")
    if a.sindy is not None and roll is not None:
        if get(a.sindy.metrics, "rollout.trajectory") != index:
            caption += (" fit-sindy rolled out another trajectory; this rollout is the saved "
                        "model's on this one.")
        gone = first_exit(roll[0], roll[1], plot_window(rec, recon))
        if gone is not None:
            caption += f" The rollout leaves the plotted range at {gone:.2f} s (diverges)."
    sec.blocks.append(Figure("fig-trajectory", caption, "image/png", png_bytes(fig),
                             alt="trajectory figure"))
    return sec


def sindy_section(a: Artifacts, study: str, wd: str | None) -> Section:
    sec = stage_section("sindy", "SINDy output dynamics and the rigid-body term (paper §III-C)",
                        a.sindy is not None, ["fit-sindy"], study, wd)
    if a.sindy is None:
        return sec
    if (line := protocol_line(a)) is not None:
        sec.intro.append(line + " The gains C: below and in the regime section.")
    sec.blocks += [sindy_tables.sindy_summary(a.sindy), sindy_tables.sindy_c_estimates(a.sindy)]
    if a.sindy.features:
        sec.blocks.append(sindy_tables.sindy_coefficients(a.sindy))
    if a.sindy.equations:
        sec.blocks.append(Text(a.sindy.equations, pre=True, title="equations.txt"))
    return sec


def composite_section(a: Artifacts, study: str, wd: str | None) -> Section:
    from dlonid.report.figures import error_horizon_figure, gamma_sweep_figure, png_bytes

    sec = stage_section("composite", "Output-dynamics models open loop (paper §IV-B, Table II)",
                        a.composite is not None, ["eval-composite"], study, wd)
    if a.composite is None:
        return sec
    m = a.composite.metrics
    sec.blocks.append(tables.table2(a))
    sw = a.composite.gamma_sweep
    if sw is not None and "gamma" in sw:
        series, refs = {}, {}
        for split in dict.fromkeys(str(s) for s in sw["split"]):
            for model in dict.fromkeys(str(x) for x in sw["model"]):
                sel = (sw["split"] == split) & (sw["model"] == model)
                g = np.asarray(sw["gamma"], float)[sel]
                tr = np.asarray(sw["trans_mean_m"], float)[sel]
                ro = np.asarray(sw["rot_mean_rad"], float)[sel]
                if not sel.any():
                    continue
                if np.isfinite(g).all():
                    series[(model, split)] = (g, tr, ro)
                else:
                    refs[(model, split)] = (float(tr[0]), float(ro[0]))
        fig = gamma_sweep_figure(series, refs, m.get("gamma"),
                                 title=f"γ sweep (chosen by {m.get('gamma_rule', '?')})")
        sec.blocks.append(Figure(
            "fig-gamma-sweep", "Mean (over windows) maximum prediction error of the composite "
            "models against γ (α = γ^N_e over the window), on the validation and test "
            "windows; the γ-free rigid and least-squares models as horizontal lines.",
            "image/png", png_bytes(fig), alt="gamma sweep"))
    ev = a.composite.error_vs_time
    if ev is not None and "t_s" in ev:
        curves = {}
        for model in dict.fromkeys(str(x) for x in ev["model"]):
            sel = ev["model"] == model
            curves[model] = (np.asarray(ev["t_s"], float)[sel],
                             np.asarray(ev["trans_mean_m"], float)[sel],
                             np.asarray(ev["rot_mean_rad"], float)[sel])
        fig = error_horizon_figure(curves, title="error against prediction horizon (test)")
        sec.blocks.append(Figure(
            "fig-error-horizon", "Mean over the test windows of each model's error at each "
            "step of the open-loop prediction (worst free terminal per step).", "image/png",
            png_bytes(fig), alt="error against horizon"))
    return sec


def collect_section(a: Artifacts, study: str, wd: str | None) -> Section:
    sec = stage_section("dataset", "Dataset (paper §III-A)", a.collect is not None,
                        ["collect"], study, wd)
    if a.collect is None:
        return sec
    ds = a.collect.dataset
    counts = a.collect.summary.get("split_counts") or [int((ds.split == i).sum())
                                                       for i in range(3)]
    sec.intro.append(
        f"{ds.n_trajectories} trajectories × {ds.n_steps} samples at {ds.sample_rate_hz:g} Hz "
        f"({ds.n_steps / ds.sample_rate_hz:.1f} s each); {ds.n_terminals} terminals, terminal "
        f"{ds.held_terminal} held; split train / validation / test = "
        f"{' / '.join(str(c) for c in counts)} trajectories.")
    if (line := imported_line(ds.attrs)) is not None:
        sec.intro.append(line)
    return sec


def imported_line(attrs: dict[str, Any]) -> str | None:
    """The sentence saying a dataset was imported from a measured log (``dlonid import``) and
    from which file, or None for a simulated one."""
    if not attrs.get("imported"):
        return None
    c = json_dict(attrs.get("import_counts")) or {}
    return (f"Measured data, not simulated: imported by dlonid import from "
            f"{attrs.get('source', '?')} (SHA-256 {attrs.get('source_sha256', '?')}); "
            f"{c.get('rows', '?')} rows, {c.get('nan_rows', '?')} with missing poses, "
            f"{c.get('gaps_bridged', '?')} gaps bridged, {c.get('gaps_split', '?')} split; "
            f"u {attrs.get('u_source', '?')}. There is no state: fit-maps and run-install do "
            "not apply.")


# ----------------------------------------------------------------------------- provenance
def _prov(a: Artifacts, name: str) -> dict[str, Any] | None:
    if name == "collect":
        if a.collect is None:
            return None
        p = dict(a.collect.attrs)
        p["wall_time_s"] = a.collect.summary.get("wall_time_s")
        return p
    art = {"fit-maps": a.maps, "fit-sindy": a.sindy, "eval-composite": a.composite,
           "run-install": a.install}[name]
    if art is None:
        return None
    p = dict(art.metrics.get("provenance") or {})
    wall = {"fit-maps": art.metrics.get("wall_time_s"),
            "fit-sindy": get(art.metrics, "time_s.total")}.get(name, p.get("wall_time_s"))
    p["wall_time_s"] = wall
    return p


def _part_sha(resolved: dict[str, Any], name: str, study_dir: Path | None) -> str:
    """The stage's config-part hash; for run-install without the problem files, which its
    artifacts do not record (they record each run's problem, not the DLON file behind it)."""
    from dlonid.config import config_sha256

    part = config_part(resolved, name, study_dir)
    if name == "run-install":
        part = {k: v for k, v in part.items() if k != "problems"}
    return config_sha256(part)


def provenance_section(a: Artifacts, current: dict[str, Any] | None, study_dir: Path | None,
                       study: str, wd: str | None) -> Section:
    sec = Section("provenance", "Provenance")
    if a.collect is not None and (line := imported_line(a.collect.attrs)) is not None:
        sec.intro.append(line)
    cols = [C.Column(x, k) for x, k in (
        ("stage", "stage"), ("status", "status"), ("created (UTC)", "created_utc"),
        ("dlonid", "dlonid_version"), ("git commit", "git_commit"), ("seed", "seed"),
        ("config SHA-256", "config_sha256"), ("stage-config SHA-256", "part_sha256"),
        ("matches the study file", "part_matches"), ("wall time (s)", "wall_time_s"))]
    rows, versions = [], {}
    for s in STAGES:
        p = _prov(a, s.name)
        if p is None:
            rows.append([C.text(s.name, "mono"), C.Cell("not run yet", cls="notrun"),
                         *[C.Cell(C.MISSING, value="") for _ in range(8)]])
            continue
        rec = recorded_config(a.workdir, s.name)
        norm = normalise_resolved(rec) if rec else None
        part = _part_sha(norm, s.name, study_dir) if norm else ""
        if not part or current is None:
            match = C.MISSING
        else:
            match = "yes" if part == _part_sha(current, s.name, study_dir) else "no: re-run it"
        if (pv := json_dict(p.get("package_versions"))) is not None:
            versions[s.name] = pv
        sha = str(p.get("config_sha256", ""))
        rows.append([
            C.text(s.name, "mono"), C.Cell("ran"), C.Cell(str(p.get("created_utc", C.MISSING))),
            C.Cell(str(p.get("dlonid_version", C.MISSING))),
            C.Cell(str(p.get("git_commit", "")) or C.MISSING, cls="mono"),
            C.Cell(str(p.get("seed", C.MISSING))),
            C.Cell(sha[:12] or C.MISSING, value=sha, cls="mono", title=sha),
            C.Cell(part[:12] or C.MISSING, value=part, cls="mono", title=part),
            C.Cell(match, cls="dnf" if match.startswith("no") else ""),
            C.cell(p.get("wall_time_s"), lambda v: C.fixed(v, 1))])
    sec.blocks.append(C.Table("table-provenance", "Stages and their provenance", cols, rows, [
        "Config SHA-256: of the resolved study the artifact records. Stage-config SHA-256: of "
        "the part of it that stage reads (what the Make stamps key on; for run-install without "
        "the problem files, which each run file records as its problem config); 'matches' "
        "compares it with the study file as it is now. Wall time: of the stage's last run."]))
    pkgs = sorted({k for v in versions.values() for k in v})
    if pkgs:
        cols = [C.Column("package", "package")] + [C.Column(s, s) for s in versions]
        rows = [[C.text(k, "mono")] + [C.Cell(str(versions[s].get(k, C.MISSING)))
                                       for s in versions] for k in pkgs]
        sec.blocks.append(C.Table("table-packages", "Package versions per stage", cols, rows))
    return sec


# ----------------------------------------------------------------------------- report
def build_report(workdir: Path, study_name: str, description: str = "",
                 current: dict[str, Any] | None = None, study_dir: Path | None = None,
                 workdir_option: str | None = None, gifs: bool = True,
                 title: str | None = None, bench: list[dict] | None = None) -> Report:
    """Read ``workdir``'s artifacts and compute the whole report (no files written).

    Parameters
    ----------
    workdir : the study's work directory (dataset.h5, maps/, sindy/, composite/, install/).
    study_name : the study as given to --study (in the "not run yet" commands).
    current : the study file's resolved config now (:meth:`Study.resolved`), to say in the
        provenance table whether each stage's output is up to date with it.
    study_dir : resolves problem paths relative to the study file.
    workdir_option : the ``--workdir`` given (repeated in the commands), or None.
    gifs : animate the installation runs.
    title : the study's name for the title (default ``study_name``).
    bench : benchmark results (:func:`dlonid.report.bench.load_results`); a section when any.
    """
    a = load_artifacts(Path(workdir), study_name, workdir_option)
    wd = workdir_option
    sections = [collect_section(a, study_name, wd)]
    t1 = Section("table-1", "Table I: output map, its inverse and the SINDy model "
                 "(paper §III-B, §III-C)")
    if a.maps is None and a.sindy is None:
        t1.commands = [_cmd("fit-maps", study_name, wd), _cmd("fit-sindy", study_name, wd)]
    else:
        t1.blocks.append(tables.table1(a))
        for stage, art in (("fit-maps", a.maps), ("fit-sindy", a.sindy)):
            if art is None:
                t1.notes.append(f"Rows of {stage}: not run yet: `{_cmd(stage, study_name, wd)}`")
    sections += [t1, trajectory_section(a, study_name, wd), sindy_section(a, study_name, wd),
                 regime_section(a, study_name, wd),
                 composite_section(a, study_name, wd),
                 install_section(a, study_name, wd, study_dir, gifs=gifs)]
    if bench:
        sections.append(bench_section(bench))
    suite_runs = benchmark_section(find_benchmarks(Path(workdir), title or study_name))
    sections += [suite_runs] if suite_runs is not None else []
    sweeps = robustness_section(find_sweeps(Path(workdir), title or study_name))
    sections += [sweeps] if sweeps is not None else []
    sections.append(provenance_section(a, current, study_dir, study_name, wd))
    stages = []
    for s in STAGES:
        ran = {"collect": a.collect, "fit-maps": a.maps, "fit-sindy": a.sindy,
               "eval-composite": a.composite, "run-install": a.install}[s.name] is not None
        stages.append({"name": s.name, "status": "ran" if ran else "not run yet",
                       "command": _cmd(s.command, study_name, wd)})
    return Report(study=title or study_name, description=description, workdir=str(wd or ""),
                  sections=sections, stages=stages)


def render_html(report: Report) -> str:
    """The page's HTML (jinja2 with autoescaping)."""
    import jinja2

    env = jinja2.Environment(loader=jinja2.PackageLoader("dlonid.report", "templates"),
                             autoescape=True, trim_blocks=True, lstrip_blocks=True,
                             keep_trailing_newline=True, undefined=jinja2.StrictUndefined)
    env.tests["instanceof_table"] = lambda b: isinstance(b, C.Table)
    env.tests["instanceof_figure"] = lambda b: isinstance(b, Figure)
    return env.get_template("index.html.j2").render(report=report)


def write_report(report: Report, out: Path) -> list[Path]:
    """Write every table as ``<table id>.csv`` beside ``out``, then the page ``out`` (last, so
    its presence means the CSVs are there). CSVs of tables no longer in the report are
    removed. Returns the paths written."""
    out = Path(out)
    check_final_paths([*(out.parent / f"{t.id}.csv" for t in report.tables), out])
    written = []
    names = set()
    for t in report.tables:
        p = out.parent / f"{t.id}.csv"
        write_csv(p, t.frame())
        names.add(p.name)
        written.append(p)
    for stale in out.parent.glob("table-*.csv"):
        if stale.name not in names:
            stale.unlink()
    write_bytes(out, render_html(report).encode("utf-8"))
    written.append(out)
    return written


__all__ = ["Figure", "Report", "Section", "Text", "build_report", "render_html",
           "write_report"]
