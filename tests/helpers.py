"""Small scenes built directly from arrays, for the physics tests."""

import contextlib
import os

import numpy as np

from taichi_dem import config
from taichi_dem.setup.scene import Disks


def scene(material=None, run=None, numerics=None, packing=None):
    """A custom scene: no gravity, no global damping unless given."""
    cfg = config.SceneConfig(name="test")
    return cfg.replace(
        material={"gamma_t": 0.0, "gamma_r": 0.0, **(material or {})},
        run={"gravity": 0.0, **(run or {})},
        numerics=numerics or {},
        packing=packing or {},
    )


def disks(pos, vel=None, radius=0.008, omega=None, box=(1.0, 1.0)):
    pos = np.asarray(pos, dtype=np.float64)
    n = len(pos)
    vel = np.zeros((n, 2)) if vel is None else np.asarray(vel, dtype=np.float64)
    radius = np.broadcast_to(np.asarray(radius, dtype=np.float64), (n,)).copy()
    omega = np.zeros(n) if omega is None else np.asarray(omega, dtype=np.float64)
    return Disks(pos, vel, omega, radius, box)


def in_contact_pair(sim) -> bool:
    p = sim.state.pos.to_numpy()
    r = sim.props.radius.to_numpy()
    return bool(np.linalg.norm(p[1] - p[0]) < r[0] + r[1])


@contextlib.contextmanager
def production_compile():
    """``ti.init`` inside this compiles as production runs do (Taichi's advanced IR
    optimisation on: tests/conftest.py turns it off for speed), for the bit-exact tests."""
    key, old = "TI_ADVANCED_OPTIMIZATION", os.environ.get("TI_ADVANCED_OPTIMIZATION")
    os.environ[key] = "1"
    try:
        yield
    finally:
        if old is None:
            os.environ.pop(key, None)
        else:
            os.environ[key] = old
