"""Top-down picks off the moving belt: the plan (a joint timeline with named phases) and its executor.

A pick is one chain of continuous segments (joint position, velocity and acceleration join exactly):

=========== ====================================================================================
approach    ruckig from the current state to the pregrasp above where the object *will* be when the
            arm arrives (fixed-point intercept), arriving with the TCP at the belt velocity (from rest
            below the pregrasp height, e.g. at a drop point, it first rises straight up)
descend     belt-frame line down ``pregrasp_height_m`` (:func:`control.cartesian.belt_frame_line`)
close       belt-frame hold while the fingers ramp closed; ends when both fingers settle (the
            executor then re-times the rest of the plan) or after the ramp time + CLOSE_MARGIN_S
lift        belt-frame line up ``lift_height_m``
transport   ruckig from the moving state to rest at the drop configuration (a drop point below the
            lift height is reached through the point above it at the lift height, passed sinking)
release     at rest for RELEASE_HOLD_S while the fingers open fully
done        at rest at the drop configuration; plan the next pick from there or ``go_to`` a pose
=========== ====================================================================================

The arm is executed kinematically: :meth:`PickExecutor.update`, called before every ``mj_step``, writes
the six arm joints' qpos AND qvel for ``data.time`` (and the finger controls). Objects are held by
pad friction only. Times are absolute sim times (s); positions world metres; yaw about world +z (rad).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Final, Literal

import mujoco
import numpy as np
import ruckig
from numpy.typing import ArrayLike, NDArray

from control.cartesian import (
    AxialLimits,
    BeltFrameSegment,
    StationarySegment,
    belt_frame_hold,
    belt_frame_line,
    belt_tracking_state,
    solve_top_down_exact,
)
from control.exceptions import (
    IKFailedError,
    InterceptNotConvergedError,
    PickPlanningError,
    TrajectoryDiscontinuityError,
    TrajectoryPlanningError,
)
from control.fingers import FingerCommand
from control.frames import as_transform, invert_transform, joint_vector, vector3
from control.ik import TopDownIK, ur_top_down_reach_excess_m
from control.kinematics import arm_kinematics
from control.trajectory import DEFAULT_JOINT_LIMITS, JointLimits, JointSegment, JointTrajectory, State, \
    intercept_segment, plan_segment
from robots import CLOSE_RAMP_MPS, FINGER_CTRL_MAX_M, MAX_OPENING_M, RobotNames, finger_ctrl_for_opening

#: Descent with empty fingers (m/s, m/s^2, m/s^3): brisk, as nothing is held yet (10 cm in 0.31 s).
DESCENT_LIMITS: Final[AxialLimits] = AxialLimits(velocity_mps=0.8, acceleration_mps2=6.0, jerk_mps3=120.0)
#: Lift with the object (m/s, m/s^2, m/s^3): the 5 m/s^2 under which friction grasps were verified (10 cm in
#: 0.34 s from rest to rest, 0.27 s ending at LIFT_END_SPEED_MPS).
LIFT_LIMITS: Final[AxialLimits] = AxialLimits(velocity_mps=0.8, acceleration_mps2=5.0, jerk_mps3=100.0)
#: Upward TCP speed (m/s) at the end of the lift: the transport swing takes over from a rising TCP instead
#: of from a stop, which saves the lift's braking; the swing then rises about 2 cm further (measured over
#: 30 picks: a median of 3.1 cm above the lift's end, 0.9 cm from a stop).
LIFT_END_SPEED_MPS: Final[float] = 0.4
#: Joint limits on the belt-frame lines: the ruckig velocity limit, but 4x its acceleration. A vertical TCP
#: line close to the base needs wrist 1 to turn about 3x faster than the TCP's lever suggests; the light
#: wrist joints can, and the 6 rad/s^2 of the big joint moves would stretch each 10 cm line to 0.6 s.
LINE_JOINT_LIMITS: Final[JointLimits] = JointLimits.uniform(acceleration_rad_s2=24.0, jerk_rad_s3=600.0)
#: Extra time (s) of the close beyond the ramp to full closure, if the fingers never settle earlier.
CLOSE_MARGIN_S: Final[float] = 0.15
#: Time (s) at rest above the bin with the fingers open: a 12 cm object held at mid-height falls clear of the
#: pads in 0.12 s, so the next swing cannot catch it.
RELEASE_HOLD_S: Final[float] = 0.12
#: Shortest time (s) from the end of the lift to the release: a grasp is judged by whether the object is
#: still held 0.5 s after a 10 cm lift, so a short swing to a nearby bin waits above it for the rest.
MIN_HOLD_BEFORE_RELEASE_S: Final[float] = 0.5
#: A swing (approach, transport) may take the TCP at most this far (m) below the lower of its two end
#: points (of a 10 cm lift, 7 cm stay under the object). A drop further below the lift is reached via the
#: point above it at the lift height, and a pick that starts at rest further below the pregrasp height
#: first rises straight up to it: a joint-space swing between different heights would cut the corner.
CLEARANCE_TOL_M: Final[float] = 0.03
#: Vertical TCP speed (m/s) at those via points (rising off the drop, sinking onto it), so that the arm
#: does not stop there: ``sqrt(2 * VIA_VERTICAL_DECELERATION_MPS2 * height)``, at most VIA_VERTICAL_SPEED_MPS.
#: 1 m/s^2 is about what the joint limits leave for braking the vertical motion near the drop point.
VIA_VERTICAL_DECELERATION_MPS2: Final[float] = 1.0
VIA_VERTICAL_SPEED_MPS: Final[float] = 0.8
#: At most this many via points lift a sagging swing (see PickExecutor._high_swing).
MAX_CLEARANCE_VIAS: Final[int] = 2
#: Sampling period (s) of the clearance check.
CLEARANCE_SAMPLE_S: Final[float] = 0.02

PHASES: Final[tuple[str, ...]] = ("approach", "descend", "close", "lift", "transport", "release", "done")
Phase = Literal["approach", "descend", "close", "lift", "transport", "release", "done"]
ExecutorPhase = Literal["idle", "move", "approach", "descend", "close", "lift", "transport", "release", "done"]


@dataclass(frozen=True)
class PickRequest:
    """One object to pick off the belt and where to drop it.

    Attributes:
        grasp_position_m: World TCP target (m, (3,)) at ``reference_time_s``: where the TCP must be at grasp
            if the object were still where it was at that time. The belt carries it on at
            ``belt_velocity_mps``.
        yaw_rad: Grasp yaw about world +z (rad): the fingers close along ``Rz(yaw) @ (0, 1, 0)``; yaw and
            yaw + pi are the same grasp.
        opening_m: Pad opening before the descent (m), in (0, MAX_OPENING_M].
        reference_time_s: Sim time (s) at which the object was at ``grasp_position_m``.
        belt_velocity_mps: Belt velocity (world, m/s, (3,)).
        drop_position_m: World TCP point above the bin where the fingers open (m, (3,)).
        pregrasp_height_m: Height of the pregrasp above the grasp (m); the descent length.
        lift_height_m: Lift above the grasp before the transport (m).
    """

    grasp_position_m: NDArray[np.float64]
    yaw_rad: float
    opening_m: float
    reference_time_s: float
    belt_velocity_mps: NDArray[np.float64]
    drop_position_m: NDArray[np.float64]
    pregrasp_height_m: float = 0.10
    lift_height_m: float = 0.10

    def __post_init__(self) -> None:
        for name in ("grasp_position_m", "belt_velocity_mps", "drop_position_m"):
            v = vector3(getattr(self, name), name=name)
            v.setflags(write=False)
            object.__setattr__(self, name, v)
        for name in ("yaw_rad", "opening_m", "reference_time_s", "pregrasp_height_m", "lift_height_m"):
            value = float(getattr(self, name))
            if not np.isfinite(value):
                raise ValueError(f"PickRequest.{name} must be finite, got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        if not 0.0 < self.opening_m <= MAX_OPENING_M + 1e-9:
            raise ValueError(f"PickRequest.opening_m must be in (0, {MAX_OPENING_M}] m, got {self.opening_m}")
        if self.pregrasp_height_m <= 0.0 or self.lift_height_m <= 0.0:
            raise ValueError("PickRequest.pregrasp_height_m and lift_height_m must be positive (m), got "
                             f"{self.pregrasp_height_m} and {self.lift_height_m}")

    def grasp_point_at(self, t_s: float) -> NDArray[np.float64]:
        """World TCP grasp point (m) at sim time ``t_s``: it rides the belt."""
        return self.grasp_position_m + self.belt_velocity_mps * (float(t_s) - self.reference_time_s)


@dataclass(eq=False)
class PickPlan:
    """A planned pick: the joint timeline and its phase boundaries (absolute sim times, s).

    ``t_start <= t_pregrasp <= t_grasp <= t_closed <= t_lifted <= t_drop <= t_opened == t_end``.
    Until the close has settled (``close_settled``), ``t_closed`` and everything after it are the latest
    they can be (the close at its full ramp time + margin); :class:`PickExecutor` moves them earlier in
    place when the fingers settle sooner.

    Attributes:
        request: What was asked for.
        trajectory: The joint chain; its clock's 0 is ``t_start`` (use :meth:`at` for absolute times).
        segments: The segments of each phase ("approach" ... "release"), in order: "approach" may start
            with a vertical rise, "transport" may end with the sink onto a drop point below the lift.
        yaw_used_rad: The grasp yaw realised (the requested one or it + pi).
        q_pregrasp_rad, q_grasp_rad, q_drop_rad: Joint configurations at t_pregrasp, t_grasp and t_drop.
    """

    request: PickRequest
    trajectory: JointTrajectory
    segments: dict[str, list[object]]
    t_start: float
    t_pregrasp: float
    t_grasp: float
    t_closed: float
    t_lifted: float
    t_drop: float
    t_opened: float
    t_end: float
    yaw_used_rad: float
    q_pregrasp_rad: NDArray[np.float64]
    q_grasp_rad: NDArray[np.float64]
    q_drop_rad: NDArray[np.float64]
    close_settled: bool = False
    _close_full: BeltFrameSegment | None = field(default=None, repr=False)
    _q_above_drop: NDArray[np.float64] | None = field(default=None, repr=False)

    def at(self, t_s: float) -> State:
        """Joint state ``(q, qd, qdd)`` at sim time ``t_s`` (clamped to [t_start, t_end])."""
        return self.trajectory.at(float(t_s) - self.t_start)

    def phase_at(self, t_s: float) -> Phase:
        """The phase at sim time ``t_s``; before ``t_start`` it is "approach", from ``t_end`` on "done"."""
        t = float(t_s)
        for phase, t_end in zip(PHASES, (self.t_pregrasp, self.t_grasp, self.t_closed, self.t_lifted,
                                         self.t_drop, self.t_opened)):
            if t < t_end:
                return phase  # type: ignore[return-value]
        return "done"

    @property
    def cycle_time_s(self) -> float:
        """``t_end - t_start`` (s)."""
        return self.t_end - self.t_start

    @property
    def phase_durations_s(self) -> dict[str, float]:
        """Duration (s) of each phase from "approach" to "release"."""
        bounds = (self.t_start, self.t_pregrasp, self.t_grasp, self.t_closed, self.t_lifted, self.t_drop,
                  self.t_opened)
        return {phase: bounds[i + 1] - bounds[i] for i, phase in enumerate(PHASES[:-1])}


def _via_speed(height_m: float) -> float:
    """Vertical TCP speed (m/s) at a via point ``height_m`` above or below the end of the motion."""
    return min(float(np.sqrt(2.0 * VIA_VERTICAL_DECELERATION_MPS2 * max(height_m, 0.0))), VIA_VERTICAL_SPEED_MPS)


def pad_contacts(model: mujoco.MjModel, data: mujoco.MjData, robot: RobotNames, body_id: int) -> tuple[bool, bool]:
    """Whether body ``body_id`` touches the (left, right) pad geom, from the contacts in ``data.contact``."""
    pads = [model.geom(name).id for name in robot.pad_geoms]
    touching = [False, False]
    if data.ncon == 0:
        return False, False
    geom1, geom2 = data.contact.geom1[: data.ncon], data.contact.geom2[: data.ncon]
    for side, pad in enumerate(pads):
        other = np.concatenate([geom2[geom1 == pad], geom1[geom2 == pad]])
        touching[side] = bool(np.any(model.geom_bodyid[other] == body_id))
    return touching[0], touching[1]


class PickExecutor:
    """Plans picks and plays them back on a robot in a MuJoCo model, one physics step at a time.

    Args:
        model, data: The compiled model with the robot (and anything else) and its state.
        robot: The robot's names (``robots.add_robot``).
        T_world_base: World pose of the arm's base (4x4).
        ik: Top-down IK of the arm (built if None; reuse one, it compiles a model).
        joint_limits: Limits of the ruckig segments (approach, transport, go_to).

    Call :meth:`update` before every ``mj_step``. Until the first plan or move it holds the arm where
    ``data.qpos`` has it, at zero velocity.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        robot: RobotNames,
        *,
        T_world_base: ArrayLike,
        ik: TopDownIK | None = None,
        joint_limits: JointLimits = DEFAULT_JOINT_LIMITS,
    ) -> None:
        self.model, self.data, self.robot = model, data, robot
        self.T_world_base = as_transform(T_world_base)
        self.ik = ik if ik is not None else TopDownIK(arm="ur5e")
        self.joint_limits = joint_limits
        self.qpos_adr = np.array([model.joint(j).qposadr[0] for j in robot.arm_joints])
        self.dof_adr = np.array([model.joint(j).dofadr[0] for j in robot.arm_joints])
        self.fingers = FingerCommand(model, data, robot)
        self._mode: Literal["idle", "move", "pick"] = "idle"
        self._hold_q = data.qpos[self.qpos_adr].copy()
        self._move: JointSegment | None = None
        self._move_t0 = 0.0
        self._plan: PickPlan | None = None
        self._finger_stage = 0  # 0: opened for the approach, 1: closing, 2: opened for the release

    # --- state ----------------------------------------------------------------------------------------------
    def state_at(self, t_s: float) -> State:
        """The commanded arm state ``(q, qd, qdd)`` at sim time ``t_s``."""
        if self._mode == "pick" and self._plan is not None:
            return self._plan.at(t_s)
        if self._mode == "move" and self._move is not None and float(t_s) < self._move_t0 + self._move.duration_s:
            return self._move.at(float(t_s) - self._move_t0)
        zeros = np.zeros_like(self._hold_q)
        return self._hold_q.copy(), zeros, zeros.copy()

    @property
    def current_plan(self) -> PickPlan | None:
        """The pick being executed (or the last one), None during/after a :meth:`go_to`."""
        return self._plan if self._mode == "pick" else None

    @property
    def busy(self) -> bool:
        """True while a pick or a move is still running at ``data.time``."""
        t = float(self.data.time)
        if self._mode == "pick" and self._plan is not None:
            return t < self._plan.t_end
        if self._mode == "move" and self._move is not None:
            return t < self._move_t0 + self._move.duration_s
        return False

    @property
    def phase(self) -> ExecutorPhase:
        """The pick phase at ``data.time``; "move" during a :meth:`go_to`, "idle" otherwise."""
        t = float(self.data.time)
        if self._mode == "pick" and self._plan is not None:
            return self._plan.phase_at(t)
        if self._mode == "move" and self.busy:
            return "move"
        return "idle"

    # --- planning -------------------------------------------------------------------------------------------
    def _exact_ik(self, p_world: NDArray[np.float64], yaw: float, q_start: NDArray[np.float64], *, stage: str,
                  when: str) -> tuple[NDArray[np.float64], float]:
        """Exact top-down IK warm-started from ``q_start``; if that fails, from ``q_start`` turned about the
        base joint to face the target (a local solver warm-started half a turn away, e.g. for a bin behind
        the base, runs into the elbow's limit)."""
        try:
            return solve_top_down_exact(self.ik, position_m=p_world, yaw_rad=yaw, q_start_rad=q_start,
                                        T_world_base=self.T_world_base)
        except IKFailedError as error:
            q_facing = self._facing(q_start, p_world)
            if q_facing is not None:
                try:
                    return solve_top_down_exact(self.ik, position_m=p_world, yaw_rad=yaw, q_start_rad=q_facing,
                                                T_world_base=self.T_world_base)
                except IKFailedError:
                    pass
            raise self._unreachable(stage, p_world, when, error) from None

    def _facing(self, q: NDArray[np.float64], p_world: NDArray[np.float64]) -> NDArray[np.float64] | None:
        """``q`` with the base joint turned (the shorter way, inside its range) so that the TCP's bearing
        about the base axis is that of ``p_world``; None if it already faces it or cannot turn."""
        T_base_world = invert_transform(self.T_world_base)
        p_tcp = T_base_world[:3, :3] @ self._tcp_world(q)[:3, 3] + T_base_world[:3, 3]
        p_target = T_base_world[:3, :3] @ np.asarray(p_world, dtype=float) + T_base_world[:3, 3]
        turn = float(np.arctan2(p_target[1], p_target[0]) - np.arctan2(p_tcp[1], p_tcp[0]))
        turn = (turn + np.pi) % (2 * np.pi) - np.pi
        lim = self.joint_limits
        lo, hi = (-np.inf, np.inf) if lim.position_min_rad is None else (lim.position_min_rad[0], lim.position_max_rad[0])
        for base in (q[0] + turn, q[0] + turn - np.sign(turn) * 2 * np.pi):
            if abs(turn) > 1e-3 and lo <= base <= hi:
                q_facing = np.array(q, dtype=float)
                q_facing[0] = base
                return q_facing
        return None

    def _unreachable(self, stage: str, p_world: NDArray[np.float64], when: str, error: Exception) -> PickPlanningError:
        T_base_world = invert_transform(self.T_world_base)
        p_base = T_base_world[:3, :3] @ p_world + T_base_world[:3, 3]
        reach = ""
        if self.ik.arm == "ur5e":
            excess = ur_top_down_reach_excess_m(p_base)
            reach = (f" ({excess * 100:.1f} cm beyond the top-down workspace)" if excess > 0
                     else " (inside the top-down workspace)")
        return PickPlanningError(
            f"the {stage} TCP point {np.round(p_world, 3).tolist()} m {when}{reach} cannot be reached: {error}",
            reason="unreachable", stage=stage)

    def _line(
        self, *, stage: str, v: NDArray[np.float64], q_start: NDArray[np.float64], p_start: NDArray[np.float64],
        yaw: float, dz: float, duration: float | None = None, limits: AxialLimits | None = None,
        end_speed_mps: float = 0.0,
    ) -> BeltFrameSegment:
        """A belt-frame line (``duration`` None) or hold; IK and speed failures become "unreachable"."""
        try:
            if duration is None:
                assert limits is not None
                return belt_frame_line(ik=self.ik, q_start=q_start, p_start_world=p_start, yaw_rad=yaw, dz_m=dz,
                                       belt_velocity_mps=v, T_world_base=self.T_world_base, limits=limits,
                                       joint_limits=LINE_JOINT_LIMITS, end_speed_mps=end_speed_mps)
            return belt_frame_hold(ik=self.ik, q_start=q_start, p_start_world=p_start, yaw_rad=yaw,
                                   duration_s=duration, belt_velocity_mps=v, T_world_base=self.T_world_base,
                                   joint_limits=LINE_JOINT_LIMITS)
        except (IKFailedError, TrajectoryPlanningError) as error:
            what = f"{dz * 100:+.0f} cm belt-frame line" if duration is None else f"{duration:.2f} s belt-frame hold"
            raise self._unreachable(stage, np.asarray(p_start), f"(start of a {what})", error) from None

    @staticmethod
    def _planning_error(error: TrajectoryPlanningError, stage: str) -> PickPlanningError:
        beyond_range = error.result_code == int(ruckig.Result.ErrorPositionalLimits)
        return PickPlanningError(str(error), reason="unreachable" if beyond_range else "trajectory", stage=stage)

    def _ruckig(self, *, stage: str, start: State, target: tuple) -> JointSegment:
        """Ruckig from ``start`` to ``target = (q, qd | None, qdd | None)`` under the executor's joint limits."""
        try:
            return plan_segment(q_start=start[0], qd_start=start[1], qdd_start=start[2], q_target=target[0],
                                qd_target=target[1], qdd_target=target[2], limits=self.joint_limits)
        except TrajectoryPlanningError as error:
            raise self._planning_error(error, stage) from None

    def _tcp_world(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        return arm_kinematics(self.ik.arm).tcp_pose(q, T_world_base=self.T_world_base)

    def _vertical_state(self, q: NDArray[np.float64], vz_mps: float, *, stage: str) -> State:
        qd, qdd = belt_tracking_state(q, tcp_velocity_mps=[0.0, 0.0, vz_mps], T_world_base=self.T_world_base,
                                      arm=self.ik.arm)
        excess = self._limit_excess(qd, qdd)
        if excess is not None:
            raise PickPlanningError(f"moving the TCP vertically at {vz_mps:+.2f} m/s there {excess}",
                                    reason="unreachable", stage=stage)
        return q, qd, qdd

    def _limit_excess(self, qd: NDArray[np.float64], qdd: NDArray[np.float64]) -> str | None:
        """None if (qd, qdd) are within the ruckig limits, else what exceeds them (near a singularity)."""
        lim = self.joint_limits
        for name, values, bound, unit in (("speed", qd, lim.velocity_rad_s, "rad/s"),
                                          ("acceleration", qdd, lim.acceleration_rad_s2, "rad/s^2")):
            ratio = np.abs(values) / bound
            if np.max(ratio) > 1.0:
                j = int(np.argmax(ratio))
                return (f"needs joint {j} at a {name} of {abs(values[j]):.2f} {unit}, above its {bound[j]:.2f} "
                        f"{unit} limit (near the edge of the workspace or a singularity)")
        return None

    def plan(self, request: PickRequest, *, now_s: float) -> PickPlan:
        """Plan ``request`` from the executor's commanded state at ``now_s`` (normally ``data.time``).

        Raises:
            PickPlanningError: ``reason="unreachable"`` when the pregrasp, grasp, lift or drop is out of
                reach, against a joint limit or needs a joint beyond its speed limit (``stage`` and the
                message say which and why); ``"intercept"`` when the object moves too fast to catch;
                ``"trajectory"`` when ruckig fails otherwise or a swing would dip too low.
        """
        now = float(now_s)
        start = self.state_at(now)
        v = request.belt_velocity_mps
        up_pre = np.array([0.0, 0.0, request.pregrasp_height_m])
        T = self.T_world_base
        z_pre = float(request.grasp_position_m[2] + request.pregrasp_height_m)

        # approach, 1: rise straight up first when starting at rest below the pregrasp height (e.g. at a drop)
        approach: list[object] = []
        T_tcp = self._tcp_world(start[0])
        at_rest = float(np.max(np.abs(start[1]))) < 1e-9
        if at_rest and T_tcp[2, 2] < -0.999 and T_tcp[2, 3] < z_pre - CLEARANCE_TOL_M:
            yaw_start = float(np.arctan2(T_tcp[1, 0], T_tcp[0, 0]))
            p_rise = np.array([T_tcp[0, 3], T_tcp[1, 3], z_pre])
            q_rise, _ = self._exact_ik(p_rise, yaw_start, start[0], stage="approach", when="above the start")
            rise = self._ruckig(stage="approach", start=start,
                                target=self._vertical_state(q_rise, _via_speed(z_pre - T_tcp[2, 3]), stage="approach"))
            approach.append(rise)
            start = rise.end_state
        t_from = now + sum(seg.duration_s for seg in approach)  # type: ignore[attr-defined]

        # approach, 2: fixed-point intercept of the pregrasp that rides the belt
        warm = [start[0]]
        yaw_used = [request.yaw_rad]
        excess: list[str | None] = [None]
        lim = self.joint_limits

        def target_fn(T_arrival: float) -> tuple[NDArray[np.float64], ...]:
            t_arrival = t_from + T_arrival
            p = request.grasp_point_at(t_arrival) + up_pre
            q, yaw_used[0] = self._exact_ik(p, request.yaw_rad, warm[0], stage="pregrasp",
                                            when=f"at t = {t_arrival:.3f} s")
            warm[0] = q
            qd, qdd = belt_tracking_state(q, tcp_velocity_mps=v, T_world_base=T, arm=self.ik.arm)
            # An early guess of the arrival time may lie near the workspace's edge; only the final one counts.
            excess[0] = self._limit_excess(qd, qdd)
            return (q, np.clip(qd, -lim.velocity_rad_s, lim.velocity_rad_s),
                    np.clip(qdd, -lim.acceleration_rad_s2, lim.acceleration_rad_s2))

        z_low = min(float(self._tcp_world(start[0])[2, 3]), z_pre)
        for n_vias in range(MAX_CLEARANCE_VIAS + 1):
            try:
                intercept, T_arrival = intercept_segment(q_start=start[0], qd_start=start[1], qdd_start=start[2],
                                                         target_fn=target_fn, limits=self.joint_limits)
            except InterceptNotConvergedError as error:
                raise PickPlanningError(str(error), reason="intercept", stage="approach") from None
            except TrajectoryPlanningError as error:
                if excess[0] is None:
                    raise self._planning_error(error, "approach") from None
            if excess[0] is not None:
                raise PickPlanningError(f"riding the belt at the pregrasp {excess[0]}", reason="unreachable",
                                        stage="pregrasp")
            z_min, t_min = self._lowest_point(intercept)
            if z_min >= z_low - CLEARANCE_TOL_M:
                break
            if n_vias == MAX_CLEARANCE_VIAS:
                raise self._clearance_error(z_min, z_low, "approach")
            # The swing sags: pass its lowest point raised to z_low, then intercept again from there.
            via = self._raised_via(intercept, t_min, z_low, stage="approach")
            to_via = self._ruckig(stage="approach", start=start, target=via)
            approach.append(to_via)
            start = to_via.end_state
            t_from += to_via.duration_s
        approach.append(intercept)
        q_pre = intercept.end_state[0]
        # The pregrasp was planned for arrival at t_from + T_arrival (|T_arrival - duration| <= 0.1 ms).
        p_pre = request.grasp_point_at(t_from + T_arrival) + up_pre

        descend = self._line(stage="grasp", v=v, q_start=q_pre, p_start=p_pre, yaw=yaw_used[0],
                             dz=-request.pregrasp_height_m, limits=DESCENT_LIMITS)
        q_grasp, p_grasp = descend.end_state[0], descend.p_tcp_world_m[-1]
        ramp_s = (FINGER_CTRL_MAX_M - finger_ctrl_for_opening(request.opening_m)) / CLOSE_RAMP_MPS
        close_full = self._line(stage="grasp", v=v, q_start=q_grasp, p_start=p_grasp, yaw=yaw_used[0], dz=0.0,
                                duration=ramp_s + CLOSE_MARGIN_S)
        lift, transport, q_drop, q_high = self._lift_and_transport(request, close_full, yaw_used[0], fixed=None)
        release = StationarySegment(q_drop, duration_s=RELEASE_HOLD_S)

        segments = {"approach": approach, "descend": [descend], "close": [close_full], "lift": [lift],
                    "transport": transport, "release": [release]}
        plan = PickPlan(request=request, trajectory=JointTrajectory(), segments={}, t_start=now,
                        t_pregrasp=0.0, t_grasp=0.0, t_closed=0.0, t_lifted=0.0, t_drop=0.0,
                        t_opened=0.0, t_end=0.0, yaw_used_rad=yaw_used[0], q_pregrasp_rad=q_pre.copy(),
                        q_grasp_rad=q_grasp.copy(), q_drop_rad=q_drop.copy(), _close_full=close_full,
                        _q_above_drop=q_high)
        self._set_timeline(plan, segments)
        return plan

    def _lowest_point(self, segment: JointSegment) -> tuple[float, float]:
        """(lowest TCP height (world z, m), time (s) into ``segment``), sampled every CLEARANCE_SAMPLE_S."""
        n = max(int(np.ceil(segment.duration_s / CLEARANCE_SAMPLE_S)), 1)
        times = np.linspace(0.0, segment.duration_s, n + 1)
        z = np.array([self._tcp_world(q)[2, 3] for q in segment.sample(times)[0]])
        i = int(np.argmin(z))
        return float(z[i]), float(times[i])

    def _raised_via(self, segment: JointSegment, t_s: float, z_m: float, *, stage: str) -> State:
        """The state of ``segment`` at ``t_s`` with the TCP lifted straight up to ``z_m`` (same joint velocity)."""
        q, qd, _ = segment.at(t_s)
        T_tcp = self._tcp_world(q)
        p = np.array([T_tcp[0, 3], T_tcp[1, 3], z_m])
        yaw = float(np.arctan2(T_tcp[1, 0], T_tcp[0, 0]))
        q_via, _ = self._exact_ik(p, yaw, q, stage=stage, when="(a via point that keeps the swing high)")
        lim = self.joint_limits.velocity_rad_s
        return q_via, np.clip(qd, -lim, lim), np.zeros_like(qd)

    def _clearance_error(self, z_min: float, z_low: float, stage: str) -> PickPlanningError:
        return PickPlanningError(
            f"the {stage} swing would take the TCP down to z = {z_min:.3f} m, {(z_low - z_min) * 100:.1f} cm "
            f"below the lower of its end points (z = {z_low:.3f} m), where it could hit the belt or its rails, "
            f"even through {MAX_CLEARANCE_VIAS} via points", reason="trajectory", stage=stage)

    def _high_swing(self, *, stage: str, start: State, target: tuple, z_low: float) -> list[JointSegment]:
        """Ruckig from ``start`` to ``target`` that keeps the TCP above ``z_low - CLEARANCE_TOL_M``.

        A joint-space swing between configurations far apart (e.g. an extended and a folded elbow) sags
        between them; each sag is lifted by splitting the segment at its lowest point, raised to ``z_low``
        and passed at the original joint velocity (at most MAX_CLEARANCE_VIAS times).
        """
        segments = [self._ruckig(stage=stage, start=start, target=target)]
        for _ in range(MAX_CLEARANCE_VIAS + 1):
            lows = [self._lowest_point(seg) for seg in segments]
            k = int(np.argmin([z for z, _ in lows]))
            z_min, t_min = lows[k]
            if z_min >= z_low - CLEARANCE_TOL_M:
                return segments
            if len(segments) > MAX_CLEARANCE_VIAS:
                break
            seg = segments[k]
            via = self._raised_via(seg, t_min, z_low, stage=stage)
            first = self._ruckig(stage=stage, start=seg.start_state, target=via)
            segments[k:k + 1] = [first, self._ruckig(stage=stage, start=first.end_state, target=seg.end_state)]
        raise self._clearance_error(z_min, z_low, stage)

    def _transport(
        self, request: PickRequest, lift: BeltFrameSegment, q_drop: NDArray[np.float64],
        q_high: NDArray[np.float64] | None,
    ) -> list[JointSegment]:
        """Ruckig from the lift's end to rest at ``q_drop``, kept at the lift height (:meth:`_high_swing`);
        via ``q_high`` (above the drop at the lift height, passed sinking) when the drop is lower."""
        z_lift = float(lift.p_tcp_world_m[-1, 2])
        if q_high is None:
            segments = self._high_swing(stage="transport", start=lift.end_state, target=(q_drop, None, None),
                                        z_low=min(z_lift, float(request.drop_position_m[2])))
        else:
            height = z_lift - float(request.drop_position_m[2])
            via = self._vertical_state(q_high, -_via_speed(height), stage="drop")
            swing = self._high_swing(stage="transport", start=lift.end_state, target=via, z_low=z_lift)
            segments = [*swing, self._ruckig(stage="transport", start=swing[-1].end_state,
                                             target=(q_drop, None, None))]
        short_s = MIN_HOLD_BEFORE_RELEASE_S - sum(seg.duration_s for seg in segments)
        if short_s > 0:
            segments.append(StationarySegment(q_drop, duration_s=short_s))
        return segments

    def _lift_and_transport(
        self, request: PickRequest, close: BeltFrameSegment, yaw: float,
        *, fixed: tuple[NDArray[np.float64], NDArray[np.float64] | None] | None,
    ) -> tuple[BeltFrameSegment, list[JointSegment], NDArray[np.float64], NDArray[np.float64] | None]:
        q_closed, p_closed = close.end_state[0], close.p_tcp_world_m[-1]
        lift = self._line(stage="lift", v=request.belt_velocity_mps, q_start=q_closed, p_start=p_closed, yaw=yaw,
                          dz=request.lift_height_m, limits=LIFT_LIMITS, end_speed_mps=LIFT_END_SPEED_MPS)
        if fixed is not None:
            return lift, self._transport(request, lift, *fixed), fixed[0], fixed[1]
        drop = request.drop_position_m
        z_lift = float(lift.p_tcp_world_m[-1, 2])
        p_high = np.array([drop[0], drop[1], z_lift]) if drop[2] < z_lift - CLEARANCE_TOL_M else None
        # The drop yaw is free, and for a top-down TCP on the wrist-3 axis it is wrist 3 alone: turn wrist 3
        # towards 0 as far as it can without travelling more than the other joints (so at no cost in time).
        # That keeps it centred pick after pick, where the quickest drop yaw would wind it up to its limit.
        q_lift = lift.end_state[0]
        q_drop, _ = self._exact_ik(drop, yaw, q_lift, stage="drop", when="above the bin")
        travel = float(np.max(np.abs(q_drop[:5] - q_lift[:5])))
        q_drop[5] = float(np.clip(0.0, q_lift[5] - travel, q_lift[5] + travel))
        q_high = None
        if p_high is not None:
            q_high, _ = self._exact_ik(p_high, yaw, q_drop, stage="drop", when="above the drop point")
            q_high[5] = q_drop[5]
        return lift, self._transport(request, lift, q_drop, q_high), q_drop, q_high

    def _set_timeline(self, plan: PickPlan, segments: dict[str, list[object]]) -> None:
        """Chain ``segments`` (phase order) into ``plan.trajectory`` and set the phase times from them."""
        try:
            chain = [seg for name in PHASES[:-1] for seg in segments[name]]
            plan.trajectory = JointTrajectory(chain)  # type: ignore[arg-type]  # segment-like, duck-typed
        except TrajectoryDiscontinuityError as error:  # a bug, not a user error: the segments are built to join
            raise PickPlanningError(f"internal: segments do not join ({error})", reason="trajectory") from None
        plan.segments = segments
        t = plan.t_start
        bounds = []
        for name in PHASES[:-1]:
            t += sum(seg.duration_s for seg in segments[name])  # type: ignore[attr-defined]
            bounds.append(t)
        (plan.t_pregrasp, plan.t_grasp, plan.t_closed, plan.t_lifted, plan.t_drop, plan.t_opened) = bounds
        plan.t_end = plan.t_opened

    def _cut_close(self, plan: PickPlan, t_s: float) -> None:
        """The fingers settled at ``t_s``: end the close at the next hold sample and re-time the rest."""
        full = plan._close_full
        assert full is not None
        k = int(np.searchsorted(plan.t_grasp + full.times_s, t_s - 1e-9, side="left"))
        plan.close_settled = True
        if k >= full.times_s.size - 1:
            return
        close = full.truncated(k + 1)
        try:
            lift, transport, _, _ = self._lift_and_transport(plan.request, close, plan.yaw_used_rad,
                                                             fixed=(plan.q_drop_rad, plan._q_above_drop))
        except PickPlanningError:
            return  # keep the full close: it was planned and checked already
        segments = dict(plan.segments)
        segments.update(close=[close], lift=[lift], transport=transport)
        self._set_timeline(plan, segments)

    # --- execution ------------------------------------------------------------------------------------------
    def start(self, plan: PickPlan) -> None:
        """Execute ``plan`` from now on (it must have been planned from the executor's current state).

        Raises:
            PickPlanningError: ``reason="stale_plan"`` if the arm's commanded state at ``plan.t_start`` is
                not the plan's start state (re-plan with ``now_s=data.time``).
        """
        expected = self.state_at(plan.t_start)
        actual = plan.at(plan.t_start)
        if (np.max(np.abs(expected[0] - actual[0])) > 1e-6 or np.max(np.abs(expected[1] - actual[1])) > 1e-5):
            raise PickPlanningError("the plan starts from another arm state than the executor's; re-plan it "
                                    "with now_s=data.time right before start()", reason="stale_plan")
        self._plan, self._mode, self._move = plan, "pick", None
        self.fingers.open(plan.request.opening_m, t_s=plan.t_start)
        self._finger_stage = 0

    def go_to(self, q_target: ArrayLike, *, now_s: float) -> JointSegment:
        """Move (ruckig, time-optimal) from the commanded state at ``now_s`` to rest at ``q_target`` (rad).

        Replaces whatever runs; the fingers keep their command. Returns the segment (its ``duration_s``).
        """
        q = joint_vector(q_target, name="q_target", n=self.qpos_adr.size)
        start = self.state_at(now_s)
        segment = self._ruckig(stage="go_to", start=start, target=(q, None, None))
        self._move, self._move_t0, self._mode = segment, float(now_s), "move"
        self._plan = None
        self._hold_q = q.copy()
        return segment

    def update(self) -> None:
        """Write the arm's qpos and qvel and the finger controls for ``data.time``; call before each mj_step."""
        t = float(self.data.time)
        plan = self._plan if self._mode == "pick" else None
        if plan is not None:
            if self._finger_stage == 0 and t >= plan.t_grasp:
                self.fingers.close(t_s=plan.t_grasp)
                self._finger_stage = 1
            if self._finger_stage == 1 and not plan.close_settled and t < plan.t_closed:
                if self.fingers.is_settled(self.data):
                    self._cut_close(plan, t)
            if self._finger_stage < 2 and t >= plan.t_drop:
                self.fingers.open(MAX_OPENING_M, t_s=plan.t_drop)
                self._finger_stage = 2
            if t >= plan.t_end:
                self._hold_q = plan.q_drop_rad.copy()
        q, qd, _ = self.state_at(t)
        self.data.qpos[self.qpos_adr] = q
        self.data.qvel[self.dof_adr] = qd
        self.fingers.update(t)
