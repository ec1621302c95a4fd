"""Model files as data: ``.npz`` arrays plus a JSON header with a schema version.

A model file ``name.npz`` holds numeric arrays only (loaded with ``allow_pickle=False``)
and one extra entry, ``__header__``, a UTF-8 JSON document::

    {"schema_version": 1, "class": "GMR", "lfd_drake_version": "0.1.0", "params": {...}}

``params`` carries the JSON-serialisable constructor arguments and scalars. Nothing is
ever unpickled, so a model file cannot execute code.

Loading verifies the file before reading a number: every zip member's CRC-32
(``ZipFile.testzip``, which also covers files written before this check existed), every
array header (a shape whose byte count differs from the member's size is refused, so a
flipped bit in a shape can neither truncate an array nor ask for exabytes), and the JSON
header (an object with an int ``schema_version``, a str ``class`` and an object
``params``). Any failure, whatever the low-level exception, is a :class:`ModelFileError`
naming the path and the field. The model classes' ``load`` then run the same validation
as a fresh fit (shapes, finiteness, stochastic matrices, positive-definite covariances),
also raising :class:`ModelFileError` with the path and the field.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

#: Version of the on-disk layout written by :func:`save_arrays`.
SCHEMA_VERSION = 1

_HEADER_KEY = "__header__"


class ModelFileError(ValueError):
    """A model file is corrupt, of another class or schema, or holds invalid values.

    Attributes:
        path: The file (``None`` if not given).
        field: The array, header or parameter at fault (``None``: the file as a whole).
    """

    def __init__(self, message: str, *, path: str | Path | None = None,
                 field: str | None = None):
        if path is not None and not str(message).startswith(str(path)):
            message = f"{path}: {message}"
        super().__init__(message)
        self.path = None if path is None else Path(path)
        self.field = field


def invalid_contents(path: str | Path, cls: str, exc: BaseException) -> ModelFileError:
    """The :class:`ModelFileError` of a file whose values fail validation: ``exc`` (from a
    constructor or a validator, whose message names the argument) becomes the message; a
    ``KeyError`` names the missing array or parameter."""
    if isinstance(exc, KeyError):
        name = str(exc.args[0]) if exc.args else "?"
        return ModelFileError(f"invalid {cls} contents: missing field {name!r}", path=path,
                              field=name)
    text = " ".join(str(exc).split()) or type(exc).__name__
    field = text.split(" ", 1)[0].strip("'\":,") if text else None
    return ModelFileError(f"invalid {cls} contents: {text}", path=path, field=field)


def save_arrays(path: str | Path, cls: str, arrays: dict[str, np.ndarray],
                params: dict[str, Any] | None = None) -> Path:
    """Write ``arrays`` and a JSON header describing model class ``cls`` to ``path``.

    Args:
        path: Target file; ``.npz`` is appended when missing.
        cls: Class name stored in the header and checked by :func:`load_arrays`.
        arrays: Numeric arrays (object arrays are refused).
        params: JSON-serialisable scalars/lists (constructor arguments and the like).

    Returns:
        The path written.
    """
    from lfd_drake import __version__

    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
    clean: dict[str, np.ndarray] = {}
    for key, value in arrays.items():
        if key == _HEADER_KEY:
            raise ValueError(f"array name {_HEADER_KEY!r} is reserved")
        arr = np.asarray(value)
        if arr.dtype == object:
            raise TypeError(f"array {key!r} has dtype object; model files hold numbers only")
        clean[key] = arr
    header = {
        "schema_version": SCHEMA_VERSION,
        "class": cls,
        "lfd_drake_version": __version__,
        "params": params or {},
    }
    blob = np.frombuffer(json.dumps(header, sort_keys=True).encode("utf-8"), dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, **clean, **{_HEADER_KEY: blob})
    return path


def _read_archive(path: Path) -> dict[str, np.ndarray]:
    """Every member read whole (so its CRC-32 is checked, also for files written before
    this check existed), its array header checked against the member's size, then parsed
    without pickles."""
    import io

    arrays = {}
    with zipfile.ZipFile(path) as zf:
        for info in zf.infolist():
            name = info.filename.removesuffix(".npy")
            if not info.filename.endswith(".npy") or name in arrays:
                raise ModelFileError(f"unexpected member {info.filename!r}", path=path,
                                     field=info.filename)
            if info.file_size > _MAX_MEMBER_BYTES:
                raise ModelFileError(f"array {name!r} is {info.file_size} bytes (more than "
                                     f"{_MAX_MEMBER_BYTES})", path=path, field=name)
            try:
                raw = zf.read(info)  # raises on a CRC mismatch
            except zipfile.BadZipFile as exc:
                raise ModelFileError(f"array {name!r}: {exc} (the file is corrupt)",
                                     path=path, field=name) from exc
            fh = io.BytesIO(raw)
            version = np.lib.format.read_magic(fh)
            if version not in ((1, 0), (2, 0)):
                raise ModelFileError(f"array {name!r}: .npy version {version}", path=path,
                                     field=name)
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else \
                np.lib.format.read_array_header_2_0
            shape, fortran, dtype = read(fh, max_header_size=10000)
            if dtype.hasobject:
                raise ModelFileError(f"array {name!r} has dtype object", path=path, field=name)
            count = 1
            for n in shape:
                count *= int(n)
            if count * dtype.itemsize != len(raw) - fh.tell():
                raise ModelFileError(
                    f"array {name!r}: shape {shape} of {dtype} needs {count * dtype.itemsize} "
                    f"bytes, the member holds {len(raw) - fh.tell()}", path=path, field=name)
            data = np.frombuffer(raw, dtype=dtype, count=count, offset=fh.tell())
            arrays[name] = (data.reshape(shape[::-1]).T if fortran else
                            data.reshape(shape)).copy()
    return arrays


#: Largest array member read (a model file holds models, not data sets).
_MAX_MEMBER_BYTES = 1 << 30


def load_arrays(path: str | Path, cls: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a file written by :func:`save_arrays`, checking archive, header, class, schema.

    Returns:
        ``(arrays, params)``.

    Raises:
        FileNotFoundError: ``path`` does not exist.
        ModelFileError: corrupt file (CRC, array header, zip structure), missing or
            malformed header, other class or unknown schema version; it names the path and
            the field.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model file not found: {path}")
    try:
        arrays = _read_archive(path)
    except ModelFileError:
        raise
    except Exception as exc:  # noqa: BLE001 - zip, npy-header, tokenize, memory, ... errors
        text = " ".join(str(exc).split())[:200]
        raise ModelFileError(f"not a readable .npz model file ({type(exc).__name__}: "
                             f"{text})", path=path) from exc
    if _HEADER_KEY not in arrays:
        raise ModelFileError(f"no {_HEADER_KEY} entry; not an lfd_drake model file", path=path,
                             field=_HEADER_KEY)
    blob = arrays.pop(_HEADER_KEY)
    try:
        if blob.dtype != np.uint8 or blob.ndim != 1:
            raise ValueError(f"{_HEADER_KEY} must be 1-D uint8 bytes, got {blob.dtype} "
                             f"{blob.shape}")
        header = json.loads(blob.tobytes().decode("utf-8"))
    except Exception as exc:  # noqa: BLE001 - decode, JSON and recursion errors alike
        raise ModelFileError(f"corrupt JSON header ({type(exc).__name__}: {exc})", path=path,
                             field=_HEADER_KEY) from exc
    if not isinstance(header, dict):
        raise ModelFileError(f"the JSON header must be an object, got "
                             f"{type(header).__name__}", path=path, field=_HEADER_KEY)
    version = header.get("schema_version")
    if type(version) is not int or version != SCHEMA_VERSION:
        raise ModelFileError(
            f"schema_version {version!r} is not supported (expected {SCHEMA_VERSION})",
            path=path, field="schema_version")
    if header.get("class") != cls:
        raise ModelFileError(f"holds a {header.get('class')!r}, expected a {cls!r}",
                             path=path, field="class")
    params = header.get("params", {})
    if not isinstance(params, dict):
        raise ModelFileError(f"header field 'params' must be an object, got "
                             f"{type(params).__name__}", path=path, field="params")
    for key, arr in arrays.items():
        if arr.dtype.kind not in "biuf":
            raise ModelFileError(f"array {key!r} has dtype {arr.dtype}; model files hold "
                                 "real numbers", path=path, field=key)
    return arrays, dict(params)


def param(params: dict, name: str, kind: type | tuple[type, ...], path: str | Path, *,
          default: Any = ..., cls: str = "model") -> Any:
    """``params[name]`` checked to be of ``kind`` (bools are not ints or floats; an int is
    accepted for a float); a :class:`ModelFileError` naming the field otherwise. Without
    ``default`` the field is required."""
    if name not in params:
        if default is ...:
            raise ModelFileError(f"invalid {cls} contents: missing parameter {name!r}",
                                 path=path, field=name)
        return default
    value = params[name]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    ok = any((isinstance(value, k) and not (isinstance(value, bool) and k is not bool)) or
             (k is float and isinstance(value, int) and not isinstance(value, bool))
             for k in kinds)
    if not ok:
        raise ModelFileError(f"invalid {cls} contents: parameter {name!r} must be "
                             f"{' or '.join(k.__name__ for k in kinds)}, got {value!r}",
                             path=path, field=name)
    return float(value) if kinds == (float,) else value
