"""Robot models for the cell: the UR5e arm, the parallel-jaw gripper and their assembly.

Build models in code with ``mujoco.MjSpec``; see :mod:`robots.ur5e`, :mod:`robots.gripper` and
:mod:`robots.robot` for frames and units.
"""

from robots.gripper import (
    CLOSE_OVERSHOOT_M,
    CLOSE_RAMP_MPS,
    FINGER_CTRL_MAX_M,
    FINGER_TRAVEL_M,
    GRIP_FORCE_LIMIT_N,
    GRIPPER_LENGTH_M,
    MAX_OPENING_M,
    PALM_DEPTH_M,
    GripperNames,
    add_parallel_gripper,
    finger_ctrl_for_opening,
    opening_from_finger_q,
)
from robots.robot import (
    ARMS,
    ArmModel,
    RobotNames,
    add_robot,
    apply_grasp_solver_options,
    build_arm_only_spec,
    get_arm,
)
from robots.ur5e import (
    HOME_Q_RAD,
    JOINT_LIMITS_RAD,
    JOINT_NAMES,
    JOINT_SPEED_LIMIT_RAD_S,
    LINK_MASSES_KG,
    add_ur5e_arm,
    dh_forward_kinematics,
)

__all__ = [
    "ARMS",
    "CLOSE_OVERSHOOT_M",
    "CLOSE_RAMP_MPS",
    "FINGER_CTRL_MAX_M",
    "FINGER_TRAVEL_M",
    "GRIPPER_LENGTH_M",
    "GRIP_FORCE_LIMIT_N",
    "HOME_Q_RAD",
    "JOINT_LIMITS_RAD",
    "JOINT_NAMES",
    "JOINT_SPEED_LIMIT_RAD_S",
    "LINK_MASSES_KG",
    "MAX_OPENING_M",
    "PALM_DEPTH_M",
    "ArmModel",
    "GripperNames",
    "RobotNames",
    "add_parallel_gripper",
    "add_robot",
    "add_ur5e_arm",
    "apply_grasp_solver_options",
    "build_arm_only_spec",
    "dh_forward_kinematics",
    "finger_ctrl_for_opening",
    "get_arm",
    "opening_from_finger_q",
]
