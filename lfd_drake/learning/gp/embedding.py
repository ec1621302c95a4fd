"""Low-dimensional posture (seed 002, §III-A): :class:`PostureEmbedding` of joint-angle
vectors by PCA or LLE, and :func:`pc_amplitude_by_velocity`, the relation of Fig. 3.

* ``method="pca"``: scikit-learn ``PCA``; ``transform`` is ``(q − mean) @ componentsᵀ``.
* ``method="lle"``: scikit-learn ``LocallyLinearEmbedding`` (standard LLE, ARPACK). Its
  out-of-sample map is the one scikit-learn's ``transform`` uses: the barycentric weights
  of the query's ``n_neighbors`` nearest training postures (regularised by
  ``reg · trace(C)``) applied to their embedding. It is written out here (brute-force
  neighbours over the stored training postures) so it has a single-query path and can be
  saved without pickles; ``tests/learning/test_gp_embedding.py`` checks it equals
  scikit-learn's ``transform``. Its cost grows with the number of training postures
  (measured in ``benchmarks/bench_gp.py``); PCA's does not.

The paper also used Manifold Charting, which scikit-learn does not have; it is not built.

Nothing here imports pydrake.
"""

from __future__ import annotations

import numpy as np
from threadpoolctl import threadpool_limits

from lfd_drake.seeds import rng

__all__ = ["PostureEmbedding", "pc_amplitude_by_velocity", "EMBEDDINGS"]

#: Embedding methods.
EMBEDDINGS = ("pca", "lle")


def _barycenter_weights(x: np.ndarray, neighbours: np.ndarray, reg: float) -> np.ndarray:
    """Weights w (sum 1) minimising ‖x − Σ w_j n_j‖² with sklearn's regularisation."""
    G = neighbours - x
    C = G @ G.T
    trace = np.trace(C)
    C[np.diag_indices_from(C)] += reg * trace if trace > 0 else reg
    w = np.linalg.solve(C, np.ones(C.shape[0]))
    return w / w.sum()


class PostureEmbedding:
    """Joint angles → a few coordinates by PCA or LLE (see the module docstring).

    Args:
        method: ``"pca"`` or ``"lle"``.
        n_components: Output dimension.
        n_neighbors: LLE neighbourhood size.
        reg: LLE regularisation.
        random_state: Seed (ARPACK start vector of LLE) via ``lfd_drake.seeds.rng``.

    Attributes:
        n_joints_: Input dimension.
        mean_, components_: PCA (``components_`` (n_components, n_joints)).
        explained_variance_ratio_: PCA.
        training_, embedding_: LLE training postures and their coordinates.
    """

    def __init__(self, method: str = "pca", n_components: int = 3, n_neighbors: int = 12,
                 reg: float = 1e-3, random_state: int = 0):
        self.method = method
        self.n_components = n_components
        self.n_neighbors = n_neighbors
        self.reg = reg
        self.random_state = random_state

    def fit(self, Q) -> PostureEmbedding:
        """Fit on joint-angle vectors ``Q`` (n, n_joints)."""
        Q = np.asarray(Q, dtype=float)
        if self.method not in EMBEDDINGS:
            raise ValueError(f"method must be one of {EMBEDDINGS}, got {self.method!r}")
        if Q.ndim != 2 or not np.all(np.isfinite(Q)):
            raise ValueError(f"Q must be a finite 2-D array (n, n_joints), got shape {Q.shape}")
        k = int(self.n_components)
        if not 1 <= k <= Q.shape[1]:
            raise ValueError(f"n_components must be in [1, {Q.shape[1]}], got {k}")
        need = k + 1 if self.method == "pca" else int(self.n_neighbors) + 1
        if Q.shape[0] < need:
            raise ValueError(f"{self.method} with these settings needs at least {need} "
                             f"postures, got {Q.shape[0]}")
        seed = int(rng(self.random_state, "posture_embedding").integers(2**31 - 1))
        with threadpool_limits(1):
            if self.method == "pca":
                from sklearn.decomposition import PCA

                pca = PCA(n_components=k, random_state=seed).fit(Q)
                # C order, as a loaded model file has it: the same layout gives the same
                # floating-point results (BLAS kernels depend on it).
                self.mean_ = np.ascontiguousarray(pca.mean_)
                self.components_ = np.ascontiguousarray(pca.components_)
                self.explained_variance_ratio_ = pca.explained_variance_ratio_
            else:
                from sklearn.manifold import LocallyLinearEmbedding

                lle = LocallyLinearEmbedding(n_neighbors=int(self.n_neighbors), n_components=k,
                                             reg=float(self.reg), random_state=seed).fit(Q)
                self.training_ = Q.copy()
                self.embedding_ = np.ascontiguousarray(lle.embedding_)
        self.n_joints_ = Q.shape[1]
        return self

    def _check(self, Q: np.ndarray) -> None:
        if not hasattr(self, "n_joints_"):
            raise RuntimeError("PostureEmbedding is not fitted; call fit(Q) first")
        if Q.shape[-1] != self.n_joints_:
            raise ValueError(f"joint-angle vectors must have {self.n_joints_} entries, got "
                             f"{Q.shape[-1]}")

    def transform(self, Q) -> np.ndarray:
        """Coordinates (n, n_components) of postures ``Q`` (n, n_joints)."""
        Q = np.atleast_2d(np.asarray(Q, dtype=float))
        self._check(Q)
        if self.method == "pca":
            return (Q - self.mean_) @ self.components_.T
        return np.stack([self.transform_one(q) for q in Q])

    def transform_one(self, q) -> np.ndarray:
        """Coordinates (n_components,) of one posture (the control-rate path)."""
        q = np.asarray(q, dtype=float)
        if self.method == "pca":
            self._check(q)
            return (q - self.mean_) @ self.components_.T
        self._check(q)
        d2 = np.einsum("ij,ij->i", self.training_ - q, self.training_ - q)
        k = int(self.n_neighbors)
        idx = np.argpartition(d2, k - 1)[:k]
        idx = idx[np.argsort(d2[idx], kind="stable")]
        w = _barycenter_weights(q, self.training_[idx], float(self.reg))
        return w @ self.embedding_[idx]

    def fit_transform(self, Q) -> np.ndarray:
        return self.fit(Q).transform(Q)

    # Model-file support (used by StabilityModel.save/load).
    def to_arrays(self) -> tuple[dict[str, np.ndarray], dict]:
        """``(arrays, params)`` describing the fitted embedding."""
        self._check(np.zeros(getattr(self, "n_joints_", 0)))
        params = {"method": self.method, "n_components": int(self.n_components),
                  "n_neighbors": int(self.n_neighbors), "reg": float(self.reg),
                  "random_state": int(self.random_state)}
        if self.method == "pca":
            arrays = {"mean": self.mean_, "components": self.components_,
                      "explained_variance_ratio": self.explained_variance_ratio_}
        else:
            arrays = {"training": self.training_, "embedding": self.embedding_}
        return arrays, params

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], params: dict) -> PostureEmbedding:
        """Inverse of :meth:`to_arrays`. Raises ``ValueError`` on inconsistent arrays."""
        emb = cls(**params)
        k = int(emb.n_components)
        if emb.method == "pca":
            comp = np.asarray(arrays["components"], float)
            mean = np.asarray(arrays["mean"], float)
            if comp.ndim != 2 or comp.shape[0] != k or mean.shape != (comp.shape[1],):
                raise ValueError(f"PCA arrays have inconsistent shapes: components "
                                 f"{comp.shape}, mean {mean.shape}, n_components {k}")
            emb.mean_, emb.components_ = np.ascontiguousarray(mean), np.ascontiguousarray(comp)
            emb.explained_variance_ratio_ = np.asarray(arrays["explained_variance_ratio"],
                                                       float)
            emb.n_joints_ = comp.shape[1]
        elif emb.method == "lle":
            tr = np.asarray(arrays["training"], float)
            em = np.asarray(arrays["embedding"], float)
            if tr.ndim != 2 or em.shape != (tr.shape[0], k):
                raise ValueError(f"LLE arrays have inconsistent shapes: training {tr.shape}, "
                                 f"embedding {em.shape}, n_components {k}")
            emb.training_, emb.embedding_ = np.ascontiguousarray(tr), np.ascontiguousarray(em)
            emb.n_joints_ = tr.shape[1]
        else:
            raise ValueError(f"method must be one of {EMBEDDINGS}, got {emb.method!r}")
        for name, arr in arrays.items():
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"embedding array {name!r} is not finite")
        return emb


def pc_amplitude_by_velocity(first_pc, velocity, rate_hz: float = 100.0,
                             window_s: float = 2.0) -> dict:
    """Fig. 3's relation: amplitude of the first principal component against walking speed.

    The trace is cut into consecutive windows of ``window_s`` (a whole number of gait
    cycles or more); per window the amplitude is ``(max − min) / 2`` of the first PC and
    the velocity is the window's mean. ``correlation`` is Pearson's r between amplitude and
    ``|velocity|`` (the paper: "the amplitude of the first principal component is
    proportional to the robot's walking velocity"; walking backward the amplitude grows
    again, so the speed is the variable), ``slope``/``intercept`` the least-squares line.

    Returns:
        ``{"velocity": [...], "amplitude": [...], "correlation", "slope", "intercept"}``.
    """
    pc = np.asarray(first_pc, dtype=float).ravel()
    v = np.asarray(velocity, dtype=float).ravel()
    if pc.shape != v.shape:
        raise ValueError(f"first_pc and velocity must have one length, got {pc.shape} and "
                         f"{v.shape}")
    n = max(1, int(round(window_s * rate_hz)))
    n_win = pc.size // n
    if n_win < 3:
        raise ValueError(f"need at least 3 windows of {n} samples, got {pc.size} samples")
    P = pc[:n_win * n].reshape(n_win, n)
    V = v[:n_win * n].reshape(n_win, n).mean(axis=1)
    amp = 0.5 * (P.max(axis=1) - P.min(axis=1))
    speed = np.abs(V)
    r = float(np.corrcoef(speed, amp)[0, 1]) if np.std(speed) > 0 and np.std(amp) > 0 else \
        float("nan")
    slope, intercept = np.polyfit(speed, amp, 1) if np.std(speed) > 0 else (np.nan, np.nan)
    return {"velocity": V.tolist(), "amplitude": amp.tolist(), "correlation": r,
            "slope": float(slope), "intercept": float(intercept)}
