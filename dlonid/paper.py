"""The paper's published values, in one place: every stage and the report that sets our numbers
beside the paper's imports them from here. Each constant names the table or paragraph of the
paper it is copied from (the paper's LaTeX source: its ``\\label`` names are given), and
tests/test_paper.py checks them against that source.

Units: metres and radians; ``None`` marks a cell the paper leaves empty ("N/A") or a run that
did not finish.
"""

from __future__ import annotations

#: Table I, "Mean model prediction errors" (``table: network errors``), test split. Rows:
#: (number of parameters, translational error m, rotational error rad); None: N/A.
TABLE1: dict[str, tuple[int | None, float | None, float | None]] = {
    "h": (5631, 1.50e-3, 1.53e-3),       # ‖ĥ(x) − y‖
    "H": (9939, None, 5.19e-2),          # ‖Ĥ(y) − x‖
    "hH": (None, 2.08e-3, 5.28e-3),      # ‖ĥ(Ĥ(y)) − y‖
    "f_s": (110, 3.57e-4, 1.09e-3),      # ‖f_s(y_k) − y_{k+1}‖
}

#: §III-C, "Sparse identification of output dynamics" (``subsec: sindy dynamics``): the
#: optimal model's number of terms, its λ and T, and the R² of the rigid-body term f_rb
#: averaged over the free terminals; with Table I row 4's one-step errors.
SINDY: dict[str, float] = {
    "n_terms": 110, "lambda": 0.957, "threshold": 0.108,
    "trans_err_m": TABLE1["f_s"][1], "rot_err_rad": TABLE1["f_s"][2],  # type: ignore[dict-item]
    "r2_trans": 0.972, "r2_rot": 0.477,
}

#: Table II, "Maximum trajectory prediction error (mean ± std)"
#: (``table: ensemble model prediction error``): (translational mean, std m, rotational mean,
#: std rad) per output model.
TABLE2: dict[str, tuple[float, float, float, float]] = {
    "rigid": (0.065, 0.102, 0.278, 0.532),
    "least_squares": (0.043, 0.037, 0.174, 0.202),
    "composite": (0.036, 0.049, 0.156, 0.293),
}

#: Table III, "Simulation problem constraint c(y) satisfaction"
#: (``table: simulated model constraints``): (maximum c(y) between TMs, final c(y)) per problem
#: and model; None: did not finish.
TABLE3: dict[str, dict[str, tuple[float, float] | None]] = {
    "easy": {"rigid": (-0.210, -0.302), "composite": (-0.210, -0.305)},
    "rotated": {"rigid": (-0.136, -0.264), "composite": (-0.143, -0.290)},
    "obstacles": {"rigid": None, "composite": (0.031, -0.015)},
    "wall": {"rigid": (0.012, -0.049), "composite": (0.017, -0.115)},
}

__all__ = ["SINDY", "TABLE1", "TABLE2", "TABLE3"]
