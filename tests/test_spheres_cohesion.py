"""Cohesion sjkr between spheres (docs/MODEL.md 3.10 and 9): the pull is k_c times the area
pi a^2 of the circle two spheres (or a sphere and a wall) share, LIGGGHTS's formula, a^2 =
R delta - delta^2 / 4 for a pair of equal spheres, 2 R delta - delta^2 on a wall. Under
Hertz-Mindlin (the law LIGGGHTS derived sjkr for) the resting overlaps and the pull-off forces
of a pair and of a sphere on the floor against NumPy's root and maximum of
pi k_c a^2 - (4/3) E* sqrt(R*) delta^(3/2): the rests to 1e-6, the pull-offs within 1 %, as
in 2D (tests/test_cohesion_sjkr.py). Under the linear law the area's pull grows as delta, as
the spring does: it softens a contact but holds nothing unless pi k_c R > k_n, so the test
is Hertz's."""

import math

import numpy as np
import pytest

from taichi_dem.engine.simulation import Simulation
from taichi_dem.setup.scene import disks_from_arrays

from .helpers import pull_until_open, rest_and_pull_off, scene

R_PAIR, R_WALL = 0.008, 0.009
K_C = 5.0e7  # N/m^2: a pair rests 1e-3 of its radius deep; pull-off ~100 sphere weights
HERTZ = {"law": "hertz_mindlin", "youngs_modulus": 1.0e10, "poisson_ratio": 0.3,
         "restitution": 0.5}
E_STAR = HERTZ["youngs_modulus"] / (2.0 * (1.0 - HERTZ["poisson_ratio"] ** 2))


def reference():
    out = {}
    for key, area, r_star in (("pair", lambda d: math.pi * (R_PAIR * d - d**2 / 4), R_PAIR / 2),
                              ("wall", lambda d: math.pi * (2 * R_WALL * d - d**2), R_WALL)):
        def net(d, area=area, r_star=r_star):  # > 0: it pulls
            return K_C * area(d) - 4.0 / 3.0 * E_STAR * math.sqrt(r_star) * d**1.5

        out[key + "_rest"], out[key + "_pull_off"] = rest_and_pull_off(net)
    return out


def test_spheres_rest_and_let_go_where_numpy_says(rt):
    ref = reference()
    cfg = scene(material={**HERTZ, "cohesion": {"model": "sjkr", "energy_density": K_C}},
                packing={"dim": 3, "n_columns": 1, "n_rows": 1},
                numerics={"mode": "serial", "contact_slots": 8})
    pos = [[0.1 - R_PAIR, 0.1, 0.1], [0.1 + R_PAIR, 0.1, 0.1], [0.05, 0.05, R_WALL]]
    d = disks_from_arrays(np.array(pos), np.array([R_PAIR, R_PAIR, R_WALL]), (0.2, 0.2, 0.2))
    sim = Simulation(cfg, rt, d)
    sim.set_external_force([0, 1, 2], [[1e-3, 0, 0], [-1e-3, 0, 0], [0, 0, -1e-3]])
    sim.advance(2000)
    sim.clear_external_forces()
    sim.advance(4000)
    v = sim.state_view()
    pair_rest = 2 * R_PAIR - (v.pos[1, 0] - v.pos[0, 0])
    wall_rest = R_WALL - v.pos[2, 2]
    f_pair, f_wall = ref["pair_pull_off"], ref["wall_pull_off"]
    # near the top 0.1 % of the pull-off force every 100 steps: a contact past its largest
    # pull takes a few hundred steps to open, which the measured force overshoots by about
    # one ramp step's worth
    pair_open, wall_open = pull_until_open(
        sim, [*np.arange(0.01, 0.9, 0.01), *np.arange(0.9, 1.2, 0.001)], f_pair, f_wall,
        R_PAIR, R_WALL)
    opened = {"pair": pair_open, "wall": wall_open}
    print(f"rest: pair {pair_rest:.6e} m ({pair_rest / ref['pair_rest'] - 1:+.1e}), wall "
          f"{wall_rest:.6e} m ({wall_rest / ref['wall_rest'] - 1:+.1e}); pull-off: pair "
          f"{opened['pair']} N of {f_pair:.5g}, wall {opened['wall']} N of {f_wall:.5g}")
    assert pair_rest == pytest.approx(ref["pair_rest"], rel=1e-6)
    assert wall_rest == pytest.approx(ref["wall_rest"], rel=1e-6)
    assert opened["pair"] == pytest.approx(f_pair, rel=0.01)
    assert opened["wall"] == pytest.approx(f_wall, rel=0.01)
