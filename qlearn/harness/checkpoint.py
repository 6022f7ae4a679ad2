"""Checkpoints: named NumPy arrays plus a JSON header in one ``.npz``, never a pickle.

A checkpoint holds the arrays that define an agent (a Q-table, or a network's parameters and
its optimizer state) and a header ``{"format_version", "agent", "env", "config", ...}``
stored as a JSON string, so that loading can refuse a file from another kind of agent, env or a
newer qlearn before anything is used. Files are loaded with ``allow_pickle=False`` and
written atomically (a temporary file, then ``os.replace``), so a crash mid-write never
leaves half a checkpoint where a good one was.

>>> import tempfile, pathlib
>>> path = pathlib.Path(tempfile.mkdtemp()) / "checkpoint.npz"
>>> save(path, {"q": np.zeros((2, 3))}, agent="tabular", env="qlearn/RobotArm-v0", config={})
>>> arrays, header = load(path, agent="tabular")
>>> arrays["q"].shape, header["format_version"]
((2, 3), 3)
"""

import json
import math
import os
import struct
import tempfile
import zipfile
import zlib
from pathlib import Path

import numpy as np

FORMAT_VERSION = 3  # 2: components saved under their names (agent.online.0.W, q, ...)
# 3: the header names the kind of agent "agent" (version 2 called it "algo"; still read)
_HEADER = "__header__"


class CheckpointError(ValueError):
    """A checkpoint that cannot be used, with the reason in words."""


def atomic_write(path, write):
    """Call ``write(file_object)`` on a temporary file beside ``path``, then rename it over
    ``path``: readers see the old file or the new one, never half of one."""
    os.replace(stage(path, write), path)


def stage(path, write):
    """Call ``write(file_object)`` on a temporary file beside ``path`` and return its name;
    the caller renames it into place (:func:`atomic_write`, :class:`StagedWrites`). A write
    that fails leaves no temporary."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
    except BaseException:
        os.unlink(tmp)
        raise
    return tmp


class StagedWrites:
    """Several files that must land together: each is written under a temporary name
    (:meth:`write`), and only when every one is written are they renamed into place, in the
    order given. A write that fails removes the temporaries and leaves every old file as
    it was, so a run folder is never half old, half new where it matters: the file that
    says "finished" is given last.

    >>> import tempfile, pathlib
    >>> folder = pathlib.Path(tempfile.mkdtemp())
    >>> with StagedWrites() as files:
    ...     files.write(folder / "a.txt", lambda f: f.write(b"a"))
    ...     files.write(folder / "b.txt", lambda f: f.write(b"b"))
    ...     sorted(p.name for p in folder.iterdir() if not p.name.startswith("."))
    []
    >>> sorted(p.name for p in folder.iterdir())
    ['a.txt', 'b.txt']
    """

    def __init__(self):
        self.files = []  # (temporary, final path), in rename order

    def write(self, path, write):
        self.files.append((stage(path, write), Path(path)))

    def __enter__(self):
        return self

    def __exit__(self, kind, *exc):
        try:
            while kind is None and self.files:
                tmp, path = self.files[0]
                os.replace(tmp, path)
                self.files.pop(0)
        finally:
            for tmp, _ in self.files:  # a failed write or rename: nothing more lands
                os.unlink(tmp)
            self.files = []
        return False


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def save(path, arrays, *, agent, env, config, files=None, **extra):
    """Write ``arrays`` (name -> array) and the header to ``path`` atomically; with
    ``files`` (:class:`StagedWrites`), written now and renamed when ``files`` lands."""
    header = {
        "format_version": FORMAT_VERSION,
        "agent": agent,
        "env": env,
        "config": config,
        **extra,
    }
    payload = _payload(arrays, header)
    (files.write if files is not None else atomic_write)(path, lambda f: np.savez(f, **payload))


def _payload(arrays, header):
    payload = {name: np.asarray(a) for name, a in arrays.items()}
    bad = [n for n, a in payload.items() if a.dtype == object]
    if bad:
        raise CheckpointError(f"arrays {bad} hold Python objects; checkpoints store numbers only")
    bad = [f"{n!r} ({a.dtype.str})" for n, a in payload.items() if a.dtype.kind not in "biuf"]
    if bad:  # load reads booleans, integers and floats only: refused now, not at resume
        raise CheckpointError(
            f"arrays {', '.join(bad)}: a checkpoint stores booleans, integers and floats only"
        )
    payload[_HEADER] = np.array(json.dumps(header))
    return payload


MAX_ARRAY_BYTES = 4 * 2**30  # no agent qlearn can train holds a larger array
MAX_HEADER_BYTES = 2**24  # the JSON header: a config and a resume state, a few KB
MAX_HEADER_DEPTH = 16  # header -> resume -> rng -> state -> ...: 5 levels in practice


def load(path, *, agent=None, env=None, expect=None):
    """Read a checkpoint: ``(arrays, header)``. Raises :class:`CheckpointError` for a
    missing, truncated, corrupted or pickle-carrying file, a newer format, or one saved by
    another ``agent``/``env`` than asked for. Nothing is trusted before it is checked:
    every member must be an ``.npy`` array of numbers whose header (read before its data)
    claims at most :data:`MAX_ARRAY_BYTES` and exactly the bytes the member holds;
    ``expect(header)``, if given, returns ``{name: (shape, dtype)}`` that those arrays must
    have, checked from the array headers before any data is read."""
    path = Path(path)
    with _archive(path) as archive:
        header = _check_header(path, _read(path, archive, _HEADER, header=True))
        for key, wanted in (("agent", agent), ("env", env)):
            if wanted is not None and header.get(key) != wanted:
                raise CheckpointError(
                    f"{path} was saved by {key}={header.get(key)!r}, not {key}={wanted!r}"
                )
        wanted = {} if expect is None else expect(header)
        arrays = {}
        for name in archive.namelist():
            if not name.endswith(".npy"):
                raise CheckpointError(f"{path}: member {name!r} is not an .npy array")
            if name[:-4] != _HEADER:
                arrays[name[:-4]] = _read(path, archive, name[:-4], want=wanted.get(name[:-4]))
    missing = sorted(set(wanted) - set(arrays))
    if missing:
        raise CheckpointError(f"{path} has no array {missing[0]!r}, which its agent needs")
    for name, a in arrays.items():
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            why = f" (the run diverged: {header['diverged']})" if "diverged" in header else ""
            raise CheckpointError(f"{path}: array {name!r} holds NaN or infinite values{why}")
    return arrays, header


def read_header(path):
    """The header of the checkpoint at ``path``, checked as :func:`load` checks it, without
    reading its arrays."""
    path = Path(path)
    with _archive(path) as archive:
        return _check_header(path, _read(path, archive, _HEADER, header=True))


class _archive:
    """The checkpoint at ``path`` opened as a zip archive, any failure a CheckpointError."""

    def __init__(self, path):
        if not path.is_file():
            raise CheckpointError(f"no checkpoint at {path}")
        with open(path, "rb") as f:
            if f.read(4) != b"PK\x03\x04":  # every .npz is a zip archive
                raise CheckpointError(f"{path} is not an .npz archive: truncated or corrupted")
        self.path = path

    def __enter__(self):
        try:
            self.zip = zipfile.ZipFile(self.path)
        except _ZIP_ERRORS as e:
            raise _corrupt(self.path, e) from None
        return self.zip

    def __exit__(self, kind, error, tb):
        self.zip.close()
        if isinstance(error, _ZIP_ERRORS) and not isinstance(error, CheckpointError):
            raise _corrupt(self.path, error) from None
        return False


# what zipfile and zlib raise on damaged bytes: a bad CRC, an unknown zip version or
# compression method (NotImplementedError), an "encrypted" flag (RuntimeError), ...
_ZIP_ERRORS = (
    zipfile.BadZipFile,
    EOFError,
    OSError,
    KeyError,
    ValueError,
    NotImplementedError,
    RuntimeError,
    OverflowError,
    UnicodeDecodeError,
    struct.error,
    zlib.error,
)


def _corrupt(path, e):
    return CheckpointError(f"{path} is truncated or corrupted ({type(e).__name__}: {e})")


def _read(path, archive, name, *, want=None, header=False):
    """Array ``name`` of ``archive``: its .npy header checked (numbers, a sane size, the
    size the member holds, ``want``'s shape and dtype) before its data is read."""
    what = "its header" if header else f"array {name!r}"
    try:
        info = archive.getinfo(name + ".npy")
    except KeyError:
        if header:
            raise CheckpointError(
                f"{path} has no qlearn header; it was not written by qlearn"
            ) from None
        raise
    with archive.open(info) as f:
        try:
            version = np.lib.format.read_magic(f)
            read = {(1, 0): np.lib.format.read_array_header_1_0}.get(
                version, np.lib.format.read_array_header_2_0
            )
            shape, fortran, dtype = read(f)
        except (ValueError, SyntaxError, TypeError) as e:
            raise CheckpointError(f"{path}: {what} is not an .npy array ({e})") from None
        if dtype.hasobject:
            raise CheckpointError(
                f"{path}: {what} holds pickled Python objects; qlearn never unpickles "
                "(allow_pickle=False)"
            )
        if dtype.kind not in ("U" if header else "biuf"):
            raise CheckpointError(f"{path}: {what} holds {dtype.str}, not numbers")
        n_bytes = math.prod(shape) * dtype.itemsize
        limit = MAX_HEADER_BYTES if header else MAX_ARRAY_BYTES
        if header and shape != ():
            raise CheckpointError(f"{path}: {what} has shape {shape}, not one string")
        if n_bytes > limit:
            raise CheckpointError(
                f"{path}: {what} claims shape {shape} of {dtype}, {_size(n_bytes)}; "
                f"qlearn never writes more than {_size(limit)}: corrupted"
            )
        if want is not None and (shape != tuple(want[0]) or dtype != np.dtype(want[1])):
            raise CheckpointError(
                f"{path}: {what} has shape {shape} and dtype {dtype}; its config needs "
                f"shape {tuple(want[0])} and dtype {np.dtype(want[1])}"
            )
        if info.file_size - f.tell() != n_bytes:
            raise CheckpointError(
                f"{path}: {what} is truncated or corrupted: its header claims {n_bytes} "
                f"bytes, the file holds {info.file_size - f.tell()}"
            )
        data = f.read(n_bytes)
    a = np.frombuffer(bytearray(data), dtype=dtype)
    return a.reshape(shape, order="F" if fortran else "C")


def _size(n_bytes):
    """``35.2 TB``, ``4.29 GB``: a byte count in words."""
    for unit, scale in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes} bytes"


def _check_header(path, text):
    """The header's JSON, a checked dict; a v2 header's "algo" becomes "agent"."""
    try:
        header = json.loads(str(text))
    except json.JSONDecodeError as e:
        raise CheckpointError(f"{path} has an unreadable header: {e}") from None
    except RecursionError:
        raise CheckpointError(f"{path} has a header nested too deeply") from None
    if not isinstance(header, dict):
        raise CheckpointError(f"{path} has a header that is not a JSON object")
    if _depth(header) > MAX_HEADER_DEPTH:
        raise CheckpointError(
            f"{path} has a header nested more than {MAX_HEADER_DEPTH} levels deep; qlearn writes 5"
        )
    version = header.get("format_version")
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise CheckpointError(f"{path} has format version {version!r}; valid: {FORMAT_VERSION}")
    if version > FORMAT_VERSION:
        raise CheckpointError(
            f"{path} has format version {version}; this qlearn reads "
            f"version {FORMAT_VERSION}: upgrade qlearn"
        )
    if version == 2:
        header["agent"] = header.pop("algo", None)
    elif version < FORMAT_VERSION:
        raise CheckpointError(
            f"{path} has format version {version}, from an older qlearn; "
            f"this one reads version {FORMAT_VERSION}: train it again"
        )
    return header


def _depth(value):
    """How deeply JSON ``value`` nests (a number: 0, ``[1]``: 1), without recursion."""
    deepest, todo = 0, [(value, 0)]
    while todo:
        value, depth = todo.pop()
        if isinstance(value, (dict, list)):
            deepest = max(deepest, depth + 1)
            todo.extend(
                (v, depth + 1) for v in (value.values() if isinstance(value, dict) else value)
            )
    return deepest
