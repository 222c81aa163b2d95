"""Picking objects off a 0.1 m/s belt with the kinematically executed arm: friction alone holds them.

The scene is built here: the cell's arm mount (base at (0, -0.45, 0.75), turned +90 deg), a static belt
box whose top (z = 0.75) moves at 0.1 m/s along +x by ``surfacevel``, its rails, a floor, and one free
object resting on the belt upstream. Every physics step, :meth:`PickExecutor.update` writes the arm's
qpos and qvel before ``mj_step``; fingers and objects are physics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
import pytest

import robots
from control import (
    LINE_JOINT_LIMITS,
    MAX_JOINT_ACCELERATION_RAD_S2,
    MAX_JOINT_VELOCITY_RAD_S,
    FingerCommand,
    PickExecutor,
    PickPlan,
    PickPlanningError,
    PickRequest,
    pad_contacts,
)
from tests.control.conftest import CELL_T_WORLD_BASE

BELT_TOP_Z_M = 0.75
BELT_SPEED_MPS = 0.1
BELT_VELOCITY_MPS = np.array([BELT_SPEED_MPS, 0.0, 0.0])
DT_S = 0.002
OBSERVE_Q_RAD = np.array([0.0, *robots.HOME_Q_RAD[1:]])  # the cell's out-of-view pose
LOW_DROP_M = np.array([-0.45, -0.58, 0.60])  # 5 cm above a bin rim 0.2 m below the belt, 0.47 m from the base
HIGH_DROP_M = np.array([0.45, -0.58, 0.88])  # above the other bin, at the lift height


@dataclass(frozen=True)
class BeltObject:
    kind: str  # "box" (60 mm cube) or "can" (16-sided prism, radius 33 mm, 120 mm tall)
    mass_kg: float
    half_height_m: float
    opening_m: float
    x0_m: float  # start position on the belt (upstream of the arm)
    yaw_rad: float


BOX = BeltObject("box", 0.10, 0.03, 0.08, -0.28, 0.0)
CAN = BeltObject("can", 0.05, 0.06, 0.085, -0.22, 0.7)


def build_scene(obj: BeltObject | None) -> tuple[mujoco.MjModel, mujoco.MjData, robots.RobotNames]:
    spec = mujoco.MjSpec()
    robots.apply_grasp_solver_options(spec)
    world = spec.worldbody
    world.add_geom(name="belt", type=mujoco.mjtGeom.mjGEOM_BOX, size=[1.2, 0.22, 0.02],
                   pos=[-0.2, 0.0, BELT_TOP_Z_M - 0.02], friction=[0.8, 0.005, 0.0001],
                   surfacevel=[BELT_SPEED_MPS, 0, 0, 0, 0, 0])
    for side in (1.0, -1.0):
        world.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[1.2, 0.0075, 0.03],
                       pos=[-0.2, side * 0.2075, BELT_TOP_Z_M + 0.01], friction=[0.2, 0.005, 0.0001])
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_BOX, size=[2.0, 2.0, 0.05], pos=[0, 0, -0.05])
    mount = world.add_body(name="robot_mount", pos=[0.0, -0.45, BELT_TOP_Z_M],
                           quat=[np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)])
    names = robots.add_robot(spec, mount)
    if obj is not None:
        body = world.add_body(name="object", pos=[obj.x0_m, 0.0, BELT_TOP_Z_M + obj.half_height_m])
        body.add_freejoint(name="object_free")
        if obj.kind == "box":
            body.add_geom(name="object", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.03, 0.03], mass=obj.mass_kg,
                          friction=[0.6, 0.005, 0.0001])
        else:
            angles = 2 * np.pi * (np.arange(16) + 0.5) / 16
            verts = [[0.033 * np.cos(a), 0.033 * np.sin(a), z] for z in (-obj.half_height_m, obj.half_height_m)
                     for a in angles]
            spec.add_mesh(name="can_hull", uservert=np.asarray(verts, dtype=np.float32).ravel())
            body.add_geom(name="object", type=mujoco.mjtGeom.mjGEOM_MESH, meshname="can_hull", mass=obj.mass_kg,
                          friction=[0.6, 0.005, 0.0001])
    model = spec.compile()
    data = mujoco.MjData(model)
    for name, q in zip(names.arm_joints, OBSERVE_Q_RAD):
        data.joint(name).qpos = q
    mujoco.mj_forward(model, data)
    return model, data, names


@dataclass
class PickRun:
    """What one simulated pick recorded, step by step (before each mj_step) and at the phase times."""

    obj: BeltObject
    plan: PickPlan
    request: PickRequest
    t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    q: np.ndarray = field(default_factory=lambda: np.zeros(0))
    qd: np.ndarray = field(default_factory=lambda: np.zeros(0))
    phase: list[str] = field(default_factory=list)
    tcp_at_grasp: tuple[float, np.ndarray, np.ndarray] | None = None  # (t, position, linear velocity)
    object_at_grasp: np.ndarray | None = None
    object_z_closed: float = np.nan
    object_z_lifted: float = np.nan
    pads_after_lift: tuple[bool, bool] = (False, False)
    object_at_drop: np.ndarray | None = None
    pads_at_end: tuple[bool, bool] = (True, True)
    object_after_end: np.ndarray | None = None
    object_vz_after_end: float = np.nan


def run_pick(ik, obj: BeltObject, drop_m: np.ndarray, *, settle_s: float = 0.2) -> PickRun:
    model, data, names = build_scene(obj)
    executor = PickExecutor(model, data, names, T_world_base=CELL_T_WORLD_BASE, ik=ik)
    body = model.body("object").id
    tcp = model.site(names.tcp_site).id
    for _ in range(int(round(settle_s / DT_S))):  # the object lands and rides the belt
        executor.update()
        mujoco.mj_step(model, data)
    grasp = data.xpos[body].copy()  # grasp at the object's centre
    request = PickRequest(grasp_position_m=grasp, yaw_rad=obj.yaw_rad, opening_m=obj.opening_m,
                          reference_time_s=float(data.time), belt_velocity_mps=BELT_VELOCITY_MPS,
                          drop_position_m=drop_m)
    plan = executor.plan(request, now_s=float(data.time))
    executor.start(plan)
    run = PickRun(obj, plan, request)
    ts, qs, qds = [], [], []
    marks = {"grasp": False, "closed": False, "lifted": False, "after_lift": False, "drop": False, "end": False}
    best_grasp_gap = np.inf
    velocity = np.zeros(6)
    while data.time < plan.t_end + 0.1:
        executor.update()
        t = float(data.time)
        ts.append(t)
        qs.append(data.qpos[executor.qpos_adr].copy())
        qds.append(data.qvel[executor.dof_adr].copy())
        run.phase.append(executor.phase)
        if not marks["closed"] and t >= plan.t_closed:
            run.object_z_closed, marks["closed"] = float(data.xpos[body][2]), True
        if not marks["lifted"] and t >= plan.t_lifted:
            run.object_z_lifted, marks["lifted"] = float(data.xpos[body][2]), True
        if not marks["after_lift"] and t >= plan.t_lifted + 0.5:
            run.pads_after_lift, marks["after_lift"] = pad_contacts(model, data, names, body), True
        if not marks["drop"] and t >= plan.t_drop:
            run.object_at_drop, marks["drop"] = data.xpos[body].copy(), True
        if not marks["end"] and t >= plan.t_end:
            run.pads_at_end, marks["end"] = pad_contacts(model, data, names, body), True
        mujoco.mj_step(model, data)
        # After the step, site_xpos and the site velocity are those of the state written at t.
        if abs(t - plan.t_grasp) < best_grasp_gap:
            best_grasp_gap = abs(t - plan.t_grasp)
            mujoco.mj_objectVelocity(model, data, mujoco.mjtObj.mjOBJ_SITE, tcp, velocity, 0)
            run.tcp_at_grasp = (t, data.site_xpos[tcp].copy(), velocity[3:].copy())
            run.object_at_grasp = data.xpos[body].copy()
    run.object_after_end = data.xpos[body].copy()
    run.object_vz_after_end = float(data.qvel[model.joint("object_free").dofadr[0] + 2])
    run.t, run.q, run.qd = np.array(ts), np.array(qs), np.array(qds)
    return run


@pytest.fixture(scope="module", params=[(BOX, "low"), (CAN, "high")], ids=["box-low-drop", "can-high-drop"])
def pick_run(request, ik) -> PickRun:
    obj, drop = request.param
    return run_pick(ik, obj, LOW_DROP_M if drop == "low" else HIGH_DROP_M)


# --- the pick, measured in the physics -------------------------------------------------------------------------
def test_the_tcp_meets_the_moving_grasp_point_within_3mm_at_the_belt_velocity_within_2cm_per_s(pick_run):
    t, p_tcp, v_tcp = pick_run.tcp_at_grasp
    assert abs(t - pick_run.plan.t_grasp) <= DT_S / 2 + 1e-9
    assert np.linalg.norm(p_tcp - pick_run.request.grasp_point_at(t)) < 3e-3
    assert np.linalg.norm(v_tcp - BELT_VELOCITY_MPS) < 0.02
    # ... and the object really is there: the belt carried it where the request predicted
    assert np.linalg.norm((p_tcp - pick_run.object_at_grasp)[:2]) < 5e-3


def test_the_object_is_lifted_10cm_held_by_both_pads_half_a_second_later_and_falls_free_at_the_drop(pick_run, capsys):
    run, plan = pick_run, pick_run.plan
    assert plan.close_settled  # the fingers settled before the close's time-out
    assert abs((run.object_z_lifted - run.object_z_closed) - plan.request.lift_height_m) < 5e-3
    assert run.pads_after_lift == (True, True)  # mid-transport, 0.5 s after the lift
    drop = plan.request.drop_position_m
    assert np.linalg.norm((run.object_at_drop - drop)[:2]) < 0.02  # carried to the drop point
    assert run.pads_at_end == (False, False)  # released, not stuck on a pad
    assert run.object_after_end[2] < run.object_at_drop[2] - 0.05 and run.object_vz_after_end < -0.5  # falling
    with capsys.disabled():
        durations = ", ".join(f"{k} {v:.3f}" for k, v in plan.phase_durations_s.items())
        print(f"\n[control] pick of a {run.obj.kind} to z = {drop[2]:.2f} m: cycle time {plan.cycle_time_s:.3f} s "
              f"({durations} s)")


def test_consecutive_steps_write_joint_states_that_jump_no_more_than_the_limits_allow(pick_run):
    q, qd, phases = pick_run.q, pick_run.qd, pick_run.phase
    dq = np.abs(np.diff(q, axis=0))
    assert np.max(dq) <= MAX_JOINT_VELOCITY_RAD_S * DT_S * (1 + 1e-6)
    lines = {"descend", "close", "lift"}
    accel = np.array([max(LINE_JOINT_LIMITS.acceleration_rad_s2[0] if a in lines or b in lines
                          else MAX_JOINT_ACCELERATION_RAD_S2, 0.0) for a, b in zip(phases[:-1], phases[1:])])
    dqd = np.max(np.abs(np.diff(qd, axis=0)), axis=1)
    assert np.all(dqd <= accel * DT_S * (1 + 1e-3) + 1e-9)
    # the velocity written is the one the positions move with (no teleporting hand)
    finite = np.diff(q, axis=0) / DT_S
    assert np.max(np.abs(finite - 0.5 * (qd[1:] + qd[:-1]))) < 1e-3
    # every phase was visited in order, and the arm ends at rest
    order = [p for i, p in enumerate(phases) if i == 0 or p != phases[i - 1]]
    assert order == ["approach", "descend", "close", "lift", "transport", "release", "done"]
    assert np.max(np.abs(qd[-1])) == 0.0


def test_descent_and_lift_stay_within_5mm_of_the_approach_axis_in_the_belt_frame(full_robot, pick_run):
    plan = pick_run.plan
    for t_from, t_to, dz in ((plan.t_pregrasp, plan.t_grasp, -plan.request.pregrasp_height_m),
                             (plan.t_closed, plan.t_lifted, plan.request.lift_height_m)):
        p0, _, _ = full_robot.tcp_world(plan.at(t_from)[0])
        for t in np.arange(t_from, t_to, 0.001):
            p, R, _ = full_robot.tcp_world(plan.at(t)[0])
            p_belt = p - BELT_VELOCITY_MPS * (t - t_from)  # where the TCP is relative to the belt
            assert np.linalg.norm(p_belt[:2] - p0[:2]) < 5e-3
            assert min(0.0, dz) - 1e-4 <= p_belt[2] - p0[2] <= max(0.0, dz) + 1e-4
            assert R[2, 2] < -0.9998  # approach axis vertical within 1 deg
        p_end, _, _ = full_robot.tcp_world(plan.at(t_to)[0])
        assert abs((p_end - BELT_VELOCITY_MPS * (t_to - t_from) - p0)[2] - dz) < 1e-4


def test_the_loaded_tcp_stays_at_lift_height_until_it_is_above_a_lower_drop_point(ik, full_robot, pick_run):
    plan = pick_run.plan
    lift_end_z = plan.segments["lift"][-1].p_tcp_world_m[-1, 2]
    drop = plan.request.drop_position_m
    for t in np.arange(plan.t_lifted, plan.t_drop, 0.005):
        p, _, _ = full_robot.tcp_world(plan.at(t)[0])
        if np.linalg.norm((p - drop)[:2]) > 0.01:  # not yet above the drop point
            assert p[2] > min(lift_end_z, drop[2]) - 0.01


# --- planning ------------------------------------------------------------------------------------------------------
def _idle_executor(ik) -> tuple[PickExecutor, mujoco.MjData]:
    model, data, names = build_scene(None)
    return PickExecutor(model, data, names, T_world_base=CELL_T_WORLD_BASE, ik=ik), data


def _request(grasp, drop=HIGH_DROP_M, t_ref=0.0) -> PickRequest:
    return PickRequest(grasp_position_m=grasp, yaw_rad=0.0, opening_m=0.08, reference_time_s=t_ref,
                       belt_velocity_mps=BELT_VELOCITY_MPS, drop_position_m=drop)


def test_a_grasp_1_5m_away_is_refused_as_unreachable_at_the_pregrasp(ik):
    executor, data = _idle_executor(ik)
    with pytest.raises(PickPlanningError, match="pregrasp") as info:
        executor.plan(_request([1.5, 0.0, 0.78]), now_s=data.time)
    assert info.value.reason == "unreachable" and info.value.stage == "pregrasp"


def test_a_drop_point_out_of_reach_is_refused_as_unreachable_at_the_drop(ik):
    executor, data = _idle_executor(ik)
    with pytest.raises(PickPlanningError, match="beyond the top-down workspace") as info:
        executor.plan(_request([-0.15, 0.0, 0.78], drop=[0.0, 0.9, 0.9]), now_s=data.time)
    assert info.value.reason == "unreachable" and info.value.stage == "drop"


def test_a_bin_behind_the_base_is_reached_by_turning_the_arm_to_face_it_when_the_plain_warm_start_fails(
        ik, monkeypatch):
    behind_base = np.array([0.0, -0.98, 0.85])  # the cell's glass bin, 0.53 m behind the base
    reject_bin = np.array([0.42, -0.72, 0.85])

    def second_pick() -> PickPlan:
        executor, data = _idle_executor(ik)
        first = executor.plan(PickRequest(grasp_position_m=np.array([-0.2, 0.0, 0.8]), yaw_rad=0.5, opening_m=0.08,
                                          reference_time_s=0.0, belt_velocity_mps=BELT_VELOCITY_MPS,
                                          drop_position_m=reject_bin), now_s=data.time)
        executor.start(first)
        data.time = first.t_end  # the arm rests above the reject bin
        return executor.plan(PickRequest(grasp_position_m=np.array([-0.1, -0.1, 0.8]), yaw_rad=0.0, opening_m=0.08,
                                         reference_time_s=data.time, belt_velocity_mps=BELT_VELOCITY_MPS,
                                         drop_position_m=behind_base), now_s=data.time)

    plan = second_pick()
    assert plan.t_end > plan.t_drop > plan.t_lifted
    monkeypatch.setattr(PickExecutor, "_facing", lambda self, q, p: None)  # only the plain warm start
    with pytest.raises(PickPlanningError) as info:
        second_pick()
    assert info.value.stage == "drop"


def test_a_pick_from_a_low_drop_point_rises_straight_up_before_it_swings_over_the_belt(ik, full_robot):
    executor, data = _idle_executor(ik)
    first = executor.plan(_request([-0.2, 0.0, 0.78], drop=LOW_DROP_M), now_s=data.time)
    executor.start(first)
    data.time = first.t_end  # jump to the end of the first pick: the arm rests at the low drop point
    second = executor.plan(_request([-0.2, 0.0, 0.78], drop=LOW_DROP_M, t_ref=first.t_end), now_s=data.time)
    assert len(second.segments["approach"]) == 2  # the rise, then the intercept
    z_pregrasp = 0.78 + second.request.pregrasp_height_m
    for t in np.arange(second.t_start, second.t_pregrasp, 0.005):
        p, _, _ = full_robot.tcp_world(second.at(t)[0])
        if np.linalg.norm((p - LOW_DROP_M)[:2]) > 0.01:  # left the column above the drop point
            assert p[2] > z_pregrasp - 0.01


def test_go_to_brings_the_arm_to_rest_at_the_target_configuration(ik):
    executor, data = _idle_executor(ik)
    model = executor.model
    segment = executor.go_to(robots.HOME_Q_RAD, now_s=data.time)
    assert executor.busy and executor.phase == "move"
    for _ in range(int(np.ceil(segment.duration_s / DT_S)) + 1):
        executor.update()
        mujoco.mj_step(model, data)
    executor.update()
    assert not executor.busy and executor.phase == "idle"
    assert np.max(np.abs(data.qpos[executor.qpos_adr] - robots.HOME_Q_RAD)) < 1e-9
    assert np.max(np.abs(data.qvel[executor.dof_adr])) == 0.0


# --- fingers --------------------------------------------------------------------------------------------------------
def test_fingers_closing_on_nothing_settle_only_once_fully_closed():
    model, data, names = build_scene(None)
    fingers = FingerCommand(model, data, names)
    fingers.open(robots.MAX_OPENING_M, t_s=data.time)
    for _ in range(50):
        fingers.update(data.time)
        mujoco.mj_step(model, data)
    t_close = float(data.time)
    fingers.close(t_s=t_close)
    t_settled = None
    while data.time < t_close + 1.0:
        fingers.update(data.time)
        if fingers.is_settled(data) and t_settled is None:
            t_settled = float(data.time)
        mujoco.mj_step(model, data)
    # 42.5 mm of travel at 0.1 m/s, then 30 ms still; never settled while still at rest before the ramp
    assert t_settled is not None and 0.42 < t_settled - t_close < 0.55
    assert fingers.opening_m(data) < 1e-3
    assert data.ctrl[model.actuator(names.finger_actuators[0]).id] == pytest.approx(robots.FINGER_CTRL_MAX_M)
