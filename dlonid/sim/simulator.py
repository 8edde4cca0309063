"""The PyBullet DLON simulator: one planar multibody with explicit joint springs.

Construction (docs/methods.md#simulator): the junction is the base, cable segments are rigid
cylinders joined by
revolute-z joints, so with gravity off the motion is exactly planar and a tree maps onto
``linkParentIndices``. Each step the torques ``tau = -k (q - q_rest) - c qdot - F sat(qdot /
v_s)`` (spring, damper, Coulomb friction) are sent with ``TORQUE_CONTROL``; with
``sim.joint_friction = "motors"`` (the model before 2026-12-15) the friction is instead the max
force of zero-target velocity motors. A held terminal is a ``JOINT_FIXED`` constraint to the
world whose pivot follows ``rho_ref <- rho_ref + u dt`` under ``sim.hold_max_force``, kept
within ``sim.hold_max_lag_m`` of the terminal; a mated terminal is the same constraint, fixed
at its goal, ``sim.mate_force_factor`` times stronger (docs/methods.md#gripper-force).

The simulator owns its ``BulletClient``: create one per process (or per task), never share or
pickle it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from dlonid.config import SimConfig
from dlonid.errors import DivergenceError, InputError, SimulationError
from dlonid.interrupts import deferred
from dlonid.sim.model import DlonModel, base_pose_holding
from dlonid.sim.pybullet_util import native_output_silenced, quat_z, yaw
from dlonid.sim.scene import Scene

_OBSTACLE_HEIGHT = 0.2  # m; tall enough that the planar DLON at z = 0 always meets it
_LAG_CHECK_EVERY = 8  # steps between checks of the gripper's lag (SimConfig.hold_max_lag_m)
_RESIDUAL_THRESHOLD = 1e-12  # squared impulse change, N^2 s^2, that ends a solver pass early


@dataclass
class _Hold:
    terminal: int
    constraint: int
    ref: np.ndarray  # reference pose of the held terminal, (3,)


class DlonSim:
    """A simulated DLON in a scene, stepped at ``sim.rate_hz``.

    Parameters
    ----------
    model : the DLON's bodies and joints (:func:`dlonid.sim.model.build_model`).
    sim : physics settings.
    scene : workspace, obstacles and receptacles; ``None`` is the free plane.

    Nothing is built until :meth:`reset`.
    """

    def __init__(self, model: DlonModel, sim: SimConfig, scene: Scene | None = None) -> None:
        self.model = model
        self.sim = sim
        self.scene = scene or Scene()
        self.dt = 1.0 / sim.rate_hz
        self._p: Any = None  # the pybullet client (BulletClient: untyped), made by _client()
        self._body = -1
        self._hold: _Hold | None = None
        self._mated: dict[int, int] = {}
        self._theta_prev: list[float] | None = None
        self._terminal_links = list(model.terminal_links)
        self._joints: list[int] = []
        self._params: list[tuple[float, float, float, float, float]] = []
        self._states: Any = ()  # the last getJointStates read, kept by reset() and step()
        self.steps = 0

    # ------------------------------------------------------------------ lifecycle
    def __enter__(self) -> DlonSim:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Disconnect the physics client."""
        if self._p is not None:
            with deferred():  # a half-disconnected client would fail again in its __del__
                self._p.disconnect()
                self._p = None

    def _client(self):  # noqa: ANN202 - pybullet's client has no public type
        if self._p is None:
            with native_output_silenced():
                import pybullet
                from pybullet_utils.bullet_client import BulletClient

                # A signal inside the constructor would leave a client without its id, whose
                # __del__ then prints a traceback: hold it until the client exists.
                with deferred():
                    self._p = BulletClient(connection_mode=pybullet.DIRECT)
                self._pb = pybullet
        return self._p

    def reset(
        self,
        base_pose: np.ndarray | None = None,
        q: np.ndarray | None = None,
        *,
        hold: int | None = None,
        hold_pose: np.ndarray | None = None,
    ) -> np.ndarray:
        """Rebuild the world from scratch and place the DLON at rest.

        Parameters
        ----------
        base_pose : (3,) junction pose [x, y, theta]; default the origin.
        q : (n_joints,) joint angles, rad; default the rest angles.
        hold : terminal to grasp after placing, or None.
        hold_pose : (3,) with ``hold``: place the DLON so this terminal is at this pose
            (then ``base_pose`` is ignored).

        Returns
        -------
        (n_terminals, 3) the terminal poses.
        """
        p = self._client()
        p.resetSimulation()
        p.setGravity(0, 0, 0)
        p.setTimeStep(self.dt)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1)
        if self.sim.joint_friction == "torque":
            # Without friction rows the solver converges in a few iterations and would stop at
            # PyBullet's default residual (1e-7), leaving the held terminal lagging its pivot
            # by ~1e-5 rad after 3 s; 1e-12 keeps the constraints as tight as the 50 full
            # iterations of "motors" mode did, at almost no cost
            # (docs/notes/2026-12-15-sim-speed.md).
            p.setPhysicsEngineParameter(solverResidualThreshold=_RESIDUAL_THRESHOLD)
        m = self.model
        q = m.rest_q if q is None else np.asarray(q, dtype=float)
        if q.shape != (m.n_joints,):
            raise InputError(f"q must have shape ({m.n_joints},), got {q.shape}")
        if hold_pose is not None:
            if hold is None:
                raise InputError("hold_pose needs hold (the terminal to put there)")
            base_pose = base_pose_holding(m, hold, np.asarray(hold_pose, dtype=float), q)
        base_pose = np.zeros(3) if base_pose is None else np.asarray(base_pose, dtype=float)
        self._body = self._build(p, base_pose)
        for j, qj in enumerate(q):
            p.resetJointState(self._body, m.joint_links[j], float(qj), 0.0)
        self._states = p.getJointStates(self._body, self._joints)
        for c in self.scene.cylinders:
            shape = p.createCollisionShape(p.GEOM_CYLINDER, radius=c.r, height=_OBSTACLE_HEIGHT)
            p.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape,
                              basePosition=[c.x, c.y, 0.0])
        self._hold = None
        self._mated = {}
        self._theta_prev = None
        self.steps = 0
        if hold is not None:
            self.grasp(hold)
        return self.observe()

    def _build(self, p, base_pose: np.ndarray) -> int:  # noqa: ANN001
        m = self.model
        rot_x = p.getQuaternionFromEuler([0.0, math.pi / 2, 0.0])  # cylinder axis z -> x
        shapes, masses, pos, orn, com, parents, types = [], [], [], [], [], [], []
        for ln in m.links:
            if ln.kind == "segment":
                shape = p.createCollisionShape(
                    p.GEOM_CYLINDER, radius=ln.radius, height=ln.length,
                    collisionFramePosition=[ln.length / 2, 0.0, 0.0],
                    collisionFrameOrientation=rot_x)
                types.append(p.JOINT_REVOLUTE)
            else:
                h = ln.length / 2
                shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[h, h, h])
                # a swivelling terminal (Branch.swivel) turns about its centre
                types.append(p.JOINT_REVOLUTE if ln.revolute else p.JOINT_FIXED)
            shapes.append(shape)
            masses.append(ln.mass)
            pos.append([ln.offset[0], ln.offset[1], 0.0])
            orn.append(quat_z(ln.yaw))
            com.append([ln.com[0], ln.com[1], 0.0])
            parents.append(ln.parent + 1)  # pybullet: 0 is the base, k is link k-1
        base_shape = p.createCollisionShape(p.GEOM_SPHERE, radius=m.base_radius)
        n = len(m.links)
        body = p.createMultiBody(
            baseMass=m.base_mass, baseCollisionShapeIndex=base_shape,
            basePosition=[base_pose[0], base_pose[1], 0.0],
            baseOrientation=quat_z(float(base_pose[2])),
            linkMasses=masses, linkCollisionShapeIndices=shapes,
            linkVisualShapeIndices=[-1] * n, linkPositions=pos, linkOrientations=orn,
            linkInertialFramePositions=com, linkInertialFrameOrientations=[[0, 0, 0, 1]] * n,
            linkParentIndices=parents, linkJointTypes=types, linkJointAxis=[[0, 0, 1]] * n,
        )
        # Settings one at a time and read back: changeDynamics silently drops some combinations.
        p.changeDynamics(body, -1, localInertiaDiagonal=list(m.base_inertia))
        p.changeDynamics(body, -1, linearDamping=m.linear_drag, angularDamping=m.angular_drag)
        for i, ln in enumerate(m.links):
            p.changeDynamics(body, i, localInertiaDiagonal=list(ln.inertia))
            if ln.revolute:
                p.changeDynamics(body, i, jointLowerLimit=ln.rest_angle - ln.limit,
                                 jointUpperLimit=ln.rest_angle + ln.limit)
                p.changeDynamics(body, i, maxJointVelocity=self.sim.max_joint_speed * 1.5)
        for i, ln in enumerate(m.links):
            got = p.getDynamicsInfo(body, i)[2]
            if not np.allclose(got, ln.inertia, rtol=1e-6):
                raise SimulationError(f"PyBullet did not take the inertia of link {ln.name}")
        joints = list(m.joint_links)
        motors = self.sim.joint_friction == "motors"
        # PyBullet gives every joint a velocity motor; in "torque" mode its max force is 0, so
        # the solver finds nothing to iterate on and stops at once.
        friction = [m.links[i].friction if motors else 0.0 for i in joints]
        p.setJointMotorControlArray(body, joints, p.VELOCITY_CONTROL,
                                    targetVelocities=[0.0] * len(joints), forces=friction)
        self._joints = joints
        # Per joint (k, c, q_rest, F, 1 / v_s) as Python floats: the step's arithmetic runs on
        # 30-odd scalars, where a Python loop beats numpy's per-call overhead.
        self._params = [(ln.stiffness, ln.damping, ln.rest_angle,
                         0.0 if motors else ln.friction,
                         1.0 / ln.friction_speed if ln.friction_speed > 0 and not motors else 0.0)
                        for ln in (m.links[i] for i in joints)]
        return body

    # ------------------------------------------------------------------ grasping and mating
    @property
    def held(self) -> int | None:
        """The terminal held by the gripper, or None."""
        return None if self._hold is None else self._hold.terminal

    @property
    def mated(self) -> tuple[int, ...]:
        return tuple(sorted(self._mated))

    def _fix(self, terminal: int, pose: np.ndarray) -> int:
        p = self._p
        return p.createConstraint(
            self._body, self.model.terminal_links[terminal], -1, -1, p.JOINT_FIXED,
            [0, 0, 0], [0, 0, 0], [float(pose[0]), float(pose[1]), 0.0],
            childFrameOrientation=quat_z(float(pose[2])))

    def _check_terminal(self, terminal: int) -> None:
        if not 0 <= terminal < self.model.n_terminals:
            raise InputError(f"no terminal {terminal}: the DLON has {self.model.n_terminals}")

    def grasp(self, terminal: int) -> None:
        """Hold ``terminal`` where it is now; it then follows the commanded velocity."""
        self._check_terminal(terminal)
        if self._hold is not None:
            raise SimulationError(f"terminal {self._hold.terminal} is already held")
        if terminal in self._mated:
            raise SimulationError(f"terminal {terminal} is mated and cannot be grasped")
        pose = self.terminal_poses()[terminal]
        cid = self._fix(terminal, pose)
        self._p.changeConstraint(cid, maxForce=self.sim.hold_max_force)
        self._hold = _Hold(terminal, cid, pose.copy())

    def release(self) -> None:
        """Let go of the held terminal (no-op when nothing is held)."""
        if self._hold is not None:
            self._p.removeConstraint(self._hold.constraint)
            self._hold = None

    def mate(self, terminal: int, pose: np.ndarray | None = None) -> None:
        """Fix ``terminal`` at ``pose`` (its goal; default where it is): the insertion force."""
        self._check_terminal(terminal)
        if self._hold is not None and self._hold.terminal == terminal:
            self.release()
        if terminal in self._mated:
            return
        pose = self.terminal_poses()[terminal] if pose is None else np.asarray(pose, float)
        cid = self._fix(terminal, pose)
        self._p.changeConstraint(cid, maxForce=self.sim.hold_max_force
                                 * self.sim.mate_force_factor)
        self._mated[terminal] = cid

    # ------------------------------------------------------------------ stepping
    def step(self, u: np.ndarray | None = None, n: int = 1) -> None:
        """Advance ``n`` steps of ``dt`` with held-terminal velocity ``u`` = [vx, vy, wz].

        ``u`` is in the world frame (m/s, m/s, rad/s) and ignored when nothing is held.
        Raises DivergenceError after the step that made a joint faster than
        ``sim.max_joint_speed`` (or non-finite)."""
        if self._p is None:
            raise SimulationError("call reset() before step()")
        # The hot loop calls the pybullet module directly (the BulletClient wrapper costs a
        # Python call per function), reads the joints once per step (after stepping: the next
        # step's springs and joint_angles() use the same read) and does the plain formulas'
        # arithmetic on Python floats, so "motors" mode is bit-identical to the numpy version.
        pb, cid = self._pb, self._p._client
        body, joints, params = self._body, self._joints, self._params
        get_states, set_motors = pb.getJointStates, pb.setJointMotorControlArray
        change, step_sim, torque = pb.changeConstraint, pb.stepSimulation, pb.TORQUE_CONTROL
        vmax, states = self.sim.max_joint_speed, self._states
        t_drag = self.model.terminal_drag if any(self.model.terminal_drag) else None
        hold = self._hold
        if hold is not None:
            du = ((0.0, 0.0, 0.0) if u is None else
                  tuple(float(v) * self.dt for v in np.asarray(u, dtype=float)))
            lead, fmax = self.sim.hold_lead, self.sim.hold_max_force
            lag_m, lag_rad = self.sim.hold_max_lag_m, self.sim.hold_max_lag_rad
            rx, ry, rt = (float(v) for v in hold.ref)
        for _ in range(n):
            if (hold is not None and self.steps % _LAG_CHECK_EVERY == 0
                    and (lag_m > 0 or lag_rad > 0)):
                rx, ry, rt = self._limit_lag(hold.terminal, rx, ry, rt, lag_m, lag_rad)
            # spring, damper and Coulomb friction f * sat(qdot / v_s) (0 in "motors" mode)
            tau = [-k * (q - q0) - c * qd - f * (1.0 if qd * iv > 1.0 else
                                                 -1.0 if qd * iv < -1.0 else qd * iv)
                   for (k, c, q0, f, iv), (q, qd, _f, _t) in zip(params, states, strict=True)]
            set_motors(body, joints, torque, forces=tau, physicsClientId=cid)
            if hold is not None:
                rx, ry, rt = rx + du[0], ry + du[1], rt + du[2]
                th = rt + lead * du[2]
                change(hold.constraint, [rx + lead * du[0], ry + lead * du[1], 0.0],
                       (0.0, 0.0, math.sin(th / 2), math.cos(th / 2)),
                       maxForce=fmax, physicsClientId=cid)
                hold.ref[:] = (rx, ry, rt)
            if t_drag:
                self._apply_terminal_drag(*t_drag)
            step_sim(physicsClientId=cid)
            self.steps += 1
            states = self._states = get_states(body, joints, physicsClientId=cid)
            if not all(-vmax < st[1] < vmax for st in states):  # also catches NaN
                self._diverged(np.array([st[1] for st in states]))

    def _apply_terminal_drag(self, linear: float, angular: float) -> None:
        """This step's drag on every terminal cube (DlonConfig.terminal.drag): a force
        -linear * v at its centre and a torque -angular * omega_z, world frame, from the
        velocities after the last step (explicit, like the joint dampers; PyBullet clears
        external forces after each step)."""
        pb, cid, body = self._pb, self._p._client, self._body
        links = self.model.terminal_links
        for link, st in zip(links, pb.getLinkStates(body, list(links), computeLinkVelocity=1,
                                                    physicsClientId=cid), strict=True):
            (vx, vy, _vz), (_wx, _wy, wz) = st[6], st[7]
            if linear > 0.0:
                pb.applyExternalForce(body, link, (-linear * vx, -linear * vy, 0.0), st[0],
                                      pb.WORLD_FRAME, physicsClientId=cid)
            if angular > 0.0:
                pb.applyExternalTorque(body, link, (0.0, 0.0, -angular * wz), pb.WORLD_FRAME,
                                       physicsClientId=cid)

    def _limit_lag(self, terminal: int, rx: float, ry: float, rt: float, lag_m: float,
                   lag_rad: float) -> tuple[float, float, float]:
        """The reference (rx, ry, rt) pulled back to within ``lag_m`` / ``lag_rad`` of where the
        held terminal is (a limit of 0 leaves that part alone).

        A gripper at its force limit against a taut cable cannot follow; without this its
        pivot would run on, metres ahead after a long stall, and the saturated constraint
        would pull ever harder against the mated one until PyBullet diverges."""
        st = self._pb.getLinkStates(self._body, [self.model.terminal_links[terminal]],
                                    physicsClientId=self._p._client)[0]
        x, y, th = st[4][0], st[4][1], yaw(st[5])
        dx, dy = rx - x, ry - y
        d = math.hypot(dx, dy)
        if lag_m > 0 and d > lag_m:
            rx, ry = x + dx * lag_m / d, y + dy * lag_m / d
        e = (rt - th + math.pi) % (2 * math.pi) - math.pi  # rt is unwrapped, th is not
        if lag_rad > 0 and abs(e) > lag_rad:
            rt -= e - math.copysign(lag_rad, e)
        return rx, ry, rt

    def _diverged(self, qd: np.ndarray) -> None:
        j = int(np.nanargmax(np.where(np.isfinite(qd), np.abs(qd), np.inf)))
        raise DivergenceError(
            f"simulation diverged at t = {self.steps * self.dt:.3f} s: joint "
            f"{self.model.joint_names[j]} speed {qd[j]:.3g} rad/s (limit "
            f"{self.sim.max_joint_speed:g}); lower the DLON's stiffness or raise its "
            "stabiliser factors")

    @property
    def time(self) -> float:
        return self.steps * self.dt

    # ------------------------------------------------------------------ observation
    def joint_angles(self) -> np.ndarray:
        """(n_joints,) joint angles, rad."""
        if self._p is None:
            raise SimulationError("call reset() before joint_angles()")
        return np.array([s[0] for s in self._states])

    def base_pose(self) -> np.ndarray:
        pos, orn = self._p.getBasePositionAndOrientation(self._body)
        return np.array([pos[0], pos[1], yaw(orn)])

    def _terminal_rows(self) -> list[tuple[float, float, float]]:
        """The terminal poses as Python floats (one row each): observe() runs at every collect
        step, where numpy's per-call overhead on 3 x 3 values would cost more than the read."""
        if self._p is None:
            raise SimulationError("call reset() before observing")
        states = self._pb.getLinkStates(self._body, self._terminal_links,
                                        physicsClientId=self._p._client)
        rows = [(s[4][0], s[4][1], yaw(s[5])) for s in states]
        if not all(math.isfinite(v) for r in rows for v in r):
            raise DivergenceError(f"simulation diverged at t = {self.time:.3f} s: "
                                  "non-finite terminal poses")
        return rows

    def terminal_poses(self) -> np.ndarray:
        """(n_terminals, 3) terminal poses [x, y, theta] as PyBullet has them (theta wrapped)."""
        return np.array(self._terminal_rows())

    def observe(self, rng: np.random.Generator | None = None, pos_std: float = 0.0,
                rot_std: float = 0.0) -> np.ndarray:
        """Measured terminal poses, (n_terminals, 3), theta unwrapped across calls.

        Optional Gaussian measurement noise (std in m and rad) is drawn from ``rng``.
        Raises DivergenceError if the DLON has flown apart."""
        rows = self._terminal_rows()
        bx, by, bz = self._pb.getBasePositionAndOrientation(
            self._body, physicsClientId=self._p._client)[0]
        reach = [math.hypot(x - bx, y - by) for x, y, _ in rows]
        far = max(range(len(reach)), key=reach.__getitem__)
        if reach[far] > self.model.total_length or abs(bz) > 0.05:
            raise DivergenceError(
                f"simulation diverged at t = {self.time:.3f} s: links flew apart "
                f"(terminal {far} is {reach[far]:.3f} m from the junction, "
                f"the DLON is {self.model.total_length:.3f} m long)")
        y = np.array(rows)
        if rng is not None and (pos_std > 0 or rot_std > 0):
            y = y + rng.normal(0.0, 1.0, y.shape) * np.array([pos_std, pos_std, rot_std])
        prev = self._theta_prev
        if prev is not None:  # the same float arithmetic as numpy's elementwise version
            y[:, 2] = [p + (th - p + math.pi) % (2 * math.pi) - math.pi
                       for p, th in zip(prev, y[:, 2].tolist(), strict=True)]
        self._theta_prev = y[:, 2].tolist()
        return y

    @property
    def held_reference(self) -> np.ndarray | None:
        """(3,) the pose the held terminal is commanded to, or None."""
        return None if self._hold is None else self._hold.ref.copy()
