"""ruckig joint segments and chains: limits respected, joints synchronised, chains continuous."""

from __future__ import annotations

import numpy as np
import pytest

import robots
from control import (
    DEFAULT_JOINT_LIMITS,
    MAX_JOINT_ACCELERATION_RAD_S2,
    MAX_JOINT_JERK_RAD_S3,
    MAX_JOINT_VELOCITY_RAD_S,
    JointLimits,
    JointTrajectory,
    TrajectoryDiscontinuityError,
    TrajectoryPlanningError,
    plan_segment,
)

N_SAMPLES = 1000


def _random_state(rng, *, speed_fraction: float):
    q = robots.HOME_Q_RAD + rng.uniform(-1.5, 1.5, 6)
    qd = rng.uniform(-1.0, 1.0, 6) * speed_fraction * MAX_JOINT_VELOCITY_RAD_S
    return q, qd


def _assert_within_limits(q, qd, qdd, dt):
    v_max, a_max, j_max = MAX_JOINT_VELOCITY_RAD_S, MAX_JOINT_ACCELERATION_RAD_S2, MAX_JOINT_JERK_RAD_S3
    assert np.max(np.abs(qd)) <= v_max * (1 + 1e-9)
    assert np.max(np.abs(qdd)) <= a_max * (1 + 1e-9)
    # A finite difference of the acceleration is the mean jerk over the step, so it obeys the bound too.
    jerk = np.diff(qdd, axis=0) / dt
    assert np.max(np.abs(jerk)) <= j_max * (1 + 1e-6)
    # ...and the samples are consistent with each other (velocity integrates to position).
    np.testing.assert_allclose(np.diff(q, axis=0) / dt, 0.5 * (qd[1:] + qd[:-1]), atol=a_max * dt)


def test_sampled_segments_stay_within_velocity_acceleration_and_jerk_limits():
    rng = np.random.default_rng(42)
    for _ in range(30):
        q0, qd0 = _random_state(rng, speed_fraction=0.5)
        q1, qd1 = _random_state(rng, speed_fraction=0.1)
        segment = plan_segment(q_start=q0, qd_start=qd0, q_target=q1, qd_target=qd1)
        t = np.linspace(0.0, segment.duration_s, N_SAMPLES)
        q, qd, qdd = segment.sample(t)
        _assert_within_limits(q, qd, qdd, t[1] - t[0])
        # Every joint arrives at its target at the same time (time synchronisation).
        np.testing.assert_allclose(q[-1], q1, atol=1e-9)
        np.testing.assert_allclose(qd[-1], qd1, atol=1e-9)
        np.testing.assert_allclose(q[0], q0, atol=1e-12)


def test_a_long_move_runs_at_the_velocity_limit_for_a_while():
    q0 = robots.HOME_Q_RAD
    segment = plan_segment(q_start=q0, qd_start=np.zeros(6), q_target=q0 - np.array([4.0, 0, 0, 0, 0, 0]))
    q, qd, _ = segment.sample(np.linspace(0, segment.duration_s, N_SAMPLES))
    assert np.max(np.abs(qd[:, 0])) == pytest.approx(MAX_JOINT_VELOCITY_RAD_S, rel=1e-6)
    # 4 rad at v = pi rad/s, plus the ramps: T = d/v + v/a + a/j.
    expected = 4.0 / MAX_JOINT_VELOCITY_RAD_S + MAX_JOINT_VELOCITY_RAD_S / MAX_JOINT_ACCELERATION_RAD_S2 \
        + MAX_JOINT_ACCELERATION_RAD_S2 / MAX_JOINT_JERK_RAD_S3
    assert segment.duration_s == pytest.approx(expected, rel=0.02)


def test_chained_segments_join_continuously_in_position_velocity_and_acceleration():
    rng = np.random.default_rng(5)
    q0, qd0 = _random_state(rng, speed_fraction=0.0)
    chain = JointTrajectory([plan_segment(q_start=q0, qd_start=qd0, q_target=q0 + 0.5,
                                          qd_target=np.full(6, 0.3))])
    for _ in range(3):
        q1, qd1 = _random_state(rng, speed_fraction=0.2)
        chain.extend_to(q_target=q1, qd_target=qd1)
    chain.extend_to(q_target=robots.HOME_Q_RAD)  # come to rest at home
    assert len(chain) == 5
    np.testing.assert_allclose(chain.start_times_s[1:], np.cumsum([s.duration_s for s in chain.segments])[:-1])
    for t_join in chain.start_times_s[1:]:
        before, after = chain.at(t_join - 1e-9), chain.at(t_join + 1e-9)
        for a, b, tol in zip(before, after, (1e-8, 1e-7, 1e-6)):
            np.testing.assert_allclose(a, b, atol=tol)
    t = np.linspace(0.0, chain.duration_s, N_SAMPLES * len(chain))
    q, qd, qdd = (np.array(x) for x in zip(*(chain.at(ti) for ti in t)))
    _assert_within_limits(q, qd, qdd, t[1] - t[0])
    np.testing.assert_allclose(chain.at(chain.duration_s + 5.0)[0], robots.HOME_Q_RAD, atol=1e-9)
    np.testing.assert_allclose(chain.at(-1.0)[0], q0, atol=1e-12)


def test_a_segment_that_does_not_start_where_the_chain_ends_is_refused():
    q0 = robots.HOME_Q_RAD
    chain = JointTrajectory([plan_segment(q_start=q0, qd_start=np.zeros(6), q_target=q0 + 0.2)])
    jump = plan_segment(q_start=q0 + 0.3, qd_start=np.zeros(6), q_target=q0)
    with pytest.raises(TrajectoryDiscontinuityError, match="position jump"):
        chain.append(jump)
    moving = plan_segment(q_start=q0 + 0.2, qd_start=np.full(6, 0.1), q_target=q0)
    with pytest.raises(TrajectoryDiscontinuityError, match="velocity jump"):
        chain.append(moving)


def test_segment_state_is_clamped_outside_its_duration():
    q0 = robots.HOME_Q_RAD
    segment = plan_segment(q_start=q0, qd_start=np.zeros(6), q_target=q0 + 0.2, qd_target=np.full(6, 0.1))
    q_end, qd_end, _ = segment.at(segment.duration_s + 1.0)
    np.testing.assert_allclose(q_end, q0 + 0.2, atol=1e-12)
    np.testing.assert_allclose(qd_end, 0.1, atol=1e-12)
    np.testing.assert_allclose(segment.at(-3.0)[0], q0, atol=1e-12)


def test_a_target_velocity_above_the_limit_raises_with_ruckigs_result_code():
    q0 = robots.HOME_Q_RAD
    with pytest.raises(TrajectoryPlanningError, match="velocity") as info:
        plan_segment(q_start=q0, qd_start=np.zeros(6), q_target=q0 + 0.1, qd_target=np.full(6, 4.0))
    assert info.value.result_code == -100  # ruckig.Result.ErrorInvalidInput


def test_a_path_that_would_overshoot_the_elbow_limit_is_refused():
    q0 = robots.HOME_Q_RAD.copy()
    q0[2] = 3.0  # 0.14 rad below the elbow's +pi limit, moving towards it at 3 rad/s
    with pytest.raises(TrajectoryPlanningError, match="joint 2") as info:
        plan_segment(q_start=q0, qd_start=np.array([0, 0, 3.0, 0, 0, 0]), q_target=q0)
    assert info.value.result_code == -102  # ruckig.Result.ErrorPositionalLimits
    free = JointLimits.uniform(joint_range_rad=None)
    plan_segment(q_start=q0, qd_start=np.array([0, 0, 3.0, 0, 0, 0]), q_target=q0, limits=free)


def test_a_minimum_duration_stretches_a_short_move():
    q0 = robots.HOME_Q_RAD
    segment = plan_segment(q_start=q0, qd_start=np.zeros(6), q_target=q0 + 0.01, minimum_duration_s=1.5)
    assert segment.duration_s == pytest.approx(1.5)


def test_limits_must_be_positive():
    with pytest.raises(ValueError, match="acceleration_rad_s2"):
        JointLimits.uniform(acceleration_rad_s2=0.0)
    assert DEFAULT_JOINT_LIMITS.n_joints == 6
