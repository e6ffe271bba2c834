"""Tiny scenes and app runners shared by the tests/test_reliability_*.py files (and a check
that the tiny scene is what they assume)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
APP = ROOT / "apps" / "deposit.py"

# 36 soft disks: dt_crit is 10x the paper's, so a few thousand steps land the pile and make
# sticking and sliding contacts (friction and tangential history matter).
SOFT = """preset = "small"
name = "soft"

[material]
k_n = 1e5
k_t = 6.6e4
k_wall = 1e5

[packing]
n_columns = 6
n_rows = 6

[run]
dt = 5e-5
steps = {steps}
frames = {frames}
{run_extra}

[numerics]
check_every = {check_every}
"""


def write_scene(folder: Path, steps: int = 12_000, frames: int = 4, name: str = "soft.toml",
                run_extra: str = "", check_every: int = 500) -> Path:
    path = Path(folder) / name
    path.write_text(SOFT.format(steps=steps, frames=frames, run_extra=run_extra,
                                check_every=check_every))
    return path


def app_cmd(*args) -> list[str]:
    return [sys.executable, str(APP), *map(str, args), "--no-progress"]


def run_app(*args, timeout: float = 240) -> subprocess.CompletedProcess:
    return subprocess.run(app_cmd(*args), capture_output=True, text=True, timeout=timeout)


def test_the_soft_scene_is_stable_and_tiny(tmp_path):
    """The scene the other reliability tests run: valid, 36 disks, well below dt_crit."""
    from taichi_dem import config
    from taichi_dem.runs.deposition import Options, preflight
    from taichi_dem.setup.scene import mass_and_inertia
    from taichi_dem.setup.stability import critical_step

    cfg = config.load_toml(write_scene(tmp_path))
    disks = preflight(cfg, Options())
    limit = critical_step(cfg.material, mass_and_inertia(disks.radius, cfg.material)[0])
    assert disks.n == 36 and 0.2 < cfg.run.dt / limit.dt_crit < 0.5
