"""Top-down grasp inverse kinematics with mink (differential IK iterated to convergence).

Frames: targets are given in the world frame together with ``T_world_base`` (the arm's mounting pose,
identity by default, i.e. targets already in the base frame). A top-down grasp at yaw ``psi`` asks for
``R_world_tcp = Rz(psi) @ diag(1, -1, -1)``: TCP +z (approach) points down and TCP y, the line along which
the jaws close, is world +y turned by ``psi`` about world +z (``Rz(psi) @ (0, -1, 0)``).

The IK runs on the arm-only model without gripper joints (``robots.build_arm_only_spec(with_gripper=False)``,
whose ``tcp`` site equals the gripper's TCP), so the finger joints cannot move by construction and the QP
has 6 unknowns instead of 8.

A parallel gripper cannot tell yaw from yaw + pi. Both poses differ only by half a turn of wrist 3 (the TCP
lies on the wrist-3 axis), so one solve gives both: :meth:`TopDownIK.solve` converges on one of them, then
puts wrist 3 on whichever of ``q6 + k pi`` (inside its limits) is closest to the start's wrist 3.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

import mink
import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

import robots
from robots import ur5e
from control.exceptions import IKFailedError
from control.frames import as_transform, invert_transform, joint_vector, top_down_rotation, vector3, wrap_angle

IKFailureReason = Literal["out_of_reach", "joint_limits", "not_converged"]

#: Integration step handed to mink (s). With only a ConfigurationLimit (no VelocityLimit) the step size
#: is dt-independent: mink returns v = dq / dt and integrating v dt restores the full Newton step dq.
IK_DT_S: Final[float] = 0.01
#: Weight of the pull towards the comfortable elbow-up posture (``robots.HOME_Q_RAD``), per radian.
#: Small next to the frame task (1 per metre and per radian) so it only picks the arm branch.
POSTURE_COST: Final[float] = 1e-2
#: Levenberg-Marquardt damping of the frame task (unitless, scaled by the squared error): tames the first
#: large steps towards far or infeasible targets and vanishes near convergence.
FRAME_LM_DAMPING: Final[float] = 0.1
#: Global Tikhonov damping of the IK QP (per rad^2): keeps it strictly convex.
QP_DAMPING: Final[float] = 1e-9
#: Once the pose is within this many times the tolerances of the target, the posture task is dropped: a 6-DoF
#: arm has no null space left for it and its residual pull would otherwise bias the final pose.
POSTURE_RELEASE_FACTOR: Final[float] = 20.0
#: An IK run stops as stalled when its error score has not dropped below STALL_IMPROVEMENT x its best for
#: STALL_PATIENCE_ITERS steps (converging runs need 3-6 steps in the pick zone).
STALL_PATIENCE_ITERS: Final[int] = 10
STALL_IMPROVEMENT: Final[float] = 0.9
#: Distance (rad) from a joint limit below which an unconverged solution is blamed on the limits.
JOINT_LIMIT_MARGIN_RAD: Final[float] = 1e-3


@dataclass(frozen=True)
class IKResult:
    """Outcome of one top-down IK query.

    Attributes:
        q_rad: Arm joint angles (rad), shape (6,). When ``converged`` is False this is the best
            configuration found (closest to the target), or ``q_start`` (clipped into the limits) for
            ``"out_of_reach"``; it is always inside the joint limits but must not be executed as a grasp.
        converged: True when the TCP is within ``pos_tol_m`` and ``rot_tol_rad`` of the target pose
            (up to the gripper's yaw symmetry).
        position_error_m: Distance from the TCP to the target position (m).
        orientation_error_rad: Rotation angle between the TCP and the target rotation at ``yaw_used_rad``.
        iterations: Differential IK steps taken (both runs when the restart was needed).
        yaw_used_rad: The grasp yaw (world frame, rad, in [-pi, pi)) the solution realises: the requested
            yaw or yaw + pi, whichever needs less wrist-3 motion.
        reason: None on success, else ``"out_of_reach"`` (the wrist cannot get there in any
            configuration), ``"joint_limits"`` (the solver got stuck against a joint limit) or
            ``"not_converged"`` (ran out of iterations or stalled away from the limits).
    """

    q_rad: NDArray[np.float64]
    converged: bool
    position_error_m: float
    orientation_error_rad: float
    iterations: int
    yaw_used_rad: float
    reason: IKFailureReason | None

    def require(self) -> NDArray[np.float64]:
        """Return ``q_rad`` if converged, else raise :class:`control.exceptions.IKFailedError`."""
        if not self.converged:
            raise IKFailedError(
                reason=self.reason,
                position_error_m=self.position_error_m,
                orientation_error_rad=self.orientation_error_rad,
            )
        return self.q_rad


def _rotation_angle(R_a: NDArray[np.float64], R_b: NDArray[np.float64]) -> float:
    """Angle (rad) of the relative rotation ``R_a^T R_b``."""
    cos_angle = 0.5 * (float(np.sum(R_a * R_b)) - 1.0)
    return float(np.arccos(np.clip(cos_angle, -1.0, 1.0)))


def ur_top_down_reach_excess_m(p_tcp_base_m: ArrayLike) -> float:
    """How far (m) a top-down TCP position (base frame) lies outside the UR5e's workspace; <= 0 inside.

    Exact for a vertical approach: the wrist-3 origin sits ``GRIPPER_LENGTH_M + d6`` above the TCP; the
    wrist-2 axis is then horizontal, so the wrist-1 origin sits ``d5`` from it along the arm plane's
    horizontal, offset ``d4`` from the arm plane. That point must be within ``|a2| + |a3|`` of the
    shoulder (at height ``d1``) and the wrist-3 origin at least ``d4`` from the base axis.
    """
    p = vector3(p_tcp_base_m, name="p_tcp_base_m")
    a2, a3 = abs(float(ur5e.DH_A_M[1])), abs(float(ur5e.DH_A_M[2]))
    d1, d4, d5, d6 = (float(ur5e.DH_D_M[i]) for i in (0, 3, 4, 5))
    wrist = p + np.array([0.0, 0.0, robots.GRIPPER_LENGTH_M + d6])
    rho = float(np.hypot(wrist[0], wrist[1]))
    lateral_excess = d4 - rho  # > 0: the wrist would have to pass through the base axis
    r_plane = np.sqrt(max(rho**2 - d4**2, 0.0))
    radial = abs(r_plane - d5)  # wrist-1 origin as close to the shoulder axis as the wrist allows
    height = wrist[2] - d1
    reach_excess = float(np.hypot(radial, height)) - (a2 + a3)
    return max(reach_excess, lateral_excess)


@dataclass(frozen=True)
class _Attempt:
    """One run of the differential IK loop (internal)."""

    q: NDArray[np.float64]
    converged: bool
    position_error_m: float
    orientation_error_rad: float
    iterations: int
    yaw_target_rad: float
    score: float  # position error / tolerance + orientation error / tolerance


class TopDownIK:
    """Top-down grasp IK for one arm type: FrameTask on the TCP + PostureTask + ConfigurationLimit (daqp).

    Build once and reuse: construction compiles the arm-only model. Not thread-safe (one mink
    Configuration is reused across queries).
    """

    def __init__(self, *, arm: str = "ur5e", solver: str = "daqp") -> None:
        self.arm = arm
        self.solver = solver
        self.model: mujoco.MjModel = robots.build_arm_only_spec(arm=arm, with_gripper=False).compile()
        self.configuration = mink.Configuration(self.model)
        self.tcp_site_id: int = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
        #: Joint limits of the compiled model (rad), shape (6, 2); every returned q lies inside them.
        self.joint_range_rad: NDArray[np.float64] = self.model.jnt_range.copy()
        self.home_q_rad: NDArray[np.float64] = robots.get_arm(arm).home_q_rad.copy()
        self.frame_task = mink.FrameTask(
            frame_name="tcp",
            frame_type="site",
            position_cost=1.0,
            orientation_cost=1.0,
            lm_damping=FRAME_LM_DAMPING,
        )
        self.posture_task = mink.PostureTask(model=self.model, cost=POSTURE_COST)
        self.posture_task.set_target(self.home_q_rad)
        self.limits = [mink.ConfigurationLimit(model=self.model)]

    # --- helpers ----------------------------------------------------------------------------------------
    def _tcp_base(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        data = self.configuration.data
        return data.site_xpos[self.tcp_site_id].copy(), data.site_xmat[self.tcp_site_id].reshape(3, 3).copy()

    def _errors(self, p_target: NDArray[np.float64], R_target: NDArray[np.float64]) -> tuple[float, float]:
        p, R = self._tcp_base()
        return float(np.linalg.norm(p - p_target)), _rotation_angle(R_target, R)

    def _near_limit(self, q: NDArray[np.float64]) -> bool:
        lo, hi = self.joint_range_rad[:, 0], self.joint_range_rad[:, 1]
        return bool(np.any((q - lo < JOINT_LIMIT_MARGIN_RAD) | (hi - q < JOINT_LIMIT_MARGIN_RAD)))

    def _closest_wrist3(self, q: NDArray[np.float64], q6_start: float) -> tuple[NDArray[np.float64], int]:
        """Put wrist 3 on the ``q6 + k pi`` inside its limits closest to ``q6_start``; return (q, k)."""
        lo, hi = self.joint_range_rad[5]
        k_all = np.arange(-4, 5)
        candidates = q[5] + k_all * np.pi
        inside = (candidates >= lo) & (candidates <= hi)
        k_inside, c_inside = k_all[inside], candidates[inside]
        best = int(np.argmin(np.abs(c_inside - q6_start)))
        q_out = q.copy()
        q_out[5] = c_inside[best]
        return q_out, int(k_inside[best])

    # --- query ------------------------------------------------------------------------------------------
    def solve(
        self,
        *,
        position_m: ArrayLike,
        yaw_rad: float,
        q_start_rad: ArrayLike,
        T_world_base: ArrayLike | None = None,
        max_iters: int = 60,
        pos_tol_m: float = 1e-3,
        rot_tol_rad: float = float(np.deg2rad(1.0)),
    ) -> IKResult:
        """Joint angles that put the TCP at ``position_m`` (world, m) pointing down at grasp yaw ``yaw_rad``.

        Args:
            position_m: TCP target position in the world frame (m), shape (3,).
            yaw_rad: Grasp yaw about world +z (rad); yaw and yaw + pi are equivalent grasps.
            q_start_rad: Warm start (rad), shape (6,): the arm's current or previous configuration. It is
                clipped into the joint limits first.
            T_world_base: Pose of the arm base in the world (4x4); None = identity.
            max_iters: Maximum number of differential IK steps.
            pos_tol_m: Position tolerance (m) for ``converged``.
            rot_tol_rad: Orientation tolerance (rad) for ``converged``.

        Returns:
            An :class:`IKResult`; see its attributes for what ``q_rad`` holds when not converged.

        The target is first checked against the arm's workspace (UR5e: :func:`ur_top_down_reach_excess_m`);
        then differential IK runs from ``q_start_rad`` with a posture pull to ``HOME_Q_RAD``. If that
        stalls, one restart from the home posture turned to face the target follows (``iterations``
        counts both runs).
        """
        if max_iters < 0:
            raise ValueError(f"max_iters must be >= 0, got {max_iters}")
        p_world = vector3(position_m, name="position_m")
        if not np.isfinite(yaw_rad):
            raise ValueError(f"yaw_rad must be finite, got {yaw_rad!r}")
        q_start = joint_vector(q_start_rad, name="q_start_rad")
        q_start = np.clip(q_start, self.joint_range_rad[:, 0], self.joint_range_rad[:, 1])
        T_base_world = invert_transform(as_transform(T_world_base))
        R_base_world = T_base_world[:3, :3]
        p_target = T_base_world[:3, :3] @ p_world + T_base_world[:3, 3]

        if self.arm == "ur5e" and ur_top_down_reach_excess_m(p_target) > pos_tol_m:
            self.configuration.update(q=q_start)
            R_target, yaw_target = self._nearer_grasp(R_base_world, float(yaw_rad))
            pos_err, rot_err = self._errors(p_target, R_target)
            return IKResult(q_start.copy(), False, pos_err, rot_err, 0, wrap_angle(yaw_target), "out_of_reach")

        tols = (pos_tol_m, rot_tol_rad)
        attempt = self._attempt(q_start, self.home_q_rad, p_target, R_base_world, float(yaw_rad), max_iters, tols)
        iterations = attempt.iterations
        if not attempt.converged:
            # Local minimum (typically a target behind the arm): restart once from the home posture with the
            # shoulder pan turned to face the target (HOME faces base +x at pan = pi).
            pan = np.arctan2(p_target[1], p_target[0]) + np.pi
            lo, hi = self.joint_range_rad[0]
            pan_options = pan + 2.0 * np.pi * np.arange(-2, 3)
            pan_options = pan_options[(pan_options >= lo) & (pan_options <= hi)]
            seed = self.home_q_rad.copy()
            seed[0] = pan_options[np.argmin(np.abs(pan_options - q_start[0]))]
            retry = self._attempt(seed, seed, p_target, R_base_world, float(yaw_rad), max_iters, tols)
            iterations += retry.iterations
            if retry.converged or retry.score < attempt.score:
                attempt = retry

        q_out, k = self._closest_wrist3(attempt.q, float(q_start[5]))
        yaw_used = wrap_angle(attempt.yaw_target_rad + k * np.pi)
        reason: IKFailureReason | None = None
        if not attempt.converged:
            reason = "joint_limits" if self._near_limit(attempt.q) else "not_converged"
        return IKResult(
            q_out, attempt.converged, attempt.position_error_m, attempt.orientation_error_rad,
            iterations, yaw_used, reason,
        )

    def _nearer_grasp(self, R_base_world: NDArray[np.float64], yaw_rad: float) -> tuple[NDArray[np.float64], float]:
        """Of the equivalent grasps at ``yaw_rad`` and ``yaw_rad + pi`` (world), the one whose base-frame
        rotation is nearer the current TCP rotation (at most pi/2 away about z): (R_base_target, yaw)."""
        _, R_now = self._tcp_base()
        R_a = R_base_world @ top_down_rotation(yaw_rad)
        R_b = R_base_world @ top_down_rotation(yaw_rad + np.pi)
        if _rotation_angle(R_b, R_now) < _rotation_angle(R_a, R_now):
            return R_b, yaw_rad + np.pi
        return R_a, yaw_rad

    def _attempt(
        self,
        q_init: NDArray[np.float64],
        posture_q: NDArray[np.float64],
        p_target: NDArray[np.float64],
        R_base_world: NDArray[np.float64],
        yaw_rad: float,
        max_iters: int,
        tols: tuple[float, float],
    ) -> _Attempt:
        """Iterate differential IK from ``q_init``; return the best configuration met (inside the limits)."""
        pos_tol_m, rot_tol_rad = tols
        self.configuration.update(q=q_init)
        R_target, yaw_target = self._nearer_grasp(R_base_world, yaw_rad)
        self.frame_task.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(R_target), p_target))
        self.posture_task.set_target(posture_q)
        tasks_far = [self.frame_task, self.posture_task]
        tasks_near = [self.frame_task]
        best_q, best_score = q_init.copy(), np.inf
        pos_err, rot_err = self._errors(p_target, R_target)
        converged = False
        iterations = last_improvement = 0
        for iterations in range(max_iters + 1):
            score = pos_err / pos_tol_m + rot_err / rot_tol_rad
            if score < STALL_IMPROVEMENT * best_score:
                last_improvement = iterations
            if score < best_score:
                best_q, best_score = self.configuration.q.copy(), score
            if iterations - last_improvement >= STALL_PATIENCE_ITERS:
                break
            if pos_err <= pos_tol_m and rot_err <= rot_tol_rad:
                converged = True
                break
            if iterations == max_iters:
                break
            near = pos_err < POSTURE_RELEASE_FACTOR * pos_tol_m and rot_err < POSTURE_RELEASE_FACTOR * rot_tol_rad
            v = mink.solve_ik(
                self.configuration,
                tasks_near if near else tasks_far,
                IK_DT_S,
                self.solver,
                damping=QP_DAMPING,
                limits=self.limits,
            )
            self.configuration.integrate_inplace(v, IK_DT_S)
            pos_err, rot_err = self._errors(p_target, R_target)
        q_best = np.clip(best_q, self.joint_range_rad[:, 0], self.joint_range_rad[:, 1])
        self.configuration.update(q=q_best)
        pos_err, rot_err = self._errors(p_target, R_target)
        return _Attempt(q_best, converged, pos_err, rot_err, iterations, yaw_target,
                        pos_err / pos_tol_m + rot_err / rot_tol_rad)
