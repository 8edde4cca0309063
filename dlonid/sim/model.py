"""The DLON as a tree of rigid bodies: pure geometry, no physics engine.

A :class:`DlonModel` is what the simulator turns into one PyBullet multibody, and what planar
forward kinematics (used to draw a DLON and to check the simulator) works on. Frames: every link's
frame sits at its joint (proximal end) with x along the link; a terminal's frame sits at the cube's
centre with x pointing out of the branch.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from dlonid.config import DlonConfig, SimConfig
from dlonid.se2 import compose, inverse


@dataclass(frozen=True)
class LinkSpec:
    """One body of the multibody (a cable segment or a terminal cube).

    ``offset`` and ``yaw`` place the joint frame in the parent's frame (m, rad); ``parent`` is a
    link index or -1 for the junction (the base)."""

    name: str
    parent: int
    kind: str  # "segment" | "terminal"
    branch: int
    offset: tuple[float, float]
    yaw: float
    length: float  # segment length (m) or cube side (m)
    radius: float
    mass: float
    inertia: tuple[float, float, float]  # principal, about the CoM, kg m^2
    com: tuple[float, float]  # centre of mass in the link frame, m
    revolute: bool
    rest_angle: float = 0.0
    stiffness: float = 0.0  # N m / rad
    damping: float = 0.0  # N m s / rad
    limit: float = math.pi  # max |q - rest|, rad
    friction: float = 0.0  # N m
    # |qdot| below which the friction torque is viscous (SimConfig.joint_friction = torque), rad/s
    friction_speed: float = 0.0
    lead: bool = False  # a joint of the branch's soft lead (Branch.tip)


@dataclass(frozen=True)
class DlonModel:
    """A DLON ready to build: bodies in parent-before-child order, and the index maps.

    Attributes
    ----------
    links : tuple of LinkSpec, in multibody link order (a parent before its children).
    joint_links : tuple of int, link index of each revolute joint, in the order of ``q``.
    terminal_links : tuple of int, link index of each terminal, in terminal order.
    """

    name: str
    links: tuple[LinkSpec, ...]
    joint_links: tuple[int, ...]
    terminal_links: tuple[int, ...]
    joint_names: tuple[str, ...]
    terminal_names: tuple[str, ...]
    base_mass: float
    base_radius: float
    base_inertia: tuple[float, float, float]
    terminal_size: float
    linear_drag: float
    angular_drag: float
    total_length: float
    # DlonConfig.terminal.drag: extra drag on every terminal cube, (N s/m, N m s/rad); (0, 0): none
    terminal_drag: tuple[float, float] = (0.0, 0.0)

    @property
    def n_joints(self) -> int:
        return len(self.joint_links)

    @property
    def n_terminals(self) -> int:
        return len(self.terminal_links)

    @property
    def rest_q(self) -> np.ndarray:
        """Rest joint angles, shape (n_joints,), rad."""
        return np.array([self.links[i].rest_angle for i in self.joint_links])

    @property
    def max_stiffness(self) -> float:
        return max(self.links[i].stiffness for i in self.joint_links)


#: The friction torque's viscous slope (friction / friction_speed) is kept at 1 / FRICTION_MARGIN
#: of the link's inertia / dt: the stability margin the shipped stabiliser gives the damping
#: (``damping_factor`` 8), so the explicit friction is as stable as the explicit damper.
FRICTION_MARGIN = 8.0


def friction_speed(friction: float, inertia_z: float, dt: float) -> float:
    """The regularisation speed v_s (rad/s) of a joint's Coulomb friction ``friction`` (N m)
    on a link of rotational inertia ``inertia_z`` (kg m^2) at time step ``dt`` (s).

    The torque is -friction * clip(qdot / v_s, -1, 1): Coulomb friction above v_s, a viscous
    torque of slope friction / v_s = inertia_z / (FRICTION_MARGIN dt) below it, which an
    explicit step integrates stably (a slope of inertia_z / dt would stop the link in one step,
    what a perfectly converged stiction constraint does)."""
    if friction <= 0.0:
        return 0.0
    return friction * FRICTION_MARGIN * dt / inertia_z


def _cylinder_inertia(m: float, r: float, length: float) -> tuple[float, float, float]:
    # axis along x
    ix = 0.5 * m * r * r
    iyz = m * (3 * r * r + length * length) / 12.0
    return (ix, iyz, iyz)


def build_model(cfg: DlonConfig, dt: float) -> DlonModel:
    """Turn a DLON description into bodies and joints.

    Parameters
    ----------
    cfg : the validated DLON description.
    dt : simulation time step, s; it sets the inertia floor of the stabiliser.
    """
    swivels = [b.swivel for b in cfg.branches if b.swivel is not None]
    k_max = max([b.bending_stiffness / (b.length / b.links) for b in cfg.branches]
                + [w.stiffness for w in swivels])
    c_max = max([b.damping for b in cfg.branches] + [w.damping for w in swivels])
    i_floor = max(cfg.stabiliser.spring_factor * k_max * dt * dt,
                  cfg.stabiliser.damping_factor * c_max * dt)

    def floored(i3: tuple[float, float, float]) -> tuple[float, float, float]:
        return tuple(max(v, i_floor) for v in i3)  # type: ignore[return-value]

    t_drag = cfg.terminal.drag
    terminal_drag = (t_drag.linear, t_drag.angular) if t_drag is not None else (0.0, 0.0)
    # The terminal's explicit angular drag gets the stabiliser's damper margin.
    i_terminal = cfg.stabiliser.damping_factor * terminal_drag[1] * dt
    links: list[LinkSpec] = []
    joint_links: list[int] = []
    terminal_links: list[int] = []
    joint_names: list[str] = []
    segment_index: dict[str, list[int]] = {}
    s = cfg.terminal.size
    for bi, b in enumerate(cfg.branches):
        seg_len = b.length / b.links
        k = b.bending_stiffness / seg_len
        if b.parent is None:
            parent, offset = -1, (0.0, 0.0)
        else:
            psegs = segment_index[b.parent]
            # Snap the attachment to the nearest joint inside the parent (a link's far end).
            j = min(max(round(b.at * len(psegs)), 1), len(psegs)) - 1
            parent = psegs[j]
            offset = (links[parent].length, 0.0)
        segs: list[int] = []
        m = b.linear_density * seg_len
        # The soft lead (Branch.tip): the joints of the branch's last tip.links links.
        first_tip = b.links - b.tip.links if b.tip is not None else b.links
        k_tip = k * b.tip.bending_stiffness_scale if b.tip is not None else k
        for li in range(b.links):
            idx = len(links)
            inertia = floored(_cylinder_inertia(m, b.radius, seg_len))
            links.append(LinkSpec(
                name=f"{b.name}_{li}", parent=parent, kind="segment", branch=bi,
                offset=offset, yaw=math.radians(b.heading_deg) if li == 0 else 0.0,
                length=seg_len, radius=b.radius, mass=m,
                inertia=inertia, com=(seg_len / 2, 0.0), revolute=True,
                rest_angle=0.0 if li == 0 else b.rest_curvature * seg_len,
                stiffness=k_tip if li >= first_tip else k, damping=b.damping,
                limit=math.radians(b.joint_limit_deg),
                friction=b.joint_friction,
                friction_speed=friction_speed(b.joint_friction, inertia[2], dt),
                lead=li >= first_tip,
            ))
            joint_links.append(idx)
            joint_names.append(f"q_{b.name}_{li}")
            segs.append(idx)
            parent, offset = idx, (seg_len, 0.0)
        segment_index[b.name] = segs
        mt = cfg.terminal.mass
        idx = len(links)
        links.append(LinkSpec(
            name=f"terminal_{bi}", parent=segs[-1], kind="terminal", branch=bi,
            offset=(seg_len + s / 2, 0.0), yaw=0.0, length=s, radius=s / 2, mass=mt,
            inertia=floored((max(mt * s * s / 6, i_terminal),) * 3),
            com=(0.0, 0.0), revolute=b.swivel is not None,
            stiffness=b.swivel.stiffness if b.swivel is not None else 0.0,
            damping=b.swivel.damping if b.swivel is not None else 0.0,
            limit=math.radians(b.swivel.limit_deg) if b.swivel is not None else math.pi,
        ))
        terminal_links.append(idx)
        if b.swivel is not None:
            joint_links.append(idx)
            joint_names.append(f"q_{b.name}_swivel")
    links, joint_links, terminal_links = _pybullet_order(links, joint_links, terminal_links)
    jm = cfg.junction.mass
    jr = cfg.junction.radius
    return DlonModel(
        name=cfg.name, links=tuple(links), joint_links=tuple(joint_links),
        terminal_links=tuple(terminal_links), joint_names=tuple(joint_names),
        terminal_names=tuple(b.name for b in cfg.branches),
        base_mass=jm, base_radius=jr, base_inertia=floored((0.4 * jm * jr * jr,) * 3),
        terminal_size=s, linear_drag=cfg.drag.linear, angular_drag=cfg.drag.angular,
        total_length=sum(b.length for b in cfg.branches) + cfg.n_terminals * s,
        terminal_drag=terminal_drag,
    )


def _pybullet_order(links: list[LinkSpec], joint_links: list[int], terminal_links: list[int]
                    ) -> tuple[list[LinkSpec], list[int], list[int]]:
    """The links renumbered in the order PyBullet's ``createMultiBody`` gives them.

    PyBullet numbers a multibody's links depth first from the base, a link's children in
    increasing index order, whatever order they were passed in. Built branch by branch, a
    branch attached part-way along another (``parent:``) comes after every link of its parent
    branch here but right after its parent branch's end there, so link and joint indices
    disagreed: terminals were read, held and mated on the wrong links, springs set on the wrong
    joints (a generated 4-terminal DLON slid 0.25 m in 1 s when grasped with u = 0). With
    branches only from the junction the two orders are the same (the permutation is the
    identity). ``q``'s order (``joint_links``' order) and the terminal order do not change."""
    children: dict[int, list[int]] = {}
    for i, ln in enumerate(links):
        children.setdefault(ln.parent, []).append(i)
    order: list[int] = []
    stack = list(reversed(children.get(-1, [])))
    while stack:
        i = stack.pop()
        order.append(i)
        stack.extend(reversed(children.get(i, [])))
    if order == list(range(len(links))):
        return links, joint_links, terminal_links
    new = {old: k for k, old in enumerate(order)}
    moved = [replace(links[old], parent=-1 if links[old].parent < 0 else new[links[old].parent])
             for old in order]
    return moved, [new[i] for i in joint_links], [new[i] for i in terminal_links]


def sim_model(dlon: DlonConfig, sim: SimConfig | None = None) -> DlonModel:
    """The DLON's bodies and joints as the simulator at ``sim.rate_hz`` takes them: the one way
    every stage gets the model of a DLON (:func:`build_model` with dt = 1 / ``sim.rate_hz``).

    ``sim`` None is the default physics (:class:`SimConfig`), for uses that only read the
    geometry (drawing, checking a problem): dt sets only the inertia floor, never a length.
    """
    return build_model(dlon, 1.0 / (sim if sim is not None else SimConfig()).rate_hz)


def forward_kinematics(model: DlonModel, base_pose: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Planar poses of every link frame.

    Parameters
    ----------
    base_pose : (..., 3) junction pose [x, y, theta] in the world (m, m, rad).
    q : (..., n_joints) joint angles, rad.

    Returns
    -------
    (..., n_links, 3) link-frame poses [x, y, theta]; theta is not wrapped.
    """
    base_pose = np.asarray(base_pose, dtype=float)
    q = np.asarray(q, dtype=float)
    lead = np.broadcast_shapes(base_pose.shape[:-1], q.shape[:-1])
    out = np.empty(lead + (len(model.links), 3))
    qi = {link: j for j, link in enumerate(model.joint_links)}
    for i, ln in enumerate(model.links):
        p = base_pose if ln.parent < 0 else out[..., ln.parent, :]
        c, s_ = np.cos(p[..., 2]), np.sin(p[..., 2])
        out[..., i, 0] = p[..., 0] + c * ln.offset[0] - s_ * ln.offset[1]
        out[..., i, 1] = p[..., 1] + s_ * ln.offset[0] + c * ln.offset[1]
        th = p[..., 2] + ln.yaw
        if ln.revolute:
            th = th + q[..., qi[i]]
        out[..., i, 2] = th
    return out


def terminal_poses(model: DlonModel, base_pose: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Terminal poses, (..., n_terminals, 3), from the junction pose and joint angles."""
    return forward_kinematics(model, base_pose, q)[..., list(model.terminal_links), :]


def base_pose_holding(
    model: DlonModel, terminal: int, terminal_pose: np.ndarray, q: np.ndarray
) -> np.ndarray:
    """The junction pose (3,) that puts ``terminal`` at ``terminal_pose`` for joint angles ``q``."""
    in_base = terminal_poses(model, np.zeros(3), q)[terminal]
    return compose(np.asarray(terminal_pose, dtype=float), inverse(in_base))


def cable_lengths(model: DlonModel) -> np.ndarray:
    """(n_t, n_t) length of cable between terminal centres along the DLON's tree, m: an
    upper bound on their distance (the DLON cannot stretch)."""
    depth = np.zeros(len(model.links))
    for i, ln in enumerate(model.links):
        depth[i] = (0.0 if ln.parent < 0 else depth[ln.parent]) + float(np.hypot(*ln.offset))

    def ancestors(i: int) -> list[int]:
        out = []
        while i >= 0:
            out.append(i)
            i = model.links[i].parent
        return out

    tl = model.terminal_links
    L = np.zeros((len(tl), len(tl)))
    for a, la in enumerate(tl):
        anc_a = ancestors(la)
        for b, lb in enumerate(tl):
            common = [i for i in ancestors(lb) if i in set(anc_a)]
            lca_depth = depth[common[0]] if common else 0.0
            L[a, b] = depth[la] + depth[lb] - 2 * lca_depth
    return L
