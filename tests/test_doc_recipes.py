"""Every recipe in README.md and docs/*.md runs as written (issue 28, item 1).

The rule, for each fenced block:

* ``bash``, ``sh``, ``shell``, ``python`` and ``py`` blocks are what a user pastes. Unmarked,
  the suite runs one as written: in a session folder that links the clone's top-level files
  (``apps``, ``examples``, ``taichi_dem``, ...) and ``.venv`` (this interpreter's prefix), so
  that ``.venv/bin/python``, ``taichi-dem`` and ``python`` are this venv's and every output
  lands in the session's own ``out/``, after the README's first command
  (``.venv/bin/python apps/deposit.py``, run once per session: ``out/small``), in the order
  the docs give them (README.md, then docs/*.md by name), each under a timeout.
* A block that must not run in the suite carries a marker on the line before its fence,
  ``<!-- recipe: KIND why -->``:
  ``setup`` the README's install block (the session fixture runs its deposit command);
  ``long`` too long for the suite (``why`` says how long); ``window`` opens a window;
  ``tested-by tests/FILE.py`` run as written by that test file (docs/API.md's scripts).
  ``fragment`` a python block too short to run alone (it must compile);
  ``file NAME`` (on any fence) the block is the text of the file NAME that a later command
  reads (docs/INTERACTIVE.md's demo.txt): the session writes it.
  The shell blocks of every kind are still checked: each ``taichi-dem``, ``apps/*.py`` or
  ``python -m taichi_dem...`` command line parses with the real parser (the subcommand, its
  flags and their values), and each file or folder it reads exists in the clone or is
  written by an earlier command; any other command must be one of a few named tools
  (``EXTERNAL``). A ``long`` python block must compile.
* Every other fence (no language, ``text``, ``console``, ``toml``, ...) is output or a file's
  text and is not run; ``toml`` blocks must parse, and none may begin like a command or a
  script (``import``, ``python``, ``taichi-dem``, ``.venv/bin/``, ...: ``LOOKS_PASTED``), which
  would slip a recipe past the rule.

A marker on any other block, an unknown kind, or an unmarked paste block fails the test.

The two picture recipes (OVITO, and ParaView's filters through pyvista) also run on a frame of
three disks of known radii (two touching, one apart): each disk's rendered extent must be 2R
within a pixel (the scale taken from the distance of the centres), the bond between the
touching pair must show along the line of centres, and be thinner than the smallest disk.

Cost, measured on the loaded 2-core machine (2026-12-23, `-n 0`, three runs: 51 s warm,
44 s from an empty kernel cache, 64 s warm at a busier moment): the session's first command
14 - 20 s (the fixture, README.md's first block); the frames run 10 - 15 s; the README's
``Simulation`` block 5 - 9 s and its API pile 4 s (docs/API.md's kernels); the OVITO script
3 - 4 s and the pyvista one 2.5 - 4 s, and again on the three disks 2 s and 2.5 s;
docs/MODELS.md's q-model 1 s; the parsing 0.5 s.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
PASTE = {"bash", "sh", "shell", "python", "py"}
KINDS = {"setup", "long", "window", "tested-by", "file", "fragment"}
# The first line of a block a user would paste: such a block must be marked as one.
LOOKS_PASTED = re.compile(
    r"^(\$ |import |from \S+ import |\.venv/bin/|python3? |taichi-dem |pip )")
MARK = re.compile(r"^<!-- recipe: (\S+)\s*(.*?)\s*-->$")
FENCE = re.compile(r"^```(\S*)\s*$")
FIRST = ".venv/bin/python apps/deposit.py"  # the README's first command: out/small
# Commands that are not taichi_dem's; a session only parses them.
EXTERNAL = {"pip", "mpirun", "lmp", "cd", "venv", "pytest"}
TIMEOUT = 300  # s, per block
REUSE = ("resume", "reanalyse", "replot")  # options that go on in their --out folder


@dataclass(frozen=True)
class Block:
    doc: str  # its file, relative to the clone
    line: int  # of the opening fence, 1-based
    lang: str
    text: str
    kind: str | None  # the marker's kind, None when unmarked
    why: str

    @property
    def name(self) -> str:
        return f"{self.doc}:{self.line}"

    @property
    def shell(self) -> bool:
        return self.lang in {"bash", "sh", "shell"}


def blocks() -> list[Block]:
    found = []
    for path in DOCS:
        lines = path.read_text().splitlines()
        i = 0
        while i < len(lines):
            m = FENCE.match(lines[i])
            if m:
                j = next(k for k in range(i + 1, len(lines)) if lines[k].strip() == "```")
                mark = MARK.match(lines[i - 1].strip()) if i else None
                found.append(Block(str(path.relative_to(ROOT)), i + 1, m.group(1),
                                   "\n".join(lines[i + 1:j]) + "\n",
                                   mark.group(1) if mark else None,
                                   mark.group(2) if mark else ""))
                i = j
            i += 1
    return found


BLOCKS = blocks()
PASTED = [b for b in BLOCKS if b.lang in PASTE]


# --- command lines: parsed by the real parsers --------------------------------------------

FOR_LOOP = re.compile(r"^for (\w+) in ([^;#]+); do[^\n]*\n(.*?)^done\b[^\n]*$", re.M | re.S)
BRACES = re.compile(r"\{(\d+)\.\.(\d+)\}")


def _unrolled(text: str) -> str:
    """A ``for VAR in A B ...; do ... done`` loop written out once per value, as bash runs it."""
    def body(m):
        return "".join(m.group(3).replace(f"${m.group(1)}", value)
                       for value in m.group(2).split())
    return FOR_LOOP.sub(body, text)


def _expanded(word: str) -> list[str]:
    """bash's brace expansion of ``{N..M}`` in one word."""
    m = BRACES.search(word)
    if m is None:
        return [word]
    return [w for k in range(int(m.group(1)), int(m.group(2)) + 1)
            for w in _expanded(word[:m.start()] + str(k) + word[m.end():])]


def commands(text: str) -> list[list[str]]:
    """The block's commands as argv lists: continuations joined, comments dropped, loops
    unrolled, braces expanded, ``nice -n N`` taken off, split at ``&&``, ``;`` and ``|``."""
    out = []
    for line in _unrolled(text.replace("\\\n", " ")).splitlines():
        words, cmd = [w for word in shlex.split(line, comments=True) for w in _expanded(word)], []
        for w in [*words, "&&"]:
            if w in {"&&", ";", "|", "||"}:
                if cmd:
                    out.append(cmd[3:] if cmd[:2] == ["nice", "-n"] else cmd)
                cmd = []
            else:
                cmd.append(w)
    return out


def _subcommand_of_app(app: str) -> str | None:
    path = ROOT / app
    m = re.search(r'_main\(\["([a-z-]+)"', path.read_text()) if path.is_file() else None
    return m.group(1) if m else None


def taichi_dem_argv(cmd: list[str]) -> tuple[str, list[str]] | None:
    """("cli", argv) for the taichi-dem command, ("gpu_check", argv) for its module, None
    for an external tool; an AssertionError for anything else."""
    head = Path(cmd[0]).name
    if head == "taichi-dem":
        return "cli", cmd[1:]
    if re.fullmatch(r"python3?", head):
        assert len(cmd) > 1, f"{cmd}: a bare python"
        if cmd[1] == "-m":
            module = cmd[2]
            if module == "taichi_dem.cli":
                return "cli", cmd[3:]
            if module == "taichi_dem.bench.gpu_check":
                return "gpu_check", cmd[3:]
            assert module in EXTERNAL, f"{shlex.join(cmd)}: unknown module {module}"
            return None
        assert (ROOT / cmd[1]).is_file(), f"{shlex.join(cmd)}: {cmd[1]} is not in the clone"
        sub = _subcommand_of_app(cmd[1])
        if sub is not None:
            return "cli", [sub, *cmd[2:]]
        if cmd[1] == "apps/render_trajectory_ovito.py":
            return "render", cmd[2:]
        raise AssertionError(f"{shlex.join(cmd)}: not a taichi-dem app")
    assert head in EXTERNAL, f"{shlex.join(cmd)}: {head} is neither taichi-dem nor one of " \
        f"the tools this test knows ({', '.join(sorted(EXTERNAL))})"
    return None


def _parse(parser, argv: list[str], line: str):
    try:
        return parser.parse_args(argv)
    except SystemExit as exc:
        raise AssertionError(f"{line}: the parser refuses it (exit {exc.code})") from None


def _reads_writes(args, sub: str) -> tuple[list[str], list[str]]:
    """The files and folders a parsed command reads and writes (relative to the clone)."""
    from taichi_dem.config.scene import PRESETS

    reads, writes = [], []
    scene = getattr(args, "scene", None)
    if scene is not None and scene not in PRESETS:
        reads.append(scene)
    for dest in ("state", "source", "script"):
        value = getattr(args, dest, None)
        reads.extend([value] if isinstance(value, str) else value or [])
    if sub == "deposit" and args.resume:
        reads.append(args.resume)
        writes.append(args.resume)
    if sub == "import":
        reads.append(args.folder)
    if sub in ("export", "examples"):
        writes.append(args.folder)
    if getattr(args, "out", None):
        writes.append(str(args.out))
    elif sub == "deposit" and not args.resume:
        writes.append(f"out/{Path(scene or 'small').stem}")
    return reads, writes


def check_block_commands(block: Block, written: set[str],
                         written_here: set[str] | None = None) -> None:
    """Asserts each command of a shell block parses and reads what is there (in the clone,
    or in ``written``: by an earlier command of any doc), and writes into no folder that an
    earlier command of its own doc wrote (``written_here``) unless it says --overwrite; adds
    what it writes to both. (docs/ANALYSIS.md repeats a README recipe: a second recipe, not a
    second run.)"""
    written_here = written if written_here is None else written_here
    from taichi_dem.bench import gpu_check
    from taichi_dem.cli.main import build_parser

    elsewhere = False  # after a `cd`: the commands run in another folder (a cluster)
    for cmd in commands(block.text):
        line = f"{block.name}: {shlex.join(cmd)}"
        which = taichi_dem_argv(cmd)
        if Path(cmd[0]).name == "cd":
            elsewhere = True
        if which is None or elsewhere:
            continue
        tool, argv = which
        if tool == "gpu_check":
            args = _parse_gpu(gpu_check, argv, line)
            reads, writes = [], [args.out]
        elif tool == "render":
            assert len(argv) >= 2, f"{line}: the render script takes FOLDER PNG"
            reads, writes = [argv[0]], [argv[1]]
        else:
            name = next((a for a in argv if not a.startswith("-")), None)
            args = _parse(build_parser(name), argv, line)
            assert args.command is not None, f"{line}: no subcommand"
            reads, writes = _reads_writes(args, args.command)
        for path in reads:
            there = (ROOT / path).exists() or any(
                path == w or path.startswith(w.rstrip("/") + "/") for w in written)
            assert there, f"{line}: reads {path}, which is neither in the clone nor " \
                "written by an earlier command"
        reuse = tool == "cli" and any(getattr(args, k, None) for k in REUSE)
        for path in writes if reuse else ():  # the run it goes on from, or analyses again
            assert (ROOT / path).exists() or path in written, \
                f"{line}: goes on from {path}, which no earlier command wrote"
        if tool == "cli" and not getattr(args, "overwrite", True) and not reuse:
            again = [w for w in writes if w in written_here]
            assert not again, f"{line}: writes into {again[0]}, which an earlier command " \
                "wrote, without --overwrite (refused: results are never overwritten)"
        written.update(writes)
        written_here.update(writes)


def _parse_gpu(gpu_check, argv, line):
    try:
        return gpu_check.parse_args(argv)
    except SystemExit as exc:
        raise AssertionError(f"{line}: the parser refuses it (exit {exc.code})") from None


def test_every_paste_block_is_run_or_marked():
    """The rule of the module docstring: markers only on paste blocks, known kinds, the
    setup block holds the first command, tested-by names a test that reads the doc."""
    assert len(PASTED) >= 30, "the docs' blocks were not found"
    for b in BLOCKS:
        if b.kind is None:
            continue
        assert b.lang in PASTE or b.kind == "file", \
            f"{b.name}: a recipe marker on a ```{b.lang} block"
        assert b.kind in KINDS, f"{b.name}: unknown recipe kind {b.kind!r} ({sorted(KINDS)})"
        if b.kind == "long":
            assert b.why, f"{b.name}: a long block says why (how long it takes)"
        if b.kind == "tested-by":
            test = ROOT / b.why
            assert test.is_file(), f"{b.name}: {b.why} is not there"
            assert Path(b.doc).name in test.read_text(), f"{b.name}: {b.why} does not read {b.doc}"
    for b in BLOCKS:
        first = next((s for s in b.text.splitlines() if s.strip()), "")
        assert b.lang in PASTE or not LOOKS_PASTED.match(first), \
            f"{b.name}: a ```{b.lang or '(none)'} block that begins like a recipe: {first!r}"
    setup = [b for b in BLOCKS if b.kind == "setup"]
    assert len(setup) == 1 and setup[0] is PASTED[0], "the setup block is the README's first"
    assert FIRST in setup[0].text


def test_every_shell_command_parses_and_reads_what_is_there():
    written: set[str] = set()
    per_doc: dict[str, set[str]] = {}
    for b in BLOCKS:
        if b.kind == "file":
            written.add(b.why)
        elif b.lang not in PASTE:
            continue
        elif b.shell:
            check_block_commands(b, written, per_doc.setdefault(b.doc, set()))
        elif b.kind in ("long", "window", "fragment"):
            compile(b.text, b.name, "exec")


def test_toml_blocks_parse():
    for b in BLOCKS:
        if b.lang == "toml":
            tomllib.loads(b.text)


def test_the_rule_catches_bad_blocks():
    """The checks fail where they should: a flag that does not exist, a bad value, a file
    that nobody wrote, an unknown command, the README's old write into out/small."""
    bad = ["taichi-dem deposit --scene small --no-such-flag",
           "taichi-dem deposit --precision f16",
           ".venv/bin/python apps/stress.py --state out/nowhere/final.npz",
           "ovito-render frame.png",
           ".venv/bin/python apps/deposit.py --resume out/paper",
           f"{FIRST}\n.venv/bin/python apps/deposit.py --scene small --dump-every 4000"]
    for text in bad:
        with pytest.raises(AssertionError):
            check_block_commands(Block("x.md", 1, "bash", text + "\n", "long", "x"), set())
    check_block_commands(Block("x.md", 1, "bash", "taichi-dem deposit --scene paper\n"
                               ".venv/bin/python apps/deposit.py --resume out/paper\n",
                               "long", "x"), set())


# --- running the blocks ------------------------------------------------------------------

def _env(folder: Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg",
            "PATH": f"{folder / '.venv' / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"}


def _run(folder: Path, block: Block, text: str | None = None, name: str | None = None):
    text = block.text if text is None else text
    name = name or f"block_{Path(block.doc).stem}_{block.line}"
    script = folder / (name + (".sh" if block.shell else ".py"))
    script.write_text(("set -euo pipefail\n" if block.shell else "") + text)
    argv = ["bash", script.name] if block.shell else [sys.executable, script.name]
    done = subprocess.run(argv, cwd=folder, env=_env(folder), capture_output=True, text=True,
                          timeout=TIMEOUT)
    assert done.returncode == 0, f"{block.name} failed ({done.returncode}):\n" \
        f"{done.stdout[-2000:]}\n{done.stderr[-3000:]}"
    return done


def _quoted_last_line(block: Block) -> str | None:
    """What the paragraph after a block says it prints ("It prints X as its last line")."""
    lines = (ROOT / block.doc).read_text().splitlines()
    after = lines[block.line + len(block.text.splitlines()) + 1:]  # past the closing fence
    while after and not after[0].strip():
        after = after[1:]
    paragraph = " ".join(after[:next((k for k, t in enumerate(after) if not t.strip()),
                                     len(after))])
    m = re.search(r"\bIt prints (\S+) as its last line", paragraph)
    return m.group(1) if m else None


@pytest.fixture(scope="session")
def clone(tmp_path_factory) -> Path:
    """A folder that looks like the clone after the README's first command: out/small."""
    folder = tmp_path_factory.mktemp("recipes")
    for entry in ROOT.iterdir():
        if entry.name not in {"out", ".venv", ".git"} and not entry.name.startswith("."):
            (folder / entry.name).symlink_to(entry)
    (folder / ".venv").symlink_to(Path(sys.prefix))
    for b in BLOCKS:
        if b.kind == "file":
            (folder / b.why).write_text(b.text)
    setup = next(b for b in BLOCKS if b.kind == "setup")
    _run(folder, Block(setup.doc, setup.line, "bash", FIRST + "\n", "setup", ""))
    assert (folder / "out" / "small" / "final.npz").is_file()
    return folder


RUN = [b for b in PASTED if b.kind is None]  # in the docs' order, which the runs keep
_DONE: set[str] = set()  # the blocks run in this session's clone


@pytest.mark.parametrize("block", RUN, ids=[b.name for b in RUN])
def test_block_runs_as_written(clone, block):
    if "ovito" in block.text:
        pytest.importorskip("ovito", reason="the ovito package is not installed")
    if "pyvista" in block.text:
        pytest.importorskip("pyvista", reason="the pyvista package is not installed")
    for earlier in RUN[:RUN.index(block)]:  # what it reads, when run alone (-k)
        if earlier.name not in _DONE:
            _run(clone, earlier)
            _DONE.add(earlier.name)
    done = _run(clone, block)
    _DONE.add(block.name)
    quoted = _quoted_last_line(block)
    if quoted is not None:  # the prose quotes its output: that must be today's
        last = done.stdout.strip().splitlines()[-1] if done.stdout.strip() else ""
        assert last == quoted, f"{block.name} prints {last!r}; the doc says {quoted!r}"
    for png in re.findall(r'"(out/[^"]+\.png)"', block.text):
        assert (clone / png).stat().st_size > 1000, f"{block.name}: {png} is empty"


# --- the pictures: true sizes, thin bonds, visible contacts ---------------------------------

R = np.array([0.01, 0.01, 0.005])  # m: a touching pair and a smaller disk apart
POS = np.array([[0.03, 0.02], [0.05, 0.02], [0.08, 0.03]])


def three_disks(folder: Path) -> None:
    from taichi_dem.trajectory import lammps_dump, vtk_xml
    from taichi_dem.trajectory.frame import Frame

    frame = Frame(step=0, time=0.0, box=np.array([0.1, 0.05]), ids=np.arange(1, 4),
                  types=np.array([1, 1, 2]), pos=POS, vel=np.zeros((3, 2)), omega=np.zeros(3),
                  radius=R, mass=np.full(3, 1e-3), force=np.zeros((3, 2)),
                  contact_i=np.array([0]), contact_j=np.array([1]),
                  contact_force=np.array([[-1.0, 0.0]]), fn=np.array([1.0]),
                  ft=np.array([0.0]), branch=np.array([[0.02, 0.0]]))
    folder.mkdir(parents=True)
    lammps_dump.write_frame(folder, frame)
    vtp = vtk_xml.write_frame(folder, frame)
    vtk_xml.write_collection(folder / "trajectory.pvd", [(0.0, vtp.name)])


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of each run of True."""
    idx = np.flatnonzero(mask)
    if not len(idx):
        return []
    cuts = np.flatnonzero(np.diff(idx) > 1)
    return list(zip(idx[np.r_[0, cuts + 1]], idx[np.r_[cuts, len(idx) - 1]], strict=True))


def measure(png: Path) -> dict[str, float]:
    """Pixel sizes of the three-disk picture: extents of the pair and the lone disk, the
    scale (pixels per m) from their centres, and the bond's pixels between the pair's
    centres (reddish: red above blue; the disks are blue, the background white)."""
    from PIL import Image

    img = np.asarray(Image.open(png).convert("RGB"), dtype=float) / 255.0
    dark = 1.0 - img.mean(axis=2)
    full = np.median(dark[dark > 0.05])
    ink = dark > 0.5 * full  # at least half covered by a disk or a bond
    cols = _runs(ink.any(axis=0))
    assert len(cols) == 2, f"{png}: {len(cols)} groups of columns, not the pair and the lone disk"
    (a0, a1), (b0, b1) = cols
    rows_a, rows_b = (_runs(ink[:, c0:c1 + 1].any(axis=1)) for c0, c1 in cols)
    assert len(rows_a) == 1 and len(rows_b) == 1, f"{png}: the disks are not one blob each"
    centre = lambda lo, hi: 0.5 * (lo + hi)  # noqa: E731
    d_px = np.hypot(centre(b0, b1) - centre(a0, a1),
                    centre(*rows_b[0]) - centre(*rows_a[0]))
    scale = d_px / np.hypot(*(POS[2] - POS[:2].mean(axis=0)))
    red = (img[:, :, 0] - img[:, :, 2]) > 0.05  # bond over a disk: +0.13 or more; disk <0
    x1, x2 = (centre(a0, a1) + s * 0.5 * (POS[1, 0] - POS[0, 0]) * scale for s in (-1, 1))
    between = red[:, int(x1) + 2:int(x2) - 1]
    widths = between.sum(axis=0)
    return {"scale": scale, "pair_w": a1 - a0 + 1, "pair_h": rows_a[0][1] - rows_a[0][0] + 1,
            "lone_w": b1 - b0 + 1, "lone_h": rows_b[0][1] - rows_b[0][0] + 1,
            "bond_cover": float(np.mean(widths > 0)), "bond_width": float(np.median(widths)),
            "red_near_lone": int(red[:, b0:b1 + 1].sum())}


def check_picture(png: Path) -> dict[str, float]:
    m = measure(png)
    s = m["scale"]
    for key, size in (("pair_w", 2 * (R[0] + R[1])), ("pair_h", 2 * R[0]),
                      ("lone_w", 2 * R[2]), ("lone_h", 2 * R[2])):
        assert abs(m[key] - size * s) <= 1.0, \
            f"{png}: {key} {m[key]} px, not 2R = {size * s:.1f} px: disks not at true size ({m})"
    assert m["bond_cover"] > 0.9, f"{png}: the contact does not show between the centres ({m})"
    assert 0 < m["bond_width"] < 2 * R[2] * s, f"{png}: bond as wide as a disk ({m})"
    assert m["red_near_lone"] == 0, f"{png}: a bond on the disk that touches nothing ({m})"
    return m


def test_the_docs_pictures_are_there_and_small():
    """The recipes' pictures of the small pile (README.md) are committed, referenced and a
    few tens of kB each."""
    text = (ROOT / "README.md").read_text()
    for name in ("ovito_small.png", "paraview_small.png", "three_disks_ovito.png",
                 "three_disks_pyvista.png"):
        assert f"](docs/img/{name})" in text, f"README.md does not show docs/img/{name}"
        assert 1_000 < (ROOT / "docs" / "img" / name).stat().st_size < 64_000, name
    for name in ("three_disks_ovito.png", "three_disks_pyvista.png"):  # the test's own frame
        check_picture(ROOT / "docs" / "img" / name)


def _recipe(word: str) -> Block:
    found = [b for b in PASTED if b.lang == "python" and b.doc == "README.md"
             and re.search(rf"^(from|import) {word}\b", b.text, re.M)]
    assert len(found) == 1, f"README.md has {len(found)} {word} recipes"
    return found[0]


@pytest.mark.parametrize("word,folder,png", [
    ("ovito", "out/small_frames/trajectory", "out/small_frames/ovito.png"),
    ("pyvista", "out/small_frames/trajectory", "out/small_frames/paraview.png")])
def test_picture_recipe_draws_true_sizes_and_thin_visible_bonds(tmp_path, word, folder, png):
    pytest.importorskip(word, reason=f"the {word} package is not installed")
    block = _recipe(word)
    text = block.text
    for old in (folder, png):
        assert text.count(f'"{old}') == 1, f"{block.name}: {old} not once in the recipe"
    three_disks(tmp_path / "tiny")
    text = text.replace(f'"{png}"', f'"{tmp_path / "tiny.png"}"')
    text = text.replace(f'"{folder}', f'"{tmp_path / "tiny"}')
    _run(tmp_path, block, text, name=f"three_disks_{word}")
    check_picture(tmp_path / "tiny.png")
