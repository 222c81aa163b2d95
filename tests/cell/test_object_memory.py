"""The camera planner's memory: an object riding the belt keeps its class votes from look to look."""

import numpy as np

from cell.planners.object_memory import FORGET_AFTER_S, ObjectMemory

BELT = np.array([0.1, 0.0, 0.0])


def test_votes_follow_an_object_down_the_belt_and_outvote_one_bad_look():
    memory = ObjectMemory()
    assert memory.update([np.array([-0.30, 0.05, 0.8])], [5], [0.9], time_s=0.0, belt_velocity_mps=BELT) == [(5, 1.0)]
    assert memory.update([np.array([-0.25, 0.05, 0.8])], [5], [0.8], time_s=0.5, belt_velocity_mps=BELT) == [(5, 1.0)]
    # One look says class 3: the summed votes still say 5, with 1.7 of the 2.4 votes.
    [(c, share)] = memory.update([np.array([-0.20, 0.05, 0.8])], [3], [0.7], time_s=1.0, belt_velocity_mps=BELT)
    assert c == 5 and abs(share - 1.7 / 2.4) < 1e-9
    assert len(memory.objects) == 1


def test_a_detection_elsewhere_is_another_object_and_old_objects_are_forgotten():
    memory = ObjectMemory()
    memory.update([np.array([0.0, 0.0, 0.8])], [2], [0.9], time_s=0.0, belt_velocity_mps=BELT)
    # Where the first one is not (it moved 5 cm downstream): a new object with its own vote.
    assert memory.update([np.array([0.0, 0.0, 0.8])], [4], [0.5], time_s=0.5, belt_velocity_mps=BELT) == [(4, 1.0)]
    assert len(memory.objects) == 2
    memory.update([], [], [], time_s=0.5 + FORGET_AFTER_S + 0.1, belt_velocity_mps=BELT)
    assert memory.objects == []


def test_two_detections_do_not_share_one_remembered_object():
    memory = ObjectMemory()
    memory.update([np.array([0.0, 0.0, 0.8])], [2], [0.9], time_s=0.0, belt_velocity_mps=BELT)
    voted = memory.update([np.array([0.01, 0.0, 0.8]), np.array([0.0, 0.01, 0.8])], [2, 7], [0.9, 0.9],
                          time_s=0.1, belt_velocity_mps=BELT)
    assert sorted(c for c, _ in voted) == [2, 7] and len(memory.objects) == 2
