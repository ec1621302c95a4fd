"""Model files are validated to the last byte: every single-byte corruption of a small model
file, and every crafted header or value, either loads the exact model that was saved or
raises ``ModelFileError`` naming the path (and the field), never another exception."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from lfd_drake.learning.features.objects import N_OBJECT_STATES
from lfd_drake.learning.features.skeleton import N_ANGLES
from lfd_drake.learning.gmr import GMR
from lfd_drake.learning.hmm.gmra import GMRa
from lfd_drake.learning.lifting.model import LiftModels
from lfd_drake.learning.pahmm.model import PaHMM, SingleLayerHMM
from lfd_drake.learning.serialization import ModelFileError, load_arrays, save_arrays


def _covs(rng, k, d):
    a = rng.normal(size=(k, d, d))
    return a @ np.swapaxes(a, 1, 2) + 0.5 * np.eye(d)


def _gmr(rng, k=2, d=3) -> GMR:
    return GMR.from_params([0.4, 0.6][:k], rng.normal(size=(k, d)), _covs(rng, k, d),
                           np.arange(k) % 2, n_samples=10)


def _gmra(rng) -> GMRa:
    return GMRa([0.3, 0.7], [[0.9, 0.1], [0.2, 0.8]], rng.normal(size=(2, 3)),
                _covs(rng, 2, 3), in_idx=[0, 1], out_idx=[2], priors=[0.5, 0.5], reg=1e-9)


def _lift(rng) -> LiftModels:
    gmr = _gmr(rng)
    return LiftModels(gmr=gmr, hmm=(np.array([0.5, 0.5]), np.array([[0.9, 0.1], [0.3, 0.7]])),
                      guard_threshold=-12.0,
                      demos={"leader": [rng.normal(size=(3, 3))], "follower": []},
                      demo_stats={"max_jerk": 2.0}, guard_engage_nats=1.5, guard_goal_x=0.9)


def _pahmm(rng, **kw) -> PaHMM:
    M, N, D, P = 2, 2, 2, 2
    lr = np.array([[0.8, 0.2], [0.0, 1.0]])
    args = dict(names=["a", "b"], startprobs=np.tile([1.0, 0.0], (M, 1)),
                transmats=np.stack([lr, lr]), means=rng.normal(size=(M, N, D)),
                variances=np.full((M, N, D), 0.5), feature_mean=np.zeros(D),
                feature_std=np.ones(D), obj_startprobs=np.tile([1.0, 0.0], (M, 1)),
                obj_transmats=np.stack([lr, lr]),
                obj_emissions=np.full((M, P, N_OBJECT_STATES), 1.0 / N_OBJECT_STATES),
                theta=rng.normal(size=(M, N, N_ANGLES)), k=rng.normal(size=(M, N, 3)),
                c=np.full((M, N), 0.5), cooperative=[True, True])
    args.update(kw)
    names = args.pop("names")
    order = ("startprobs", "transmats", "means", "variances", "feature_mean", "feature_std",
             "obj_startprobs", "obj_transmats", "obj_emissions", "theta", "k", "c",
             "cooperative")
    return PaHMM(names, *(args.pop(a) for a in order), **args)


def _state(model) -> list:
    """Everything a model file defines, for exact comparison."""
    if isinstance(model, LiftModels):
        return [*_state(model.gmr), *model.hmm, model.guard_threshold, model.guard_engage_nats,
                model.guard_goal_x, *model.demos["leader"], len(model.demos["follower"]),
                json.dumps(model.demo_stats)]
    if isinstance(model, GMR):
        return [model.weights_, model.means_, model.covariances_, model.component_source_,
                model.n_samples_]
    if isinstance(model, GMRa):
        r = model.regressor
        return [model.startprob, model.transmat, r.means, model._joint_covars, r.weights,
                r.in_idx, r.out_idx, model.reg, model.max_hold_ticks]
    return [model.names, *(getattr(model, a) for a in model._ARRAYS),
            *(getattr(model, a) for a in model._OPTIONAL_ARRAYS), model._settings()]


def _same(a, b) -> bool:
    sa, sb = _state(a), _state(b)
    return len(sa) == len(sb) and all(
        np.array_equal(x, y, equal_nan=True) if isinstance(x, np.ndarray) else x == y
        for x, y in zip(sa, sb, strict=True))


def _save(model, path):
    return path / model.save(path)[0] if isinstance(model, LiftModels) else model.save(path)


MODELS = {"GMR": (_gmr, GMR.load), "GMRa": (_gmra, GMRa.load),
          "LiftingModel": (_lift, LiftModels.load), "PaHMM": (_pahmm, PaHMM.load)}


# One bit per byte (turns a shape digit '3' into '2': numpy would read fewer bytes and skip
# the CRC) or the whole byte, at every byte (PaHMM, the slowest to build: every 7th byte);
# ~8k loads in all, which keeps this under ~20 s.
@pytest.mark.parametrize("name, masks, stride", [
    ("GMR", (0x01,), 1), ("LiftingModel", (0x01,), 1), ("GMRa", (0xFF,), 1),
    ("PaHMM", (0x01, 0xFF), 7)])
def test_every_byte_flip_loads_the_same_model_or_raises_model_file_error(name, masks, stride,
                                                                         tmp_path):
    make, load = MODELS[name]
    model = make(np.random.default_rng(0))
    path = _save(model, tmp_path)
    assert _same(load(path), model)
    data = bytearray(path.read_bytes())
    target = tmp_path / "flipped.npz"
    escaped, same, refused = [], 0, 0
    flips = [(i, mask) for i in range(0, len(data), stride) for mask in masks]
    for i, mask in flips:
        data[i] ^= mask
        target.write_bytes(data)
        data[i] ^= mask
        try:
            loaded = load(target)
        except ModelFileError as exc:
            assert str(target) in str(exc)
            refused += 1
            continue
        except Exception as exc:  # noqa: BLE001 - the point of the test
            escaped.append((i, mask, f"{type(exc).__name__}: {exc}"))
            continue
        if _same(loaded, model):
            same += 1
        else:
            escaped.append((i, mask, "loaded a different model"))
    assert not escaped, escaped[:10]
    assert refused > 0.7 * len(flips)  # the rest hit zip metadata only (times, extras)


def test_pahmm_and_single_layer_load_run_the_fit_checks(tmp_path):
    rng = np.random.default_rng(1)
    model = _pahmm(rng)
    single = SingleLayerHMM.from_pahmm(model)
    assert _same(SingleLayerHMM.load(single.save(tmp_path / "s.npz")), single)
    bad_means = model.means.copy()
    bad_means[0, 1, 1] = np.nan
    bad_trans = model.transmats.copy()
    bad_trans[1, 0] = [0.5, 0.6]
    for field, value in (("means", bad_means), ("transmats", bad_trans),
                         ("variances", -model.variances), ("theta", model.theta[..., :0] + 1),
                         ("feature_std", np.zeros(2)), ("obj_emissions", model.obj_emissions * 2)):
        arrays = {a: getattr(model, a) for a in model._ARRAYS}
        arrays[field] = value
        path = save_arrays(tmp_path / f"{field}.npz", "PaHMM", arrays,
                           {"names": list(model.names), **model._settings()})
        with pytest.raises(ModelFileError) as info:
            PaHMM.load(path)
        assert str(path) in str(info.value)
        if field != "theta":
            assert info.value.field == field, str(info.value)
    with pytest.raises(ValueError, match="means contains NaN"):
        _pahmm(rng, means=bad_means)  # the same check as a fresh model


def test_lifting_hmm_must_be_stochastic_and_gmra_indices_must_cover(tmp_path):
    rng = np.random.default_rng(2)
    lift = _lift(rng)
    for hmm, field in (((np.array([0.5, np.nan]), lift.hmm[1]), "startprob"),
                       ((lift.hmm[0], np.array([[0.5, 0.4], [0.3, 0.7]])), "transmat"),
                       ((lift.hmm[0], np.eye(3) / 1.0), "transmat")):
        bad = LiftModels(**{**lift.__dict__, "hmm": hmm})
        path = tmp_path / f"lift_{field}_{len(hmm[1])}"
        with pytest.raises(ModelFileError) as info:
            LiftModels.load(path / bad.save(path)[0])
        assert info.value.field == field and str(path) in str(info.value)
    gmra = _gmra(rng)
    arrays = {"startprob": gmra.startprob, "transmat": gmra.transmat,
              "means": gmra.regressor.means, "covars": gmra._joint_covars,
              "priors": gmra.priors, "in_idx": np.array([0]), "out_idx": np.array([2])}
    path = save_arrays(tmp_path / "gmra_idx.npz", "GMRa", arrays, {"reg": 0.0})
    with pytest.raises(ModelFileError, match="cover"):
        GMRa.load(path)
    arrays["in_idx"] = np.array([0, 1])
    path = save_arrays(tmp_path / "gmra_noreg.npz", "GMRa", arrays, {})
    with pytest.raises(ModelFileError, match="'reg'") as info:
        GMRa.load(path)
    assert info.value.field == "reg"
    cov = gmra._joint_covars.copy()
    cov[1] = -np.eye(3)
    gmr_arrays = {"weights": [0.5, 0.5], "means": gmra.regressor.means, "covariances": cov,
                  "component_source": [0, 1]}
    path = save_arrays(tmp_path / "gmr_pd.npz", "GMR", gmr_arrays, {"n_components": 2})
    with pytest.raises(ModelFileError, match="positive definite"):
        GMR.load(path)


def _write_npz(path, members: dict[str, bytes]):
    with zipfile.ZipFile(path, "w") as zf:
        for name, blob in members.items():
            zf.writestr(name, blob)
    return path


def _npy(arr) -> bytes:
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def _header(doc) -> bytes:
    return _npy(np.frombuffer(json.dumps(doc).encode(), dtype=np.uint8))


@pytest.mark.parametrize("doc, field", [
    ([1, 2], "__header__"),
    ("GMR", "__header__"),
    (3.5, "__header__"),
    ({"schema_version": "1", "class": "GMR", "params": {}}, "schema_version"),
    ({"schema_version": True, "class": "GMR", "params": {}}, "schema_version"),
    ({"schema_version": 99, "class": "GMR", "params": {}}, "schema_version"),
    ({"schema_version": 1, "class": "GMRa", "params": {}}, "class"),
    ({"schema_version": 1, "params": {}}, "class"),
    ({"schema_version": 1, "class": "GMR", "params": [1]}, "params"),
    ({"schema_version": 1, "class": "GMR", "params": "x"}, "params"),
])
def test_crafted_headers_name_path_and_field(doc, field, tmp_path):
    path = _write_npz(tmp_path / "m.npz", {"__header__.npy": _header(doc)})
    with pytest.raises(ModelFileError) as info:
        load_arrays(path, "GMR")
    assert str(path) in str(info.value) and info.value.field == field, str(info.value)


def test_crafted_arrays_are_refused_before_reading(tmp_path):
    ok = _header({"schema_version": 1, "class": "GMR", "params": {}})
    # A shape asking for exabytes, with a valid CRC (no MemoryError, nothing allocated).
    huge = _npy(np.zeros(3)).replace(b"(3,)", b"(1152921504606846976,)")
    cases = {"huge": {"__header__.npy": ok, "weights.npy": huge},
             "short": {"__header__.npy": ok,
                       "weights.npy": _npy(np.zeros(3)).replace(b"(3,)", b"(2,)")},
             "object": {"__header__.npy": ok,
                        "weights.npy": _npy(np.zeros(2)).replace(b"<f8", b"|O ")},
             "text": {"__header__.npy": ok, "weights.npy": _npy(np.array(["ab", "cd"]))},
             "header_dtype": {"__header__.npy": _npy(np.zeros(3))},
             "not_npy": {"__header__.npy": ok, "notes.txt": b"hello"},
             "garbage": {"__header__.npy": b"\x93NUMPY\x01\x00" + b"\xff" * 40}}
    for name, members in cases.items():
        path = _write_npz(tmp_path / f"{name}.npz", members)
        with pytest.raises(ModelFileError) as info:
            GMR.load(path)
        assert str(path) in str(info.value), (name, str(info.value))
    (tmp_path / "empty.npz").write_bytes(b"")
    with pytest.raises(ModelFileError):
        GMR.load(tmp_path / "empty.npz")
    with pytest.raises(FileNotFoundError):
        GMR.load(tmp_path / "missing.npz")
