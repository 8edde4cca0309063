"""The report's figures: functions that take arrays and return matplotlib figures, and
:func:`png_bytes`, a deterministic in-memory PNG (no metadata, same figure -> same bytes)."""

from __future__ import annotations

import io
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from dlonid.models import registry  # noqa: E402
from dlonid.report.draw import (  # noqa: E402
    draw_dlon,
    draw_paths,
    draw_scene,
    draw_terminals,
    terminal_colour,
)
from dlonid.sim.model import DlonModel  # noqa: E402
from dlonid.sim.scene import Scene  # noqa: E402

plt.rcParams.update({"font.size": 8, "axes.titlesize": 9, "svg.hashsalt": "dlonid"})

#: name -> (colour, label) of every registered model and Table II variant, then the rows of
#: no registered model (eval-composite's open-loop SINDy f_s).
def _styles() -> dict[str, tuple[str, str]]:
    colours, short = registry.colours(), registry.labels()  # a model's short label, a
    return {k: (colours[k], short.get(k, v))                 # variant's Table II label
            for k, v in registry.table_labels().items()}


MODEL_STYLE = _styles()


def png_bytes(fig, dpi: int | None = None) -> bytes:
    """The figure as PNG bytes without metadata (deterministic), and close it."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None}, dpi=dpi)
    plt.close(fig)
    return buf.getvalue()


def _labelled(ax, xlabel: str, ylabel: str) -> None:
    """Axis labels and the light grid every figure's axes share."""
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, lw=0.3, alpha=0.5)


def _finished(fig, title: str = ""):
    """``fig`` with its title (if any) above all panels, laid out; returned."""
    if title:
        fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    return fig


def plot_window(recorded: np.ndarray, *others: np.ndarray | None,
                min_pad: tuple[float, float, float] = (0.02, 0.02, 0.05)
                ) -> np.ndarray:
    """(3, 2) y-limits per pose component: the recorded (and ``others``') range padded by half
    of it (at least ``min_pad``: m, m, rad), so a diverging prediction leaves the plot rather
    than squashing it."""
    data = [np.asarray(recorded, float)] + [np.asarray(o, float) for o in others
                                            if o is not None]
    allv = np.concatenate(data, axis=0)
    lo, hi = np.nanmin(allv, axis=0)[:3], np.nanmax(allv, axis=0)[:3]
    pad = np.maximum(0.5 * (hi - lo), np.asarray(min_pad))
    return np.column_stack([lo - pad, hi + pad])


def first_exit(t: np.ndarray, pred: np.ndarray, window: np.ndarray) -> float | None:
    """The first time (s) a prediction (K, 3) is outside ``window`` (3, 2) or non-finite."""
    pred = np.asarray(pred, float)
    with np.errstate(invalid="ignore"):
        out = ~np.isfinite(pred).all(axis=1) | ((pred < window[:, 0]) |
                                                 (pred > window[:, 1])).any(axis=1)
    k = np.flatnonzero(out)
    return float(t[k[0]]) if k.size else None


def trajectory_figure(t: np.ndarray, recorded: np.ndarray, reconstructed: np.ndarray | None,
                      t_pred: np.ndarray | None, predicted: np.ndarray | None,
                      title: str = ""):
    """Paper Fig. 2: one free terminal's pose [x, y, θ] against time.

    Parameters
    ----------
    t : (K,) s. recorded : (K, 3) the recorded pose (m, m, rad), solid.
    reconstructed : (K, 3) ĥ(Ĥ(y)), dashed, or None.
    t_pred, predicted : (K',) s and (K', 3), the SINDy open-loop rollout from the first
        sample, dotted (NaN after divergence), or None. The axes are limited to
        :func:`plot_window` of the recorded and reconstructed poses.
    """
    window = plot_window(recorded, reconstructed)
    fig, axes = plt.subplots(3, 1, figsize=(6.4, 5.2), dpi=110, sharex=True)
    for i, (ax, lab) in enumerate(zip(axes, ("x (m)", "y (m)", "θ (rad)"), strict=True)):
        ax.plot(t, recorded[:, i], "-", color="tab:blue", lw=1.6, label="recorded y")
        if reconstructed is not None:
            ax.plot(t, reconstructed[:, i], "--", color="tab:orange", lw=1.4,
                    label="ĥ(Ĥ(y))")
        if predicted is not None and t_pred is not None:
            with np.errstate(invalid="ignore"):
                p = np.where(np.abs(predicted[:, i]) < 1e6, predicted[:, i], np.nan)
            ax.plot(t_pred, p, ":", color="tab:green", lw=1.8, label="SINDy rollout f_s")
        ax.set_ylim(*window[i])
        ax.set_ylabel(lab)
        ax.grid(True, lw=0.3, alpha=0.5)
    axes[0].legend(loc="best", fontsize=7, ncol=3)
    axes[-1].set_xlabel("t (s)")
    if title:
        axes[0].set_title(title)
    fig.tight_layout()
    return fig


def gamma_sweep_figure(series: dict[tuple[str, str], tuple[np.ndarray, np.ndarray, np.ndarray]],
                       references: dict[tuple[str, str], tuple[float, float]],
                       chosen: float | None, title: str = ""):
    """Mean maximum errors of the composite models against γ, the γ-free models as horizontal
    lines, the chosen γ marked.

    Parameters
    ----------
    series : (model, split) -> (γ (G,), trans (G,) m, rot (G,) rad).
    references : (model, split) -> (trans m, rot rad), e.g. the rigid and least-squares models.
    chosen : the γ the stage chose, or None.
    Split ``test`` is drawn solid, any other split dashed.
    """
    fig, axes = plt.subplots(1, 2, figsize=(7.8, 3.2), dpi=110)
    for k, (ax, lab) in enumerate(zip(axes, ("mean max translational error (m)",
                                             "mean max rotational error (rad)"), strict=True)):
        for (model, split), (g, tr, ro) in series.items():
            order = np.argsort(g)
            colour, label = MODEL_STYLE.get(model, ("0.4", model))
            ax.plot(np.asarray(g)[order], np.asarray(tr if k == 0 else ro)[order],
                    "o-" if split == "test" else "o--", color=colour, ms=2.5, lw=1.1,
                    label=f"{label} ({split})")
        for (model, split), vals in references.items():
            colour, label = MODEL_STYLE.get(model, ("0.4", model))
            ax.axhline(vals[k], color=colour, ls="-" if split == "test" else "--", lw=0.9,
                       alpha=0.7, label=f"{label} ({split})")
        if chosen is not None:
            ax.axvline(chosen, color="tab:orange", lw=1.0, ls=":",
                       label=f"chosen γ = {chosen:g}")
        _labelled(ax, "γ", lab)
    axes[1].legend(fontsize=6, loc="best")
    return _finished(fig, title)


def error_horizon_figure(curves: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]],
                         title: str = ""):
    """Mean error against prediction time per model.

    Parameters
    ----------
    curves : model -> (t (S,) s, trans (S,) m, rot (S,) rad), the mean over windows of the
        per-step error.
    """
    fig, axes = plt.subplots(1, 2, figsize=(7.6, 3.0), dpi=110)
    for name, (t, tr, ro) in curves.items():
        colour, label = MODEL_STYLE.get(name, ("0.4", name))
        axes[0].plot(t, tr, color=colour, lw=1.3, label=label)
        axes[1].plot(t, ro, color=colour, lw=1.3, label=label)
    for ax, lab in zip(axes, ("mean translational error (m)", "mean rotational error (rad)"),
                       strict=True):
        _labelled(ax, "prediction time (s)", lab)
    axes[0].legend(fontsize=7, loc="upper left")
    return _finished(fig, title)


@dataclass(frozen=True)
class InstallPanel:
    """What one top view of an installation run shows.

    y : (n, n_t, 3) measured terminal poses at F_c; held : (n,) held terminal or -1.
    start_base, start_q : the DLON's junction pose and joint angles at the start.
    end_base, end_q : the same at the end, or None when the run did not record them (then
        the final terminal poses ``y[-1]`` are drawn without the cable).
    """

    title: str
    y: np.ndarray
    held: np.ndarray
    start_base: np.ndarray
    start_q: np.ndarray
    end_base: np.ndarray | None = None
    end_q: np.ndarray | None = None


def bounds(scene: Scene, points: np.ndarray, pad: float = 0.05
           ) -> tuple[float, float, float, float]:
    """Axis limits covering the workspace, every cylinder and ``points`` (..., 2), m."""
    xs = [np.asarray(points)[..., 0].ravel()]
    ys = [np.asarray(points)[..., 1].ravel()]
    if scene.workspace is not None:
        w = scene.workspace
        xs.append(np.array([w.x_min, w.x_max]))
        ys.append(np.array([w.y_min, w.y_max]))
    for c in scene.cylinders:
        xs.append(np.array([c.x - c.r, c.x + c.r]))
        ys.append(np.array([c.y - c.r, c.y + c.r]))
    x, y = np.concatenate(xs), np.concatenate(ys)
    x, y = x[np.isfinite(x)], y[np.isfinite(y)]
    return (float(x.min() - pad), float(x.max() + pad), float(y.min() - pad),
            float(y.max() + pad))


def install_axes(ax, scene: Scene, model: DlonModel, panel: InstallPanel,
                 r_clear: float | None, limits: tuple[float, float, float, float]) -> None:
    """Draw one run from above: scene, DLON at the start (faded) and at the end, paths."""
    draw_scene(ax, scene, r_clear=r_clear)
    draw_dlon(ax, model, panel.start_base, panel.start_q, alpha=0.3, labels=False)
    draw_paths(ax, panel.y, panel.held)
    if panel.end_base is not None and panel.end_q is not None:
        draw_dlon(ax, model, panel.end_base, panel.end_q)
    else:
        draw_terminals(ax, panel.y[-1], model.terminal_size)
    ax.set_xlim(limits[0], limits[1])
    ax.set_ylim(limits[2], limits[3])
    ax.set_aspect("equal")
    _labelled(ax, "x (m)", "y (m)")
    ax.set_title(panel.title)


def install_figure(scene: Scene, model: DlonModel, panels: list[InstallPanel],
                   r_clear: float | None = None, title: str = ""):
    """One problem from above, one panel per model run (paper Fig. 4)."""
    pts = np.concatenate([p.y[..., :2].reshape(-1, 2) for p in panels]) if panels \
        else np.zeros((1, 2))
    limits = bounds(scene, pts)
    n = max(1, len(panels))
    fig, axes = plt.subplots(1, n, figsize=(3.9 * n, 3.6), dpi=110, squeeze=False)
    for ax, panel in zip(axes[0], panels, strict=False):
        install_axes(ax, scene, model, panel, r_clear, limits)
    return _finished(fig, title)


def install_background(scene: Scene, model: DlonModel, base: np.ndarray, q: np.ndarray,
                       limits: tuple[float, float, float, float], r_clear: float | None = None,
                       title: str = ""):
    """The static part of an installation animation: the scene and the DLON at the start
    (faded), on fixed axes. Returns (figure, axes); the axes fix the world-to-pixel map."""
    fig, ax = plt.subplots(figsize=(4.6, 4.0), dpi=80)
    draw_scene(ax, scene, r_clear=r_clear)
    draw_dlon(ax, model, base, q, alpha=0.25, labels=False)
    ax.set_xlim(limits[0], limits[1])
    ax.set_ylim(limits[2], limits[3])
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=8)
    ax.tick_params(labelsize=6)
    fig.tight_layout()
    fig.subplots_adjust(bottom=0.13)  # room for the frame's time label
    return fig, ax


def install_c_figure(runs: dict[str, tuple[np.ndarray, np.ndarray]], title: str = ""):
    """c(y) over time per run: runs maps a model name (its colour and label) to
    (t (n,) s, c (n,) m)."""
    fig, ax = plt.subplots(figsize=(6.4, 2.4), dpi=110)
    for i, (model, (t, c)) in enumerate(runs.items()):
        cc = np.where(np.isfinite(c), c, np.nan)
        colour, label = MODEL_STYLE.get(model, (terminal_colour(i + 4), model))
        ax.plot(t, cc, lw=1.0, color=colour, label=label)
    ax.axhline(0.0, color="tab:red", lw=0.8, ls="--")
    _labelled(ax, "t (s)", "c(y) (m)")
    ax.legend(fontsize=7, loc="best")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return fig


__all__ = ["InstallPanel", "bounds", "error_horizon_figure", "first_exit",
           "gamma_sweep_figure", "install_axes", "install_background", "install_c_figure",
           "install_figure", "plot_window", "png_bytes", "trajectory_figure"]
