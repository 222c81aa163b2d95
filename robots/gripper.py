"""Parallel-jaw gripper (Robotiq 2F-85 class) built with MjSpec, tuned for friction grasps that hold.

Gripper frame (the frame of the ``{prefix}gripper`` body, coincident with the flange it is mounted on):

- +z is the approach direction: the palm occupies z = 0 .. :data:`PALM_DEPTH_M` and the fingers extend
  along +z to the pads at z = :data:`GRIPPER_LENGTH_M`.
- the fingers close along the y axis: the left finger sits at +y and moves towards -y, the right finger
  at -y moves towards +y. The grasp's opening (width) direction is therefore the TCP's y axis.
- the ``{prefix}tcp`` site lies midway between the pad centres, at (0, 0, GRIPPER_LENGTH_M), with the
  same orientation as the flange. A top-down grasp at yaw ``psi`` has ``R_world_tcp = Rz(psi) @ diag(1, -1, -1)``.

Finger joint ``q`` (m) is each finger's inward travel: 0 = fully open (:data:`MAX_OPENING_M` between the
pad inner faces), :data:`FINGER_TRAVEL_M` = closed. Contact values follow the verified recipe in
``shared/recipes/friction_grasp.xml`` (pads: condim 4, priority 1, stiff solref; fingers: damping 10,
armature 0.01; position actuators kp 2000 saturating at :data:`GRIP_FORCE_LIMIT_N`).

To grasp: ramp each finger's control at :data:`CLOSE_RAMP_MPS` to ``finger_ctrl_for_opening(width) +
CLOSE_OVERSHOOT_M`` (or simply to :data:`FINGER_CTRL_MAX_M`); the position error then exceeds
``GRIP_FORCE_LIMIT_N / kp`` so the grip ends at the force limit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np

#: Distance between the pad inner faces with both fingers at q = 0 (m).
MAX_OPENING_M: Final[float] = 0.085
#: Travel of each finger from open to closed (m).
FINGER_TRAVEL_M: Final[float] = MAX_OPENING_M / 2
#: Actuator force limit per finger (N).
GRIP_FORCE_LIMIT_N: Final[float] = 40.0
#: Speed at which to ramp the finger control target when closing (m/s).
CLOSE_RAMP_MPS: Final[float] = 0.1
#: How far past contact (or past full closure) to drive the control target (m).
CLOSE_OVERSHOOT_M: Final[float] = 0.02
#: Upper end of the finger control range (m): full closure plus the overshoot.
FINGER_CTRL_MAX_M: Final[float] = FINGER_TRAVEL_M + CLOSE_OVERSHOOT_M
#: Position gain of the finger actuators (N/m).
FINGER_KP_N_PER_M: Final[float] = 2000.0

#: Distance from the flange (gripper origin) to the TCP / pad centres along +z (m), as a Robotiq 2F-85.
GRIPPER_LENGTH_M: Final[float] = 0.15
#: Depth of the palm housing along +z from the flange (m). The palm face is GRIPPER_LENGTH_M - PALM_DEPTH_M
#: behind the TCP, so objects up to that far above the grasp point fit between the fingers.
PALM_DEPTH_M: Final[float] = 0.07
#: Mass of the gripper housing (kg), without fingers.
PALM_MASS_KG: Final[float] = 0.8

# Pads (half sizes, m): x (finger width) 10 mm, y (thickness) 2.5 mm, z (height) 10 mm.
PAD_HALF_SIZE_M: Final[tuple[float, float, float]] = (0.01, 0.0025, 0.01)
_PAD_FRICTION: Final[list[float]] = [1.0, 0.02, 0.0005]
_PAD_SOLREF: Final[list[float]] = [0.01, 1.0]
_PAD_SOLIMP: Final[list[float]] = [0.95, 0.99, 0.001, 0.5, 2.0]
_PAD_MASS_KG: Final[float] = 0.01
# Finger link behind each pad: half sizes (m), from 5 mm below the palm face down to the pad's tip.
_FINGER_GAP_BELOW_PALM_M: Final[float] = 0.005
_FINGER_LINK_HALF_X_M: Final[float] = 0.01
_FINGER_LINK_HALF_Y_M: Final[float] = 0.004
_FINGER_LINK_MASS_KG: Final[float] = 0.05
_FINGER_DAMPING_NS_PER_M: Final[float] = 10.0
_FINGER_ARMATURE_KG: Final[float] = 0.01
# Stiff finger joint limits: with MuJoCo's default (0.02 s, d 0.9-0.95) the 40 N grip pushes a 70 g finger
# 7 mm past full closure; with these, 0.1 mm. (solref[0] = 2 timesteps, the refsafe minimum at 2 ms.)
_LIMIT_SOLREF: Final[list[float]] = [0.004, 1.0]
_LIMIT_SOLIMP: Final[list[float]] = [0.99, 0.999, 0.001, 0.5, 2.0]

_RGBA_PALM: Final[list[float]] = [0.15, 0.15, 0.17, 1.0]
_RGBA_FINGER: Final[list[float]] = [0.55, 0.56, 0.58, 1.0]
_RGBA_PAD: Final[list[float]] = [0.05, 0.05, 0.05, 1.0]


@dataclass(frozen=True)
class GripperNames:
    """Names of the gripper's elements in the compiled model (all prefixed). Pairs are (left, right)."""

    body: str
    finger_bodies: tuple[str, str]
    finger_joints: tuple[str, str]
    finger_actuators: tuple[str, str]
    pad_geoms: tuple[str, str]
    finger_link_geoms: tuple[str, str]
    palm_geom: str
    tcp_site: str

    @property
    def collision_geoms(self) -> tuple[str, ...]:
        """Every gripper geom that collides: palm, finger links and pads."""
        return (self.palm_geom, *self.finger_link_geoms, *self.pad_geoms)


def finger_ctrl_for_opening(opening_m: float) -> float:
    """Control target (m, per finger, both fingers alike) that puts the pad inner faces ``opening_m`` apart.

    Openings above :data:`MAX_OPENING_M` clip to fully open. Negative openings down to
    ``-2 * CLOSE_OVERSHOOT_M`` command a squeeze past closure (the result is clipped to the control range
    ``[0, FINGER_CTRL_MAX_M]``).
    """
    return float(np.clip((MAX_OPENING_M - opening_m) / 2.0, 0.0, FINGER_CTRL_MAX_M))


def opening_from_finger_q(q_left_m: float, q_right_m: float) -> float:
    """Distance between the pad inner faces (m) for finger joint positions ``q_left_m``, ``q_right_m`` (m)."""
    return MAX_OPENING_M - q_left_m - q_right_m


def add_parallel_gripper(
    spec: mujoco.MjSpec,
    flange: mujoco.MjsBody,
    *,
    prefix: str = "",
    contype: int = 1,
    conaffinity: int = 1,
) -> GripperNames:
    """Mount the parallel gripper on ``flange`` (gripper frame = flange frame) and return its names.

    ``contype``/``conaffinity`` are the collision bits of the palm, finger links and pads. Contacts of the
    palm with the fingers and of the two fingers with each other are excluded (``spec.add_exclude``), so
    with nothing between them the fingers close fully against their joint limits.
    """
    n = GripperNames(
        body=f"{prefix}gripper",
        finger_bodies=(f"{prefix}left_finger", f"{prefix}right_finger"),
        finger_joints=(f"{prefix}left_finger_joint", f"{prefix}right_finger_joint"),
        finger_actuators=(f"{prefix}left_finger_actuator", f"{prefix}right_finger_actuator"),
        pad_geoms=(f"{prefix}left_pad", f"{prefix}right_pad"),
        finger_link_geoms=(f"{prefix}left_finger_link", f"{prefix}right_finger_link"),
        palm_geom=f"{prefix}palm",
        tcp_site=f"{prefix}tcp",
    )

    gripper = flange.add_body(name=n.body, gravcomp=1.0)
    half_palm = [0.03, 0.055, PALM_DEPTH_M / 2]
    gripper.explicitinertial = True
    gripper.mass = PALM_MASS_KG
    gripper.ipos = [0.0, 0.0, PALM_DEPTH_M / 2]
    gripper.inertia = [
        PALM_MASS_KG / 3 * (half_palm[1] ** 2 + half_palm[2] ** 2),
        PALM_MASS_KG / 3 * (half_palm[0] ** 2 + half_palm[2] ** 2),
        PALM_MASS_KG / 3 * (half_palm[0] ** 2 + half_palm[1] ** 2),
    ]
    gripper.add_geom(
        name=n.palm_geom,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=half_palm,
        pos=[0.0, 0.0, PALM_DEPTH_M / 2],
        contype=contype,
        conaffinity=conaffinity,
        rgba=_RGBA_PALM,
        mass=0.0,
    )
    gripper.add_site(name=n.tcp_site, pos=[0.0, 0.0, GRIPPER_LENGTH_M], size=[0.005, 0, 0],
                     rgba=[1.0, 0.2, 0.2, 0.5])

    pad_centre_y_m = MAX_OPENING_M / 2 + PAD_HALF_SIZE_M[1]
    link_top_z_m = PALM_DEPTH_M + _FINGER_GAP_BELOW_PALM_M  # in the gripper frame
    link_bottom_z_m = GRIPPER_LENGTH_M + PAD_HALF_SIZE_M[2]
    link_half_z_m = (link_bottom_z_m - link_top_z_m) / 2
    link_centre_z_m = (link_bottom_z_m + link_top_z_m) / 2 - GRIPPER_LENGTH_M  # in the finger frame
    for side, sign in enumerate((1.0, -1.0)):  # left at +y closes along -y; right at -y closes along +y
        finger = gripper.add_body(
            name=n.finger_bodies[side], pos=[0.0, sign * pad_centre_y_m, GRIPPER_LENGTH_M], gravcomp=1.0
        )
        finger.add_joint(
            name=n.finger_joints[side],
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0.0, -sign, 0.0],
            range=[0.0, FINGER_TRAVEL_M],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
            damping=_FINGER_DAMPING_NS_PER_M,
            armature=_FINGER_ARMATURE_KG,
            solref_limit=_LIMIT_SOLREF,
            solimp_limit=_LIMIT_SOLIMP,
        )
        finger.add_geom(
            name=n.pad_geoms[side],
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(PAD_HALF_SIZE_M),
            condim=4,
            friction=_PAD_FRICTION,
            priority=1,
            solref=_PAD_SOLREF,
            solimp=_PAD_SOLIMP,
            margin=0.0,
            mass=_PAD_MASS_KG,
            contype=contype,
            conaffinity=conaffinity,
            rgba=_RGBA_PAD,
        )
        finger.add_geom(
            name=n.finger_link_geoms[side],
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[_FINGER_LINK_HALF_X_M, _FINGER_LINK_HALF_Y_M, link_half_z_m],
            pos=[0.0, sign * (PAD_HALF_SIZE_M[1] + _FINGER_LINK_HALF_Y_M), link_centre_z_m],
            mass=_FINGER_LINK_MASS_KG,
            contype=contype,
            conaffinity=conaffinity,
            rgba=_RGBA_FINGER,
        )
        actuator = spec.add_actuator(
            name=n.finger_actuators[side],
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            target=n.finger_joints[side],
        )
        actuator.set_to_position(kp=FINGER_KP_N_PER_M)
        actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.ctrlrange = [0.0, FINGER_CTRL_MAX_M]
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-GRIP_FORCE_LIMIT_N, GRIP_FORCE_LIMIT_N]

    spec.add_exclude(bodyname1=n.body, bodyname2=n.finger_bodies[0])
    spec.add_exclude(bodyname1=n.body, bodyname2=n.finger_bodies[1])
    spec.add_exclude(bodyname1=n.finger_bodies[0], bodyname2=n.finger_bodies[1])
    return n
