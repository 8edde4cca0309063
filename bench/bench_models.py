"""Per-step cost of the output-dynamics models as the MPC uses them, and the eval-composite stage.

Run: OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_models.py
Baseline (same run): one bare ``np.linalg.lstsq`` on an (N_e, 3) window, the least work a
least-squares refit can do; each row gives its median and the ratio to that baseline.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402


def median_us(fn, repeat: int = 2000) -> float:
    for _ in range(50):
        fn()
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return 1e6 * float(np.median(ts))


def main() -> None:
    import casadi as ca

    from dlonid.models import B_rb, B_rb_casadi, CompositeModel

    rng = np.random.default_rng(0)
    rows = []
    for n_t in (3, 6):
        d = 3 * n_t
        U, Yd = rng.uniform(-1, 1, (30, 3)), rng.normal(size=(30, d))
        y, Yb = rng.normal(size=d), rng.normal(size=(150, d))
        base = median_us(lambda U=U, Yd=Yd: np.linalg.lstsq(U, Yd, rcond=1e-3))
        m = CompositeModel(n_t, 0, gamma=0.95, N_e=30)
        for k in range(30):
            m.update(Yd[k], U[k], None)

        def step(m=m, Yd=Yd, U=U, y=y):  # one MPC step: new sample, then the model at y
            m.update(Yd[0], U[0], None)
            return m.B(y)

        s = ca.SX.sym("y", d)
        f = ca.Function("B", [s], [B_rb_casadi(s, 0)])
        cases = {
            "lstsq (N_e=30) baseline": base,
            "B_rb numpy, one y": median_us(lambda y=y: B_rb(y, 0)),
            "B_rb numpy, 150 y batched": median_us(lambda Yb=Yb: B_rb(Yb, 0)),
            "B_rb casadi Function eval": median_us(lambda f=f, y=y: f(y)),
            "composite update + B(y)": median_us(step),
        }
        for name, us in cases.items():
            rows.append((n_t, name, us, us / base))
    print(f"{'n_t':>3}  {'case':<28} {'median us':>10} {'x baseline':>10}")
    for n_t, name, us, r in rows:
        print(f"{n_t:>3}  {name:<28} {us:>10.1f} {r:>10.2f}")

    path = Path("data/paper/dataset.h5")
    if path.exists():
        from dlonid.config import load_study
        from dlonid.dataset import read_dataset
        from dlonid.evaluate.composite import evaluate_composite

        ds, cfg = read_dataset(path), load_study("paper").config.composite
        ts = []
        for _ in range(3):
            t0 = time.perf_counter()
            evaluate_composite(ds, cfg)
            ts.append(time.perf_counter() - t0)
        print(f"\neval-composite on {path} ({ds.n_trajectories} trajectories, "
              f"{len(cfg.gamma_grid)} gammas x 2 forms x 2 splits): median {np.median(ts):.2f} s")


if __name__ == "__main__":
    main()
