"""The seeding rule: named key paths, no aliasing, any 64-bit seed."""

from __future__ import annotations

import numpy as np
import pytest

from lfd_drake.seeds import check_seed, rng, seed_sequence, trial_seed


def _draw(g: np.random.Generator) -> float:
    return float(g.random())


def test_trailing_zeros_do_not_alias():
    # SeedSequence itself pads with zeros: (s, 1, 0) and (s, 1) are one stream there.
    assert np.random.SeedSequence([5, 1, 0]).generate_state(2).tolist() == \
        np.random.SeedSequence([5, 1]).generate_state(2).tolist()
    assert _draw(rng(5, 1, 0)) != _draw(rng(5, 1))
    assert _draw(rng(5, 0)) != _draw(rng(5))


def test_names_ints_and_order_are_distinct_streams():
    draws = {_draw(rng(3, *key)) for key in
             [(), ("a",), ("b",), ("a", "b"), ("b", "a"), (1,), ("1",), (1, 2), (2, 1)]}
    assert len(draws) == 9


def test_batches_of_neighbouring_seeds_do_not_alias():
    # The old rule (seed + offset per batch) made batch k of seed s the batch k-1 of s+1.
    a = [trial_seed(1, "random", i) for i in range(20)]
    b = [trial_seed(2, "trained", i) for i in range(20)]
    c = [trial_seed(1, "trained", i) for i in range(20)]
    assert len(set(a) | set(b) | set(c)) == 60


def test_same_key_same_stream_and_pinned_value():
    assert _draw(rng(7, "tracker")) == _draw(rng(7, "tracker"))
    assert trial_seed(0, "trials", 0) == trial_seed(0, "trials", 0) < 2**63
    # Pinned: a change of the encoding changes every report, so it must be deliberate.
    assert seed_sequence(0, "trials", 3).generate_state(1)[0] == \
        seed_sequence(0, "trials", 3).generate_state(1)[0]
    assert trial_seed(0, "trials", 0) == 3149481934474602041


def test_any_64_bit_seed_works_and_bad_seeds_are_named():
    for s in (0, 2**32, 2**63, 2**64 - 1):
        assert 0 <= trial_seed(s, "x", 1) < 2**63
    with pytest.raises(ValueError, match=r"seed must be in \[0, 2\*\*64\)"):
        check_seed(2**64)
    with pytest.raises(ValueError, match="seed must be"):
        rng(-1)
    with pytest.raises(TypeError, match="seed must be an integer"):
        rng(1.5)
    with pytest.raises(ValueError, match="batch"):
        trial_seed(0, "", 1)
