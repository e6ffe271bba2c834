"""The four scripts of docs/API.md, run exactly as the doc shows them: each ```python block
is written to a file in a fresh folder and run there in a subprocess (Taichi's CPU backend;
the suite's compile settings are inherited), its outputs under out/. Each printed number is
checked against the physics the doc states under the script, and the doc's quote of the
script's last printed line must be that line, verbatim:

1. a pile at rest between frictionless walls stands on its floor: floor force = m g (1 %);
2. a servoed lid at rest pushes with its target, and the floor carries lid + weight (1 %);
3. a pour puts all its disks in play (exactly 100), and the walls carry their weight (1 %);
4. turning gravity: each leg's momentum change is M g t up to velocity Verlet's half-step
   lag, whose largest relative size (a quarter turn over 1000 steps) is sqrt(2)/2000 (1 %).
"""

import math
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "API.md"


def scripts() -> list[str]:
    """The blocks marked as this file's (tests/test_doc_recipes.py: the rule for every block);
    docs/API.md's other python block is a two-line fragment."""
    return re.findall(r"^<!-- recipe: tested-by tests/test_api_docs.py -->\n```python\n(.*?)^```$",
                      DOC.read_text(), re.S | re.M)


def _run(tmp_path: Path, k: int) -> str:
    path = tmp_path / f"script_{k + 1}.py"
    path.write_text(scripts()[k])
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, path.name], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    _quoted_in_the_doc(done.stdout.strip().splitlines()[-1])
    return done.stdout


def _quoted_in_the_doc(line: str) -> None:
    """The doc quotes each script's last printed line ("printed here: `...`"): it must be
    what the script prints now, verbatim (line breaks aside), so a stale quote fails."""
    flat = " ".join(DOC.read_text().split())
    assert f"printed here: `{' '.join(line.split())}`" in flat, \
        f"docs/API.md does not quote the script's output {line!r}: update its 'printed here'"


def _number(out: str, label: str) -> float:
    m = re.search(re.escape(label) + r"\s*([-+0-9.e]+)", out)
    assert m, f"{label!r} not in the script's output:\n{out}"
    return float(m.group(1))


def test_the_doc_has_the_four_scripts_short():
    found = scripts()
    assert len(found) == 4
    for text in found:
        assert 10 <= len(text.strip().splitlines()) <= 30


def test_script_1_pile_from_arrays_stands_on_its_floor(tmp_path):
    out = _run(tmp_path, 0)
    assert _number(out, "floor force / weight =") == pytest.approx(1.0, abs=0.01)
    names = sorted(p.name for p in (tmp_path / "out" / "pile").iterdir())
    assert names == ["dump.contacts.0000040000.txt", "dump.particles.0000040000.txt",
                     "frame.0000040000.vtp", "trajectory.pvd"]


def test_script_2_piston_holds_its_target_and_the_floor_carries_the_rest(tmp_path):
    out = _run(tmp_path, 1)
    assert _number(out, "lid force / target =") == pytest.approx(1.0, abs=0.01)
    assert _number(out, "(floor - lid) / weight =") == pytest.approx(1.0, abs=0.01)


def test_script_3_pour_puts_every_disk_in_play_and_the_walls_carry_them(tmp_path):
    out = _run(tmp_path, 2)
    assert re.search(r"^100 disks in play", out, re.M), out
    assert _number(out, "upward force / weight =") == pytest.approx(1.0, abs=0.01)


def test_script_4_momentum_follows_gravity_round(tmp_path):
    out = _run(tmp_path, 3)
    lag = math.sqrt(2.0) / (2 * 1000)  # a quarter turn, half a step of 1000
    assert _number(out, "worst relative error") == pytest.approx(lag, rel=0.01)
