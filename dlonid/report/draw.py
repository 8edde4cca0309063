"""Top views of a DLON and its scene, as matplotlib figures and deterministic PNG files."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.patches import Circle as CirclePatch  # noqa: E402
from matplotlib.patches import Polygon, Rectangle  # noqa: E402

from dlonid.atomic import write_bytes
from dlonid.sim.model import DlonModel, forward_kinematics  # noqa: E402
from dlonid.sim.scene import Scene  # noqa: E402

TERMINAL_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple",
                    "tab:brown", "tab:pink", "tab:olive", "tab:cyan", "tab:gray")


def _colour(t: int) -> str:
    return TERMINAL_COLOURS[t % len(TERMINAL_COLOURS)]


def _square(x: float, y: float, th: float, side: float) -> np.ndarray:
    h = side / 2
    corners = np.array([[-h, -h], [h, -h], [h, h], [-h, h]])
    c, s = np.cos(th), np.sin(th)
    return corners @ np.array([[c, s], [-s, c]]) + np.array([x, y])


def draw_dlon(ax, model: DlonModel, base_pose: np.ndarray, q: np.ndarray | None = None, *,
              alpha: float = 1.0, labels: bool = True) -> None:
    """Draw the DLON from above: cable segments (soft leads thinner), junction, numbered
    terminals."""
    q = model.rest_q if q is None else q
    frames = forward_kinematics(model, np.asarray(base_pose, float), q)
    for ln, f in zip(model.links, frames, strict=True):
        if ln.kind == "segment":
            end = f[:2] + ln.length * np.array([np.cos(f[2]), np.sin(f[2])])
            # a soft lead (Branch.tip) is drawn thinner and lighter
            ax.plot([f[0], end[0]], [f[1], end[1]], color="0.6" if ln.lead else "0.25",
                    lw=1.4 if ln.lead else 2.5, alpha=alpha, solid_capstyle="round", zorder=3)
    for t, li in enumerate(model.terminal_links):
        x, y, th = frames[li]
        ax.add_patch(Polygon(_square(x, y, th, model.terminal_size), closed=True,
                             fc=_colour(t), ec="k", lw=0.8, alpha=alpha, zorder=4))
        if labels:
            ax.annotate(f"t{t}", (x, y), ha="center", va="center", fontsize=7, color="w",
                        zorder=5, weight="bold")
    ax.add_patch(CirclePatch(tuple(np.asarray(base_pose)[:2]), model.base_radius, fc="0.1",
                             alpha=alpha, zorder=4))


def draw_scene(ax, scene: Scene, *, r_clear: float | None = None) -> None:
    """Workspace (yellow), obstacles (grey), receptacles (terminal colours) and goals.

    ``r_clear`` (r_t + r_eps) draws each circle's clearance ring, the constraint boundary."""
    w = scene.workspace
    if w is not None:
        ax.add_patch(Rectangle((w.x_min, w.y_min), w.x_max - w.x_min, w.y_max - w.y_min,
                               fc="#fff6c0", ec="#c8a800", lw=1.0, zorder=0))
    for o in scene.obstacles:
        ax.add_patch(CirclePatch((o.x, o.y), o.r, fc="0.75", ec="0.3", zorder=2))
        if r_clear:
            ax.add_patch(CirclePatch((o.x, o.y), o.r + r_clear, fill=False, ls=":", ec="0.5",
                                     zorder=1))
    for r in scene.receptacles:
        c = r.circle
        ax.add_patch(CirclePatch((c.x, c.y), c.r, fc=_colour(r.terminal), ec="k", alpha=0.6,
                                 zorder=2))
        if r_clear:
            ax.add_patch(CirclePatch((c.x, c.y), c.r + r_clear, fill=False, ls=":",
                                     ec=_colour(r.terminal), zorder=1))
        gx, gy, gth = r.goal
        ax.add_patch(Polygon(_square(gx, gy, gth, 0.045), closed=True, fill=False,
                             ec=_colour(r.terminal), ls="--", lw=1.2, zorder=2))


def top_view(model: DlonModel, base_pose: np.ndarray, q: np.ndarray | None = None,
             scene: Scene | None = None, title: str = "", r_clear: float | None = None):
    """A figure of the DLON (and scene) from above, axes in metres."""
    fig, ax = plt.subplots(figsize=(6, 5), dpi=110)
    if scene is not None:
        draw_scene(ax, scene, r_clear=r_clear)
    draw_dlon(ax, model, base_pose, q)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.margins(0.08)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.3, alpha=0.5)
    if title:
        ax.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


def save_png(fig, path: Path) -> None:
    """Save a figure as PNG without metadata (same figure, same bytes), atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    write_bytes(path, buf.getvalue())


# ----------------------------------------------------------------------------- report additions
def terminal_colour(t: int) -> str:
    """The colour of terminal ``t`` in every figure (and its receptacle's)."""
    return _colour(t)


def square_corners(pose: np.ndarray, side: float) -> np.ndarray:
    """(4, 2) corners of a square of ``side`` (m) centred at pose [x, y, theta]."""
    x, y, th = np.asarray(pose, dtype=float)[:3]
    return _square(x, y, th, side)


def cable_segments(model: DlonModel, base_pose: np.ndarray, q: np.ndarray) -> np.ndarray:
    """(n_segments, 2, 2) start and end points (m) of the DLON's cable segments."""
    frames = forward_kinematics(model, np.asarray(base_pose, float), np.asarray(q, float))
    out = []
    for ln, f in zip(model.links, frames, strict=True):
        if ln.kind == "segment":
            out.append([f[:2], f[:2] + ln.length * np.array([np.cos(f[2]), np.sin(f[2])])])
    return np.asarray(out, dtype=float).reshape(-1, 2, 2)


def draw_terminals(ax, poses: np.ndarray, side: float, *, alpha: float = 1.0,
                   labels: bool = True, held: int | None = None) -> None:
    """Terminal squares at ``poses`` (n_t, 3) (a DLON whose cable shape is not known)."""
    for t, pose in enumerate(np.asarray(poses, dtype=float)):
        ax.add_patch(Polygon(square_corners(pose, side), closed=True, fc=_colour(t),
                             ec="k", lw=2.0 if t == held else 0.8, alpha=alpha, zorder=4))
        if labels:
            ax.annotate(f"t{t}", (pose[0], pose[1]), ha="center", va="center", fontsize=7,
                        color="w", zorder=5, weight="bold")


def draw_paths(ax, y: np.ndarray, held: np.ndarray | None = None) -> None:
    """Terminal paths from above: y (n, n_t, 3); with ``held`` (n,), the samples where a
    terminal is held are drawn thicker."""
    y = np.asarray(y, dtype=float)
    for t in range(y.shape[1]):
        ax.plot(y[:, t, 0], y[:, t, 1], color=_colour(t), lw=0.8, alpha=0.8, zorder=3)
        if held is not None:
            xy = np.where((np.asarray(held) == t)[:, None], y[:, t, :2], np.nan)
            ax.plot(xy[:, 0], xy[:, 1], color=_colour(t), lw=2.2, alpha=0.9, zorder=3)
