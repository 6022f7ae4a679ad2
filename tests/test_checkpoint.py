"""qlearn/harness/checkpoint.py: arrays and header round trip, object arrays refused at save time,
every kind of bad file refused at load time with its reason, atomic writes."""

import io
import json
import os
import stat
import zipfile

import numpy as np
import pytest

from qlearn.harness.checkpoint import (
    FORMAT_VERSION,
    CheckpointError,
    StagedWrites,
    _depth,
    _size,
    atomic_write,
    load,
    read_header,
    save,
)


def test_round_trip_keeps_every_array_its_dtype_and_the_header(tmp_path):
    arrays = {
        "q": np.arange(24.0).reshape(2, 3, 4),
        "visits": np.arange(6, dtype=np.int64),
        "agent.online.0.W": np.full((2, 2), 0.25, np.float32),
        "t": np.array(7),
        "flags": np.array([True, False]),
    }
    config = {"gamma": 0.9, "hidden": [16, 16], "env_kwargs": {"width": 3}}
    save(
        tmp_path / "c.npz",
        arrays,
        agent="tabular",
        env="qlearn/RobotArm-v0",
        config=config,
        resume={"env_steps": 5},
        wall_seconds=1.5,
    )
    loaded, header = load(tmp_path / "c.npz", agent="tabular", env="qlearn/RobotArm-v0")
    assert sorted(loaded) == sorted(arrays)
    for name, a in arrays.items():
        assert loaded[name].dtype == a.dtype, name
        np.testing.assert_array_equal(loaded[name], a, err_msg=name)
    assert header == {
        "format_version": FORMAT_VERSION,
        "agent": "tabular",
        "env": "qlearn/RobotArm-v0",
        "config": config,
        "resume": {"env_steps": 5},
        "wall_seconds": 1.5,
    }


def test_object_arrays_are_refused_at_save_time_and_nothing_is_written(tmp_path):
    path = tmp_path / "c.npz"
    for bad in (np.array([{"a": 1}], dtype=object), np.array([1, "two", None], dtype=object)):
        with pytest.raises(CheckpointError, match=r"arrays \['evil'\] hold Python objects"):
            save(path, {"q": np.zeros(2), "evil": bad}, agent="dqn", env="e", config={})
        assert not path.exists() and list(tmp_path.iterdir()) == []


def test_arrays_load_would_refuse_are_refused_at_save_time_naming_each(tmp_path):
    # load reads booleans, integers and floats only; a complex, bytes or text array saved
    # would be a checkpoint that no load (no resume) reads back
    path = tmp_path / "c.npz"
    odd = {"z": np.zeros(2, np.complex128), "s": np.array([b"ab"]), "u": np.array(["ab"])}
    with pytest.raises(CheckpointError) as e:
        save(path, {"q": np.zeros(2), **odd}, agent="dqn", env="e", config={})
    assert str(e.value) == (
        "arrays 'z' (<c16), 's' (|S2), 'u' (<U2): "
        "a checkpoint stores booleans, integers and floats only"
    )
    assert list(tmp_path.iterdir()) == []


def write_raw(path, **arrays):
    np.savez(path, **arrays)
    return path


def header(**fields):
    return np.array(json.dumps({"format_version": FORMAT_VERSION, "agent": "dqn", **fields}))


@pytest.mark.parametrize(
    "make, fragment",
    [
        (lambda p: p, "no checkpoint at"),
        (lambda p: p.write_bytes(b"not a zip file at all" * 10) and p, "not an .npz archive"),
        (lambda p: write_raw(p, q=np.zeros(2)), "has no qlearn header"),
        (lambda p: write_raw(p, __header__=np.array("{not json")), "unreadable header"),
        (
            lambda p: write_raw(p, __header__=np.array("[1, 2]")),
            "header that is not a JSON object",
        ),
        (
            lambda p: write_raw(p, __header__=header(format_version=99)),
            f"format version 99; this qlearn reads version {FORMAT_VERSION}: upgrade qlearn",
        ),
        (
            lambda p: write_raw(p, __header__=header(format_version=1)),
            "format version 1, from an older qlearn",
        ),
        (lambda p: write_raw(p, __header__=header(format_version="2")), "format version '2'"),
        (lambda p: write_raw(p, __header__=header(format_version=True)), "format version True"),
        (lambda p: write_raw(p, __header__=header(format_version=0)), "format version 0"),
        (
            lambda p: write_raw(p, __header__=header(), evil=np.array([{"a": 1}], dtype=object)),
            "holds pickled Python objects",
        ),
    ],
)
def test_bad_files_are_refused_with_the_reason(tmp_path, make, fragment):
    path = make(tmp_path / "c.npz")
    with pytest.raises(CheckpointError, match=fragment.replace("(", r"\(").replace(".", r"\.")):
        load(path)


def test_a_truncated_file_is_refused(tmp_path):
    good = tmp_path / "good.npz"
    save(good, {"q": np.arange(1000.0)}, agent="tabular", env="e", config={})
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[:300])
    with pytest.raises(CheckpointError, match="truncated or corrupted"):
        load(cut)


def test_a_zip_header_over_garbage_names_the_zip_error(tmp_path):
    path = tmp_path / "c.npz"
    path.write_bytes(b"PK\x03\x04" + b"garbage" * 20)
    with pytest.raises(CheckpointError) as e:
        load(path)
    assert str(e.value) == f"{path} is truncated or corrupted (BadZipFile: File is not a zip file)"


def test_the_temporary_file_sits_beside_the_target_with_a_dot_name(tmp_path):
    # os.replace is atomic only within one file system: the temporary must be in the same
    # folder, hidden (".checkpoint.npz.XXXX.tmp") so nothing mistakes it for a checkpoint.
    path = tmp_path / "checkpoint.npz"
    seen = []

    def write(f):
        seen.extend(p.name for p in tmp_path.iterdir())
        f.write(b"data")

    atomic_write(path, write)
    assert (
        len(seen) == 1 and seen[0].startswith(".checkpoint.npz.") and seen[0].endswith(".tmp")
    ), seen
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.npz"]
    assert path.read_bytes() == b"data"


def test_another_algo_or_env_is_refused_by_name(tmp_path):
    path = tmp_path / "c.npz"
    save(path, {"q": np.zeros(2)}, agent="dqn", env="CartPole-v1", config={})
    with pytest.raises(CheckpointError, match="agent='dqn', not agent='tabular'"):
        load(path, agent="tabular")
    with pytest.raises(CheckpointError, match="env='CartPole-v1', not env='Acrobot-v1'"):
        load(path, env="Acrobot-v1")
    assert load(path, agent="dqn", env="CartPole-v1")[1]["agent"] == "dqn"


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    path = tmp_path / "checkpoint.npz"
    save(path, {"q": np.ones(3)}, agent="tabular", env="e", config={})

    class Boom(Exception):
        pass

    def fail_midway(f):
        f.write(b"half a file")
        raise Boom

    with pytest.raises(Boom):
        atomic_write(path, fail_midway)
    np.testing.assert_array_equal(load(path)[0]["q"], np.ones(3))
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.npz"]


def test_written_files_get_the_usual_mode_and_missing_folders_are_made(tmp_path):
    path = tmp_path / "new" / "deeper" / "c.npz"
    save(path, {"q": np.ones(1)}, agent="tabular", env="e", config={})
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask


def test_a_version_2_checkpoint_still_loads_its_algo_read_as_agent(tmp_path):
    # format 2 named the kind of agent "algo"; format 3 calls it "agent" and reads both
    old = {"format_version": 2, "algo": "tabular", "env": "qlearn/RobotArm-v0", "config": {}}
    path = tmp_path / "old.npz"
    np.savez(path, q=np.ones((2, 3)), __header__=np.array(json.dumps(old)))
    arrays, header = load(path, agent="tabular")
    assert header["agent"] == "tabular" and "algo" not in header
    np.testing.assert_array_equal(arrays["q"], np.ones((2, 3)))
    with pytest.raises(CheckpointError, match="agent='tabular', not agent='dqn'"):
        load(path, agent="dqn")


def test_a_zip_version_no_reader_knows_is_refused_as_corrupted(tmp_path):
    # found by tests/adversarial_runs.py: one flipped byte in a member's "version needed
    # to extract" made zipfile raise NotImplementedError, a traceback
    path = tmp_path / "c.npz"
    save(path, {"q": np.arange(4.0)}, agent="tabular", env="e", config={})
    blob = bytearray(path.read_bytes())
    central = blob.index(b"PK\x01\x02")  # the first member's central directory entry
    blob[central + 6] = 99  # version needed to extract: 9.9
    path.write_bytes(bytes(blob))
    with pytest.raises(CheckpointError, match=r"truncated or corrupted \(NotImplementedError"):
        load(path)


def test_an_array_header_claiming_terabytes_is_refused_before_reading(tmp_path):
    path = tmp_path / "c.npz"
    save(path, {"q": np.zeros(2)}, agent="tabular", env="e", config={})
    with np.load(path) as data:
        head = data["__header__"]
    import io
    import zipfile

    fake = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        fake, {"descr": "<f8", "fortran_order": False, "shape": (2**22, 2**20)}
    )
    with zipfile.ZipFile(path, "w") as z:
        buf = io.BytesIO()
        np.lib.format.write_array(buf, head)
        z.writestr("__header__.npy", buf.getvalue())
        z.writestr("q.npy", fake.getvalue() + b"\0" * 16)
    with pytest.raises(CheckpointError, match=r"array 'q' claims shape .* 35.2 TB"):
        load(path)


def npy(array=None, *, descr=None, shape=None, fortran=False, data=b"", version=(1, 0)):
    """The bytes of one .npy member: ``array`` written by NumPy, or a bare header that claims
    ``descr`` and ``shape`` followed by ``data`` (what a corrupted file can say)."""
    buf = io.BytesIO()
    if array is not None:
        np.lib.format.write_array(buf, array, version=version)
        return buf.getvalue()
    head = {"descr": descr, "fortran_order": fortran, "shape": shape}
    np.lib.format.write_array_header_1_0(buf, head)
    return buf.getvalue() + data


def zipped(path, **members):
    """A checkpoint written member by member (``name`` -> bytes, ``.npy`` added), with
    qlearn's header unless one is given (None: none)."""
    members.setdefault("__header__", npy(header()))
    with zipfile.ZipFile(path, "w") as z:
        for name, raw in members.items():
            if raw is None:  # left out
                continue
            z.writestr(name if name.endswith(".txt") else name + ".npy", raw)
    return path


def refusal(path, **kwargs):
    with pytest.raises(CheckpointError) as e:
        load(path, **kwargs)
    return str(e.value)


def test_every_refusal_names_the_file_and_read_header_refuses_a_header_as_load_does(tmp_path):
    path = tmp_path / "c.npz"
    for members, says in [
        ({"__header__": None, "q": npy(np.zeros(2))}, " has no qlearn header; it was not "
         "written by qlearn"),
        ({"__header__": npy(np.array("{not json"))}, " has an unreadable header: "),
        ({"__header__": npy(header(format_version=99))}, " has format version 99; "),
    ]:  # fmt: skip
        message = refusal(zipped(path, **members))
        assert message.startswith(f"{path}{says}"), message
        with pytest.raises(CheckpointError) as e:
            read_header(path)
        assert str(e.value) == message
    zipped(path, q=npy(descr="<f8", shape=(2,), data=b"\0" * 8))
    assert refusal(path).startswith(f"{path}: array 'q' is truncated or corrupted")
    assert read_header(path)["agent"] == "dqn"  # only an array is bad: the header reads


def test_a_pickled_object_array_is_refused_saying_qlearn_never_unpickles(tmp_path):
    path = tmp_path / "c.npz"
    np.savez(path, __header__=header(), evil=np.array([{"a": 1}], dtype=object))
    assert refusal(path) == (
        f"{path}: array 'evil' holds pickled Python objects; qlearn never unpickles "
        "(allow_pickle=False)"
    )


def test_a_member_that_is_not_an_npy_array_is_refused_naming_it(tmp_path):
    path = zipped(tmp_path / "c.npz", **{"notes.txt": b"hello"})
    assert refusal(path) == f"{path}: member 'notes.txt' is not an .npy array"
    path = zipped(tmp_path / "d.npz", q=b"not an npy file at all")
    assert refusal(path).startswith(f"{path}: array 'q' is not an .npy array (")


def test_arrays_of_anything_but_booleans_integers_and_floats_are_refused(tmp_path):
    for kind in (np.zeros(2, np.complex128), np.array([b"ab"]), np.array(["ab"])):
        path = zipped(tmp_path / "c.npz", z=npy(kind))
        assert refusal(path) == f"{path}: array 'z' holds {kind.dtype.str}, not numbers"
    path = zipped(tmp_path / "c.npz", __header__=npy(np.array([1.0])))
    assert refusal(path) == f"{path}: its header holds <f8, not numbers"


def test_a_header_that_is_not_one_string_is_refused(tmp_path):
    path = zipped(tmp_path / "c.npz", __header__=npy(np.array(["{}", "{}"])))
    assert refusal(path) == f"{path}: its header has shape (2,), not one string"


def test_the_size_a_member_claims_is_refused_past_its_limit_and_read_up_to_it(tmp_path):
    # The limits: 2^24 bytes of header (a '<U4194304' string, 4 bytes a character) and 2^32
    # of array (2^29 float64s). At the limit a claim passes and the missing bytes are what
    # is refused; one past it is refused for its size, before any data is read.
    path = tmp_path / "c.npz"
    cases = [
        ("__header__", "<U4194304", (), "its header is truncated or corrupted: its header "
         "claims 16777216 bytes, the file holds 0"),
        ("__header__", "<U4194305", (), "its header claims shape () of <U4194305, 16.8 MB; "
         "qlearn never writes more than 16.8 MB: corrupted"),
        ("q", "<f8", (2**29,), "array 'q' is truncated or corrupted: its header claims "
         "4294967296 bytes, the file holds 0"),
        ("q", "<f8", (2**29 + 1,), "array 'q' claims shape (536870913,) of float64, 4.29 GB; "
         "qlearn never writes more than 4.29 GB: corrupted"),
        ("q", "<f8", (2**21 + 1,), "array 'q' is truncated or corrupted: its header claims "
         "16777224 bytes, the file holds 0"),  # an array may be larger than a header
    ]  # fmt: skip
    for name, descr, shape, says in cases:
        zipped(path, **{name: npy(descr=descr, shape=shape)})
        assert refusal(path) == f"{path}: {says}", refusal(path)


def test_a_member_holding_fewer_bytes_than_its_header_claims_is_refused_with_both(tmp_path):
    path = zipped(tmp_path / "c.npz", q=npy(descr="<f8", shape=(4,), data=b"\0" * 16))
    assert refusal(path) == (
        f"{path}: array 'q' is truncated or corrupted: its header claims 32 bytes, the file "
        "holds 16"
    )


def test_a_flipped_data_byte_is_refused_as_corrupted_by_the_zip_checksum(tmp_path):
    path = tmp_path / "c.npz"
    save(path, {"q": np.arange(4.0)}, agent="tabular", env="e", config={})
    blob = bytearray(path.read_bytes())
    blob[blob.index(np.arange(4.0).tobytes()) + 9] ^= 1  # inside 1.0, stored uncompressed
    path.write_bytes(bytes(blob))
    assert (
        refusal(path)
        == f"{path} is truncated or corrupted (BadZipFile: Bad CRC-32 for file 'q.npy')"
    )


def test_a_fortran_ordered_array_and_an_npy_version_2_member_read_back_as_written(tmp_path):
    f = np.asfortranarray(np.arange(6.0).reshape(2, 3))  # [[0, 1, 2], [3, 4, 5]]
    v2 = np.array([[1, 2], [3, 4]], np.int32)
    path = zipped(tmp_path / "c.npz", f=npy(f), v2=npy(v2, version=(2, 0)))
    arrays, _ = load(path)
    assert arrays["f"].tolist() == [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0]]
    assert arrays["v2"].tolist() == [[1, 2], [3, 4]] and arrays["v2"].dtype == np.int32


def test_the_arrays_expect_asks_for_must_be_there_in_its_shape_and_dtype(tmp_path):
    path = tmp_path / "c.npz"
    save(path, {"q": np.zeros((2, 3)), "n": np.zeros(2, np.int64)}, agent="tabular", env="e",
         config={"rows": 2})  # fmt: skip
    seen = []

    def expect(header):  # what a config of 2 rows needs, worked from the header given
        seen.append(header["config"])
        return {"q": ((header["config"]["rows"], 3), np.float64), "n": ((2,), np.int64)}

    arrays, _ = load(path, expect=expect)
    assert seen == [{"rows": 2}] and arrays["q"].shape == (2, 3)
    for q, needs in [((3, 3), "shape (3, 3) and dtype float64"),
                     ((2, 3), "shape (2, 3) and dtype float32")]:  # fmt: skip
        dtype = needs.rsplit(" ", 1)[1]
        wants = {"q": (q, dtype)}
        assert refusal(path, expect=lambda h, wants=wants: wants) == (
            f"{path}: array 'q' has shape (2, 3) and dtype float64; its config needs {needs}"
        )
    for wants, name in [({"visits": ((2,), "i8")}, "visits"),
                        ({"b": ((1,), "f8"), "a": ((1,), "f8")}, "a")]:  # fmt: skip
        assert refusal(path, expect=lambda h, wants=wants: wants) == (
            f"{path} has no array {name!r}, which its agent needs"
        )


def test_a_float_array_with_nan_or_inf_is_refused_saying_why_the_run_diverged(tmp_path):
    path = tmp_path / "c.npz"
    ints = {"n": np.array([2**62], np.int64)}
    save(path, {**ints, "q": np.array([0.0, np.nan])}, agent="dqn", env="e", config={})
    assert refusal(path) == f"{path}: array 'q' holds NaN or infinite values"
    save(path, {**ints, "w": np.array([np.inf], np.float32)}, agent="dqn", env="e", config={},
         diverged="loss was inf at step 12")  # fmt: skip
    assert refusal(path) == (
        f"{path}: array 'w' holds NaN or infinite values (the run diverged: loss was inf at "
        "step 12)"
    )
    save(path, ints, agent="dqn", env="e", config={}, diverged="at step 3")
    assert load(path)[0]["n"].tolist() == [2**62]  # finite arrays load, a note or not


def lists(k):
    """0 inside ``k`` lists: ``lists(2) == [[0]]``."""
    return 0 if k == 0 else [lists(k - 1)]


def nested(depth):
    """A header ``depth`` levels deep: the object itself, then lists inside it."""
    return np.array(json.dumps({"format_version": FORMAT_VERSION, "deep": lists(depth - 1)}))


def test_a_header_nested_past_16_levels_is_refused_and_one_of_16_loads(tmp_path):
    path = tmp_path / "c.npz"
    np.savez(path, __header__=nested(16))
    assert load(path)[1]["deep"] == lists(15)
    np.savez(path, __header__=nested(17))
    assert refusal(path) == (
        f"{path} has a header nested more than 16 levels deep; qlearn writes 5"
    )
    np.savez(path, __header__=np.array("[" * 100_000 + "]" * 100_000))  # json's own limit
    assert refusal(path) == f"{path} has a header nested too deeply"


def test_depth_counts_the_levels_of_lists_and_objects():
    assert _depth(3) == 0 and _depth("text") == 0
    assert _depth([]) == 1 and _depth([1, 2]) == 1 and _depth({}) == 1
    assert _depth({"a": [1, [2]], "b": 0}) == 3  # object, list, list
    assert _depth([{"a": {"b": 1}}, []]) == 3
    assert _depth({"format_version": 3, "resume": {"rng": {"state": {"s": [1]}}}}) == 5


def test_a_size_is_written_in_the_largest_unit_it_reaches():
    assert _size(999_999) == "999999 bytes"
    assert _size(10**6) == "1 MB" and _size(2**24) == "16.8 MB"
    assert _size(10**9) == "1 GB" and _size(4 * 2**30) == "4.29 GB"
    assert _size(10**12) == "1 TB" and _size(2**45) == "35.2 TB"


def test_a_version_2_header_without_algo_has_no_agent(tmp_path):
    path = tmp_path / "old.npz"
    np.savez(path, q=np.ones(2), __header__=np.array(json.dumps({"format_version": 2})))
    assert load(path)[1] == {"format_version": 2, "agent": None}
    assert refusal(path, agent="tabular") == (
        f"{path} was saved by agent=None, not agent='tabular'"
    )


def test_staged_files_land_in_order_only_when_every_one_is_written(tmp_path):
    a, b, c = (tmp_path / name for name in ("a.txt", "b.txt", "c.txt"))
    a.write_bytes(b"old a")

    class Boom(Exception):
        pass

    def fail(f):
        f.write(b"half")
        raise Boom

    files = StagedWrites()
    with pytest.raises(Boom):  # a failed write: nothing lands, no temporary is left
        with files:
            files.write(a, lambda f: f.write(b"new a"))
            files.write(b, fail)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt"] and a.read_bytes() == b"old a"
    with files:  # the same object stages and lands again
        files.write(a, lambda f: f.write(b"new a"))
    assert a.read_bytes() == b"new a"
    b.mkdir()
    (b / "inside").write_bytes(b"")  # a rename over a folder fails
    with pytest.raises(OSError):
        with StagedWrites() as files:
            files.write(c, lambda f: f.write(b"c"))
            files.write(b, lambda f: f.write(b"b"))
            files.write(a, lambda f: f.write(b"newer a"))
    # c landed before the failed rename; a, after it, did not, and no temporary is left
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt", "c.txt"]
    assert (c.read_bytes(), a.read_bytes()) == (b"c", b"new a")
