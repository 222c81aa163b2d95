"""Straight TCP motions along the vertical approach axis, in a frame that rides the belt.

A top-down pick descends onto an object that the belt carries along, closes on it while moving with
it and lifts it off. In the *belt frame* (the world frame translating at the belt velocity) these are
straight vertical lines and a standstill; in the world frame the TCP follows

    p_tcp(t) = p_start + v_belt * t + (0, 0, s(t)),     rotation constant (top-down at the pick's yaw),

where ``s(t)`` is a 1-DoF ruckig profile from rest to rest (0 to ``dz_m``) under :class:`AxialLimits`.
The joint path is precomputed at plan time: one exact IK solution per physics step
(:data:`SAMPLE_PERIOD_S`), each warm-started from the previous one (a Newton iteration on the TCP
pose, converged to 1e-8 m / 1e-7 rad), with the joint velocity from the TCP Jacobian
(``qd = J^+ [v_tcp; 0]``) and the joint acceleration ``qdd = J^+ ([a_tcp; 0] - Jdot qd)``. Between
samples, :meth:`BeltFrameSegment.at` interpolates with cubic Hermite polynomials on (q, qd), so the
samples are met exactly and q, qd are continuous.

A segment starts exactly at the joint configuration it is given, with the joint velocity and
acceleration of a TCP moving at the belt velocity (:func:`belt_tracking_state`): a ruckig segment that
arrives there with that state (e.g. :func:`control.trajectory.intercept_segment` to a target from
:func:`belt_tracking_state`) joins it continuously in position, velocity and acceleration, and so does
a ruckig segment planned from its ``end_state``.

Units: metres, seconds, radians. Frames: world positions and velocities, ``T_world_base`` the arm mount.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np
import ruckig
from numpy.typing import ArrayLike, NDArray

from control.exceptions import IKFailedError, TrajectoryPlanningError
from control.frames import as_transform, joint_vector, top_down_rotation, vector3, wrap_angle
from control.ik import IKFailureReason, TopDownIK, ur_top_down_reach_excess_m
from control.kinematics import DLS_DAMPING_M, ArmKinematics, arm_kinematics
from control.trajectory import DEFAULT_JOINT_LIMITS, JointLimits, State

#: Period (s) of the joint samples: the physics step of the cell, so the executor meets them exactly.
SAMPLE_PERIOD_S: Final[float] = 0.002
#: Axial speed limit (m/s): half the UR5e's 1 m/s TCP speed; a 10 cm descent never reaches it anyway.
AXIAL_VELOCITY_MPS: Final[float] = 0.5
#: Axial acceleration limit (m/s^2): below the 5 m/s^2 lift under which friction grasps were verified.
AXIAL_ACCELERATION_MPS2: Final[float] = 4.0
#: Axial jerk limit (m/s^3): the acceleration builds up in 0.1 s, gently enough for a held object.
AXIAL_JERK_MPS3: Final[float] = 40.0
#: Newton tracking: convergence tolerances (m, rad) and iteration cap per sample.
TRACK_TOL_M: Final[float] = 1e-8
TRACK_TOL_RAD: Final[float] = 1e-7
TRACK_MAX_ITERS: Final[int] = 12
#: A TCP pose handed in as a segment's start may differ this much from the requested one (m, rad).
START_POSE_TOL_M: Final[float] = 2e-3
START_POSE_TOL_RAD: Final[float] = float(np.deg2rad(2.0))
#: Time step (s) of the finite difference that gives ``Jdot qd``.
_JDOT_STEP_S: Final[float] = 1e-5
#: At most this many re-timings when a line would exceed a joint velocity or acceleration limit.
_MAX_RESCALES: Final[int] = 4


@dataclass(frozen=True)
class AxialLimits:
    """Limits of the motion along the approach axis (m/s, m/s^2, m/s^3)."""

    velocity_mps: float = AXIAL_VELOCITY_MPS
    acceleration_mps2: float = AXIAL_ACCELERATION_MPS2
    jerk_mps3: float = AXIAL_JERK_MPS3

    def __post_init__(self) -> None:
        for name in ("velocity_mps", "acceleration_mps2", "jerk_mps3"):
            value = getattr(self, name)
            if not np.isfinite(value) or value <= 0.0:
                raise ValueError(f"AxialLimits.{name} must be positive and finite, got {value!r}")


DEFAULT_AXIAL_LIMITS: Final[AxialLimits] = AxialLimits()


# --- exact IK by Newton iteration -------------------------------------------------------------------------
class _PoseTracker:
    """Newton iteration on the TCP pose of the arm-only model (base frame); reuses one kinematics buffer."""

    def __init__(self, kin: ArmKinematics) -> None:
        self.kin = kin
        self.model, self.data, self.site = kin.model, kin.data, kin.tcp_site_id
        self.range = kin.joint_range_rad
        self._jacp = np.zeros((3, self.model.nv))
        self._jacr = np.zeros((3, self.model.nv))
        self._quat = np.zeros(4)
        self._rotvec = np.zeros(3)

    def _kinematics(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        self.data.qpos[:] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        return self.data.site_xpos[self.site].copy(), self.data.site_xmat[self.site].reshape(3, 3).copy()

    def jacobian(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        self._kinematics(q)
        mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site)
        return np.vstack([self._jacp, self._jacr])

    def pose(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self._kinematics(q)

    def _rotation_error(self, R_target: NDArray[np.float64], R: NDArray[np.float64]) -> NDArray[np.float64]:
        """Rotation vector (base frame) that turns ``R`` into ``R_target``."""
        mujoco.mju_mat2Quat(self._quat, (R_target @ R.T).reshape(9))
        mujoco.mju_quat2Vel(self._rotvec, self._quat, 1.0)
        return self._rotvec.copy()

    def solve(
        self, q_guess: NDArray[np.float64], p_target: NDArray[np.float64], R_target: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64] | None, float, float, IKFailureReason | None]:
        """(q, position error, orientation error, reason); q is None when it did not converge."""
        q = q_guess.copy()
        err_p = err_r = np.inf
        for _ in range(TRACK_MAX_ITERS + 1):
            p, R = self._kinematics(q)
            e = np.concatenate([p_target - p, self._rotation_error(R_target, R)])
            err_p, err_r = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
            if err_p <= TRACK_TOL_M and err_r <= TRACK_TOL_RAD:
                if np.any(q < self.range[:, 0]) or np.any(q > self.range[:, 1]):
                    return None, err_p, err_r, "joint_limits"
                return q, err_p, err_r, None
            mujoco.mj_jacSite(self.model, self.data, self._jacp, self._jacr, self.site)
            J = np.vstack([self._jacp, self._jacr])
            q = q + _dls(J, e)
        reason: IKFailureReason = "not_converged"
        if self.kin.arm == "ur5e" and ur_top_down_reach_excess_m(p_target) > 0.0:
            reason = "out_of_reach"
        return None, err_p, err_r, reason

    def rates(
        self, q: NDArray[np.float64], v_base: NDArray[np.float64], a_base: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint velocity and acceleration for TCP linear velocity/acceleration (base frame), no rotation."""
        J = self.jacobian(q)
        twist = np.concatenate([v_base, np.zeros(3)])
        qd = _dls(J, twist)
        J_ahead = self.jacobian(q + _JDOT_STEP_S * qd)
        jdot_qd = (J_ahead - J) @ qd / _JDOT_STEP_S
        qdd = _dls(J, np.concatenate([a_base, np.zeros(3)]) - jdot_qd)
        return qd, qdd


def _dls(J: NDArray[np.float64], e: NDArray[np.float64]) -> NDArray[np.float64]:
    """Damped least-squares solution of ``J x = e`` (damping :data:`control.kinematics.DLS_DAMPING_M`)."""
    return J.T @ np.linalg.solve(J @ J.T + (DLS_DAMPING_M**2) * np.eye(J.shape[0]), e)


_TRACKERS: dict[str, _PoseTracker] = {}


def _tracker(arm: str) -> _PoseTracker:
    tracker = _TRACKERS.get(arm)
    if tracker is None:
        tracker = _TRACKERS[arm] = _PoseTracker(arm_kinematics(arm))
    return tracker


def _to_base(T_world_base: NDArray[np.float64], p_world: NDArray[np.float64]) -> NDArray[np.float64]:
    return T_world_base[:3, :3].T @ (p_world - T_world_base[:3, 3])


def solve_top_down_exact(
    ik: TopDownIK,
    *,
    position_m: ArrayLike,
    yaw_rad: float,
    q_start_rad: ArrayLike,
    T_world_base: ArrayLike | None = None,
) -> tuple[NDArray[np.float64], float]:
    """Top-down IK converged to 1e-8 m / 1e-7 rad: ``(q_rad, yaw_used_rad)``.

    :meth:`control.ik.TopDownIK.solve` (1 mm / 1 deg, warm-started from ``q_start_rad``, choosing yaw or
    yaw + pi and the wrist-3 turn nearest the start) followed by Newton steps on the exact pose. Exact
    poses matter where a trajectory joins sampled IK: a 1 mm error between two 2 ms samples would be a
    0.5 m/s velocity spike.

    Raises:
        IKFailedError: the target is out of reach, against a joint limit, or did not converge
            (``reason`` as in :class:`control.ik.IKResult`).
    """
    T = as_transform(T_world_base)
    coarse = ik.solve(position_m=position_m, yaw_rad=yaw_rad, q_start_rad=q_start_rad, T_world_base=T)
    coarse.require()
    p_base = _to_base(T, vector3(position_m, name="position_m"))
    R_base = T[:3, :3].T @ top_down_rotation(coarse.yaw_used_rad)
    q, err_p, err_r, reason = _tracker(ik.arm).solve(coarse.q_rad, p_base, R_base)
    if q is None:
        raise IKFailedError(reason=reason, position_error_m=err_p, orientation_error_rad=err_r)
    return q, coarse.yaw_used_rad


def belt_tracking_state(
    q_rad: ArrayLike,
    *,
    tcp_velocity_mps: ArrayLike,
    tcp_acceleration_mps2: ArrayLike = (0.0, 0.0, 0.0),
    T_world_base: ArrayLike | None = None,
    arm: str = "ur5e",
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Joint velocity (rad/s) and acceleration (rad/s^2) that move the TCP at ``tcp_velocity_mps`` with
    linear acceleration ``tcp_acceleration_mps2`` (world, m/s and m/s^2) and no rotation, at ``q_rad``.

    ``qdd = J^+ ([a; 0] - Jdot qd)``: the ``Jdot qd`` term is what keeps a constant TCP velocity (e.g.
    riding the belt) on a straight line while the arm's geometry changes. The same formula gives the
    states of :func:`belt_frame_line`, so a target built from it joins a line exactly.
    """
    T = as_transform(T_world_base)
    q = joint_vector(q_rad, name="q_rad")
    R_bw = T[:3, :3].T
    v_base = R_bw @ vector3(tcp_velocity_mps, name="tcp_velocity_mps")
    a_base = R_bw @ vector3(tcp_acceleration_mps2, name="tcp_acceleration_mps2")
    return _tracker(arm).rates(q, v_base, a_base)


# --- the segment --------------------------------------------------------------------------------------------
class BeltFrameSegment:
    """Joint samples of a TCP motion in the belt frame; segment-like: ``duration_s``, ``at(t)``,
    ``start_state``, ``end_state`` (so it chains in a :class:`control.trajectory.JointTrajectory`).

    Attributes:
        times_s: Sample times (s from the segment's start), shape (m,): every :data:`SAMPLE_PERIOD_S`,
            the last one at ``duration_s``.
        q_rad, qd_rad_s, qdd_rad_s2: Joint samples, shape (m, 6) each.
        p_tcp_world_m: Planned TCP position at each sample (world, m), shape (m, 3).
        R_world_tcp: The (constant) TCP rotation.
        belt_velocity_mps: Velocity of the frame the line is straight in (world, m/s).
        dz_m: Signed travel along world z in the belt frame (negative = down).
    """

    __slots__ = ("times_s", "q_rad", "qd_rad_s", "qdd_rad_s2", "p_tcp_world_m", "R_world_tcp",
                 "belt_velocity_mps", "dz_m", "duration_s", "start_state", "end_state")

    def __init__(
        self,
        *,
        times_s: NDArray[np.float64],
        q_rad: NDArray[np.float64],
        qd_rad_s: NDArray[np.float64],
        qdd_rad_s2: NDArray[np.float64],
        p_tcp_world_m: NDArray[np.float64],
        R_world_tcp: NDArray[np.float64],
        belt_velocity_mps: NDArray[np.float64],
        dz_m: float,
    ) -> None:
        self.times_s, self.q_rad, self.qd_rad_s, self.qdd_rad_s2 = times_s, q_rad, qd_rad_s, qdd_rad_s2
        self.p_tcp_world_m, self.R_world_tcp = p_tcp_world_m, R_world_tcp
        self.belt_velocity_mps, self.dz_m = belt_velocity_mps, dz_m
        #: Duration (s).
        self.duration_s: float = float(times_s[-1])
        #: ``(q, qd, qdd)`` at the first and the last sample.
        self.start_state: State = (q_rad[0].copy(), qd_rad_s[0].copy(), qdd_rad_s2[0].copy())
        self.end_state: State = (q_rad[-1].copy(), qd_rad_s[-1].copy(), qdd_rad_s2[-1].copy())

    @property
    def n_joints(self) -> int:
        return int(self.q_rad.shape[1])

    def at(self, t_s: float) -> State:
        """State ``(q_rad, qd_rad_s, qdd_rad_s2)`` at ``t_s`` s after the start (clamped to the segment).

        Cubic Hermite interpolation of (q, qd) between samples; qdd linear.
        """
        times = self.times_s
        t = min(max(float(t_s), 0.0), self.duration_s)
        if times.size == 1:
            return self.start_state[0].copy(), self.start_state[1].copy(), self.start_state[2].copy()
        i = min(max(int(np.searchsorted(times, t, side="right")) - 1, 0), times.size - 2)
        h = times[i + 1] - times[i]
        u = (t - times[i]) / h
        q0, q1 = self.q_rad[i], self.q_rad[i + 1]
        v0, v1 = self.qd_rad_s[i], self.qd_rad_s[i + 1]
        u2, u3 = u * u, u * u * u
        q = (2 * u3 - 3 * u2 + 1) * q0 + (u3 - 2 * u2 + u) * h * v0 + (-2 * u3 + 3 * u2) * q1 + (u3 - u2) * h * v1
        qd = ((6 * u2 - 6 * u) * q0 + (3 * u2 - 4 * u + 1) * h * v0 + (-6 * u2 + 6 * u) * q1
              + (3 * u2 - 2 * u) * h * v1) / h
        qdd = (1 - u) * self.qdd_rad_s2[i] + u * self.qdd_rad_s2[i + 1]
        return q, qd, qdd

    def tcp_position_at(self, t_s: float) -> NDArray[np.float64]:
        """Planned TCP position (world, m) at ``t_s`` (linear between samples; exact at the samples)."""
        t = min(max(float(t_s), 0.0), self.duration_s)
        return np.array([np.interp(t, self.times_s, self.p_tcp_world_m[:, k]) for k in range(3)])

    def truncated(self, n_samples: int) -> BeltFrameSegment:
        """The first ``n_samples`` samples as a segment of its own (ends exactly on sample ``n_samples - 1``)."""
        if not 1 <= n_samples <= self.times_s.size:
            raise ValueError(f"n_samples must be in [1, {self.times_s.size}], got {n_samples}")
        k = slice(0, n_samples)
        return BeltFrameSegment(times_s=self.times_s[k].copy(), q_rad=self.q_rad[k].copy(),
                                qd_rad_s=self.qd_rad_s[k].copy(), qdd_rad_s2=self.qdd_rad_s2[k].copy(),
                                p_tcp_world_m=self.p_tcp_world_m[k].copy(), R_world_tcp=self.R_world_tcp,
                                belt_velocity_mps=self.belt_velocity_mps, dz_m=self.dz_m)


class StationarySegment:
    """The arm at rest at ``q_rad`` for ``duration_s`` (segment-like, see :class:`BeltFrameSegment`)."""

    __slots__ = ("q_rad", "duration_s", "start_state", "end_state")

    def __init__(self, q_rad: ArrayLike, *, duration_s: float) -> None:
        if not np.isfinite(duration_s) or duration_s < 0.0:
            raise ValueError(f"duration_s must be >= 0, got {duration_s!r}")
        self.q_rad = np.array(q_rad, dtype=float)
        self.duration_s = float(duration_s)
        zeros = np.zeros_like(self.q_rad)
        self.start_state: State = (self.q_rad.copy(), zeros.copy(), zeros.copy())
        self.end_state: State = self.start_state

    def at(self, t_s: float) -> State:
        return self.q_rad.copy(), np.zeros_like(self.q_rad), np.zeros_like(self.q_rad)


# --- planning ------------------------------------------------------------------------------------------------
def _axial_profile(dz_m: float, limits: AxialLimits, v_scale: float, a_scale: float,
                   end_speed_mps: float = 0.0) -> ruckig.Trajectory:
    otg, inp, traj = ruckig.Ruckig(1), ruckig.InputParameter(1), ruckig.Trajectory(1)
    v_max = limits.velocity_mps * v_scale
    v_end = float(np.sign(dz_m)) * min(end_speed_mps, v_max)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [float(dz_m)], [v_end], [0.0]
    inp.max_velocity = [v_max]
    inp.max_acceleration = [limits.acceleration_mps2 * a_scale]
    inp.max_jerk = [limits.jerk_mps3 * a_scale**1.5]
    result = otg.calculate(inp, traj)
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise TrajectoryPlanningError(f"ruckig found no axial profile for dz = {dz_m} m ({result.name})",
                                      result_code=int(result))
    return traj


def _sample_times(duration_s: float, period_s: float) -> NDArray[np.float64]:
    n = int(np.floor(duration_s / period_s + 1e-9))
    times = period_s * np.arange(n + 1)
    if duration_s - times[-1] > 1e-9:
        times = np.append(times, duration_s)
    return times


def _check_start(
    q_start: NDArray[np.float64], p_start_world: NDArray[np.float64], yaw_rad: float,
    T_world_base: NDArray[np.float64], tracker: _PoseTracker,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """TCP (position, rotation) of ``q_start`` in the world, checked against the requested start pose."""
    p_base, R_base = tracker.pose(q_start)
    p_world = T_world_base[:3, :3] @ p_base + T_world_base[:3, 3]
    R_world = T_world_base[:3, :3] @ R_base
    gap = float(np.linalg.norm(p_world - p_start_world))
    if gap > START_POSE_TOL_M:
        raise ValueError(f"q_start puts the TCP {gap * 1e3:.1f} mm from p_start_world; pass the configuration "
                         "of the start pose (e.g. from solve_top_down_exact or the previous segment's end_state)")
    if R_world[2, 2] > -np.cos(START_POSE_TOL_RAD):
        raise ValueError(f"q_start does not point the TCP down (its +z has world z {R_world[2, 2]:.3f}); "
                         "belt-frame lines are for top-down poses")
    yaw_now = float(np.arctan2(R_world[1, 0], R_world[0, 0]))
    yaw_gap = abs(wrap_angle(2.0 * (yaw_now - yaw_rad))) / 2.0  # yaw and yaw + pi are the same grasp
    if yaw_gap > START_POSE_TOL_RAD:
        raise ValueError(f"q_start's TCP yaw {np.rad2deg(yaw_now):.1f} deg differs from yaw_rad "
                         f"{np.rad2deg(yaw_rad):.1f} deg (mod 180); pass the configuration of the start pose")
    return p_world, R_world


def _belt_frame_motion(
    *,
    ik: TopDownIK,
    q_start: ArrayLike,
    p_start_world: ArrayLike,
    yaw_rad: float,
    dz_m: float,
    duration_s: float | None,
    belt_velocity_mps: ArrayLike,
    T_world_base: ArrayLike,
    limits: AxialLimits,
    joint_limits: JointLimits,
    sample_period_s: float,
    end_speed_mps: float = 0.0,
) -> BeltFrameSegment:
    T = as_transform(T_world_base)
    q0 = joint_vector(q_start, name="q_start")
    p_req = vector3(p_start_world, name="p_start_world")
    v_world = vector3(belt_velocity_mps, name="belt_velocity_mps")
    if not np.isfinite(dz_m):
        raise ValueError(f"dz_m must be finite, got {dz_m!r}")
    if not sample_period_s > 0.0:
        raise ValueError(f"sample_period_s must be positive, got {sample_period_s!r}")
    if not (np.isfinite(end_speed_mps) and end_speed_mps >= 0.0):
        raise ValueError(f"end_speed_mps must be finite and >= 0, got {end_speed_mps!r}")
    tracker = _tracker(ik.arm)
    p0_world, R_world = _check_start(q0, p_req, float(yaw_rad), T, tracker)
    R_bw = T[:3, :3].T
    R_base = R_bw @ R_world
    v_base = R_bw @ v_world
    ez_base = R_bw @ np.array([0.0, 0.0, 1.0])

    v_scale = a_scale = 1.0
    for _ in range(_MAX_RESCALES + 1):
        if duration_s is None:
            profile = _axial_profile(dz_m, limits, v_scale, a_scale, end_speed_mps) if dz_m != 0.0 else None
            total = float(profile.duration) if profile is not None else 0.0
        else:
            profile, total = None, float(duration_s)
        times = _sample_times(total, sample_period_s)
        m = times.size
        s = np.zeros((m, 3))  # axial position, velocity, acceleration
        if profile is not None:
            for i, t in enumerate(times):
                pos, vel, acc = profile.at_time(float(t))
                s[i] = pos[0], vel[0], acc[0]
            s[-1] = dz_m, s[-1, 1], 0.0  # exact end position (the end speed is the profile's)
        q = np.empty((m, q0.size))
        qd = np.empty_like(q)
        qdd = np.empty_like(q)
        p_world = p0_world[None, :] + times[:, None] * v_world[None, :] + s[:, :1] * np.array([0.0, 0.0, 1.0])
        q_guess = q0
        for i in range(m):
            if i == 0:
                q_i = q0
            else:
                p_base = R_bw @ (p_world[i] - T[:3, 3])
                q_i, err_p, err_r, reason = tracker.solve(q_guess, p_base, R_base)
                if q_i is None:
                    raise IKFailedError(reason=reason, position_error_m=err_p, orientation_error_rad=err_r)
            qd[i], qdd[i] = tracker.rates(q_i, v_base + s[i, 1] * ez_base, s[i, 2] * ez_base)
            q[i] = q_i
            if i + 1 < m:
                h = times[i + 1] - times[i]
                q_guess = q_i + qd[i] * h + 0.5 * qdd[i] * h * h
        over_v = float(np.max(np.abs(qd) / joint_limits.velocity_rad_s[None, :]))
        over_a = float(np.max(np.abs(qdd) / joint_limits.acceleration_rad_s2[None, :]))
        if over_v <= 1.0 and (over_a <= 1.0 or profile is None):
            break
        if profile is None:  # a hold cannot go slower than the belt
            break
        # Slow the axial profile down until the joints stay within their limits (near the base, a vertical
        # TCP line needs fast elbow and wrist-1 motion).
        if over_v > 1.0:
            v_scale /= over_v * 1.05
        if over_a > 1.0:
            a_scale /= over_a * 1.05
    if over_v > 1.0:
        j = int(np.argmax(np.max(np.abs(qd) / joint_limits.velocity_rad_s[None, :], axis=0)))
        raise TrajectoryPlanningError(
            f"the belt-frame line needs joint {j} at {np.max(np.abs(qd[:, j])):.2f} rad/s, above its "
            f"{joint_limits.velocity_rad_s[j]:.2f} rad/s limit (near a singularity): grasp further from the base"
        )
    if over_a > 1.0 and profile is not None:
        raise TrajectoryPlanningError(
            "the belt-frame line exceeds the joint acceleration limits even when slowed down: grasp further "
            "from the base"
        )
    return BeltFrameSegment(times_s=times, q_rad=q, qd_rad_s=qd, qdd_rad_s2=qdd, p_tcp_world_m=p_world,
                            R_world_tcp=R_world, belt_velocity_mps=v_world, dz_m=float(dz_m))


def belt_frame_line(
    *,
    ik: TopDownIK,
    q_start: ArrayLike,
    p_start_world: ArrayLike,
    yaw_rad: float,
    dz_m: float,
    belt_velocity_mps: ArrayLike,
    T_world_base: ArrayLike | None = None,
    limits: AxialLimits = DEFAULT_AXIAL_LIMITS,
    joint_limits: JointLimits = DEFAULT_JOINT_LIMITS,
    sample_period_s: float = SAMPLE_PERIOD_S,
    end_speed_mps: float = 0.0,
) -> BeltFrameSegment:
    """Straight vertical TCP move by ``dz_m`` (signed, m; negative = down) in the frame riding the belt.

    ``p_tcp(t) = p_start + belt_velocity * t + (0, 0, s(t))`` with ``s`` a ruckig profile from rest at 0
    to ``dz_m`` under ``limits``, arriving at rest or, with ``end_speed_mps``, still moving on along the
    line at that speed (so that the next segment need not start from a stop); the TCP rotation stays that
    of ``q_start``. If the joints would exceed ``joint_limits``' velocities or accelerations, the axial
    profile is slowed down (axial velocity, or acceleration by ``k`` and jerk by ``k^1.5``) until they do not.

    Args:
        ik: The arm's top-down IK (its ``arm`` selects the kinematics).
        q_start: Joint configuration at the start (rad); its TCP must be at ``p_start_world`` (within
            2 mm), pointing down at ``yaw_rad`` (mod pi, within 2 deg). The line starts exactly here.
        p_start_world: TCP position at the start (world, m).
        yaw_rad: Grasp yaw of the TCP (world, rad).
        dz_m: Axial travel (m): ``-0.10`` descends 10 cm, ``+0.10`` lifts 10 cm.
        belt_velocity_mps: Belt velocity (world, m/s), shape (3,).
        T_world_base: Arm mount (4x4); None = identity.
        limits: Axial velocity/acceleration/jerk limits.
        joint_limits: Joint velocity and acceleration limits the samples must keep (by re-timing).
        sample_period_s: Sample period (s); keep it at the physics step.
        end_speed_mps: Axial speed at the end (m/s, >= 0; capped at the axial velocity limit), along ``dz_m``.

    Raises:
        IKFailedError: a sample is out of reach or beyond a joint limit (``reason`` says which).
        TrajectoryPlanningError: a joint would exceed its limits even after re-timing (near a singularity).
        ValueError: ``q_start`` is not at the start pose, or an argument is malformed.
    """
    return _belt_frame_motion(ik=ik, q_start=q_start, p_start_world=p_start_world, yaw_rad=yaw_rad, dz_m=dz_m,
                              duration_s=None, belt_velocity_mps=belt_velocity_mps,
                              T_world_base=as_transform(T_world_base), limits=limits, joint_limits=joint_limits,
                              sample_period_s=sample_period_s, end_speed_mps=end_speed_mps)


def belt_frame_hold(
    *,
    ik: TopDownIK,
    q_start: ArrayLike,
    p_start_world: ArrayLike,
    yaw_rad: float,
    duration_s: float,
    belt_velocity_mps: ArrayLike,
    T_world_base: ArrayLike | None = None,
    joint_limits: JointLimits = DEFAULT_JOINT_LIMITS,
    sample_period_s: float = SAMPLE_PERIOD_S,
) -> BeltFrameSegment:
    """The TCP at rest in the belt frame for ``duration_s`` s: ``p_tcp(t) = p_start + belt_velocity * t``.

    Same arguments and errors as :func:`belt_frame_line` with ``dz_m = 0`` and a given duration.
    """
    if not np.isfinite(duration_s) or duration_s < 0.0:
        raise ValueError(f"duration_s must be >= 0, got {duration_s!r}")
    return _belt_frame_motion(ik=ik, q_start=q_start, p_start_world=p_start_world, yaw_rad=yaw_rad, dz_m=0.0,
                              duration_s=float(duration_s), belt_velocity_mps=belt_velocity_mps,
                              T_world_base=as_transform(T_world_base), limits=DEFAULT_AXIAL_LIMITS,
                              joint_limits=joint_limits, sample_period_s=sample_period_s)
