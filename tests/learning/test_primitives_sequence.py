"""Body schema (attach moves the task frame) and the sequence layer's transitions."""

import numpy as np
import pytest

from lfd_drake.learning.primitives.body_schema import (
    BodySchema,
    link_objects,
    matrix_to_pose4,
    pose4_to_matrix,
)
from lfd_drake.learning.primitives.sequence import SequenceLayer

DOWN = np.diag([1.0, -1.0, -1.0])  # gripper z pointing down


def test_attach_moves_the_task_frame_and_detach_restores_it():
    bs = BodySchema()
    X_WE = pose4_to_matrix([0.6, -0.2, 0.9, 0.3], DOWN)
    X_WO = pose4_to_matrix([0.6, -0.2, 0.78, 0.3])
    np.testing.assert_allclose(bs.task_frame("right", X_WE), X_WE)
    bs.attach("right", "red_block", X_WE, X_WO)
    np.testing.assert_allclose(bs.task_frame("right", X_WE), X_WO, atol=1e-12)
    # moving the hand moves the object with it
    X_WE2 = pose4_to_matrix([0.5, 0.1, 1.0, -0.4], DOWN)
    p = matrix_to_pose4(bs.task_frame("right", X_WE2))
    np.testing.assert_allclose(p, [0.5, 0.1, 0.88, -0.4], atol=1e-12)
    # and a desired object pose maps back to the hand pose that realises it
    X_des = pose4_to_matrix([0.7, 0.0, 0.825, 0.1])
    np.testing.assert_allclose(bs.task_frame("right", bs.effector_target("right", X_des)),
                               X_des, atol=1e-12)
    assert bs.carried("right") == "red_block" and bs.carried("left") is None
    assert bs.detach("right") == "red_block"
    np.testing.assert_allclose(bs.task_frame("right", X_WE2), X_WE2)
    with pytest.raises(ValueError, match="effector"):
        bs.attach("third", "x", X_WE, X_WO)


def test_linked_objects_follow_the_saliency_ranking():
    names = ("red_block", "green_block", "stick")
    assert link_objects([0, 1, 2], names) == {"carried": "red_block", "target": "green_block"}
    assert link_objects([1, 0, 2], names) == {"carried": "green_block", "target": "red_block"}
    with pytest.raises(ValueError, match="distinct"):
        link_objects([1, 1, 0], names)


def test_scripted_interaction_cycle_of_experiment_2():
    seq = SequenceLayer()
    log = [seq.step(ev) for ev in (
        "demo_end", "left_up",                 # one demonstration, confirmed
        "both_up",                             # reproduce with two hands
        "grasped", "infeasible",               # too difficult: ask the tutor
        "left_up",                             # try anyway
        "converged", "released", "converged")]
    assert log == ["await_confirm", "idle", "grasping", "predicting", "asking", "executing",
                   "releasing", "retreating", "idle"]
    assert seq.n_confirmed == 1 and seq.tried_anyway and not seq.frozen


def test_modes_freeze_refrain_and_abort():
    seq = SequenceLayer()
    seq.step("right_up")
    assert seq.mode == "one_handed" and seq.frozen
    seq.step(["grasped", "infeasible"])
    assert seq.gaze_at_tutor
    seq.step("right_up")  # refrain
    assert seq.state == "releasing" and seq.refrained
    seq.step(["released", "converged"])
    assert seq.state == "idle" and seq.mode == "none" and not seq.frozen
    seq.step(["both_up", "grasped", "feasible"])
    assert seq.mode == "bimanual" and seq.state == "executing"
    seq.step("block_off_table")
    assert seq.state == "aborted"
    assert seq.step("converged") == "aborted"  # no way out but releasing
    assert seq.step(None) == "aborted"
    assert seq.step("released") == "idle"
    seq.step("block_off_table")  # ignored when idle
    assert seq.state == "idle"
    with pytest.raises(ValueError, match="unknown event"):
        seq.step("wave")
