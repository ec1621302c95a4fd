"""Tests from the mutation run of ``learning/primitives/alignment.py``: the errors name the
argument at fault, ``scale`` weighs dimensions for the distance only, the medoid is the
demonstration nearest all others, an index ``reference`` is checked, and the paths and
outputs have the documented types."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.learning.primitives.alignment import DEFAULT_SCALE, align, dtw_distance, dtw_path


def _demo(n, shift=0.0, amp=1.0):
    t = np.linspace(0.0, 1.0, n)
    return np.column_stack([amp * np.sin(np.pi * t) + shift, t])


def test_errors_name_the_argument():
    ok, short = _demo(5), np.zeros((1, 2))
    for fn in (dtw_distance, dtw_path):
        with pytest.raises(ValueError, match=r"^b\b"):
            fn(ok, short)
        with pytest.raises(ValueError, match=r"^a\b"):
            fn(short, ok)
    with pytest.raises(ValueError, match="same dimension, got 2 and 3"):
        dtw_path(ok, np.zeros((4, 3)))
    with pytest.raises(ValueError, match=r"demos\[1\]"):
        align([ok, short], scale=None)
    align([ok, np.zeros((2, 2))], scale=None)  # two samples are enough
    with pytest.raises(ValueError, match="^align needs at least one demonstration$"):
        align([])
    with pytest.raises(ValueError, match=r"scale must have shape \(2,\), got \(3,\)"):
        align([ok, ok], scale=[1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match=r"reference must be .*\[0, 2\)"):
        align([ok, ok], reference=2, scale=None)


def test_scale_weighs_the_distance_and_leaves_the_output_in_original_units():
    demos = [_demo(20), _demo(26, 0.1), _demo(17, -0.2, 1.3)]
    s = np.array([1.0, 7.0])
    al = align(demos, reference=0, scale=s)
    manual = align([d * s for d in demos], reference=0, scale=None)
    np.testing.assert_allclose(al.costs, manual.costs, rtol=1e-12)
    for p, q in zip(al.paths, manual.paths, strict=True):
        np.testing.assert_array_equal(p, q)
    np.testing.assert_allclose(al.aligned * s, manual.aligned, rtol=1e-12, atol=1e-12)
    # None means unit scale; the default scale is (x, y, z, yaw) and refuses 2-D demos
    unit = align(demos, reference=0, scale=None)
    np.testing.assert_allclose(unit.costs, align(demos, reference=0, scale=[1, 1]).costs)
    assert len(DEFAULT_SCALE) == 4
    with pytest.raises(ValueError, match="scale"):
        align(demos)


def test_the_medoid_is_the_demonstration_nearest_all_others():
    # the middle amplitude is nearest both extremes; it is listed last, so index 0 or 1
    # (a shifted or flipped choice) fails
    demos = [_demo(15, amp=0.2), _demo(15, amp=2.0), _demo(15, amp=1.1)]
    al = align(demos, scale=None)
    assert al.reference == 2
    d = np.array([[dtw_distance(a, b) for b in demos] for a in demos])
    assert al.reference == int(np.argmin(d.sum(axis=1)))
    np.testing.assert_allclose(al.costs, d[:, 2], rtol=1e-9)
    assert al.costs[2] == 0.0
    assert align([demos[1]], scale=None).reference == 0


def test_paths_are_int_pairs_and_the_aligned_length_is_the_reference_length():
    demos = [_demo(12), _demo(18, 0.05)]
    dist, path = dtw_path(demos[0], demos[1])
    assert path.dtype.kind == "i" and path.shape[1] == 2
    assert dist == pytest.approx(dtw_distance(demos[0], demos[1]))
    al = align(demos, reference=1, scale=None)
    assert al.aligned.shape == (2, 18, 2)
    assert all(p.dtype.kind == "i" for p in al.paths)
    np.testing.assert_array_equal(al.aligned[1], demos[1])
