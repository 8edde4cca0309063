"""Stiff-DLO behaviour of a DLON across bending stiffness and drag (how paper3 was chosen).

For each (EI, drag) pair applied to every branch of the DLON (branch stiffness ratios kept):
  settle_Ns_mm  worst free-terminal distance (mm) from the equilibrium (the rest shape, held
                terminal fixed) N s after random joint perturbations of +-0.15 rad
                (3 perturbations; dlonid.stiffness.check_stiff_dlo);
  transl_mm     deviation (mm) from rigid motion after 3 s of translation at 0.05 m/s;
  rot_dev_m/rad deviation from a rigid body after 3 s at w = 0.3 rad/s, v = 0.02 m/s.

Run: .venv/bin/python bench/scan_stiffness.py [--dlon paper3]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from dlonid.config import DlonConfig, SimConfig, load_dlon  # noqa: E402
from dlonid.errors import DivergenceError  # noqa: E402
from dlonid.se2 import compose, relative  # noqa: E402
from dlonid.sim.model import build_model  # noqa: E402
from dlonid.sim.simulator import DlonSim  # noqa: E402
from dlonid.stiffness import check_stiff_dlo  # noqa: E402

GRID = [(0.2, 0.5), (0.2, 5.0), (0.4, 5.0), (0.02, 10.0), (0.015, 10.0), (0.015, 15.0),
        (0.01, 15.0), (0.01, 20.0)]
SETTLE_S = (2, 4, 8, 16)


def _variant(base: DlonConfig, ei: float, drag: float) -> DlonConfig:
    d = base.model_dump()
    ref = max(b["bending_stiffness"] for b in d["branches"])
    for b in d["branches"]:
        b["bending_stiffness"] = ei * b["bending_stiffness"] / ref
    d["drag"] = {"linear": drag, "angular": drag}
    return DlonConfig.model_validate(d)


def scan_one(dlon: DlonConfig, sim_cfg: SimConfig) -> dict:
    st = check_stiff_dlo(dlon, sim_cfg, held=0, n_perturbations=3, settle_s=max(SETTLE_S),
                         hold_s=0.0, seed=0)
    if st.reason.startswith("diverged"):
        raise DivergenceError(st.reason)
    out: dict = {f"settle_{t}s_mm": 1e3 * st.deviation_at(t).max() for t in SETTLE_S}
    m = build_model(dlon, 1 / sim_cfg.rate_hz)
    rate = sim_cfg.rate_hz
    with DlonSim(m, sim_cfg) as sim:
        y0 = sim.reset(hold=0)
        sim.step(np.array([0.05, 0.0, 0.0]), 3 * rate)
        y = sim.observe()
        out["transl_mm"] = 1e3 * np.abs((y[1:, :2] - y0[1:, :2]) - (y[0, :2] - y0[0, :2])).max()
        y0 = sim.reset(hold=0)
        sim.step(np.array([0.02, 0.0, 0.3]), 3 * rate)
        y = sim.observe()
        rigid = compose(y[0], relative(y0[0], y0[1:]))
        out["rot_dev_m"] = np.hypot(*(y[1:, :2] - rigid[:, :2]).T).max()
        out["rot_dev_rad"] = np.abs(y[1:, 2] - rigid[:, 2]).max()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dlon", default="paper3")
    args = ap.parse_args()
    base, _ = load_dlon(args.dlon)
    sim_cfg = SimConfig()
    cols = [f"settle_{t}s_mm" for t in SETTLE_S] + ["transl_mm", "rot_dev_m", "rot_dev_rad"]
    print(f"{'EI N m^2':>8} {'drag':>5} " + " ".join(f"{c:>12}" for c in cols))
    for ei, drag in GRID:
        try:
            r = scan_one(_variant(base, ei, drag), sim_cfg)
            print(f"{ei:>8.3f} {drag:>5.1f} " + " ".join(f"{r[c]:>12.3f}" for c in cols))
        except DivergenceError:
            print(f"{ei:>8.3f} {drag:>5.1f}   diverged")


if __name__ == "__main__":
    main()
