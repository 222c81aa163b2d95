"""Universal Robots UR5e arm: DH constants, forward kinematics and an MjSpec model.

Frames
------
- ``base``: the arm's mounting frame, +z up along the shoulder-pan axis when the arm stands upright.
  The caller positions it (its parent body is the mount).
- DH frame ``i`` (i = 1..6) follows the standard Denavit-Hartenberg convention
  ``T_{i-1,i} = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``.
- ``flange``: DH frame 6, the tool flange. Its +z points out of the tool flange (the approach axis of a
  tool mounted on it).

The MuJoCo model is built directly from the DH table, so the flange pose of the compiled model equals
:func:`dh_forward_kinematics` to machine precision: body ``link_i`` carries a hinge about its local z
(angle ``q_i``) and its child body sits at the fixed transform ``Tz(d_i) Tx(a_i) Rx(alpha_i)``.

The arm is meant to be executed kinematically (qpos and qvel of its joints written before every
``mj_step``). A large joint armature and gravity compensation keep the reaction of a held object from
moving the hand within a step; its link geoms are visual only (contype = conaffinity = 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

# --- DH table (standard convention), lengths in metres, angles in radians -----------------------------
DH_A_M: Final[NDArray[np.float64]] = np.array([0.0, -0.425, -0.3922, 0.0, 0.0, 0.0])
DH_D_M: Final[NDArray[np.float64]] = np.array([0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996])
DH_ALPHA_RAD: Final[NDArray[np.float64]] = np.array(
    [np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0]
)

JOINT_NAMES: Final[tuple[str, ...]] = (
    "shoulder_pan",
    "shoulder_lift",
    "elbow",
    "wrist_1",
    "wrist_2",
    "wrist_3",
)
LINK_NAMES: Final[tuple[str, ...]] = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
BASE_BODY_NAME: Final[str] = "base"
FLANGE_BODY_NAME: Final[str] = "flange"

#: Joint position limits (rad), one row ``[lower, upper]`` per joint: +-2 pi except the elbow (+-pi).
JOINT_LIMITS_RAD: Final[NDArray[np.float64]] = np.array(
    [
        [-2 * np.pi, 2 * np.pi],
        [-2 * np.pi, 2 * np.pi],
        [-np.pi, np.pi],
        [-2 * np.pi, 2 * np.pi],
        [-2 * np.pi, 2 * np.pi],
        [-2 * np.pi, 2 * np.pi],
    ]
)
#: Maximum speed of every joint (rad/s): 180 deg/s (published UR5e spec).
JOINT_SPEED_LIMIT_RAD_S: Final[float] = float(np.deg2rad(180.0))

#: Elbow-up home pose (rad): upper arm vertical, forearm horizontal along base +x, flange +z = base -z
#: (pointing down). The flange is then at (0.4919, 0.1333, 0.4879) m in the base frame and its rotation is
#: Rz(-pi/2) @ diag(1, -1, -1) (top-down at yaw -pi/2). Shoulder pan pi makes the arm reach along base +x.
HOME_Q_RAD: Final[NDArray[np.float64]] = np.array(
    [np.pi, -np.pi / 2, np.pi / 2, -np.pi / 2, -np.pi / 2, 0.0]
)

#: Published link masses (kg), links 1..6 (shoulder .. wrist 3).
LINK_MASSES_KG: Final[NDArray[np.float64]] = np.array([3.761, 8.058, 2.846, 1.37, 1.3, 0.365])
#: Mass of the fixed base housing (kg); it never moves relative to the mount.
BASE_MASS_KG: Final[float] = 4.0

#: Rotor inertia added to every arm joint (kg m^2). Large on purpose: see the module docstring.
ARM_JOINT_ARMATURE_KGM2: Final[float] = 100.0
#: Geom group of the arm's visual geoms (group 1 = visual, as in the cell's convention).
ARM_VISUAL_GROUP: Final[int] = 1

_RGBA_LINK: Final[list[float]] = [0.78, 0.79, 0.80, 1.0]  # UR light grey
_RGBA_JOINT: Final[list[float]] = [0.14, 0.24, 0.45, 1.0]  # UR dark blue joint caps


# --- Forward kinematics -------------------------------------------------------------------------------
def dh_transform(*, theta_rad: float, d_m: float, a_m: float, alpha_rad: float) -> NDArray[np.float64]:
    """Homogeneous transform ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` (4x4, metres)."""
    ct, st = np.cos(theta_rad), np.sin(theta_rad)
    ca, sa = np.cos(alpha_rad), np.sin(alpha_rad)
    return np.array(
        [
            [ct, -st * ca, st * sa, a_m * ct],
            [st, ct * ca, -ct * sa, a_m * st],
            [0.0, sa, ca, d_m],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def dh_forward_kinematics(q_rad: ArrayLike) -> NDArray[np.float64]:
    """Pose of the flange in the base frame, ``T_base_flange`` (4x4, metres), for joint angles ``q_rad`` (6,)."""
    q = np.asarray(q_rad, dtype=float).reshape(6)
    T_base_flange = np.eye(4)
    for i in range(6):
        T_base_flange = T_base_flange @ dh_transform(
            theta_rad=q[i], d_m=DH_D_M[i], a_m=DH_A_M[i], alpha_rad=DH_ALPHA_RAD[i]
        )
    return T_base_flange


# --- MuJoCo model ---------------------------------------------------------------------------------------
def _quat_rx(angle_rad: float) -> list[float]:
    """Unit quaternion (w, x, y, z) of a rotation about x by ``angle_rad``."""
    return [float(np.cos(angle_rad / 2)), float(np.sin(angle_rad / 2)), 0.0, 0.0]


def _rod_diaginertia(*, mass_kg: float, radius_m: float, length_m: float, axis: int) -> list[float]:
    """Principal inertia (kg m^2) of a solid cylinder whose axis is body axis ``axis`` (0 = x, 2 = z)."""
    axial = 0.5 * mass_kg * radius_m**2
    transverse = mass_kg * (3 * radius_m**2 + length_m**2) / 12.0
    inertia = [transverse, transverse, transverse]
    inertia[axis] = axial
    return inertia


def _add_visual_cylinder(
    body: mujoco.MjsBody,
    *,
    name: str,
    fromto_m: list[float],
    radius_m: float,
    rgba: list[float],
    capsule: bool = False,
) -> None:
    """Massless, non-colliding cylinder/capsule between two points of the body frame (metres)."""
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE if capsule else mujoco.mjtGeom.mjGEOM_CYLINDER,
        fromto=fromto_m,
        size=[radius_m, 0.0, 0.0],
        rgba=rgba,
        contype=0,
        conaffinity=0,
        group=ARM_VISUAL_GROUP,
        mass=0.0,
    )


@dataclass(frozen=True)
class _LinkShape:
    """Shape and inertia of one link, in its own body frame (origin on the joint axis, z = joint axis).

    Lengths in metres; ``inertia_axis`` is the body axis (0 = x, 2 = z) of the rod the mass is modelled as.
    """

    housing_z_m: tuple[float, float]
    housing_radius_m: float
    segment_m: tuple[tuple[float, float, float], tuple[float, float, float]]
    segment_radius_m: float
    com_m: tuple[float, float, float]
    inertia_axis: int
    rod_length_m: float


# The upper arm sits 138 mm out along the shoulder axis and the forearm 7 mm (the elbow steps back
# 131 mm); d4 collects the net offset up to the wrist.
_UPPER_ARM_OFFSET_M: Final[float] = 0.138
_FOREARM_OFFSET_M: Final[float] = 0.007


def _link_shape(i: int) -> _LinkShape:
    """Plausible primitive shape of link ``i`` (0-based) spanning its DH segment."""
    a, d = float(DH_A_M[i]), float(DH_D_M[i])
    if i == 0:  # shoulder: vertical column from the base up to the shoulder-lift axis
        return _LinkShape((0.06, d - 0.03), 0.063, ((0, 0, 0), (0, 0, d)), 0.060, (0, 0, 0.6 * d), 2, d)
    if i in (1, 2):  # upper arm / forearm along -x, offset along the joint axis
        z = _UPPER_ARM_OFFSET_M if i == 1 else _FOREARM_OFFSET_M
        housing = (-0.06, z + 0.05) if i == 1 else (-0.04, _UPPER_ARM_OFFSET_M - 0.05)
        radius = 0.050 if i == 1 else 0.038
        return _LinkShape(housing, radius + 0.012, ((0, 0, z), (a, 0, z)), radius, (0.5 * a, 0, z), 0, abs(a))
    # wrists: a housing along their own axis up to the next axis (wrist 3 ends at the tool flange)
    top = d if i < 5 else d - 0.012
    return _LinkShape((-0.01, top), 0.045, ((0, 0, 0), (0, 0, top)), 0.040, (0, 0, 0.5 * d), 2, d)


def add_ur5e_arm(parent: mujoco.MjsBody, *, prefix: str = "") -> mujoco.MjsBody:
    """Add a UR5e under ``parent`` and return its flange body (DH frame 6, +z out of the flange).

    Adds a fixed ``{prefix}base`` body at the parent's origin, six links with hinges
    ``{prefix}{JOINT_NAMES[i]}`` and the massless ``{prefix}flange`` body. Joint ranges are
    :data:`JOINT_LIMITS_RAD` (written in degrees when the spec's compiler uses degrees), armature
    :data:`ARM_JOINT_ARMATURE_KGM2`, damping 0, gravcomp 1 on every arm body. All arm geoms are visual
    only (contype = conaffinity = 0).
    """
    to_spec_angle = np.rad2deg if parent.compiler.degree else (lambda x: x)

    base = parent.add_body(name=f"{prefix}{BASE_BODY_NAME}", gravcomp=1.0)
    base.explicitinertial = True
    base.mass = BASE_MASS_KG
    base.ipos = [0.0, 0.0, 0.03]
    base.inertia = _rod_diaginertia(mass_kg=BASE_MASS_KG, radius_m=0.075, length_m=0.06, axis=2)
    _add_visual_cylinder(base, name=f"{prefix}base_housing", fromto_m=[0, 0, 0, 0, 0, 0.06],
                         radius_m=0.075, rgba=_RGBA_LINK)

    body = base
    for i, (joint_name, link_name) in enumerate(zip(JOINT_NAMES, LINK_NAMES)):
        # The link's frame is DH frame i-1; the child transform of the previous link placed it there.
        if i > 0:
            pos = [float(DH_A_M[i - 1]), 0.0, float(DH_D_M[i - 1])]
            quat = _quat_rx(float(DH_ALPHA_RAD[i - 1]))
        else:
            pos, quat = [0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]
        link = body.add_body(name=f"{prefix}{link_name}", pos=pos, quat=quat, gravcomp=1.0)
        shape = _link_shape(i)
        link.explicitinertial = True
        link.mass = float(LINK_MASSES_KG[i])
        link.ipos = list(shape.com_m)
        link.inertia = _rod_diaginertia(mass_kg=float(LINK_MASSES_KG[i]), radius_m=shape.segment_radius_m,
                                        length_m=shape.rod_length_m, axis=shape.inertia_axis)
        lo, hi = JOINT_LIMITS_RAD[i]
        link.add_joint(
            name=f"{prefix}{joint_name}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0.0, 0.0, 1.0],
            range=[float(to_spec_angle(lo)), float(to_spec_angle(hi))],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            armature=ARM_JOINT_ARMATURE_KGM2,
            damping=0.0,
        )
        z0, z1 = shape.housing_z_m
        _add_visual_cylinder(link, name=f"{prefix}{link_name}_joint", fromto_m=[0, 0, z0, 0, 0, z1],
                             radius_m=shape.housing_radius_m, rgba=_RGBA_JOINT)
        p0, p1 = shape.segment_m
        _add_visual_cylinder(link, name=f"{prefix}{link_name}_body", fromto_m=[*p0, *p1],
                             radius_m=shape.segment_radius_m, rgba=_RGBA_LINK, capsule=i in (1, 2))
        body = link

    flange = body.add_body(
        name=f"{prefix}{FLANGE_BODY_NAME}",
        pos=[float(DH_A_M[5]), 0.0, float(DH_D_M[5])],
        quat=_quat_rx(float(DH_ALPHA_RAD[5])),
        gravcomp=1.0,
    )
    d6 = float(DH_D_M[5])
    _add_visual_cylinder(body, name=f"{prefix}tool_flange", fromto_m=[0, 0, d6 - 0.012, 0, 0, d6],
                         radius_m=0.032, rgba=_RGBA_LINK)
    return flange
