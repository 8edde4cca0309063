"""Benchmark of fit-sindy: seconds per Optuna trial and for the whole paper-study fit.

Usage: OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_sindy.py [--dataset PATH]
       [--trials N] [--repeats R] [--no-stage]

Baseline (measured in the same run): a trial without the cache, i.e. pysindy's ``SINDy.fit`` of
plain ``STLSQ`` on all training rows. Rows: the one-off QR compression, a compressed trial of
each optimizer (median over a grid of (λ, T), including the trial's validation prediction),
the trial cost against the number of training trajectories, and the whole stage
(``fit_sindy``: tuning + pysindy refit + scoring + rigid body) with the study's budget.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dlonid.config import load_study  # noqa: E402
from dlonid.dataset import read_dataset  # noqa: E402
from dlonid.sindy.fit import fit_pysindy, fit_sindy, library_inputs, one_step_errors  # noqa: E402
from dlonid.sindy.library import polynomial_powers, theta  # noqa: E402
from dlonid.sindy.optimizer import CompressedProblem, make_optimizer  # noqa: E402

GRID = [(1e-3, 1e-3), (1e-2, 1e-2), (0.1, 0.05), (0.957, 0.108), (10.0, 0.01), (100.0, 0.1)]


def _time(f, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        f()
        out.append(time.perf_counter() - t0)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, default=ROOT / "data" / "paper" / "dataset.h5")
    ap.add_argument("--study", default="paper")
    ap.add_argument("--trials", type=int, help="stage budget [default: the study's]")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-stage", action="store_true", help="skip the whole-stage run")
    args = ap.parse_args()

    ds = read_dataset(args.dataset)
    tr, va = ds.subset("train"), ds.subset("validation")
    m = 3 * ds.n_terminals
    powers = polynomial_powers(m + 3, 2)
    print(f"dataset {args.dataset}: {tr.n_trajectories} training trajectories x {ds.n_steps} "
          f"samples = {tr.n_trajectories * ds.n_steps} rows, {powers.shape[0]} features, "
          f"{m} outputs; OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}")

    rows: list[tuple[str, float, str]] = []
    import pysindy as ps

    base = _time(lambda: fit_pysindy(tr, 2, ps.STLSQ(threshold=0.108, alpha=0.957,
                                                     unbias=False)), args.repeats)
    t_base = statistics.median(base)
    rows.append(("baseline: pysindy SINDy.fit, plain STLSQ, all rows", t_base, "1"))

    def build() -> CompressedProblem:
        Th = theta(library_inputs(tr), powers).reshape(-1, powers.shape[0])
        return CompressedProblem.from_arrays(Th, tr.ydot.reshape(-1, m))

    t_c = statistics.median(_time(build, args.repeats))
    rows.append(("cache: library + QR compression (once)", t_c, f"{t_base / t_c:.1f}"))
    problem = build()
    Theta_val = theta(library_inputs(va), powers)
    for kind in ("stlsq", "stlasso"):
        per = []
        for lam, T in GRID:
            def trial(lam=lam, T=T, kind=kind) -> None:
                Xi = problem.fit(make_optimizer(kind, lam, T))
                one_step_errors(va.y, Theta_val @ Xi, ds.dt, ds.n_terminals, ds.held_terminal)
            per.append(statistics.median(_time(trial, args.repeats)))
        t = statistics.median(per)
        rows.append((f"trial, cached, {kind} (median of {len(GRID)} (lam, T); "
                     f"range {min(per):.3f}-{max(per):.3f} s)", t, f"{t_base / t:.0f}"))
    for kind in ("stlsq", "stlasso"):
        t = statistics.median(_time(lambda kind=kind: fit_pysindy(
            tr, 2, make_optimizer(kind, 0.957, 0.108)), args.repeats))
        rows.append((f"pysindy SINDy.fit, {kind} (compressed fit), all rows", t,
                     f"{t_base / t:.1f}"))

    print(f"\n{'what':<78} {'median s':>10} {'speed-up':>9}")
    for what, t, ratio in rows:
        print(f"{what:<78} {t:>10.4f} {ratio:>9}")

    print("\ncost against the number of training trajectories (stlasso at the paper's lam, T)")
    print(f"{'n_traj':>7} {'rows':>8} {'compress s':>11} {'trial s':>9} {'pysindy fit s':>14}")
    for n in sorted({max(10, tr.n_trajectories // 4), tr.n_trajectories // 2,
                     tr.n_trajectories}):
        sub = tr.subset("train") if n == tr.n_trajectories else _first(tr, n)
        Th = theta(library_inputs(sub), powers).reshape(-1, powers.shape[0])
        tc = statistics.median(_time(lambda Th=Th, sub=sub: CompressedProblem.from_arrays(
            Th, sub.ydot.reshape(-1, m)), args.repeats))
        pb = CompressedProblem.from_arrays(Th, sub.ydot.reshape(-1, m))
        tt = statistics.median(_time(lambda pb=pb: pb.fit(make_optimizer("stlasso", 0.957,
                                                                         0.108)), args.repeats))
        tf = statistics.median(_time(lambda sub=sub: fit_pysindy(
            sub, 2, make_optimizer("stlasso", 0.957, 0.108)), 1))
        print(f"{n:>7} {n * ds.n_steps:>8} {tc:>11.3f} {tt:>9.3f} {tf:>14.3f}")

    if not args.no_stage:
        study = load_study(args.study, {"sindy.n_trials": args.trials})
        cfg = study.config.sindy
        for kind in ("stlasso", "stlsq"):
            c = cfg.model_copy(update={"optimizer": kind})
            t0 = time.perf_counter()
            r = fit_sindy(ds, c, study.config.seed, storage=None)
            wall = time.perf_counter() - t0
            mt = r.metrics
            print(f"\nwhole stage, {kind}, {mt['tuning']['n_trials']} trials: {wall:.1f} s "
                  f"({mt['tuning']['s_per_trial']:.4f} s/trial, final pysindy fit "
                  f"{mt['time_s']['final_fit']:.2f} s); lambda {mt['lambda']:.3g}, T "
                  f"{mt['threshold']:.3g}, {mt['n_terms']} terms, one-step "
                  f"{mt['one_step']['trans_err_m']:.3g} m / {mt['one_step']['rot_err_rad']:.3g}"
                  " rad (test)")


def _first(ds, n: int):
    from dataclasses import replace

    return replace(ds, y=ds.y[:n], ydot=ds.ydot[:n], u=ds.u[:n], split=ds.split[:n],
                   x=None if ds.x is None else ds.x[:n], traj_seed=None, trim_s=None)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
