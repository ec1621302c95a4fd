"""The sill box's teacher (lfd_drake.partners.sill_teacher): its phases and target tilts,
worked by hand from the module's rules."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.partners.haptic_teacher import PHASE_ALONG_WALL, PHASE_DONE, TeacherParams
from lfd_drake.partners.sill_teacher import (
    PHASE_BACK,
    PHASE_RUN,
    SillTeacherLaw,
    SillTeacherParams,
)
from lfd_drake.seeds import rng

Z = 0.023  # ball centre height on the floor (floor top 0.005 + radius 0.018)


def law(**kw):
    return SillTeacherLaw(SillTeacherParams(**kw), 0.01)


def test_back_then_run_at_the_back_wall():
    lw = law()
    # in the front, away from the back wall: keep backing up
    assert lw.next_phase(PHASE_BACK, 0.0, np.array([0.0, -0.02, Z])) == (PHASE_BACK, 0.0)
    # within 6 mm of the wall (ball centre at -0.082 there): run, remembering y
    ph, mem = lw.next_phase(PHASE_BACK, 0.0, np.array([0.01, -0.078, Z]))
    assert ph == PHASE_RUN and mem == pytest.approx(-0.078)
    # 5 mm further back than that: still back-up
    assert lw.next_phase(PHASE_BACK, 0.0, np.array([0.0, -0.075, Z]))[0] == PHASE_BACK


def test_run_keeps_the_furthest_point_and_fails_back():
    lw = law()
    ph, mem = lw.next_phase(PHASE_RUN, -0.078, np.array([0.0, 0.01, Z]))
    assert (ph, mem) == (PHASE_RUN, pytest.approx(0.01))
    # 9 mm back from the furthest point: still running
    assert lw.next_phase(PHASE_RUN, 0.01, np.array([0.0, 0.001, Z]))[0] == PHASE_RUN
    # 11 mm back: the hop failed, back up again
    assert lw.next_phase(PHASE_RUN, 0.01, np.array([0.0, -0.001, Z])) == (PHASE_BACK, 0.0)


def test_behind_the_sill_is_the_papers_along_wall_rule():
    lw = law()
    # just over the sill (2 cm short of the wall): along the wall, never "to wall"
    ph, d = lw.next_phase(PHASE_RUN, 0.01, np.array([0.06, 0.05, Z]))
    assert ph == PHASE_ALONG_WALL and d == -1.0  # beyond the hole's span at +x: roll to -x
    ph, d = lw.next_phase(PHASE_ALONG_WALL, -1.0, np.array([-0.05, 0.082, Z]))
    assert (ph, d) == (PHASE_ALONG_WALL, 1.0)  # rolled past the hole: roll back
    # inside the hole's span the direction is kept
    assert lw.next_phase(PHASE_ALONG_WALL, 1.0, np.array([0.01, 0.082, Z])) == \
        (PHASE_ALONG_WALL, 1.0)
    # back in front of the sill: back up again
    assert lw.next_phase(PHASE_ALONG_WALL, 1.0, np.array([0.0, 0.0, Z])) == (PHASE_BACK, 0.0)


def test_done_once_the_ball_is_out_and_stays_done():
    lw = law()
    assert lw.next_phase(PHASE_ALONG_WALL, 1.0, np.array([0.0, 0.08, -0.01]))[0] == PHASE_DONE
    assert lw.next_phase(PHASE_DONE, 1.0, np.array([0.0, -0.02, Z]))[0] == PHASE_DONE


def test_target_tilts():
    lw = law(tilt_back=0.15, tilt_run=0.21, tilt_wall=0.16, tilt_along=0.17)
    # roll > 0 sends the ball to -y (back), roll < 0 to +y (towards the hole)
    assert lw.target_tilt(PHASE_BACK, 0.0) == (0.15, 0.0)
    assert lw.target_tilt(PHASE_RUN, -0.05) == (-0.21, 0.0)
    assert lw.target_tilt(PHASE_ALONG_WALL, -1.0) == (-0.16, -0.17)


def test_params_and_errors():
    p = SillTeacherParams.sample(rng(0, "t"))
    assert 0.13 <= p.tilt_back <= 0.19 and 0.18 <= p.tilt_run <= 0.22
    assert 0.13 <= p.tilt_wall <= 0.19
    with pytest.raises(ValueError, match="SillTeacherParams"):
        SillTeacherLaw(TeacherParams(), 0.01)
    with pytest.raises(ValueError, match="\\+y wall"):
        SillTeacherLaw(SillTeacherParams(), 0.01, hole_xy=(0.075, 0.0))
