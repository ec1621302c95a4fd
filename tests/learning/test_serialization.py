"""Model files: npz + JSON header, schema checks, no pickles."""

from __future__ import annotations

import json

import numpy as np
import pytest

from lfd_drake.learning.serialization import (
    SCHEMA_VERSION,
    ModelFileError,
    load_arrays,
    save_arrays,
)


def test_round_trip(tmp_path):
    path = save_arrays(tmp_path / "m", "Thing", {"a": np.arange(6.0).reshape(2, 3)}, {"k": 3})
    assert path.suffix == ".npz"
    arrays, params = load_arrays(path, "Thing")
    np.testing.assert_array_equal(arrays["a"], np.arange(6.0).reshape(2, 3))
    assert params == {"k": 3}


def test_rejects_other_class_schema_and_corruption(tmp_path):
    path = save_arrays(tmp_path / "m.npz", "Thing", {"a": np.zeros(2)})
    with pytest.raises(ModelFileError, match="expected a 'Other'"):
        load_arrays(path, "Other")
    header = {"schema_version": SCHEMA_VERSION + 1, "class": "Thing", "params": {}}
    blob = np.frombuffer(json.dumps(header).encode(), dtype=np.uint8)
    np.savez(tmp_path / "future.npz", a=np.zeros(2), __header__=blob)
    with pytest.raises(ModelFileError, match="schema_version"):
        load_arrays(tmp_path / "future.npz", "Thing")
    (tmp_path / "junk.npz").write_bytes(b"not a zip file at all")
    with pytest.raises(ModelFileError, match="not a readable"):
        load_arrays(tmp_path / "junk.npz", "Thing")
    np.savez(tmp_path / "plain.npz", a=np.zeros(2))
    with pytest.raises(ModelFileError, match="no __header__"):
        load_arrays(tmp_path / "plain.npz", "Thing")
    with pytest.raises(FileNotFoundError):
        load_arrays(tmp_path / "missing.npz", "Thing")


def test_object_arrays_and_pickles_refused(tmp_path):
    with pytest.raises(TypeError, match="dtype object"):
        save_arrays(tmp_path / "o", "Thing", {"a": np.array([{"x": 1}], dtype=object)})
    np.save(tmp_path / "evil.npy", np.array([{"x": 1}], dtype=object), allow_pickle=True)
    import zipfile

    with zipfile.ZipFile(tmp_path / "evil.npz", "w") as zf:
        zf.write(tmp_path / "evil.npy", "a.npy")
        hdr = {"schema_version": SCHEMA_VERSION, "class": "Thing", "params": {}}
        np.save(tmp_path / "h.npy", np.frombuffer(json.dumps(hdr).encode(), dtype=np.uint8))
        zf.write(tmp_path / "h.npy", "__header__.npy")
    with pytest.raises(ModelFileError):
        load_arrays(tmp_path / "evil.npz", "Thing")
