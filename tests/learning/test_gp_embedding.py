"""Posture embedding (PCA / LLE) against scikit-learn, and Fig. 3's relation: the first
principal component's amplitude follows the walking speed."""

from __future__ import annotations

import numpy as np
import pytest
from sklearn.decomposition import PCA
from sklearn.manifold import LocallyLinearEmbedding

from lfd_drake.learning.gp.embedding import PostureEmbedding, pc_amplitude_by_velocity
from lfd_drake.learning.gp.synthetic import synthetic_gait
from lfd_drake.seeds import rng


@pytest.fixture(scope="module")
def gait():
    return synthetic_gait(1500, seed=4)


def test_pca_matches_sklearn_and_the_single_query_path(gait):
    Q = gait["joint_angles"]
    emb = PostureEmbedding("pca", 3).fit(Q)
    ref = PCA(3).fit(Q)
    got = emb.transform(Q[:50])
    want = ref.transform(Q[:50])
    np.testing.assert_allclose(np.abs(got), np.abs(want), atol=1e-10)   # signs may differ
    np.testing.assert_allclose(emb.transform_one(Q[7]), got[7], atol=1e-14)


def test_lle_out_of_sample_equals_sklearn_transform(gait):
    Q = gait["joint_angles"][::3]
    emb = PostureEmbedding("lle", 2, n_neighbors=10).fit(Q)
    seed = int(rng(0, "posture_embedding").integers(2**31 - 1))   # what fit() passes on
    ref = LocallyLinearEmbedding(n_neighbors=10, n_components=2, reg=1e-3,
                                 random_state=seed).fit(Q)
    np.testing.assert_allclose(emb.embedding_, ref.embedding_, atol=1e-10)
    new = gait["joint_angles"][1::7][:40]
    np.testing.assert_allclose(emb.transform(new), ref.transform(new), atol=1e-9)


@pytest.mark.parametrize("method", ["pca", "lle"])
def test_arrays_round_trip(gait, method):
    Q = gait["joint_angles"][::5]
    emb = PostureEmbedding(method, 2, n_neighbors=8).fit(Q)
    back = PostureEmbedding.from_arrays(*emb.to_arrays())
    np.testing.assert_array_equal(back.transform(Q[:10]), emb.transform(Q[:10]))


def test_first_pc_amplitude_follows_the_speed():
    g = synthetic_gait(6000, seed=1)
    pc1 = PostureEmbedding("pca", 1).fit_transform(g["joint_angles"])[:, 0]
    rel = pc_amplitude_by_velocity(pc1, g["behaviour"][:, 0], rate_hz=100, window_s=2.0)
    assert rel["correlation"] > 0.95
    assert rel["slope"] > 0
    assert len(rel["velocity"]) == len(rel["amplitude"]) == 30


def test_errors():
    with pytest.raises(ValueError, match="method must be one of"):
        PostureEmbedding("isomap").fit(np.zeros((20, 3)))
    with pytest.raises(ValueError, match="n_components"):
        PostureEmbedding("pca", 5).fit(np.random.default_rng(0).normal(size=(20, 3)))
    emb = PostureEmbedding("pca", 2).fit(np.random.default_rng(0).normal(size=(20, 3)))
    with pytest.raises(ValueError, match="3 entries, got 4"):
        emb.transform_one(np.zeros(4))
    with pytest.raises(ValueError, match="at least 3 windows"):
        pc_amplitude_by_velocity(np.zeros(100), np.zeros(100), 100, 1.0)
