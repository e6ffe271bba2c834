"""Whether a refactor left the compiled kernels as they were: the optimised LLVM IR of every
kernel of a short run, in this tree and at a base revision, compared up to the names LLVM
numbers its values and labels (docs/PERFORMANCE.md, "The levers").

    python -m taichi_dem.bench.same_code --base 3d9258f                  # small, serial
    python -m taichi_dem.bench.same_code --base 3d9258f --mode team --scene paper

The same machine code runs at the same speed: where timings on a loaded 2-core VM vary by
30-70 % between rounds, this answers "is the step as fast as before?" exactly for the code
paths the run compiles (a scene's compiled-in switches pick them). It says nothing about a
change that is meant to alter the code: time that one. Each tree compiles in a fresh process
with no kernel cache (``TI_OFFLINE_CACHE=0``), about 20 s a tree. Exit 0: every kernel the
same; 1: a kernel differs (named, with its first differing line); 2: bad input.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
IR_FILES = "taichi_kernel_cpu_llvm_ir_optimized_*.ll"

# A kernel's run: the scene, the mode, ten steps (every kernel of a run is compiled by then)
_RUN = """
import sys
sys.path.insert(0, {tree!r})
from taichi_dem import config
from taichi_dem.engine.backend import runtime
from taichi_dem.engine.simulation import Simulation
rt = runtime.init("cpu", "f64", threads=2)
cfg = config.load_scene({scene!r}).replace(numerics={{"mode": {mode!r}}})
Simulation(cfg, rt).advance(10)
"""

_NAMES = re.compile(r"([%.A-Za-z_-])[0-9]+")  # a digit run that ends a value's or label's name
_HASHES = re.compile(r"[0-9a-f]{12,}")  # the kernels' hashed names
_META = re.compile(r"([!#])[0-9]+")  # metadata and attribute group numbers


def normalised(ir: str) -> list[str]:
    """The lines of an LLVM IR module with its numbered names made alike (``%getch.i878`` and
    ``%getch.i884``, ``loopexit3409`` and ``loopexit3415``, ``!12`` and ``!14``), its
    constants and instructions kept (``i64 208556`` stays)."""
    out = []
    for line in ir.splitlines():
        line = _HASHES.sub("", line)
        line = _NAMES.sub(r"\1N", _NAMES.sub(r"\1N", line))  # twice: "a1.b2" has two runs
        out.append(_META.sub(r"\1N", line))
    return out


def compare(base: list[str], new: list[str]) -> list[str]:
    """What differs between two runs' kernels (each a list of IR texts, in compile order):
    a line per differing kernel, empty when all are the same."""
    if len(base) != len(new):
        return [f"{len(base)} kernels at the base, {len(new)} here"]
    diffs = []
    for k, (a, b) in enumerate(zip(base, new, strict=True)):
        la, lb = normalised(a), normalised(b)
        if la != lb:
            first = next((i for i, (x, y) in enumerate(zip(la, lb, strict=False)) if x != y),
                         min(len(la), len(lb)))
            diffs.append(f"kernel {k}: line {first + 1} differs "
                         f"({len(la)} against {len(lb)} lines)")
    return diffs


def kernels_of(tree: Path, scene: str, mode: str) -> list[str]:
    """The optimised IR of every kernel of the run, compiled in ``tree`` in a fresh process."""
    with tempfile.TemporaryDirectory(prefix="same_code_") as work:
        env = {**os.environ, "TI_OFFLINE_CACHE": "0", "TI_PRINT_KERNEL_LLVM_IR_OPTIMIZED": "1"}
        code = _RUN.format(tree=str(tree), scene=scene, mode=mode)
        done = subprocess.run([sys.executable, "-c", code], cwd=work, env=env,
                              capture_output=True, text=True)
        if done.returncode:
            raise RuntimeError(f"the run in {tree} failed:\n{done.stderr[-2000:]}")
        files = sorted(Path(work).glob(IR_FILES))
        return [f.read_text() for f in files]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m taichi_dem.bench.same_code",
                                     description=__doc__.split("\n\n")[0])
    parser.add_argument("--base", required=True, help="the revision to compare with (git)")
    parser.add_argument("--scene", default="small", help="preset or scene file (small)")
    parser.add_argument("--mode", default="serial", choices=("serial", "team", "parallel"))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="same_code_base_") as base_tree:
        got = subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", base_tree,
                              args.base], capture_output=True, text=True)
        if got.returncode:
            print(f"error: --base {args.base!r}: {got.stderr.strip()}", file=sys.stderr)
            return 2
        try:
            base = kernels_of(Path(base_tree), args.scene, args.mode)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", base_tree],
                           capture_output=True)
    new = kernels_of(ROOT, args.scene, args.mode)
    diffs = compare(base, new)
    for d in diffs:
        print(d)
    print(f"{args.scene}, {args.mode}: {len(new)} kernels, "
          + ("all the same as at " + args.base if not diffs else f"{len(diffs)} differ"))
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
