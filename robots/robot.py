"""Robot assembly: an arm from the :data:`ARMS` registry with the parallel gripper on its flange.

The caller owns the placement: :func:`add_robot` builds everything under a parent body whose pose is the
arm's base pose. :func:`build_arm_only_spec` makes a model with nothing but the robot on a fixed base at
the world origin, for IK (an IK configuration must not contain the cell's object free joints).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Protocol

import mujoco
import numpy as np
from numpy.typing import NDArray

from robots import ur5e
from robots.gripper import GRIPPER_LENGTH_M, add_parallel_gripper


class _AddArm(Protocol):
    def __call__(self, parent: mujoco.MjsBody, *, prefix: str = "") -> mujoco.MjsBody: ...


@dataclass(frozen=True)
class ArmModel:
    """What the rest of the project needs to know about one arm type (unprefixed names, SI units)."""

    add: _AddArm  # builds the chain under a parent body and returns the flange body (+z out of the flange)
    joint_names: tuple[str, ...]
    joint_limits_rad: NDArray[np.float64]  # (n, 2)
    joint_speed_limit_rad_s: float
    home_q_rad: NDArray[np.float64]  # flange pointing down (world -z) with an upright base
    base_body: str
    flange_body: str


#: Registered arms. Add an entry to plug in another arm; everything downstream reads these fields.
ARMS: Final[dict[str, ArmModel]] = {
    "ur5e": ArmModel(
        add=ur5e.add_ur5e_arm,
        joint_names=ur5e.JOINT_NAMES,
        joint_limits_rad=ur5e.JOINT_LIMITS_RAD,
        joint_speed_limit_rad_s=ur5e.JOINT_SPEED_LIMIT_RAD_S,
        home_q_rad=ur5e.HOME_Q_RAD,
        base_body=ur5e.BASE_BODY_NAME,
        flange_body=ur5e.FLANGE_BODY_NAME,
    ),
}


@dataclass(frozen=True)
class RobotNames:
    """Names of the robot's elements in the compiled model (all prefixed). Pairs are (left, right)."""

    arm_joints: tuple[str, ...]
    finger_joints: tuple[str, str]
    finger_actuators: tuple[str, str]
    pad_geoms: tuple[str, str]
    palm_geom: str
    tcp_site: str
    base_body: str
    flange_body: str
    gripper_body: str
    collision_geoms: tuple[str, ...]  # palm, finger links, pads: the only robot geoms that collide


def get_arm(arm: str) -> ArmModel:
    """The registered :class:`ArmModel` called ``arm``; raises ``ValueError`` naming the known arms."""
    try:
        return ARMS[arm]
    except KeyError:
        raise ValueError(f"unknown arm {arm!r}; registered arms: {sorted(ARMS)} (add one to robots.robot.ARMS)") from None


def add_robot(
    spec: mujoco.MjSpec,
    parent: mujoco.MjsBody,
    *,
    arm: str = "ur5e",
    prefix: str = "",
    contype: int = 1,
    conaffinity: int = 1,
) -> RobotNames:
    """Add ``arm`` with the parallel gripper under ``parent`` (the arm base sits at the parent's origin).

    ``contype``/``conaffinity`` are the collision bits of the gripper's palm, finger links and pads; the
    arm's own geoms never collide.
    """
    model = get_arm(arm)
    flange = model.add(parent, prefix=prefix)
    gripper = add_parallel_gripper(spec, flange, prefix=prefix, contype=contype, conaffinity=conaffinity)
    return RobotNames(
        arm_joints=tuple(f"{prefix}{j}" for j in model.joint_names),
        finger_joints=gripper.finger_joints,
        finger_actuators=gripper.finger_actuators,
        pad_geoms=gripper.pad_geoms,
        palm_geom=gripper.palm_geom,
        tcp_site=gripper.tcp_site,
        base_body=f"{prefix}{model.base_body}",
        flange_body=f"{prefix}{model.flange_body}",
        gripper_body=gripper.body,
        collision_geoms=gripper.collision_geoms,
    )


def apply_grasp_solver_options(spec: mujoco.MjSpec) -> None:
    """Set the friction-grasp recipe's solver options on ``spec`` (in place) and use radians.

    2 ms steps, implicitfast, elliptic cones, impratio 10, Newton, 100 iterations, tolerance 1e-8.
    (The cell calls this and adds island sleeping; robots must not import cell.)
    """
    opt = spec.option
    opt.timestep = 0.002
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    opt.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    opt.impratio = 10.0
    opt.solver = mujoco.mjtSolver.mjSOL_NEWTON
    opt.iterations = 100
    opt.tolerance = 1e-8
    opt.noslip_iterations = 0
    spec.compiler.degree = False


def build_arm_only_spec(*, arm: str = "ur5e", with_gripper: bool = True) -> mujoco.MjSpec:
    """A spec with only the robot, its base fixed at the world origin (base frame = world frame).

    With ``with_gripper=False`` the gripper bodies are left out but a ``tcp`` site is still added at the
    gripper's TCP pose (GRIPPER_LENGTH_M along the flange +z), so IK targets are the same either way.
    Qpos layout: the arm joints in order, then (with the gripper) the left and right finger slides.
    """
    spec = mujoco.MjSpec()
    spec.modelname = f"{arm}_arm_only"
    apply_grasp_solver_options(spec)
    if with_gripper:
        add_robot(spec, spec.worldbody, arm=arm)
    else:
        flange = get_arm(arm).add(spec.worldbody)
        flange.add_site(name="tcp", pos=[0.0, 0.0, GRIPPER_LENGTH_M], size=[0.005, 0, 0])
    return spec
