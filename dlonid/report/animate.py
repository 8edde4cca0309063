"""Animations of installation runs as GIFs: the static scene is drawn once by matplotlib, the
moving DLON on each frame by Pillow (fast, and the same inputs give the same bytes).

Pillow writes no timestamps into a GIF; every frame is quantised to one palette taken from the
first frame (no dithering), so the output depends only on the pixels.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import to_rgb  # noqa: E402
from PIL import Image, ImageDraw  # noqa: E402

from dlonid.report.draw import square_corners, terminal_colour  # noqa: E402


@dataclass(frozen=True)
class Frames:
    """The moving part of an animation, already subsampled.

    t : (F,) s; y : (F, n_t, 3) terminal poses; held : (F,) held terminal or -1;
    mated : (F, n_t) bool; cables : (F, n_seg, 2, 2) cable segment end points (m) or None
    when the run did not record the DLON's shape; side : terminal cube side, m.
    """

    t: np.ndarray
    y: np.ndarray
    held: np.ndarray
    mated: np.ndarray
    side: float
    cables: np.ndarray | None = None


def frame_indices(n: int, max_frames: int) -> np.ndarray:
    """Evenly spaced sample indices, at most ``max_frames``, first and last included."""
    if n <= max_frames:
        return np.arange(n)
    return np.unique(np.round(np.linspace(0, n - 1, max_frames)).astype(int))


def _rgb(colour: str) -> tuple[int, int, int]:
    r, g, b = to_rgb(colour)
    return int(round(255 * r)), int(round(255 * g)), int(round(255 * b))


def gif_bytes(fig, ax, frames: Frames, frame_ms: int = 100, hold_last_ms: int = 1500,
              trail: tuple[np.ndarray, np.ndarray] | None = None) -> bytes:
    """Animate ``frames`` over the static figure ``fig`` (whose ``ax`` fixes the world-to-pixel
    map); ``trail`` = (t (n,) s, xy (n, n_t, 2) m), full-rate paths drawn up to each frame's
    time (default: the frames' own positions). Closes the figure."""
    fig.canvas.draw()
    bg = Image.frombuffer("RGBA", fig.canvas.get_width_height(),
                          bytes(fig.canvas.buffer_rgba()), "raw", "RGBA", 0, 1).convert("RGB")
    height = bg.size[1]
    to_px = ax.transData.transform
    plt.close(fig)

    def px(xy: np.ndarray) -> list[tuple[float, float]]:
        d = to_px(np.asarray(xy, dtype=float).reshape(-1, 2))
        return [(float(a), float(height - b)) for a, b in d]

    n_t = frames.y.shape[1]
    colours = [_rgb(terminal_colour(t)) for t in range(n_t)]
    trail_t, trail_xy = (frames.t, frames.y[..., :2]) if trail is None else trail
    images = []
    for f in range(frames.t.size):
        im = bg.copy()
        dr = ImageDraw.Draw(im)
        # Paths so far.
        upto = int(np.searchsorted(trail_t, frames.t[f], side="right"))
        for t in range(n_t):
            pts = trail_xy[:upto, t]
            pts = pts[np.isfinite(pts).all(axis=1)]
            if len(pts) > 1:
                dr.line(px(pts), fill=colours[t], width=1)
        if frames.cables is not None:
            for seg in frames.cables[f]:
                dr.line(px(seg), fill=(60, 60, 60), width=3)
        h = int(frames.held[f])
        for t in range(n_t):
            poly = px(square_corners(frames.y[f, t], frames.side))
            outline = (0, 0, 0) if t != h else (255, 0, 0)
            dr.polygon(poly, fill=colours[t], outline=outline,
                       width=3 if t == h else 1)
            if frames.mated[f, t]:
                cx, cy = px(frames.y[f, t, :2])[0]
                dr.ellipse([cx - 3, cy - 3, cx + 3, cy + 3], fill=(255, 255, 255))
        label = f"t = {frames.t[f]:6.1f} s   " + (f"holding t{h}" if h >= 0 else "released")
        mated = [str(t) for t in range(n_t) if frames.mated[f, t]]
        if mated:
            label += "   mated: " + ", ".join(f"t{m}" for m in mated)
        # Bottom-left, under the axes' tick labels' row, clear of the title.
        y0 = height - 16
        dr.rectangle([2, y0 - 1, 6 + 6 * len(label), y0 + 12], fill=(255, 255, 255))
        dr.text((4, y0), label, fill=(0, 0, 0))
        images.append(im)
    if not images:
        images = [bg]
    palette = images[0].quantize(colors=128, method=Image.Quantize.MEDIANCUT,
                                 dither=Image.Dither.NONE)
    quantised = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    durations = [frame_ms] * len(quantised)
    durations[-1] = hold_last_ms
    buf = io.BytesIO()
    quantised[0].save(buf, format="GIF", save_all=True, append_images=quantised[1:],
                      duration=durations, loop=0, optimize=False, disposal=1)
    return buf.getvalue()


__all__ = ["Frames", "frame_indices", "gif_bytes"]
