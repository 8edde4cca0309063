"""Problem geometry (problem ``tiny``, DLON paper3 at the origin: terminal 1's cube, side
0.045 m, is centred at (0.3025, 0) heading 0, so one corner is at (0.325, 0.0225)). A start
that puts a cube or a link inside an obstacle or receptacle, a goal or terminal outside the
workspace, or an obstacle on a goal is exit 2 naming the field; a near miss is accepted."""

from __future__ import annotations

from probes.cases.common import setter, write_problem
from probes.checks import cli
from probes.harness import Probe

SHOW = ["show", "--problem", "configs/problems/bad.yaml"]
INSTALL = ["run-install", "--study", "probe", "--workdir", "work", "--problem",
           "configs/problems/bad.yaml", "--set", "install.N_bar=5", "--set", "install.max_tms=1"]


def _obstacle(x: float, y: float, r: float):
    return setter("obstacles", [{"x": x, "y": y, "r": r}])


#: (id, change of tiny, expected exit, what the message must name).
CASES = [
    ("corner", _obstacle(0.331, 0.0285, 0.01), 2, "obstacles"),
    ("corner-other", _obstacle(0.331, -0.0285, 0.01), 2, "obstacles"),
    ("centre", _obstacle(0.3025, 0.0, 0.01), 2, "obstacles"),
    ("junction", _obstacle(0.0, 0.0, 0.02), 2, "obstacles"),
    ("link", _obstacle(0.15, 0.0, 0.004), 2, "obstacles"),
    ("near-miss", _obstacle(0.3025 + 0.0225 + 0.012, 0.0, 0.01), 0, ""),
    ("receptacle-on-cube", setter("receptacles.2.pose", [-0.022, 0.221, 0.0]), 2,
     "receptacles"),
    ("goal-outside-ws", setter("receptacles.1.offset", [0.3, 0.0, 0.0]), 2, "workspace"),
    ("receptacle-outside-ws", setter("receptacles.1.pose", [0.9, -0.1137, 0.0]), 2,
     "workspace"),
    ("start-outside-ws", setter("workspace", {"x_min": 0.5, "x_max": 0.9, "y_min": -0.4,
                                              "y_max": 0.5}), 2, "workspace"),
    ("obstacle-on-goal", _obstacle(0.4968 - 0.0465, -0.1137 + 0.0338, 0.01), 2, "obstacles"),
    ("goals-overlap", setter("receptacles.1.pose", [-0.1063, -0.2421, 3.1416]), 2,
     "receptacles"),
    ("obstacle-r-zero", _obstacle(0.0, 0.3, 0.0), 2, "obstacles"),
    ("ok", lambda d: None, 0, ""),
]


def _probe(pid: str, change, code: int, field: str, cmd: str) -> Probe:
    args = SHOW if cmd == "show" else INSTALL
    return cli(f"geo-{pid}-{cmd}", "geometry", f"{cmd}: problem tiny with {pid}: exit {code}"
               + (f" naming {field}" if field else ""), args, code,
               mention=[field] if field else [], allow=["cwd/reports/show"],
               setup=lambda sb: write_problem(sb, change))


def probes() -> list[Probe]:
    """The geometry group."""
    out = [_probe(*c, "show") for c in CASES]
    out += [_probe(*c, "run-install") for c in CASES if c[0] in {"corner", "goal-outside-ws",
                                                                 "obstacle-on-goal"}]
    return out
