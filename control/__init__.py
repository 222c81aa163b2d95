"""Arm control for the cell: top-down grasp IK (mink), jerk-limited joint trajectories (ruckig), kinematics.

Frames and units are stated in each module: :mod:`control.ik`, :mod:`control.trajectory`,
:mod:`control.kinematics`, :mod:`control.frames`; errors live in :mod:`control.exceptions`.
"""

from control.exceptions import (
    ControlError,
    IKFailedError,
    InterceptNotConvergedError,
    TrajectoryDiscontinuityError,
    TrajectoryPlanningError,
)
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
    "DEFAULT_JOINT_LIMITS",
    "MAX_JOINT_ACCELERATION_RAD_S2",
    "MAX_JOINT_JERK_RAD_S3",
    "MAX_JOINT_VELOCITY_RAD_S",
    "ArmKinematics",
    "ControlError",
    "IKFailedError",
    "IKFailureReason",
    "IKResult",
    "InterceptNotConvergedError",
    "JointLimits",
    "JointSegment",
    "JointTrajectory",
    "TopDownIK",
    "TrajectoryDiscontinuityError",
    "TrajectoryPlanningError",
    "arm_kinematics",
    "as_transform",
    "intercept_segment",
    "invert_transform",
    "joint_velocity_for_tcp_velocity",
    "mount_transform",
    "plan_segment",
    "rotation_z",
    "top_down_rotation",
    "ur_top_down_reach_excess_m",
    "wrap_angle",
]
