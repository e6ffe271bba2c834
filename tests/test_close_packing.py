"""Random close packing of frictionless spheres (taichi_dem.study.close_packing;
docs/GALLERY.md, "Random close packing").

432 equal frictionless spheres (6 x 6 x 12 pitches) placed at random, squeezed by the servo
lid, released to p d / k_n = 5e-5 and left to come to rest. Against the rigid-limit theory of
frictionless packings (Roux, Phys. Rev. E 61, 6802, 2000; O'Hern et al., Phys. Rev. E 68,
011306, 2003): the force-carrying backbone is isostatic, its contacts (walls' included)
number 3 per sphere; at a finite pressure a few more, z - 6 ~ 7.7 (phi - phi_J)^(1/2) with
phi - phi_J ~ p d / k_n, so within 2 % here (measured +1.0 %); never fewer (an under-counted
packing is a mechanism, not at rest). The core's packing fraction, 2 diameters from every
wall, lies at random close packing, 0.64, within 0.02 (a core of ~50 spheres; the gallery's
4,032-sphere runs give the figure to 0.01).
"""

from __future__ import annotations

import pytest

from taichi_dem.engine.simulation import Simulation
from taichi_dem.study import close_packing as cp


def test_frictionless_spheres_jam_isostatic_at_random_close_packing(rt):
    c = cp.ClosePacking(n_side=6, n_layers=12, margin=2.0, rest_ke=1e-13, max_steps=400_000)
    sim = Simulation(cp.scene(c), rt)
    steps = cp.compress(sim, c, log=lambda _: None)
    m = cp.measure(sim.snapshot(), c)
    print(steps, {k: v for k, v in m.items() if k != "core_bounds"})
    assert 0.0 <= m["maxwell_excess"] <= 0.02
    assert m["fraction"] == pytest.approx(0.64, abs=0.02)
    assert m["rigidity"] < 1e-4  # the rigid limit the theory is of


@pytest.mark.parametrize("argv", [["--mu", "-0.1"], ["--n-side", "3"], ["--seeds", "0,0"],
                                  ["--mu", "0", "--mu", "0"], ["--margin", "-1"]])
def test_bad_close_packing_options_are_one_line_and_exit_2(tmp_path, capsys, argv):
    from taichi_dem.cli import main

    try:
        code = main.main(["close-packing", "--out", str(tmp_path / "o"), "-q", *argv])
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1, err
    assert ("close-packing" in err) or ("--seeds" in err), err
    assert not (tmp_path / "o" / "close_packing.json").exists()
