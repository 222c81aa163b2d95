"""Jerk-limited, time-synchronised joint trajectories with ruckig (Community build, offline use).

Every segment is a state-to-state ruckig trajectory: from (q, qd, qdd) to a target (q, qd, qdd) in the
shortest time the velocity, acceleration and jerk limits allow, all joints arriving together. Multi-point
motions are chains of such segments (:class:`JointTrajectory`); ruckig's ``intermediate_positions`` is
never used, because in the Community build it sends the waypoints to a remote cloud API.

Units: joint positions rad, velocities rad/s, accelerations rad/s^2, jerks rad/s^3, times s from the
segment's (or chain's) start.
"""

from __future__ import annotations

import bisect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Final

import numpy as np
import ruckig
from numpy.typing import ArrayLike, NDArray

import robots
from control.exceptions import (
    InterceptNotConvergedError,
    TrajectoryDiscontinuityError,
    TrajectoryPlanningError,
)


N_JOINTS: Final[int] = len(robots.JOINT_NAMES)

#: Joint speed limit (rad/s): the UR5e's published 180 deg/s, the same for every joint.
MAX_JOINT_VELOCITY_RAD_S: Final[float] = robots.JOINT_SPEED_LIMIT_RAD_S
#: Joint acceleration limit (rad/s^2): a fast industrial pick (a UR5e's joints reach 180 deg/s in about a
#: quarter of a second); the held object sees at most about 6 m/s^2 at the TCP on a 0.5 m lever.
MAX_JOINT_ACCELERATION_RAD_S2: Final[float] = 20.0
#: Joint jerk limit (rad/s^3): the acceleration builds up in 0.08 s, smooth enough not to shake a held
#: object loose yet barely slower than a pure acceleration-limited move.
MAX_JOINT_JERK_RAD_S3: Final[float] = 300.0

#: Tolerances with which consecutive segments must join (rad, rad/s, rad/s^2).
CONTINUITY_TOL: Final[tuple[float, float, float]] = (1e-6, 1e-5, 1e-4)

State = tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]
"""A joint state ``(q_rad, qd_rad_s, qdd_rad_s2)``, each of shape (n,)."""


def _per_joint(value: float | ArrayLike, *, name: str, n: int) -> NDArray[np.float64]:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)).copy()
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0.0):
        raise ValueError(f"{name} must be positive and finite for every joint, got {value!r}")
    return arr


@dataclass(frozen=True)
class JointLimits:
    """Kinematic limits per joint (each shape (n,)); positions are optional bounds of the whole path.

    Build with :meth:`uniform` or pass arrays. With ``position_min_rad``/``position_max_rad``,
    :func:`plan_segment` rejects (result code ``ErrorPositionalLimits``) a segment whose path would leave
    the range. The check is ours, on the planned path's extrema: the Community build of ruckig ignores
    position limits, so it does not re-plan inside them.
    """

    velocity_rad_s: NDArray[np.float64]
    acceleration_rad_s2: NDArray[np.float64]
    jerk_rad_s3: NDArray[np.float64]
    position_min_rad: NDArray[np.float64] | None = None
    position_max_rad: NDArray[np.float64] | None = None
    _lists: tuple[list[float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        n = np.asarray(self.velocity_rad_s).size
        object.__setattr__(self, "velocity_rad_s", _per_joint(self.velocity_rad_s, name="velocity_rad_s", n=n))
        object.__setattr__(self, "acceleration_rad_s2",
                           _per_joint(self.acceleration_rad_s2, name="acceleration_rad_s2", n=n))
        object.__setattr__(self, "jerk_rad_s3", _per_joint(self.jerk_rad_s3, name="jerk_rad_s3", n=n))
        if (self.position_min_rad is None) != (self.position_max_rad is None):
            raise ValueError("give both position_min_rad and position_max_rad, or neither")
        if self.position_min_rad is not None:
            lo = np.broadcast_to(np.asarray(self.position_min_rad, dtype=float), (n,)).copy()
            hi = np.broadcast_to(np.asarray(self.position_max_rad, dtype=float), (n,)).copy()
            if np.any(lo >= hi):
                raise ValueError(f"position_min_rad must be below position_max_rad, got {lo} and {hi}")
            object.__setattr__(self, "position_min_rad", lo)
            object.__setattr__(self, "position_max_rad", hi)
        # ruckig wants plain lists; convert once.
        lists = (self.velocity_rad_s.tolist(), self.acceleration_rad_s2.tolist(), self.jerk_rad_s3.tolist())
        object.__setattr__(self, "_lists", lists)

    @property
    def n_joints(self) -> int:
        """Number of joints the limits are for."""
        return int(self.velocity_rad_s.size)

    @classmethod
    def uniform(
        cls,
        *,
        velocity_rad_s: float = MAX_JOINT_VELOCITY_RAD_S,
        acceleration_rad_s2: float = MAX_JOINT_ACCELERATION_RAD_S2,
        jerk_rad_s3: float = MAX_JOINT_JERK_RAD_S3,
        n_joints: int = N_JOINTS,
        joint_range_rad: ArrayLike | None = robots.JOINT_LIMITS_RAD,
    ) -> JointLimits:
        """The same limits for every joint; ``joint_range_rad`` (n x 2, rad) bounds positions (None: free)."""
        rng = None if joint_range_rad is None else np.asarray(joint_range_rad, dtype=float).reshape(n_joints, 2)
        return cls(
            velocity_rad_s=np.full(n_joints, velocity_rad_s),
            acceleration_rad_s2=np.full(n_joints, acceleration_rad_s2),
            jerk_rad_s3=np.full(n_joints, jerk_rad_s3),
            position_min_rad=None if rng is None else rng[:, 0],
            position_max_rad=None if rng is None else rng[:, 1],
        )


#: The cell's default limits: the constants above for all six joints, positions inside the UR5e's range.
DEFAULT_JOINT_LIMITS: Final[JointLimits] = JointLimits.uniform()


class JointSegment:
    """One time-optimal, jerk-limited ruckig trajectory between two joint states.

    Use :func:`plan_segment` to make one. ``at(t)`` clamps ``t`` to ``[0, duration_s]``: before the start
    it returns the start state, after the end the end state (including a non-zero end velocity; append a
    following segment to actually keep moving).
    """

    __slots__ = ("_trajectory", "duration_s", "start_state", "end_state")

    def __init__(self, trajectory: ruckig.Trajectory, *, start_state: State, end_state: State) -> None:
        self._trajectory = trajectory
        #: Duration of the segment (s).
        self.duration_s: float = float(trajectory.duration)
        #: Planned start and end states ``(q, qd, qdd)``.
        self.start_state = start_state
        self.end_state = end_state

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(self.start_state[0].size)

    def at(self, t_s: float) -> State:
        """State ``(q_rad, qd_rad_s, qdd_rad_s2)`` at ``t_s`` seconds after the segment's start (clamped)."""
        t = min(max(float(t_s), 0.0), self.duration_s)
        q, qd, qdd = self._trajectory.at_time(t)
        return np.asarray(q), np.asarray(qd), np.asarray(qdd)

    def sample(self, t_s: ArrayLike) -> State:
        """States at the times ``t_s`` (s, shape (m,)): arrays of shape (m, n) each, clamped like :meth:`at`."""
        times = np.atleast_1d(np.asarray(t_s, dtype=float))
        out = np.empty((3, times.size, self.n_joints))
        for i, t in enumerate(times):
            out[:, i, :] = self._trajectory.at_time(min(max(float(t), 0.0), self.duration_s))
        return out[0], out[1], out[2]


class _Planner:
    """Reusable ruckig objects for one number of joints (creating them per call costs microseconds)."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.otg = ruckig.Ruckig(n)
        self.inp = ruckig.InputParameter(n)


_PLANNERS: dict[int, _Planner] = {}


def _state(value: ArrayLike | None, *, name: str, n: int) -> NDArray[np.float64]:
    """``value`` as a float vector of shape (n,) (None: zeros); finiteness is checked by the caller."""
    if value is None:
        return np.zeros(n)
    arr = np.array(value, dtype=float)  # a copy: the segment keeps it as its start/end state
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},) (one value per joint), got shape {arr.shape}")
    return arr


def plan_segment(
    *,
    q_start: ArrayLike,
    qd_start: ArrayLike,
    qdd_start: ArrayLike | None = None,
    q_target: ArrayLike,
    qd_target: ArrayLike | None = None,
    qdd_target: ArrayLike | None = None,
    limits: JointLimits = DEFAULT_JOINT_LIMITS,
    minimum_duration_s: float | None = None,
) -> JointSegment:
    """Time-optimal jerk-limited segment from a start state to a target state, all joints synchronised.

    Args:
        q_start, qd_start, qdd_start: Start state (rad, rad/s, rad/s^2); ``qdd_start`` None = zeros.
        q_target, qd_target, qdd_target: Target state; velocity/acceleration None = zeros (come to rest).
        limits: Per-joint limits; the target velocity must lie within the velocity limit.
        minimum_duration_s: Stretch the segment to last at least this long (None: time-optimal).

    Raises:
        TrajectoryPlanningError: ruckig rejected the input or found no trajectory (its result code is
            attached as ``result_code``).
    """
    n = limits.n_joints
    q0, qd0, qdd0, q1, qd1, qdd1 = states = [
        _state(value, name=name, n=n)
        for value, name in ((q_start, "q_start"), (qd_start, "qd_start"), (qdd_start, "qdd_start"),
                            (q_target, "q_target"), (qd_target, "qd_target"), (qdd_target, "qdd_target"))
    ]
    if not np.isfinite(np.concatenate(states)).all():
        bad = [name for name, v in zip(("q_start", "qd_start", "qdd_start", "q_target", "qd_target", "qdd_target"),
                                       states) if not np.isfinite(v).all()]
        raise ValueError(f"non-finite values in {bad}; every joint state must be finite")

    planner = _PLANNERS.get(n)
    if planner is None:
        planner = _PLANNERS[n] = _Planner(n)
    inp = planner.inp
    inp.current_position = q0.tolist()
    inp.current_velocity = qd0.tolist()
    inp.current_acceleration = qdd0.tolist()
    inp.target_position = q1.tolist()
    inp.target_velocity = qd1.tolist()
    inp.target_acceleration = qdd1.tolist()
    inp.max_velocity, inp.max_acceleration, inp.max_jerk = limits._lists
    inp.minimum_duration = minimum_duration_s

    trajectory = ruckig.Trajectory(n)
    try:
        result = planner.otg.calculate(inp, trajectory)
    except ruckig.RuckigError as error:  # invalid input, e.g. a target velocity above the limit
        raise TrajectoryPlanningError(
            f"ruckig rejected the segment input: {str(error).strip()}; keep target velocities within the "
            "velocity limit and all inputs finite",
            result_code=int(ruckig.Result.ErrorInvalidInput),
        ) from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise TrajectoryPlanningError(
            f"ruckig found no trajectory ({result.name}); check that the target state can be reached "
            "within the acceleration and jerk limits",
            result_code=int(result),
        )
    if limits.position_min_rad is not None:
        _check_position_limits(trajectory, limits)
    return JointSegment(trajectory, start_state=(q0, qd0, qdd0), end_state=(q1, qd1, qdd1))


def _check_position_limits(trajectory: ruckig.Trajectory, limits: JointLimits) -> None:
    """Raise :class:`TrajectoryPlanningError` if the planned path leaves the position range."""
    lo, hi = limits.position_min_rad, limits.position_max_rad
    assert lo is not None and hi is not None
    for j, extrema in enumerate(trajectory.position_extrema):
        if extrema.min < lo[j] or extrema.max > hi[j]:
            raise TrajectoryPlanningError(
                f"joint {j} would sweep [{extrema.min:.3f}, {extrema.max:.3f}] rad, outside its range "
                f"[{lo[j]:.3f}, {hi[j]:.3f}] rad (overshoot while braking, or a target outside the range); "
                "pick a target inside the range (e.g. another wrist-3 turn) or arrive slower",
                result_code=int(ruckig.Result.ErrorPositionalLimits),
            )


class JointTrajectory:
    """A chain of :class:`JointSegment` played back to back; the chain's time 0 is the first segment's start.

    Segments must join continuously in position, velocity and acceleration (within
    :data:`CONTINUITY_TOL`); :meth:`append` checks it. ``at(t)`` clamps to ``[0, duration_s]``.
    """

    def __init__(self, segments: Sequence[JointSegment] = ()) -> None:
        self.segments: list[JointSegment] = []
        #: Start time (s) of each segment on the chain's clock.
        self.start_times_s: list[float] = []
        self.duration_s: float = 0.0
        for segment in segments:
            self.append(segment)

    def __len__(self) -> int:
        return len(self.segments)

    @property
    def end_state(self) -> State:
        """The state at the end of the chain; raises ``ValueError`` when the chain is empty."""
        if not self.segments:
            raise ValueError("the trajectory is empty: append a segment (plan_segment) first")
        return self.segments[-1].end_state

    def append(self, segment: JointSegment) -> None:
        """Add ``segment`` at the end; raises :class:`TrajectoryDiscontinuityError` if it does not start at
        the chain's end state (plan it from ``end_state`` or use :meth:`extend_to`)."""
        if self.segments:
            for label, a, b, tol in zip(("position", "velocity", "acceleration"), self.end_state,
                                        segment.start_state, CONTINUITY_TOL):
                jump = float(np.max(np.abs(a - b)))
                if jump > tol:
                    raise TrajectoryDiscontinuityError(
                        f"segment {len(self.segments)} starts with a {label} jump of {jump:.3g} (tolerance "
                        f"{tol:g}); plan it from JointTrajectory.end_state or use JointTrajectory.extend_to"
                    )
        self.start_times_s.append(self.duration_s)
        self.segments.append(segment)
        self.duration_s += segment.duration_s

    def extend_to(
        self,
        *,
        q_target: ArrayLike,
        qd_target: ArrayLike | None = None,
        qdd_target: ArrayLike | None = None,
        limits: JointLimits = DEFAULT_JOINT_LIMITS,
        minimum_duration_s: float | None = None,
    ) -> JointSegment:
        """Plan a segment from the chain's end state to the target, append it and return it."""
        q, qd, qdd = self.end_state
        segment = plan_segment(q_start=q, qd_start=qd, qdd_start=qdd, q_target=q_target, qd_target=qd_target,
                               qdd_target=qdd_target, limits=limits, minimum_duration_s=minimum_duration_s)
        self.append(segment)
        return segment

    def at(self, t_s: float) -> State:
        """State ``(q_rad, qd_rad_s, qdd_rad_s2)`` at ``t_s`` seconds on the chain's clock (clamped)."""
        if not self.segments:
            raise ValueError("the trajectory is empty: append a segment (plan_segment) first")
        t = min(max(float(t_s), 0.0), self.duration_s)
        i = max(bisect.bisect_right(self.start_times_s, t) - 1, 0)
        return self.segments[i].at(t - self.start_times_s[i])


TargetFn = Callable[[float], tuple[ArrayLike, ...]]
"""Maps an arrival time T (s from now) to the joint target ``(q_rad, qd_rad_s)`` or
``(q_rad, qd_rad_s, qdd_rad_s2)`` to be met at T (a missing acceleration means zero)."""


def intercept_segment(
    *,
    q_start: ArrayLike,
    qd_start: ArrayLike,
    target_fn: TargetFn,
    qdd_start: ArrayLike | None = None,
    limits: JointLimits = DEFAULT_JOINT_LIMITS,
    max_iters: int = 10,
    tol_s: float = 1e-4,
) -> tuple[JointSegment, float]:
    """Segment that meets a moving target with its velocity, and the arrival time T (s from now).

    Fixed point ``T <- duration(plan to target_fn(T))`` starting from ``T = 0``: each step plans to where
    the target will be at the current guess of the arrival time. It contracts as long as the target moves
    slowly compared with the arm (a belt at 0.1 m/s: 3-5 steps). The returned segment reaches
    ``target_fn(T_k)`` at ``T = duration`` with ``|T - T_k| <= tol_s``, so the miss is at most the target's
    speed times ``tol_s``.

    ``target_fn(T)`` returns the joint position and joint velocity (and optionally the joint acceleration,
    default zero) of the target at time T (typically
    :meth:`control.ik.TopDownIK.solve` at the belt's position at T and
    :func:`control.kinematics.joint_velocity_for_tcp_velocity` for the belt velocity).

    Raises:
        InterceptNotConvergedError: no fixed point within ``max_iters`` (target too fast for the limits).
        TrajectoryPlanningError: a target velocity exceeds the limits, or ruckig failed otherwise.
    """
    if max_iters < 1 or not tol_s > 0.0:
        raise ValueError(f"need max_iters >= 1 and tol_s > 0, got {max_iters} and {tol_s}")
    T = 0.0
    history: list[float] = []
    for _ in range(max_iters):
        target = target_fn(T)
        q_target, qd_target = target[0], target[1]
        qdd_target = target[2] if len(target) > 2 else None
        segment = plan_segment(q_start=q_start, qd_start=qd_start, qdd_start=qdd_start,
                               q_target=q_target, qd_target=qd_target, qdd_target=qdd_target, limits=limits)
        history.append(segment.duration_s)
        if abs(segment.duration_s - T) <= tol_s:
            return segment, segment.duration_s
        T = segment.duration_s
    raise InterceptNotConvergedError(
        f"the arrival time did not settle within {max_iters} iterations (durations {np.round(history, 4).tolist()} s); "
        "the target is moving too fast for the joint limits: start the intercept earlier, raise max_iters, "
        "or loosen tol_s"
    )
