"""Property-based fuzzing of every reader of user input: random scene documents (dicts and
TOML text), particle files (CSV text, bytes, npz archives) and damaged checkpoints. The one
property: a valid result or ConfigError, never another exception.

Hypothesis runs derandomized (the same examples on every run, so a failure reproduces). Each
test drives its own Hypothesis loop (an inner ``@given`` function) and then checks, by itself
and in any order or subset of the tests, that its reader saw every input and *accepted* at
least ``MIN_ACCEPTED`` of them: a reader that refused everything with ConfigError would
otherwise pass. The minima are about half the counts accepted today (derandomized: the same
every run), so a change of the strategies does not break them but a reader gone strict does;
the reader of random bytes accepts only the valid files mixed into its inputs.
"""

import dataclasses
import math
import string

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from taichi_dem import config
from taichi_dem.config import SceneConfig, from_dict, loads_toml
from taichi_dem.core.errors import ConfigError
from taichi_dem.files import io
from taichi_dem.setup.scene import PARTICLE_COLUMNS, initial_disks, read_particle_file

FUZZ = dict(deadline=None, derandomize=True, database=None,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
N_DICTS, N_TOML, N_CSV, N_BYTES, N_NPZ, N_CHECKPOINT = 1200, 1000, 800, 400, 400, 300
N_SIZES = 400
# Accepted today (derandomized): 22 of 1200 scene dicts, 95 of 400 size distributions, 26 of
# 1000 TOML texts, 383 of 800 CSV texts, 2 of 400 byte strings (the valid CSV as .csv and
# .txt; as .npz it is refused), 181 of 400 npz archives, 12 of 300 damaged checkpoints
# (edits that hit no checked byte). The minima: about half, at least 1.
MIN_ACCEPTED = {"scene dicts": 10, "size distributions": 45, "scene TOML texts": 12,
                "particle CSV texts": 190, "particle files of random bytes": 1,
                "particle npz archives": 90, "damaged checkpoints": 5}


class Tally:
    """Inputs seen and accepted by one reader."""

    def __init__(self, name: str):
        self.name, self.seen, self.accepted = name, 0, 0

    def check(self, expected: int) -> None:
        print(f"\nfuzzed {self.name}: {self.seen} inputs, {self.accepted} accepted")
        assert self.seen >= expected, (self.name, self.seen)
        assert self.accepted >= MIN_ACCEPTED[self.name], (self.name, self.accepted)


def _accepts_or_config_error(fn, *args, tally: Tally | None = None):
    try:
        result = fn(*args)
    except ConfigError:
        return None
    if tally is not None:
        tally.accepted += 1
    return result


# -- scene documents ----------------------------------------------------------------------------

KEYS = {g: [f.name for f in dataclasses.fields(cls)] for g, cls in config._GROUPS.items()}
numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-2.0, max_value=2.0),  # near the ranges' edges (0, 1)
    st.integers(min_value=-(2**70), max_value=2**70),
    st.integers(min_value=-3, max_value=100),
    st.sampled_from([0, 1, -1, 0.0, 1.0, 1e-300, 1e300, 5e-6, 2**31, 2**63, 10**400]),
)
scalars = st.one_of(numbers, st.booleans(), st.text(max_size=12), st.none(),
                    st.sampled_from(["verlet", "euler", "sphere", "disc", "auto", "serial",
                                     "parallel", "paper", "small", "", "linear",
                                     "hertz_mindlin", "epsd", "none", "uniform",
                                     "lognormal", "table", "random"]))
values = st.recursive(scalars, lambda inner: st.one_of(
    st.lists(inner, max_size=3),
    st.dictionaries(st.one_of(st.text(max_size=6), st.integers(-3, 3)), inner, max_size=3)),
    max_leaves=6)


@st.composite
def scene_docs(draw):
    doc = {}
    for group in draw(st.lists(st.sampled_from(list(KEYS) + ["preset", "name", "matrial", 7,
                                                            "stages"]),
                               max_size=5, unique=True)):
        if group == "preset":
            doc[group] = draw(st.one_of(st.sampled_from(["paper", "small", "smal"]), values))
        elif group in KEYS and draw(st.booleans()):
            keys = KEYS[group] + ["dtt", "k", "", 0]
            doc[group] = {k: draw(values) for k in draw(st.lists(st.sampled_from(keys),
                                                                  max_size=4, unique=True))}
        else:
            doc[group] = draw(values)
    return doc


def test_fuzz_scene_dicts():
    tally = Tally("scene dicts")

    @settings(max_examples=N_DICTS, **FUZZ)
    @given(doc=st.one_of(scene_docs(), values))
    def fuzz(doc):
        tally.seen += 1
        cfg = _accepts_or_config_error(from_dict, doc, tally=tally)
        if cfg is not None:
            assert isinstance(cfg, SceneConfig)
            assert loads_toml(config.to_toml(cfg)) == cfg  # what is accepted round-trips
            p = cfg.packing
            if not p.particle_file and p.n_columns * p.n_rows <= 2000:
                disks = _accepts_or_config_error(initial_disks, cfg)
                if disks is not None:
                    assert np.all(np.isfinite(disks.pos)) and math.isfinite(disks.box[1])

    fuzz()
    tally.check(N_DICTS)


# No subnormal floats in the size strategies: once Taichi has initialised in this process
# (an earlier test in the same worker), the CPU flushes them to zero, also in Python's float
# parsing, so their TOML round trip would depend on the test order.
sizes_values = st.one_of(
    st.floats(min_value=0.004, max_value=0.04),
    st.floats(min_value=-0.5, max_value=1.5, allow_subnormal=False),
    st.sampled_from([0, 0.0, -1.0, 1e-300, 1e300, float("nan"), float("inf"), True, "0.01"]),
    st.lists(st.floats(min_value=0.0, max_value=0.03, allow_subnormal=False), max_size=3))
diameters = st.floats(min_value=0.004, max_value=0.03)


@st.composite
def own_size_keys(draw, sizes):
    """Well-formed keys of one distribution (they may still be refused: too wide for the
    contact slots, a median outside explicit cut-offs)."""
    if sizes == "bidisperse":
        small, large = sorted(draw(st.tuples(diameters, diameters)))
        return {"d_small": small, "d_large": large,
                "large_fraction": draw(st.floats(0, 1, allow_subnormal=False))}
    if sizes == "uniform":
        lo, hi = sorted(draw(st.tuples(diameters, diameters)))
        return {"d_min": lo, "d_max": hi}
    if sizes == "lognormal":
        keys = {"d_median": draw(st.floats(0.01, 0.02)), "sigma_ln": draw(st.floats(0.01, 0.5))}
        for key in draw(st.lists(st.sampled_from(["d_min", "d_max"]), max_size=2, unique=True)):
            keys[key] = draw(diameters)
        return keys
    counts = draw(st.lists(st.integers(1, 9), min_size=1, max_size=5))
    ds = draw(st.lists(diameters, min_size=len(counts), max_size=len(counts), unique=True))
    return {"size_table": [[d, c / sum(counts)] for d, c in zip(ds, counts, strict=True)]}


@st.composite
def size_docs(draw):
    """[packing] tables of the size keys: mostly well-formed distributions (so that many are
    accepted and sampled), some values out of range, some keys of another distribution."""
    sizes = draw(st.sampled_from(list(config.SIZE_DISTRIBUTIONS) * 3 + ["lognorm"]))
    packing = {"sizes": sizes,
               "placement": draw(st.sampled_from(["lattice", "random", "random", "lattice",
                                                  "rand"])),
               "n_columns": draw(st.integers(1, 15)), "n_rows": draw(st.integers(1, 15)),
               "pitch_factor": draw(st.sampled_from([1.0, 1.05, 1.1, 1.5]))}
    if sizes in config.SIZE_DISTRIBUTIONS and draw(st.integers(0, 4)):
        packing.update(draw(own_size_keys(sizes)))
    keys = ["d_large", "d_small", "large_fraction", "d_min", "d_max", "d_median", "sigma_ln",
            "pitch_factor", "box_width", "size_table"]
    for key in draw(st.lists(st.sampled_from(keys), max_size=2, unique=True)):
        packing[key] = draw(sizes_values)
    doc = {"packing": packing}
    if draw(st.booleans()):
        doc["numerics"] = {"contact_slots": draw(st.sampled_from([4, 16, 64, 4096]))}
    return doc


def test_fuzz_size_distributions():
    """Every accepted distribution round-trips through TOML, and its disks, when they fit,
    have the asked-for count and lie within the distribution's diameter range (accepted:
    the scene and its disks)."""
    tally = Tally("size distributions")

    @settings(max_examples=N_SIZES, **FUZZ)
    @given(doc=size_docs())
    def fuzz(doc):
        tally.seen += 1
        cfg = _accepts_or_config_error(from_dict, doc)
        if cfg is None:
            return
        assert loads_toml(config.to_toml(cfg)) == cfg
        p = cfg.packing
        disks = _accepts_or_config_error(initial_disks, cfg, tally=tally)
        if disks is not None:
            lo, hi = p.diameter_range
            d = 2.0 * disks.radius
            assert disks.n == p.n_columns * p.n_rows
            assert np.all(d >= lo * (1 - 1e-12)) and np.all(d <= hi * (1 + 1e-12))

    fuzz()
    tally.check(N_SIZES)


def _toml_value(v) -> str:
    return config._toml_value(v) if isinstance(v, (bool, int, float, str)) else repr(v)


@st.composite
def toml_texts(draw):
    """TOML-looking text: tables and keys from the schema, values of every type, then a few
    random edits (deleted, inserted or swapped characters)."""
    lines = []
    for group in draw(st.lists(st.sampled_from(list(KEYS) + ["preset", "zz"]), max_size=4)):
        if group == "preset":
            lines.append(f'preset = "{draw(st.sampled_from(["paper", "small", "big"]))}"')
            continue
        lines.append(f"[{group}]")
        for key in draw(st.lists(st.sampled_from(KEYS.get(group, ["a"])), max_size=4)):
            v = draw(st.one_of(numbers, st.booleans(), st.text(max_size=8)))
            if isinstance(v, float) and not math.isfinite(v):
                text = "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
            else:
                text = _toml_value(v)
            lines.append(f"{key} = {text}")
    text = "\n".join(lines)
    for _ in range(draw(st.integers(0, 3))):
        if not text:
            break
        i = draw(st.integers(0, len(text) - 1))
        text = text[:i] + draw(st.sampled_from(["", "[", "]", "=", '"', "\n", "#", "x", "1e9"])) \
            + text[i + 1:]
    return text


def test_fuzz_scene_toml():
    tally = Tally("scene TOML texts")

    @settings(max_examples=N_TOML, **FUZZ)
    @given(text=st.one_of(toml_texts(), st.text(max_size=80),
                          st.integers(1, 3000).map(lambda n: "a = " + "[" * n + "]" * n)))
    def fuzz(text):
        tally.seen += 1
        cfg = _accepts_or_config_error(loads_toml, text, tally=tally)
        assert cfg is None or isinstance(cfg, SceneConfig)

    fuzz()
    tally.check(N_TOML)


# -- particle files -----------------------------------------------------------------------------

cells = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(repr),
                  st.floats(min_value=-0.01, max_value=0.5).map(lambda x: f"{x:.4f}"),
                  st.sampled_from(["", "nan", "inf", "-0", "1e999", "abc", '"1,2"', " 0.1 ",
                                   '"a\nb"', "0x10", "1_0", "\x00"]),
                  st.text(alphabet=string.printable, max_size=6))


@st.composite
def csv_texts(draw):
    cols = draw(st.lists(st.sampled_from(list(PARTICLE_COLUMNS) + ["id", "X", ""]),
                         min_size=0, max_size=8))
    if draw(st.booleans()):
        cols = list(PARTICLE_COLUMNS) + cols[:2]
    rows = [",".join(cols)]
    for _ in range(draw(st.integers(0, 5))):
        n = len(cols) + draw(st.sampled_from([0, 0, 0, -1, 1]))
        rows.append(",".join(draw(cells) for _ in range(max(n, 0))))
    if draw(st.booleans()):
        rows.insert(draw(st.integers(0, len(rows))), draw(st.sampled_from(["", "# c", ",,,"])))
    return "\n".join(rows) + draw(st.sampled_from(["", "\n", "\r\n"]))


finite = st.floats(min_value=-1.0, max_value=1.0, allow_subnormal=False)
radii = st.floats(min_value=1e-4, max_value=0.05)


@st.composite
def valid_csv_texts(draw):
    """Well-formed files (the six columns in any order, maybe with extra ones, 1 to 5 rows of
    finite numbers and positive radii, comments and blank lines): the reader must accept
    these, so the accepting path is fuzzed too."""
    cols = draw(st.permutations(list(PARTICLE_COLUMNS) + draw(st.sampled_from([[], ["id"]]))))
    rows = [",".join(draw(st.sampled_from([c, f" {c} "])) for c in cols)]
    for _ in range(draw(st.integers(1, 5))):
        rows.append(",".join(repr(draw(radii if c == "radius" else finite)) for c in cols))
    if draw(st.booleans()):
        rows.insert(draw(st.integers(1, len(rows))), draw(st.sampled_from(["", "# c"])))
    return "\n".join(rows) + draw(st.sampled_from(["", "\n", "\r\n"]))


def _read(tmp_path, name, data, tally: Tally):
    path = tmp_path / name
    if isinstance(data, str):
        path.write_text(data, encoding="utf-8", errors="surrogatepass")
    else:
        path.write_bytes(data)
    cols = _accepts_or_config_error(read_particle_file, path, tally=tally)
    if cols is not None:
        assert set(cols) == set(PARTICLE_COLUMNS)
        n = len(cols["x"])
        assert n > 0 and all(c.shape == (n,) and c.dtype == np.float64 for c in cols.values())
        assert all(np.all(np.isfinite(c)) for c in cols.values()) and np.all(cols["radius"] > 0)


def test_fuzz_particle_csv(tmp_path):
    tally = Tally("particle CSV texts")

    @settings(max_examples=N_CSV, **FUZZ)
    @given(text=st.one_of(csv_texts(), st.text(max_size=60), valid_csv_texts()))
    def fuzz(text):
        tally.seen += 1
        try:
            text.encode("utf-8")
        except UnicodeEncodeError:
            return  # lone surrogates: not text a file can hold
        _read(tmp_path, "disks.csv", text, tally)

    fuzz()
    tally.check(N_CSV)


VALID_CSV = b"x,y,vx,vy,omega,radius\n0.1,0.1,0,0,0,0.008\n0.2,0.1,0.5,0,1,0.009\n"


def test_fuzz_particle_bytes(tmp_path):
    """Random bytes, and the bytes of one valid CSV file (1 input in 20, the reader must
    accept those), with every suffix."""
    tally = Tally("particle files of random bytes")

    @settings(max_examples=N_BYTES, **FUZZ)
    @given(data=st.one_of(st.binary(max_size=200),
                          st.binary(max_size=200).map(lambda b: b"PK\x03\x04" + b),
                          st.binary(max_size=200).map(lambda b: b"\x93NUMPY" + b),
                          st.just(VALID_CSV)),
           suffix=st.sampled_from([".csv", ".npz", ".txt"]))
    def fuzz(data, suffix):
        tally.seen += 1
        _read(tmp_path, "disks" + suffix, data, tally)

    fuzz()
    tally.check(N_BYTES)


dtypes = st.sampled_from([np.float64, np.float32, np.int64, np.uint8, np.bool_, np.complex128,
                          "U3", "S2", object, np.float16])


@st.composite
def npz_members(draw):
    members = {}
    for name in draw(st.lists(st.sampled_from(list(PARTICLE_COLUMNS) + ["extra"]),
                              max_size=8, unique=True)):
        shape = draw(st.sampled_from([(), (0,), (1,), (3,), (2, 2), (3, 1)]))
        dtype = draw(dtypes)
        size = int(np.prod(shape))
        raw = draw(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32),
                            min_size=size, max_size=size))
        a = np.asarray(raw, dtype=np.float64).reshape(shape)
        with np.errstate(all="ignore"):
            if dtype is object:
                a = a.astype(object)
            elif dtype in ("U3", "S2"):
                a = a.astype(str).astype(dtype)
            elif np.issubdtype(np.dtype(dtype), np.integer):
                a = np.nan_to_num(a, nan=0.0, posinf=0.0, neginf=0.0).clip(0, 100).astype(dtype)
            else:
                a = a.astype(dtype)
        members[name] = a
    return members


@st.composite
def valid_npz_members(draw):
    """The six columns, 1-D, of one length and a numeric dtype, finite, positive radii
    (maybe an extra member): a well-formed archive, accepted unless truncated."""
    n = draw(st.integers(1, 4))
    dtype = draw(st.sampled_from([np.float64, np.float32]))
    members = {c: np.asarray(draw(st.lists(radii if c == "radius" else finite, min_size=n,
                                           max_size=n)), dtype=dtype)
               for c in PARTICLE_COLUMNS}
    if draw(st.booleans()):
        members["extra"] = np.zeros(3)
    return members


def test_fuzz_particle_npz(tmp_path):
    """Random members (every dtype, object arrays that need pickle, 0-d and 2-D columns,
    differing lengths) and well-formed archives, sometimes truncated."""
    tally = Tally("particle npz archives")

    @settings(max_examples=N_NPZ, **FUZZ)
    @given(members=st.one_of(npz_members(), valid_npz_members()),
           cut=st.one_of(st.none(), st.floats(0.0, 1.0)))
    def fuzz(members, cut):
        tally.seen += 1
        path = tmp_path / "disks.npz"
        np.savez(path, **members) if members else path.write_bytes(b"")
        data = path.read_bytes()
        if cut is not None:
            data = data[: int(len(data) * cut)]
        _read(tmp_path, "disks.npz", data, tally)

    fuzz()
    tally.check(N_NPZ)


# -- checkpoints --------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def checkpoint_bytes(tmp_path_factory):
    from .test_reliability_files import _fake_checkpoint

    return _fake_checkpoint(tmp_path_factory.mktemp("ck") / "ck.npz").read_bytes()


def test_fuzz_checkpoint_reader(tmp_path, checkpoint_bytes):
    """Bytes overwritten at random places and random truncations of a checkpoint."""
    tally = Tally("damaged checkpoints")

    @settings(max_examples=N_CHECKPOINT, **FUZZ)
    @given(edits=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), min_size=1,
                          max_size=8),
           cut=st.one_of(st.none(), st.floats(0.0, 1.0)))
    def fuzz(edits, cut):
        tally.seen += 1
        data = bytearray(checkpoint_bytes)
        for where, byte in edits:
            data[min(int(where * len(data)), len(data) - 1)] = byte
        if cut is not None:
            data = data[: int(len(data) * cut)]
        path = tmp_path / "checkpoint.npz"
        path.write_bytes(bytes(data))
        ck = _accepts_or_config_error(io.load_checkpoint, path, tally=tally)
        assert ck is None or ck["pos"].shape == (2, 2)

    fuzz()
    tally.check(N_CHECKPOINT)
