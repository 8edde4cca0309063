"""The DLON description (branches, junction, terminals) and the physics settings of the
simulator (``sim``)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, SerializerFunctionWrapHandler, model_serializer, model_validator

from dlonid.config.base import (
    FiniteFloat,
    NonNegFloat,
    PosFloat,
    SafeName,
    Strict,
)


def _without_none(data: dict[str, Any], key: str) -> dict[str, Any]:
    """``data`` without ``key`` when it is None: an optional field added later leaves the dump
    (and so the config hashes and cached stages) of configs that do not use it unchanged."""
    if data.get(key, 0) is None:
        data = {k: v for k, v in data.items() if k != key}
    return data


class Tip(Strict):
    """A compliant end segment of a branch: its last ``links`` links form a softer lead to the
    terminal (connectors sit on a thinner, more flexible lead in real harnesses). The joints
    at the proximal ends of those links get ``bending_stiffness_scale`` times the branch's EI;
    damping, friction, limits and mass stay the branch's."""

    links: Annotated[int, Field(ge=1, le=200)] = Field(
        description="links of the branch (counted from its terminal) in the soft lead")
    bending_stiffness_scale: Annotated[float, Field(gt=0.0, le=1.0)] = Field(
        description="factor on the branch's EI for the lead's joints (1: not softer)")


class Swivel(Strict):
    """The branch's terminal turns on its lead: a revolute joint at the cube's centre (a
    connector that swivels at its cable entry) with a torsion spring and a damper, instead of
    a rigid attachment to the last link. The cube's heading can then lag the cable's without
    moving its centre. The joint's angle is part of the state q (one more joint per branch)."""

    stiffness: PosFloat = Field(description="torsion spring k of the swivel, N m/rad")
    damping: NonNegFloat = Field(0.0, description="damper c of the swivel, N m s/rad")
    limit_deg: Annotated[float, Field(gt=0, le=180)] = Field(
        90.0, description="max |q| of the swivel, degrees")


class BranchMaterial(Strict):
    """Per-branch geometry and material; every field may come from the DLON's ``defaults``."""

    links: Annotated[int, Field(ge=1, le=200)] = Field(description="rigid links in the branch")
    radius: PosFloat = Field(description="cable radius, m")
    linear_density: PosFloat = Field(description="mass per length, kg/m")
    bending_stiffness: PosFloat = Field(description="EI, N m^2; joint spring k = EI / link length")
    damping: NonNegFloat = Field(description="joint damping c, N m s/rad")
    joint_limit_deg: Annotated[float, Field(gt=0, le=180)] = Field(
        description="max |q - q_rest| per joint, degrees"
    )
    joint_friction: NonNegFloat = Field(description="Coulomb joint friction torque, N m")
    rest_curvature: FiniteFloat = Field(0.0, description="signed rest curvature, 1/m")
    tip: Tip | None = Field(None, description="a compliant end segment (None: the branch is "
                            "uniform to its terminal)")
    swivel: Swivel | None = Field(None, description="the terminal turns on a sprung joint at "
                                  "its centre (None: it is fixed to the last link)")

    @model_validator(mode="after")
    def _check_tip(self) -> BranchMaterial:
        if self.tip is not None and self.tip.links > self.links:
            raise ValueError(f"tip.links = {self.tip.links}: the branch has only {self.links} "
                             "links")
        return self

    @model_serializer(mode="wrap")
    def _drop_unset_tip(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        # A uniform branch dumps (and hashes) as it did before `tip` and `swivel` existed.
        return _without_none(_without_none(handler(self), "tip"), "swivel")


class Branch(BranchMaterial):
    """One stiff DLO of the network: it starts at the junction or part-way along another branch
    and always ends in a terminal."""

    name: str = Field(min_length=1, description="branch name (other branches name it as "
                      "parent)")
    parent: str | None = Field(None, description="branch it starts on; None: the junction")
    at: float = Field(
        0.0, description="where along the parent it starts, fraction of the parent's length"
    )
    heading_deg: FiniteFloat = Field(
        description="start direction: from the junction's x axis, or from the parent's tangent"
    )
    length: PosFloat = Field(description="branch length, m (terminal not included)")

    @model_validator(mode="after")
    def _check_at(self) -> Branch:
        if self.parent is None and self.at != 0.0:
            raise ValueError("'at' is only meaningful with a 'parent' branch")
        if self.parent is not None and not 0.0 < self.at < 1.0:
            raise ValueError("'at' must lie strictly between 0 and 1 (a fraction of the parent)")
        return self


class TerminalDrag(Strict):
    """Drag on each terminal cube beyond the medium drag of every link (a connector that
    drags on the table or is slowed by its own lead): a force -linear * v at the cube's centre
    and a torque -angular * omega_z, applied every step. Unlike PyBullet's per-multibody
    ``linearDamping`` / ``angularDamping`` (``drag``), these are absolute coefficients of one
    body. The simulator raises the cube's rotational inertia to at least
    ``stabiliser.damping_factor * angular * dt`` (the explicit damper's stability margin)."""

    linear: NonNegFloat = Field(0.0, description="N s/m on the cube's velocity")
    angular: NonNegFloat = Field(0.0, description="N m s/rad on the cube's yaw rate")


class Terminal(Strict):
    size: PosFloat = Field(description="cube side length, m")
    mass: PosFloat = Field(description="kg")
    drag: TerminalDrag | None = Field(None, description="extra drag on each terminal (None: "
                                      "only the medium drag)")

    @model_serializer(mode="wrap")
    def _drop_unset_drag(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        return _without_none(handler(self), "drag")


class Junction(Strict):
    radius: PosFloat = Field(description="collision sphere radius, m")
    mass: PosFloat = Field(description="kg")


class Drag(Strict):
    """Medium drag, PyBullet's per-link ``linearDamping`` / ``angularDamping``."""

    linear: NonNegFloat = Field(0.5, description="PyBullet linearDamping of every link")
    angular: NonNegFloat = Field(0.5, description="PyBullet angularDamping of every link")


class Stabiliser(Strict):
    """Numerical stabiliser of the explicit joint springs at the simulation rate: every body's
    rotational inertia is raised to at least ``spring_factor * k_max * dt^2`` and
    ``damping_factor * c_max * dt``. It is not physics; it keeps the explicit spring stable."""

    spring_factor: NonNegFloat = Field(5.0, description="inertia floor factor on k_max dt^2")
    damping_factor: NonNegFloat = Field(8.0, description="inertia floor factor on c_max dt")


class DlonConfig(Strict):
    """A DLON: a tree of branches from one junction, each ending in a cube terminal.

    Terminal ``i`` is at the end of branch ``i`` (the order of ``branches``). A key
    ``defaults`` may give any of the branch material fields (``links`` ... ``rest_curvature``)
    once for every branch; a branch's own value wins."""

    name: SafeName = Field(description="DLON name; it becomes a file name and a metrics key")
    description: str = Field("", description="free text")
    junction: Junction = Field(description="the junction body where the branches meet")
    terminal: Terminal = Field(description="the cube at the end of every branch")
    drag: Drag = Field(Drag(), description="medium drag on every link")
    stabiliser: Stabiliser = Field(Stabiliser(), description="numerical stabiliser of the "
                                   "joint springs")
    branches: list[Branch] = Field(min_length=2, max_length=64, description="the branches "
                                   "(at most 64); a parent is listed before its children")

    @model_validator(mode="before")
    @classmethod
    def _apply_defaults(cls, data: Any) -> Any:
        # Per-branch material may be given once under `defaults`; a branch's own value wins.
        if isinstance(data, dict) and "defaults" in data:
            data = dict(data)
            defaults = data.pop("defaults") or {}
            if not isinstance(defaults, dict):
                raise ValueError("'defaults' must be a mapping of branch fields")
            unknown = set(defaults) - set(BranchMaterial.model_fields)
            if unknown:
                raise ValueError(f"'defaults' has unknown branch fields: {sorted(unknown)}")
            branches = data.get("branches")
            if isinstance(branches, list):
                data["branches"] = [
                    {**defaults, **b} if isinstance(b, dict) else b for b in branches
                ]
        return data

    @model_validator(mode="after")
    def _check_tree(self) -> DlonConfig:
        seen: set[str] = set()
        for i, b in enumerate(self.branches):
            if b.name in seen:
                raise ValueError(f"branches[{i}]: duplicate branch name {b.name!r}")
            if b.parent is not None and b.parent not in seen:
                raise ValueError(
                    f"branches[{i}] ({b.name!r}): parent {b.parent!r} must be a branch listed "
                    "before it"
                )
            seen.add(b.name)
        return self

    @property
    def n_terminals(self) -> int:
        return len(self.branches)

    def lead_summary(self) -> list[str]:
        """One line per soft lead (Branch.tip), swivel and for the terminal drag; [] if none
        (what ``dlonid show`` prints beside the drawing)."""
        lines = [f"branch {b.name}: soft lead of its last {b.tip.links} link(s), EI x "
                 f"{b.tip.bending_stiffness_scale:g} "
                 f"({b.bending_stiffness * b.tip.bending_stiffness_scale:.3g} N m^2)"
                 for b in self.branches if b.tip is not None]
        lines += [f"branch {b.name}: its terminal swivels at its centre, k {b.swivel.stiffness:g} "
                  f"N m/rad, c {b.swivel.damping:g} N m s/rad, limit {b.swivel.limit_deg:g} deg"
                  for b in self.branches if b.swivel is not None]
        d = self.terminal.drag
        if d is not None:
            lines.append(f"terminal drag: {d.linear:g} N s/m, {d.angular:g} N m s/rad on every "
                         "terminal")
        return lines



class SimConfig(Strict):
    """Physics settings shared by every stage that simulates."""

    rate_hz: Annotated[int, Field(ge=30, le=10000)] = Field(240, description="physics "
                                                            "steps per second, Hz")
    hold_max_force: PosFloat = Field(200.0, description="N, bound of the holding constraint")
    hold_lead: NonNegFloat = Field(
        5.0,
        description="pivot lead in steps of u*dt: PyBullet's fixed constraint lags the pivot by "
        "about 5 steps (its internal ERP is 0.2 and changeConstraint's erp does not reach a "
        "multibody constraint), so leading by 5 removes the lag",
    )
    max_joint_speed: PosFloat = Field(
        90.0, description="rad/s; above this the simulation is declared diverged"
    )
    mate_force_factor: Annotated[float, Field(ge=1.0, le=1e4)] = Field(
        10.0,
        description="a mated terminal's constraint holds this times hold_max_force: a mated "
        "connector holds harder than the gripper pulls, so a taut pull saturates the gripper "
        "rather than dragging the terminal out (1: the same limit, the model before "
        "2026-12-15, where the two constraints fight and PyBullet can diverge)",
    )
    hold_max_lag_m: NonNegFloat = Field(
        0.005,
        description="m; the gripper's pivot is kept within this of the held terminal (checked "
        "every 8 steps): a force-limited gripper that cannot follow stalls instead of winding "
        "its reference up (0: no limit, the model before 2026-12-15)",
    )
    hold_max_lag_rad: NonNegFloat = Field(
        0.05, description="rad; the same for the pivot's angle (0: no limit)"
    )
    joint_friction: Literal["torque", "motors"] = Field(
        "torque",
        description="how the joints' Coulomb friction is applied: 'torque' adds a saturated "
        "viscous torque to the spring torques (the solver has nothing to iterate on); 'motors' "
        "is PyBullet's zero-target velocity motors with the friction as max force, the model "
        "before 2026-12-15, several times dearer per step (docs/methods.md#simulator)",
    )

