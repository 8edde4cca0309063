"""The robustness plots (matplotlib; the data come from :func:`dlonid.robustness.table.curves`):
success rate against the pose-noise level, with the 95 % Wilson interval, and the worst max
c(y) and violation rate against it. Each returns PNG bytes without metadata (deterministic).

A stage module: it draws with matplotlib itself rather than through the report's figure
helpers (the layering rule, docs/architecture.md#layering); the report embeds these plots.
"""

from __future__ import annotations

import io

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: every plot is drawn with matplotlib's defaults plus these, whatever another module (the
#: report's figures) set globally, so the bytes do not depend on what was imported before
STYLE = {"font.size": 8, "axes.titlesize": 9}


def _styled(draw):
    """``draw`` run inside matplotlib's default style with :data:`STYLE`."""
    def run(*args, **kwargs) -> bytes:
        with plt.style.context(["default", STYLE]):
            return draw(*args, **kwargs)
    run.__doc__, run.__name__ = draw.__doc__, draw.__name__
    return run


def png_bytes(fig, title: str) -> bytes:
    """``fig`` titled and laid out, as PNG bytes without metadata (deterministic); closed."""
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


def _labelled(ax, xlabel: str, ylabel: str) -> None:
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.grid(True, lw=0.3, alpha=0.5)


def _noise_axis(ax, curves: dict[str, dict[str, list[float]]]) -> None:
    """x in mm, with the angle noise of each level (mrad) as a second line of its tick."""
    first = next(iter(curves.values()))
    xs = np.asarray(first["pos_std_m"]) * 1e3
    ax.set_xticks(xs, [f"{p:g}\n{r * 1e3:g}" for p, r in zip(xs, first["rot_std_rad"],
                                                             strict=True)], fontsize=7)


@_styled
def success_png(curves: dict[str, dict[str, list[float]]], target_m: float) -> bytes:
    """Success rate (installed, max c(y) <= target) against the noise, one line per series."""
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=100)
    for label, c in curves.items():
        x = np.asarray(c["pos_std_m"]) * 1e3
        rate = np.asarray(c["success_rate"])
        err = np.vstack([rate - np.asarray(c["wilson_low"]),
                         np.asarray(c["wilson_high"]) - rate])
        ax.errorbar(x, rate, yerr=err, marker="o", ms=3, capsize=3, lw=1, label=label)
    ax.set_ylim(-0.05, 1.05)
    _noise_axis(ax, curves)
    _labelled(ax, "pose noise std: position, mm / angle, mrad",
              f"success rate (max c(y) ≤ +{target_m * 1e3:g} mm)")
    ax.legend(fontsize=6)
    return png_bytes(fig, "Success against pose noise (95 % Wilson intervals)")


@_styled
def violation_png(curves: dict[str, dict[str, list[float]]], target_m: float,
                  violation_m: float) -> bytes:
    """The worst max c(y) of each level (left) and the fraction of runs above the violation
    line (right) against the noise."""
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.6), dpi=100)
    for label, c in curves.items():
        x = np.asarray(c["pos_std_m"]) * 1e3
        a.plot(x, np.asarray(c["max_c_all_max"]) * 1e3, marker="o", ms=3, lw=1, label=label)
        b.plot(x, c["violation_rate"], marker="o", ms=3, lw=1, label=label)
    a.axhline(target_m * 1e3, color="g", lw=0.8, ls="--")
    a.axhline(violation_m * 1e3, color="r", lw=0.8, ls="--")
    b.set_ylim(-0.05, 1.05)
    for ax in (a, b):
        _noise_axis(ax, curves)
    _labelled(a, "pose noise std: position, mm / angle, mrad", "worst max c(y), mm")
    _labelled(b, "pose noise std: position, mm / angle, mrad",
              f"runs with c(y) > +{violation_m * 1e3:g} mm")
    a.legend(fontsize=6)
    return png_bytes(fig, "Clearance violation against pose noise (dashed: the target, "
                     "green; the violation line, red)")


__all__ = ["success_png", "violation_png"]
