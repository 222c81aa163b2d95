"""Kinematic facts of the UR5e model: MuJoCo FK equals DH FK, published limits, a top-down home pose."""

from __future__ import annotations

import mujoco
import numpy as np

from robots import (
    HOME_Q_RAD,
    JOINT_LIMITS_RAD,
    JOINT_NAMES,
    JOINT_SPEED_LIMIT_RAD_S,
    LINK_MASSES_KG,
    add_ur5e_arm,
    build_arm_only_spec,
    dh_forward_kinematics,
)
from tests.robots._kinematic_helpers import rotation_error_rad


def _arm_model() -> tuple[mujoco.MjModel, np.ndarray]:
    model = build_arm_only_spec().compile()
    qadr = np.array([model.joint(j).qposadr[0] for j in JOINT_NAMES])
    return model, qadr


def test_mujoco_flange_pose_equals_ur5e_dh_forward_kinematics_within_1mm_and_1mrad() -> None:
    model, qadr = _arm_model()
    data = mujoco.MjData(model)
    flange_id = model.body("flange").id
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = rng.uniform(JOINT_LIMITS_RAD[:, 0], JOINT_LIMITS_RAD[:, 1])
        data.qpos[qadr] = q
        mujoco.mj_kinematics(model, data)
        T_base_flange = dh_forward_kinematics(q)
        np.testing.assert_allclose(data.xpos[flange_id], T_base_flange[:3, 3], atol=1e-3)
        R_mj = data.xmat[flange_id].reshape(3, 3)
        assert rotation_error_rad(R_mj, T_base_flange[:3, :3]) < 1e-3


def test_dh_forward_kinematics_at_zero_is_the_stretched_ur5e() -> None:
    """At q = 0 the flange sits at x = a2 + a3, y = -(d4 + d6), z = d1 - d5 (standard UR5e DH)."""
    T = dh_forward_kinematics(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [-0.425 - 0.3922, -(0.1333 + 0.0996), 0.1625 - 0.0997], atol=1e-12)


def test_joint_speed_limit_is_180_deg_per_s() -> None:
    assert np.isclose(JOINT_SPEED_LIMIT_RAD_S, np.deg2rad(180.0))


def test_compiled_joint_ranges_equal_joint_limits_even_in_a_degree_spec() -> None:
    """The arm writes its ranges in the unit of the spec's compiler, so radians always come out."""
    model, _ = _arm_model()
    degree_spec = mujoco.MjSpec()  # compiler.degree defaults to True
    add_ur5e_arm(degree_spec.worldbody, prefix="r_")
    degree_model = degree_spec.compile()
    for i, name in enumerate(JOINT_NAMES):
        np.testing.assert_allclose(model.joint(name).range, JOINT_LIMITS_RAD[i], atol=1e-12)
        np.testing.assert_allclose(degree_model.joint(f"r_{name}").range, JOINT_LIMITS_RAD[i], atol=1e-9)
        assert model.jnt_limited[model.joint(name).id]
    assert np.allclose(JOINT_LIMITS_RAD[2], [-np.pi, np.pi])


def test_links_carry_the_published_masses_large_armature_and_gravity_compensation() -> None:
    model, _ = _arm_model()
    for i, name in enumerate(JOINT_NAMES):
        joint = model.joint(name)
        body_id = model.jnt_bodyid[joint.id]
        assert np.isclose(model.body_mass[body_id], LINK_MASSES_KG[i])
        assert model.body_gravcomp[body_id] == 1.0
        assert model.dof_armature[joint.dofadr[0]] >= 10.0
        assert model.dof_damping[joint.dofadr[0]] == 0.0
        assert np.all(model.body_inertia[body_id] > 0)


def test_arm_link_geoms_never_collide() -> None:
    model, _ = _arm_model()
    for g in range(model.ngeom):
        body_name = model.body(model.geom_bodyid[g]).name
        if "finger" in body_name or body_name == "gripper":
            continue
        assert model.geom_contype[g] == 0 and model.geom_conaffinity[g] == 0, model.geom(g).name


def test_home_pose_points_the_tcp_straight_down_inside_the_limits() -> None:
    model, qadr = _arm_model()
    data = mujoco.MjData(model)
    assert np.all(HOME_Q_RAD > JOINT_LIMITS_RAD[:, 0]) and np.all(HOME_Q_RAD < JOINT_LIMITS_RAD[:, 1])
    data.qpos[qadr] = HOME_Q_RAD
    mujoco.mj_kinematics(model, data)
    tcp_z_world = data.site_xmat[model.site("tcp").id].reshape(3, 3)[:, 2]
    angle_rad = np.arccos(np.clip(tcp_z_world @ np.array([0.0, 0.0, -1.0]), -1.0, 1.0))
    assert angle_rad < np.deg2rad(1.0)
    np.testing.assert_allclose(tcp_z_world @ [0, 0, 1], -1.0, atol=1e-12)
    # It reaches along base +x, elbow up (the elbow above the shoulder).
    assert data.site_xpos[model.site("tcp").id][0] > 0.4
    assert data.xpos[model.body("forearm_link").id][2] > data.xpos[model.body("upper_arm_link").id][2]


def test_arm_only_spec_without_gripper_keeps_the_tcp_site_at_the_same_pose() -> None:
    with_g = build_arm_only_spec().compile()
    without_g = build_arm_only_spec(with_gripper=False).compile()
    poses = []
    for model in (with_g, without_g):
        data = mujoco.MjData(model)
        data.qpos[:6] = HOME_Q_RAD
        mujoco.mj_kinematics(model, data)
        poses.append((data.site("tcp").xpos.copy(), data.site("tcp").xmat.copy()))
    assert without_g.nu == 0
    np.testing.assert_allclose(poses[0][0], poses[1][0], atol=1e-12)
    np.testing.assert_allclose(poses[0][1], poses[1][1], atol=1e-12)
