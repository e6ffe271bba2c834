"""Files the user gives: particle files (CSV, npz) and checkpoints/snapshots are read with no
code execution, and every malformed one raises ConfigError naming the file and, for CSV, the
physical line. (Missing column, NaN, negative radius, text, overlap, outside: test_config.)"""

import re
import zipfile

import numpy as np
import pytest

from taichi_dem.config import SceneConfig
from taichi_dem.core.errors import ConfigError
from taichi_dem.files import io
from taichi_dem.setup.scene import PARTICLE_COLUMNS, read_particle_file

GOOD = "x,y,vx,vy,omega,radius\n0.1,0.1,0,0,0,0.008\n"


def _raises(path, pattern):
    with pytest.raises(ConfigError) as err:
        read_particle_file(path)
    assert re.search(pattern, str(err.value)), str(err.value)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("name, content, pattern", [
    ("empty.csv", "", "empty"),
    ("comments.csv", "# only a comment\n\n", "empty"),
    ("header_only.csv", "x,y,vx,vy,omega,radius\n", "no disks"),
    ("twice.csv", "x,y,vx,vy,omega,radius,x\n1,1,0,0,0,1,2\n", r"\['x'\] appear more than once"),
    ("ragged.csv", GOOD + "0.2,0.1,0,0\n", "line 3: 4 fields, header has 6"),
    ("inf.csv", GOOD + "0.2,0.1,1e999,0,0,0.008\n", "line 3: vx = inf is not finite"),
    ("zero_r.csv", GOOD + "0.3,0.1,0,0,0,0\n", "line 3: radius = 0.0 must be > 0 m"),
    ("empty_field.csv", GOOD + "0.3,,0,0,0,0.008\n", "line 3: column 'y' = '' is not a number"),
    # a quoted field with a newline: the message gives the physical line, not the row number
    ("quoted.csv", 'x,y,vx,vy,omega,radius,note\n0.1,0.1,0,0,0,0.008,"two\nlines"\n'
                   '0.3,0.1,0,0,0,-1,x\n', "line 4: radius = -1.0"),
    ("comment_lines.csv", "# disks\n" + GOOD + "# more\n0.3,0.1,0,0,0,-1\n", "line 5: radius"),
])
def test_malformed_csv_names_the_line(tmp_path, name, content, pattern):
    path = tmp_path / name
    path.write_text(content)
    _raises(path, pattern)


def test_binary_junk_folders_and_npy_are_refused(tmp_path):
    junk = tmp_path / "junk.csv"
    junk.write_bytes(bytes(range(256)) * 4)
    _raises(junk, "not UTF-8 text")
    _raises(tmp_path, "is a folder")
    _raises(tmp_path / "absent.csv", "no such file")
    fake = tmp_path / "fake.npz"
    fake.write_bytes(b"PK\x03\x04" + b"\x00" * 100)  # a zip signature, then nothing
    _raises(fake, "not a readable npz archive")
    npy = tmp_path / "one.npz"
    np.save(tmp_path / "one.npy", np.zeros(3))
    (tmp_path / "one.npy").rename(npy)
    _raises(npy, "single .npy array")


def test_bom_and_whitespace_are_accepted(tmp_path):
    path = tmp_path / "excel.csv"
    path.write_text("\ufeff x , y ,vx,vy,omega, radius\n0.1, 0.1 ,0,0,0,0.008\n",
                    encoding="utf-8")
    cols = read_particle_file(path)
    assert cols["x"].tolist() == [0.1] and cols["radius"].tolist() == [0.008]


def _npz(path, **arrays):
    cols = {c: np.array([0.1]) for c in PARTICLE_COLUMNS}
    cols.update(arrays)
    np.savez(path, **{k: v for k, v in cols.items() if v is not None})
    return path


@pytest.mark.parametrize("arrays, pattern", [
    ({"omega": None}, r"missing column\(s\) \['omega'\]"),
    ({"x": np.zeros((1, 2))}, "column 'x' must be a 1-D numeric array, got shape \\(1, 2\\)"),
    ({"x": np.float64(0.1)}, "column 'x' must be a 1-D numeric array, got shape \\(\\)"),
    ({"y": np.array(["0.1"])}, "column 'y' must be a 1-D numeric array, .* dtype <U3"),
    ({"y": np.array([True])}, "column 'y' .* dtype bool"),
    ({"vx": np.array([1 + 2j])}, "column 'vx' .* dtype complex128"),
    ({"radius": np.array([0.008, 0.008])}, "columns differ in length"),
    ({"radius": np.array([-0.008])}, r"row 0: radius = -0.008 must be > 0"),
    ({"y": np.array([np.nan])}, "row 0: y = nan is not finite"),
    ({"x": np.array([], dtype=float), "y": np.array([], dtype=float),
      "vx": np.array([], dtype=float), "vy": np.array([], dtype=float),
      "omega": np.array([], dtype=float), "radius": np.array([], dtype=float)}, "no disks"),
])
def test_malformed_npz(tmp_path, arrays, pattern):
    _raises(_npz(tmp_path / "d.npz", **arrays), pattern)


def test_npz_that_needs_pickle_is_refused_and_runs_no_code(tmp_path):
    """An object array is stored as a pickle; allow_pickle=False refuses it, so a crafted
    file cannot run code (the payload here would create a file if it ran)."""

    class Payload:
        def __reduce__(self):
            return (open, (str(tmp_path / "pwned"), "w"))

    path = tmp_path / "evil.npz"
    cols = {c: np.array([0.1]) for c in PARTICLE_COLUMNS}
    cols["x"] = np.array([Payload()], dtype=object)
    np.savez(path, **cols)
    _raises(path, "not a readable npz archive .*allow_pickle")
    assert not (tmp_path / "pwned").exists()


def test_npz_is_recognised_whatever_its_suffix(tmp_path):
    path = _npz(tmp_path / "disks.npz")
    renamed = path.rename(tmp_path / "disks.DAT")
    assert read_particle_file(renamed)["radius"].tolist() == [0.1]


# -- snapshots and checkpoints ----------------------------------------------------------------

def _fake_checkpoint(path, **changes):
    """A checkpoint-shaped file written without Taichi: enough for the reader's checks."""
    cfg = SceneConfig(name="fake")
    arrays = {"pos": np.zeros((2, 2)), "vel": np.zeros((2, 2)), "omega": np.zeros(2),
              "radius": np.full(2, 0.008), "box": np.ones(2), "step": np.int64(5),
              "time": np.float64(0.1), "gravity": np.array([0.0, -9.81]),
              "material_toml": np.asarray("x"), "precision": np.asarray("f64"),
              "mode": np.asarray("serial"), "table_kind": np.asarray("half"),
              "field.state.pos": np.zeros((2, 2))}
    arrays.update(io.format_meta(io.CHECKPOINT_FORMAT, cfg, io.CHECKPOINT_VERSION))
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    io.atomic_savez(path, arrays)
    return path


def test_checkpoint_reader_refuses_other_formats_and_versions(tmp_path):
    ok = _fake_checkpoint(tmp_path / "ok.npz")
    assert int(io.load_checkpoint(ok)["step"]) == 5
    cases = [
        ({"format_version": np.int64(io.CHECKPOINT_VERSION + 1)},
         f"format version {io.CHECKPOINT_VERSION + 1} .* is newer than this taichi_dem .*"
         "upgrade taichi_dem"),
        ({"format_version": np.int64(1)}, "format version 1 .* is older"),
        ({"format": np.asarray(io.STATE_FORMAT)},
         "format 'taichi_dem.state', expected 'taichi_dem.checkpoint'"),
        ({"format": None}, "format '\\(none\\)'"),
        ({"format": np.array([1, 2])}, "'format' is int64 of shape \\(2,\\), not a text scalar"),
        ({"format_version": np.asarray("2")}, "'format_version' .* not a integer scalar"),
        ({"pos": None}, "checkpoint lacks 'pos'"),
        ({"vel": np.full((2, 2), np.nan)}, "'vel' must be finite floats of shape \\(2, 2\\)"),
        ({"radius": np.array([0.008, -1.0])}, "radii must be positive"),
        ({"field.state.pos": None}, "holds no fields"),
        ({"config_toml": None}, "no config_toml"),
    ]
    for k, (changes, pattern) in enumerate(cases):
        path = _fake_checkpoint(tmp_path / f"bad{k}.npz", **changes)
        with pytest.raises(ConfigError, match=pattern):
            io.load_checkpoint(path)
    with pytest.raises(ConfigError, match="format 'taichi_dem.checkpoint', expected "
                                          "'taichi_dem.state'"):
        io.load_state(ok)


def test_damaged_checkpoint_files_are_refused_never_misread(tmp_path):
    """Truncated files are refused; a byte flipped anywhere either makes the file refused or
    changes nothing that is read (zip CRC-32 guards each array): never a silent misread."""
    path = _fake_checkpoint(tmp_path / "good.npz")
    good, ref = path.read_bytes(), io.load_checkpoint(path)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(good[: len(good) // 2])
    for bad in (truncated, tmp_path / "absent.npz", tmp_path):
        with pytest.raises(ConfigError, match=re.escape(repr(str(bad)))):
            io.load_checkpoint(bad)
    refused = 0
    flipped = tmp_path / "flipped.npz"
    for k in range(0, len(good), 5):
        data = bytearray(good)
        data[k] ^= 0xFF
        flipped.write_bytes(bytes(data))
        try:
            got = io.load_checkpoint(flipped)
        except ConfigError:
            refused += 1
            continue
        assert set(got) == set(ref), k
        for key, value in got.items():
            assert np.array_equal(value, ref[key]) if isinstance(value, np.ndarray) \
                else value == ref[key], (k, key)
    assert refused > len(good) // 5 // 2  # most bytes are array data or zip structure


def test_checkpoint_member_that_needs_pickle_is_refused(tmp_path):
    with zipfile.ZipFile(_fake_checkpoint(tmp_path / "good.npz")) as z:
        assert "field.state.pos.npy" in z.namelist()
    evil = tmp_path / "evil.npz"
    np.savez(evil, format=np.array(["taichi_dem.checkpoint"], dtype=object))
    with pytest.raises(ConfigError, match="not a readable npz file .*allow_pickle"):
        io.load_checkpoint(evil)
