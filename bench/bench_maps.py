"""`fit-maps` cost: seconds per epoch and per Optuna trial, the cost per trial, the whole fit.

1. Seconds per training epoch on the paper dataset's training split for a few network sizes and
   batch sizes (median of --repeats), as a ratio to the smallest network at the largest batch
   measured in the same run; then the same networks' L-BFGS epochs (``lbfgs_iters``
   iterations on every ``train_stride``-th sample, the paper study's settings).
2. Seconds per Optuna trial: a short study (--trials per network, --epochs per trial) through
   `fit_maps` in a temporary folder; median trial time per network and the stage's wall time.
3. Cost against trials: the paper study's fit grown in one folder to each of --scaling trials
   per network (a re-run resumes the study, so each step adds trials); the cumulative CPU and
   wall seconds, and the least-squares line cost = a + b * trials with its R^2.
4. The whole paper-study fit: with --full, `fit_maps` with the paper study's budget in a
   temporary folder; otherwise the wall time recorded by the last real run in
   data/STUDY/maps/metrics.json, if there is one.
5. With --compare: the study's fit against the baseline variant in the same run
   (BASELINE: the paper study's maps section before issue #15, AdamW with the plateau schedule
   and the median pruner, 20 trials per network of <= 150 epochs), both on --dataset with seed
   0, one after the other in this process: CPU seconds (the comparison on a loaded machine),
   wall seconds, the five Table I errors, their ratios (new / baseline; targets: CPU <= 0.4,
   every error <= 1), and the cost against trials (a least-squares line through each
   variant's cumulative trial CPU seconds). Written to bench/results/maps.json for the bench
   page (`dlonid report --bench`, bench/page.py).

--study names the study whose maps section parts 2-4 use (default paper, AdamW; paper_lbfgs is
the L-BFGS one). Run:
OPENBLAS_NUM_THREADS=1 .venv/bin/python bench/bench_maps.py [--full] [--scaling 2 4 8] [--json P]
OPENBLAS_NUM_THREADS=1 nice -n 5 .venv/bin/python bench/bench_maps.py --compare --only-compare
    [--against study --candidate train_stride=20 --candidate max_epochs=150]

With --against study, part 5 compares the study's own maps settings with a candidate (the same
settings changed by --candidate): is a cheaper setting's Table I as good, same seed, same run?
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import yaml  # noqa: E402
from pydantic import ValidationError  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dlonid.config import MapsConfig, load_study  # noqa: E402
from dlonid.dataset import read_dataset  # noqa: E402
from dlonid.maps.fit import fit_maps, prepare  # noqa: E402
from dlonid.maps.mlp import MLPRegressor, torch_runtime  # noqa: E402

SIZES = [((32,), 1024), ((64, 64), 1024), ((64, 64), 512), ((64, 64), 256),
         ((128, 128, 128), 512)]


def epoch_seconds(data, hidden, batch, repeats: int, stride: int = 1, **solver) -> float:
    q_tr, y_tr = data.rows(0, stride)
    q_va, y_va = data.rows(1)
    times = []
    with torch_runtime(1):
        for r in range(repeats):
            reg = MLPRegressor(hidden=hidden, batch_size=batch, max_epochs=2, patience=5, seed=r,
                               **solver)
            t0 = time.perf_counter()
            reg.fit(q_tr, y_tr, q_va, y_va)
            times.append((time.perf_counter() - t0) / reg.n_epochs_)
    return float(np.median(times))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dataset", type=Path, default=ROOT / "data" / "paper" / "dataset.h5")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--trials", type=int, default=4, help="trials per network in part 2")
    ap.add_argument("--epochs", type=int, default=20, help="max epochs per trial in part 2")
    ap.add_argument("--full", action="store_true", help="time the full paper-study fit")
    ap.add_argument("--study", default="paper", help="study whose maps section parts 2-4 use")
    ap.add_argument("--scaling", type=int, nargs="*", default=[],
                    help="trials per network to grow the fit to in part 3 (e.g. 2 4 8)")
    ap.add_argument("--json", type=Path)
    ap.add_argument("--compare", action="store_true",
                    help="part 5: the study's fit against BASELINE in the same run")
    ap.add_argument("--only-compare", action="store_true", help="skip parts 1-4")
    ap.add_argument("--compare-trials", type=int, default=None,
                    help="part 5 with at most this many trials per network in both variants "
                         "(a quick check of the script, not the measurement)")
    ap.add_argument("--against", choices=("issue15", "study"), default="issue15",
                    help="part 5's baseline: the pre-issue-15 AdamW study (BASELINE) or the "
                    "study's own maps settings")
    ap.add_argument("--candidate", action="append", default=[], metavar="KEY=VALUE",
                    help="part 5: change the study's maps setting KEY (dotted, below maps; "
                    "VALUE in YAML) in the second variant; repeatable")
    ap.add_argument("--results", type=Path, default=ROOT / "bench" / "results")
    args = ap.parse_args()
    overrides = {}
    for item in args.candidate:
        key, eq, value = item.partition("=")
        if not eq or not key:
            ap.error(f"--candidate wants KEY=VALUE, got {item!r}")
        overrides[key] = yaml.safe_load(value)
    ds = read_dataset(args.dataset)
    if args.compare:
        from _maps_compare import compare  # bench/ is on sys.path when run as a script

        try:
            compare(ds, args.study, args.results,
                    " ".join(["bench/bench_maps.py", *sys.argv[1:]]),
                    max_trials=args.compare_trials, against=args.against, overrides=overrides)
        except ValidationError as exc:
            ap.error(f"--candidate: {exc.errors()[0]['loc']}: {exc.errors()[0]['msg']}")
        if args.only_compare:
            return
    data = prepare(ds)
    out: dict = {"dataset": str(args.dataset), "train_samples": len(data.rows(0)[0])}

    print(f"1. seconds per epoch, {out['train_samples']} training samples, 1 thread")
    rows = []
    for hidden, batch in SIZES:
        rows.append({"hidden": list(hidden), "batch": batch,
                     "s_per_epoch": epoch_seconds(data, hidden, batch, args.repeats)})
    base = rows[0]["s_per_epoch"]
    print(f"{'hidden':>16} {'batch':>6} {'s/epoch':>8} {'ratio':>6}")
    for r in rows:
        r["ratio"] = r["s_per_epoch"] / base
        print(f"{str(r['hidden']):>16} {r['batch']:>6} {r['s_per_epoch']:8.3f} {r['ratio']:6.2f}")
    out["epochs"] = rows
    paper = load_study(args.study).config.maps
    out["study"] = args.study
    lb = {"solver": "lbfgs", "lbfgs_iters": paper.lbfgs_iters,
          "lbfgs_history": paper.lbfgs_history}
    print(f"\n   L-BFGS epochs ({paper.lbfgs_iters} iterations, every {paper.train_stride}-th "
          "training sample)")
    lrows = []
    for hidden, _ in SIZES[:2] + SIZES[-1:]:
        sec = epoch_seconds(data, hidden, 0, args.repeats, paper.train_stride, **lb)
        lrows.append({"hidden": list(hidden), "s_per_epoch": sec, "ratio": sec / base})
        print(f"{str(list(hidden)):>16} {'full':>6} {sec:8.3f} {sec / base:6.2f}")
    out["lbfgs_epochs"] = lrows

    short = MapsConfig.model_validate({**paper.model_dump(), "n_trials": args.trials,
                                       "max_epochs": args.epochs, "timeout_s": None})
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        res = fit_maps(ds, short, seed=0, maps_dir=Path(tmp))
        wall = time.perf_counter() - t0
    trial = {role: float(np.median(r.trial_seconds)) for role, r in res.tuning.items()}
    out["short_study"] = {"trials_per_network": args.trials, "max_epochs": args.epochs,
                          "median_trial_s": trial, "wall_s": wall}
    print(f"\n2. short study: {args.trials} trials per network, <= {args.epochs} epochs each")
    overhead = wall - sum(sum(r.trial_seconds) for r in res.tuning.values())
    out["short_study"]["overhead_s"] = overhead
    print(f"   median s/trial: h {trial['h']:.1f}, H {trial['H']:.1f}; stage wall {wall:.1f} s "
          f"(beyond the trials: {overhead:.1f} s)")

    if args.scaling:
        out["scaling"] = scaling(ds, paper, sorted(args.scaling))

    print(f"\n4. whole {args.study}-study fit ({paper.n_trials} trials per network, <= "
          f"{paper.max_epochs} epochs, timeout {paper.timeout_s} s)")
    if args.full:
        with tempfile.TemporaryDirectory() as tmp:
            t0 = time.perf_counter()
            res = fit_maps(ds, paper, seed=0, maps_dir=Path(tmp))
            full = {"wall_s": time.perf_counter() - t0, "source": "measured now",
                    "n_trials": res.metrics["n_trials"],
                    "median_trial_s": {k: float(np.median(r.trial_seconds))
                                       for k, r in res.tuning.items()}}
    else:
        path = ROOT / "data" / args.study / "maps" / "metrics.json"
        if path.exists():
            m = json.loads(path.read_text())
            # wall_time_s is the last invocation's (a resumed run's is short); the trials'
            # own durations add up over every session
            full = {"wall_s": m["wall_time_s"], "source": str(path), "n_trials": m["n_trials"],
                    "median_trial_s": {k: m[k]["trial_seconds_median"] for k in ("h", "H")},
                    "trials_total_s": sum(m[k]["tuning_seconds"] for k in ("h", "H"))}
        else:
            full = {"source": "not measured (run with --full or `dlonid fit-maps`)"}
    out["paper_fit"] = full
    if "wall_s" in full:
        print(f"   {full['wall_s']:.0f} s wall ({full['wall_s'] / 60:.1f} min), "
              f"{full['n_trials']} trials, median s/trial h {full['median_trial_s']['h']:.1f}, "
              f"H {full['median_trial_s']['H']:.1f}  [{full['source']}]")
        if "trials_total_s" in full:
            print(f"   trials' own time over all sessions: {full['trials_total_s']:.0f} s "
                  "(the wall time above is the last invocation's)")
    else:
        print(f"   {full['source']}")
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(out, indent=2) + "\n")


def scaling(ds, cfg: MapsConfig, steps: list[int]) -> dict:
    """Grow one study to each of ``steps`` trials per network; cumulative CPU and wall seconds
    per step and the least-squares line cost = a + b * trials (both networks' trials)."""
    print(f"\n3. cost against trials: {cfg.solver}, {steps} trials per network")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        c0, w0 = time.process_time(), time.perf_counter()
        for n in steps:
            step = MapsConfig.model_validate({**cfg.model_dump(), "n_trials": n,
                                              "timeout_s": None})
            fit_maps(ds, step, seed=0, maps_dir=Path(tmp))
            rows.append({"trials_per_network": n, "cpu_s": time.process_time() - c0,
                         "wall_s": time.perf_counter() - w0})
            print(f"   {n:3d} trials per network: {rows[-1]['cpu_s']:7.1f} s CPU, "
                  f"{rows[-1]['wall_s']:7.1f} s wall (cumulative)")
    fit = {}
    if len(rows) >= 2:
        n = np.array([r["trials_per_network"] for r in rows], float)
        for key in ("cpu_s", "wall_s"):
            c = np.array([r[key] for r in rows])
            b, a = np.polyfit(n, c, 1)
            r2 = 1 - ((c - (a + b * n)) ** 2).sum() / max(((c - c.mean()) ** 2).sum(), 1e-300)
            fit[key] = {"a": float(a), "b_per_trial": float(b), "r2": float(r2)}
            print(f"   {key}: {a:.1f} + {b:.2f} * trials per network (R^2 {r2:.3f})")
    return {"steps": rows, "fit": fit}


if __name__ == "__main__":
    main()
