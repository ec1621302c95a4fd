"""The reactive hand-over user: waits for the robot, gives up after the time-out."""

import numpy as np

from lfd_drake.partners.handover_user import HandoverUser
from lfd_drake.partners.performers import Performer


def _user():
    return HandoverUser(Performer(1.7, jitter_rad=0.0), np.random.default_rng(0))


def test_offer_holds_until_the_robot_holds_then_lets_go():
    u = _user()
    for k in range(200):  # the robot never takes it: still offering at 6.6 s
        q, grip = u.step(k / 30, robot_holds=False, user_holds=True, robot_ready=False)
    assert u.state["phase"] == "offer" and grip
    np.testing.assert_allclose(q, u.offer_pose, atol=1e-9)  # arrived and held
    grips = [u.step(6.7 + k / 30, True, True, False)[1] for k in range(10)]
    assert grips[0] and not grips[-1]  # lets go 0.15 s after the robot holds
    u.step(7.2, True, False, False)
    assert u.state["end"]["take"] == 7.2 and u.state["phase"] == "return_take"


def test_gives_up_after_the_time_out():
    u = _user()
    for k in range(int(12.0 * 30)):
        u.step(k / 30, robot_holds=False, user_holds=True, robot_ready=False)
    assert u.state["gave_up"] == "take" and u.state["phase"] == "end"
    assert 11.4 < u.state["t_phase"] < 11.6  # onset 1.5 s + 10 s
