"""Arm control for the cell: top-down grasp IK (mink), jerk-limited joint trajectories (ruckig), kinematics.

Frames and units are stated in each module: :mod:`control.ik`, :mod:`control.trajectory`,
:mod:`control.kinematics`, :mod:`control.frames`, :mod:`control.cartesian` (belt-frame TCP lines),
:mod:`control.fingers` (gripper commands), :mod:`control.pick` (pick plans and their executor); errors live
in :mod:`control.exceptions`.
"""

from control.cartesian import (
    DEFAULT_AXIAL_LIMITS,
    SAMPLE_PERIOD_S,
    AxialLimits,
    BeltFrameSegment,
    StationarySegment,
    belt_frame_hold,
    belt_frame_line,
    belt_tracking_state,
    solve_top_down_exact,
)
from control.exceptions import (
    ControlError,
    IKFailedError,
    InterceptNotConvergedError,
    PickPlanningError,
    TrajectoryDiscontinuityError,
    TrajectoryPlanningError,
)
from control.fingers import SETTLE_SPEED_MPS, SETTLE_WINDOW_S, FingerCommand
from control.frames import (
    as_transform,
    invert_transform,
    mount_transform,
    rotation_z,
    top_down_rotation,
    wrap_angle,
)
from control.ik import IKFailureReason, IKResult, TopDownIK, ur_top_down_reach_excess_m
from control.kinematics import ArmKinematics, arm_kinematics, joint_velocity_for_tcp_velocity
from control.pick import (
    CLOSE_MARGIN_S,
    DESCENT_LIMITS,
    LIFT_LIMITS,
    LINE_JOINT_LIMITS,
    PHASES,
    RELEASE_HOLD_S,
    PickExecutor,
    PickPlan,
    PickRequest,
    pad_contacts,
)
from control.trajectory import (
    DEFAULT_JOINT_LIMITS,
    MAX_JOINT_ACCELERATION_RAD_S2,
    MAX_JOINT_JERK_RAD_S3,
    MAX_JOINT_VELOCITY_RAD_S,
    JointLimits,
    JointSegment,
    JointTrajectory,
    intercept_segment,
    plan_segment,
)

__all__ = [
    "CLOSE_MARGIN_S",
    "DEFAULT_AXIAL_LIMITS",
    "DEFAULT_JOINT_LIMITS",
    "DESCENT_LIMITS",
    "LIFT_LIMITS",
    "LINE_JOINT_LIMITS",
    "MAX_JOINT_ACCELERATION_RAD_S2",
    "MAX_JOINT_JERK_RAD_S3",
    "MAX_JOINT_VELOCITY_RAD_S",
    "PHASES",
    "RELEASE_HOLD_S",
    "SAMPLE_PERIOD_S",
    "SETTLE_SPEED_MPS",
    "SETTLE_WINDOW_S",
    "ArmKinematics",
    "AxialLimits",
    "BeltFrameSegment",
    "ControlError",
    "FingerCommand",
    "IKFailedError",
    "IKFailureReason",
    "IKResult",
    "InterceptNotConvergedError",
    "JointLimits",
    "JointSegment",
    "JointTrajectory",
    "PickExecutor",
    "PickPlan",
    "PickPlanningError",
    "PickRequest",
    "StationarySegment",
    "TopDownIK",
    "TrajectoryDiscontinuityError",
    "TrajectoryPlanningError",
    "arm_kinematics",
    "as_transform",
    "belt_frame_hold",
    "belt_frame_line",
    "belt_tracking_state",
    "intercept_segment",
    "invert_transform",
    "joint_velocity_for_tcp_velocity",
    "mount_transform",
    "pad_contacts",
    "plan_segment",
    "rotation_z",
    "solve_top_down_exact",
    "top_down_rotation",
    "ur_top_down_reach_excess_m",
    "wrap_angle",
]
