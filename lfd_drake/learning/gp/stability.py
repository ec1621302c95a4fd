"""The predictive model of the stability parameters (seed 002, §III-A/B):
:class:`StabilityModel`, one sparse GP per stability parameter ("we have often experienced
a better accuracy when using separate models", §IV), from the embedded posture and the
behaviour parameters.

Stability parameters (§III-A), in :data:`STABILITY_PARAMETERS` order:

* ``cop_x``, ``cop_y``: centre of pressure C_P = (1/R) Σ p_i r_i of the foot pressure
  sensors (m, ground plane, robot heading frame);
* ``com_y``, ``com_z``: centre of mass C_M = (1/M) Σ p_i m_i (m; C_My is the lateral model
  of Fig. 9, C_Mz the stand-up model of Fig. 5);
* ``cg_x``, ``cg_y``, ``cg_z``: C_G = m a − m g from the accelerometer (N).

Input x = [embedded posture (``embedding.n_components``), behaviour parameters
(:data:`BEHAVIOUR_PARAMETERS`, the last ``n_behaviour`` columns)]. Inputs and outputs are
standardised (mean 0, std 1). An input column that is constant in the training data (a
behaviour parameter the run never varied, e.g. the lateral velocity of a forward walk) is
dropped from the kernel (``active_``): it carries no information and would only add
hyperparameters. A constant output is an error: nothing to learn, and a zero σ would make
every measurement a perturbation.

Nothing here imports pydrake.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from lfd_drake.learning.gp.embedding import PostureEmbedding
from lfd_drake.learning.gp.kernels import PeriodicARD
from lfd_drake.learning.gp.sparse import (
    MIN_SAMPLES,
    KernelSpec,
    SparseGP,
    SparseGPBank,
    select_inducing,
)
from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays

__all__ = ["StabilityModel", "STABILITY_PARAMETERS", "BEHAVIOUR_PARAMETERS",
           "STABILITY_UNITS"]

#: The stability parameters, in the order of every stability vector (ports, model outputs).
STABILITY_PARAMETERS = ("cop_x", "cop_y", "com_y", "com_z", "cg_x", "cg_y", "cg_z")
#: Their units.
STABILITY_UNITS = {"cop_x": "m", "cop_y": "m", "com_y": "m", "com_z": "m", "cg_x": "N",
                   "cg_y": "N", "cg_z": "N"}
#: The behaviour parameters, in the order of every behaviour vector: forward walking
#: velocity (m/s, negative backward), lateral (side-step) velocity (m/s, positive left),
#: turn rate (rad/s, positive counter-clockwise), stand-up progress (0 crouched .. 1 up).
BEHAVIOUR_PARAMETERS = ("forward_velocity", "lateral_velocity", "turn_rate", "stand_up")

#: Format of the model file's params (``stability_format``).
_FORMAT = 1


def _kernel_from_spec(spec: KernelSpec):
    if spec.kind == "periodic":
        base = PeriodicARD(spec.amplitude, spec.length_scale, spec.periodicity)
    else:
        base = ConstantKernel(spec.amplitude) * RBF(spec.length_scale)
    return base + WhiteKernel(spec.noise)


class StabilityModel:
    """One :class:`~lfd_drake.learning.gp.sparse.SparseGP` per stability parameter.

    Args:
        kernel: ``"periodic"`` (the paper's kernel) or ``"se"`` (squared exponential ARD).
        n_inducing: Inducing points (one set shared by all outputs, chosen from the inputs).
        n_subset: Samples of the exact GP that learns each output's hyperparameters.
        inducing: ``"random"``, ``"kmeans"``, ``"all"`` or an array (standardised inputs).
        max_iter: Hyperparameter search iterations.
        embedding: A fitted :class:`PostureEmbedding` (for :meth:`features` /
            :meth:`predict_posture`), or ``None`` (raw joint angles are the posture).
        n_behaviour: How many trailing input columns are behaviour parameters.
        periodicity: Start of the periodic kernel's search: ``"se"`` (default: from the
            SE optimum, so it can only improve on the SE marginal likelihood), a period or
            a list of periods (see ``SparseGP``).
        random_state: Seed of the subset and the k-means.

    Attributes:
        names_: Output names (tuple).
        gps_: The fitted SparseGP per output.
        x_mean_, x_scale_, y_mean_, y_scale_: Standardisation.
        active_: Input columns the kernel uses (bool, (D,)).
    """

    def __init__(self, kernel: str = "periodic", n_inducing: int = 150, n_subset: int = 300,
                 inducing="random", max_iter: int = 100,
                 embedding: PostureEmbedding | None = None,
                 n_behaviour: int = len(BEHAVIOUR_PARAMETERS), periodicity="se",
                 random_state: int = 0):
        self.kernel = kernel
        self.n_inducing = n_inducing
        self.n_subset = n_subset
        self.inducing = inducing
        self.max_iter = max_iter
        self.embedding = embedding
        self.n_behaviour = n_behaviour
        self.periodicity = periodicity
        self.random_state = random_state

    # ----------------------------------------------------------------- features
    @staticmethod
    def make_features(posture, behaviour) -> np.ndarray:
        """``[posture, behaviour]`` rows (both 2-D with one row per sample, or both 1-D)."""
        p = np.asarray(posture, dtype=float)
        b = np.asarray(behaviour, dtype=float)
        if p.ndim != b.ndim or (p.ndim == 2 and p.shape[0] != b.shape[0]):
            raise ValueError(f"posture {p.shape} and behaviour {b.shape} do not match")
        return np.concatenate([p, b], axis=-1)

    def features(self, joint_angles, behaviour) -> np.ndarray:
        """Model input of one sample: embedded joint angles (or raw) ++ behaviour."""
        q = np.asarray(joint_angles, dtype=float)
        post = self.embedding.transform_one(q) if self.embedding is not None else q
        return np.concatenate([post, np.asarray(behaviour, dtype=float)])

    @property
    def n_joints(self) -> int:
        """Size of a joint-angle vector."""
        self._check_fitted()
        if self.embedding is not None:
            return int(self.embedding.n_joints_)
        return self.n_features_in_ - int(self.n_behaviour)

    @property
    def names(self) -> tuple[str, ...]:
        self._check_fitted()
        return self.names_

    # ---------------------------------------------------------------------- fit
    def fit(self, X, Y, names=STABILITY_PARAMETERS) -> StabilityModel:
        """Fit one GP per column of ``Y`` (n, P) on inputs ``X`` (n, D).

        Raises:
            ValueError: fewer than ``MIN_SAMPLES`` samples, non-finite data, mismatched
                shapes or names, an output column that is constant.
        """
        X = np.asarray(X, dtype=float)
        Y = np.asarray(Y, dtype=float)
        if Y.ndim == 1:
            Y = Y[:, None]
        names = tuple(names)
        if X.ndim != 2 or Y.ndim != 2 or X.shape[0] != Y.shape[0]:
            raise ValueError(f"X must be (n, D) and Y (n, P) with the same n, got {X.shape} "
                             f"and {Y.shape}")
        if X.shape[0] < MIN_SAMPLES:
            raise ValueError(f"StabilityModel needs at least {MIN_SAMPLES} samples, got "
                             f"{X.shape[0]}")
        if len(names) != Y.shape[1] or len(set(names)) != len(names):
            raise ValueError(f"names must be {Y.shape[1]} distinct names, got {names!r}")
        if not (np.all(np.isfinite(X)) and np.all(np.isfinite(Y))):
            raise ValueError("X and Y must be finite (NaN or inf in the training data)")
        nb = int(self.n_behaviour)
        if not 0 <= nb <= X.shape[1]:
            raise ValueError(f"n_behaviour must be in [0, {X.shape[1]}], got {nb}")
        if self.embedding is not None and \
                X.shape[1] != self.embedding.n_components + nb:
            raise ValueError(f"X has {X.shape[1]} columns; the embedding gives "
                             f"{self.embedding.n_components} and n_behaviour is {nb}")
        y_std = Y.std(axis=0)
        for name, s, col in zip(names, y_std, Y.T, strict=True):
            if not s > 1e-12 * max(1.0, np.abs(col).max()):
                raise ValueError(f"stability parameter {name!r} is constant in the training "
                                 "data; a GP of it has zero variance (drop it from names)")
        x_std = X.std(axis=0)
        active = x_std > 1e-12 * np.maximum(1.0, np.abs(X).max(axis=0))
        if not active.any():
            raise ValueError("every input column is constant in the training data")
        self.active_ = active
        self.x_mean_ = X.mean(axis=0)
        self.x_scale_ = np.where(active, x_std, 1.0)
        self.y_mean_ = Y.mean(axis=0)
        self.y_scale_ = y_std
        Xs = ((X - self.x_mean_) / self.x_scale_)[:, active]
        Ys = (Y - self.y_mean_) / self.y_scale_
        Z = select_inducing(Xs, self.n_inducing, self.inducing, self.random_state)
        self.gps_ = [SparseGP(self.kernel, self.n_inducing, self.n_subset, inducing=Z,
                              max_iter=self.max_iter, periodicity=self.periodicity,
                              random_state=self.random_state)
                     .fit(Xs, Ys[:, p]) for p in range(Y.shape[1])]
        self.names_ = names
        self.n_features_in_ = X.shape[1]
        self._bank = SparseGPBank(self.gps_)
        return self

    def _check_fitted(self):
        if not hasattr(self, "gps_"):
            raise RuntimeError("StabilityModel is not fitted; call fit(X, Y, names) first")

    # ------------------------------------------------------------------ predict
    def predict(self, x) -> tuple[np.ndarray, np.ndarray]:
        """``(mean (P,), std (P,))`` of the measured stability parameters at one input x."""
        self._check_fitted()
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_features_in_,):
            raise ValueError(f"x must have shape ({self.n_features_in_},), got {x.shape}")
        m, s = self._bank.predict_one(((x - self.x_mean_) / self.x_scale_)[self.active_])
        return self.y_mean_ + self.y_scale_ * m, self.y_scale_ * s

    def predict_posture(self, joint_angles, behaviour) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`predict` at ``features(joint_angles, behaviour)``."""
        return self.predict(self.features(joint_angles, behaviour))

    def predict_batch(self, X) -> tuple[np.ndarray, np.ndarray]:
        """``(means (n, P), stds (n, P))`` at the rows of ``X``."""
        self._check_fitted()
        X = np.atleast_2d(np.asarray(X, dtype=float))
        if X.shape[1] != self.n_features_in_:
            raise ValueError(f"X must have {self.n_features_in_} columns, got {X.shape[1]}")
        Xs = ((X - self.x_mean_) / self.x_scale_)[:, self.active_]
        out = [g.predict(Xs, return_std=True) for g in self.gps_]
        mean = np.column_stack([o[0] for o in out]) * self.y_scale_ + self.y_mean_
        std = np.column_stack([o[1] for o in out]) * self.y_scale_
        return mean, std

    def rmse(self, X, Y) -> dict[str, float]:
        """Root-mean-square error of the mean per stability parameter."""
        mean, _ = self.predict_batch(X)
        err = np.sqrt(np.mean((mean - np.asarray(Y, float).reshape(mean.shape)) ** 2, axis=0))
        return {n: float(e) for n, e in zip(self.names_, err, strict=True)}

    # ---------------------------------------------------------------- save/load
    def save(self, path) -> Path:
        """Write the fitted model (and its embedding) as ``.npz`` + JSON header."""
        self._check_fitted()
        specs = [g.spec_ for g in self.gps_]
        arrays = {
            "x_mean": self.x_mean_, "x_scale": self.x_scale_,
            "active": self.active_.astype(np.int8), "y_mean": self.y_mean_,
            "y_scale": self.y_scale_, "inducing_points": self.gps_[0].inducing_points_,
            "alpha": np.stack([g.alpha_ for g in self.gps_]),
            "M": np.stack([g.M_ for g in self.gps_]),
            "amplitude": np.array([s.amplitude for s in specs]),
            "length_scale": np.stack([s.length_scale for s in specs]),
            "periodicity": np.stack([s.periodicity for s in specs]),
            "noise": np.array([g.noise_ for g in self.gps_]),
        }
        params = {"stability_format": _FORMAT, "kind": specs[0].kind,
                  "names": list(self.names_),
                  "kernel": self.kernel if isinstance(self.kernel, str) else specs[0].kind,
                  "n_inducing": int(self.n_inducing), "n_subset": int(self.n_subset),
                  "max_iter": int(self.max_iter), "n_behaviour": int(self.n_behaviour),
                  "inducing": self.inducing if isinstance(self.inducing, str) else "given",
                  "random_state": int(self.random_state), "embedding": None,
                  "periodicity": self.periodicity if isinstance(self.periodicity, str) else
                  np.atleast_1d(self.periodicity).astype(float).tolist()}
        if self.embedding is not None:
            emb_arrays, emb_params = self.embedding.to_arrays()
            arrays.update({f"embedding__{k}": v for k, v in emb_arrays.items()})
            params["embedding"] = emb_params
        return save_arrays(path, "StabilityModel", arrays, params)

    @classmethod
    def load(cls, path) -> StabilityModel:
        """Read a file written by :meth:`save`, validating shapes, finiteness and the
        positive (semi)definiteness of every output's variance.

        Raises:
            FileNotFoundError: no such file.
            ModelFileError: another class, a schema or format not supported, inconsistent
                or non-finite arrays, a variance that is not positive.
        """
        arrays, params = load_arrays(path, "StabilityModel")
        try:
            return cls._from_arrays(arrays, params)
        except (KeyError, ValueError, TypeError, np.linalg.LinAlgError) as exc:
            raise ModelFileError(f"{path}: invalid StabilityModel file ({exc})") from exc

    @classmethod
    def _from_arrays(cls, arrays, params) -> StabilityModel:
        fmt = params.get("stability_format")
        if fmt != _FORMAT:
            raise ValueError(f"stability_format {fmt!r} is not supported (expected {_FORMAT})")
        for k, v in arrays.items():
            if not np.all(np.isfinite(v)):
                raise ValueError(f"array {k!r} is not finite")
        names = tuple(params["names"])
        P = len(names)
        Z = arrays["inducing_points"]
        m, D = Z.shape
        active = arrays["active"].astype(bool)
        if active.ndim != 1 or int(active.sum()) != D:
            raise ValueError(f"active mask {arrays['active']!r} does not match {D} kernel "
                             "inputs")
        F = active.size
        shapes = {"x_mean": (F,), "x_scale": (F,), "y_mean": (P,), "y_scale": (P,),
                  "alpha": (P, m), "M": (P, m, m), "amplitude": (P,), "length_scale": (P, D),
                  "periodicity": (P, D), "noise": (P,)}
        for k, shape in shapes.items():
            if arrays[k].shape != shape:
                raise ValueError(f"array {k!r} has shape {arrays[k].shape}, expected {shape}")
        for k in ("x_scale", "y_scale", "amplitude", "length_scale", "periodicity", "noise"):
            if np.any(arrays[k] <= 0):
                raise ValueError(f"array {k!r} must be positive")
        kind = params["kind"]
        if kind not in ("se", "periodic"):
            raise ValueError(f"kernel kind {kind!r} unknown")
        emb = None
        if params.get("embedding") is not None:
            emb = PostureEmbedding.from_arrays(
                {k.split("__", 1)[1]: v for k, v in arrays.items()
                 if k.startswith("embedding__")}, params["embedding"])
        model = cls(kernel=params["kernel"], n_inducing=params["n_inducing"],
                    n_subset=params["n_subset"],
                    inducing=Z if params["inducing"] == "given" else params["inducing"],
                    max_iter=params["max_iter"], embedding=emb,
                    n_behaviour=params["n_behaviour"], random_state=params["random_state"],
                    periodicity=params.get("periodicity", [4.0]))
        gps = []
        for p in range(P):
            spec = KernelSpec(kind, arrays["amplitude"][p], arrays["length_scale"][p],
                              arrays["periodicity"][p], arrays["noise"][p])
            g = SparseGP(_kernel_from_spec(spec), params["n_inducing"], inducing=Z,
                         optimize=False)
            g.kernel_, g.spec_, g.noise_ = g.kernel, spec, float(arrays["noise"][p])
            g.inducing_points_ = Z
            g.alpha_ = arrays["alpha"][p]
            g.M_ = arrays["M"][p]
            g.n_features_in_ = D
            # Positive variance check: the latent variance at the inducing points,
            # amplitude − ‖M k‖², is ≥ 0 for a valid posterior (W = K_mm⁻¹ − Σ ⪯ K_mm⁻¹).
            Kz = spec.base(Z, Z)
            var = spec.amplitude - np.sum((Kz @ g.M_.T) ** 2, axis=1)
            if np.any(var < -1e-6 * spec.amplitude):
                raise ValueError(f"output {names[p]!r}: the stored posterior gives a negative "
                                 f"variance ({var.min():.3g}); not a positive definite model")
            gps.append(g)
        if emb is not None and F != emb.n_components + int(params["n_behaviour"]):
            raise ValueError("inputs do not match the embedding and n_behaviour")
        model.gps_ = gps
        model.names_ = names
        model.n_features_in_ = F
        model.active_ = active
        model.x_mean_, model.x_scale_ = arrays["x_mean"], arrays["x_scale"]
        model.y_mean_, model.y_scale_ = arrays["y_mean"], arrays["y_scale"]
        model._bank = SparseGPBank(gps)
        return model
