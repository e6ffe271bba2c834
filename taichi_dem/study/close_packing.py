"""Random close packing (docs/GALLERY.md, "Random close packing"): equal spheres placed at
random in a box, no gravity, squeezed by a servo lid, then released to a low pressure and
left to come to rest; the packing fraction and the contacts of the core, away from the walls.

Frictionless spheres squeezed fast enough jam in the one random close packed state of the
rigid limit, phi ~ 0.64 with 6 contacts a sphere on the force-carrying backbone (isostatic:
3 equations a sphere, one unknown a contact, each contact shared by two spheres); compressed
slowly they order (Agnolin & Roux, Phys. Rev. E 76, 061302, 2007: phi_RCP ~ 0.639, z* ~ 6;
with mu = 0.3 phi ~ 0.593, z* ~ 4.5). So the lid first squeezes at a high force (the
squeeze: its speed while the spheres still flow is gain times that force); once it holds
that force the target drops tenfold (the release); once the lid pushes near that, it stops
where it is, and the packing, jammed, comes to rest in the box it closes, without the slow
creep that orders it (:func:`compress`). A slow servo alone (a lid held at the low force
from the start) crept on past phi = 0.644 without jamming, and a pile poured under gravity
never came to rest (kinetic energy 2e-9 J a sphere after 3 s): both measured here while
building this.

The core: the box shrunk by ``margin`` diameters at every wall and under the lid, where flat
walls layer the packing. Rattlers: removed iteratively, a sphere with fewer than 4 contacts
(d + 1, the least that holds a frictionless sphere) or, with friction, fewer than 2 (one
contact cannot hold it; two can, along their common line).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..analysis.structure import backbone, bulk_core
from ..config import SceneConfig, preset
from ..core.errors import SimulationError
from ..core.walls import WALL_TOP

CHECK_EVERY = 1_000  # steps between the lid's checks
REST_EVERY = 10_000  # steps between the rest tests of the release
JAMMED = 0.02  # of the hold force: a lid pushing less at rest left an unjammed packing
RESQUEEZE_SPEED = 0.01  # m/s: the lid's speed cap when it squeezes again


@dataclass(frozen=True)
class ClosePacking:
    """The test's settings: ``n_side`` x ``n_side`` x ``n_layers`` lattice pitches of
    spheres of ``diameter`` (m) placed at random, friction ``mu`` (spheres; the walls are
    smooth), the lid's ``squeeze_force`` and ``hold_force`` (N), its ``gain`` (m/s per N), a
    drag ``drag`` (1/s) on every sphere, and the rest test: kinetic energy below
    ``rest_ke`` J a sphere and the lid within 1 % of its hold force."""

    n_side: int = 12
    n_layers: int = 28  # settles about as tall as wide: a core of ~900 spheres
    mu: float = 0.0
    seed: int = 0
    diameter: float = 0.016
    pitch_factor: float = 1.3  # the random placement's volume fraction, 0.24
    squeeze_force: float = 5_000.0  # N: p d / k_n = 1.3e-4, still the rigid limit
    hold_force: float = 500.0  # N: p d / k_n = 1.3e-5
    # the packing's stiffness under the lid is ~ k_n W^2 / (d H), 1e8 N/m: the loop's time
    # constant 1 / (K gain), 0.5 ms, is ten controller updates (every 10 steps)
    gain: float = 2.0e-5
    drag: float = 20.0  # 1/s, on motion and spin: removes the squeeze's energy in tenths of a s
    margin: float = 3.0  # mean diameters
    rest_ke: float = 1.0e-14  # J a sphere: v ~ 3e-6 m/s, far below the overlaps' ~1e-7 m / ms
    squeeze_ke: float = 1.0e-9  # J a sphere: the squeeze holds its force at rest, jammed
    max_steps: int = 1_500_000

    @property
    def min_contacts(self) -> int:
        return 2 if self.mu > 0 else 4


def scene(c: ClosePacking) -> SceneConfig:
    """The scene: the small preset's material (k_n = 1e7 N/m, e = 0.57), equal spheres at
    random, no gravity, smooth walls, a servo lid just above the placement."""
    friction = c.mu > 0
    top = (c.n_layers + 0.5) * c.pitch_factor * c.diameter
    return preset("small").replace(
        name="close_packing",
        packing={"dim": 3, "n_columns": c.n_side, "n_depth": c.n_side, "n_rows": c.n_layers,
                 "sizes": "uniform", "d_min": c.diameter, "d_max": c.diameter,
                 "placement": "random", "pitch_factor": c.pitch_factor,
                 "max_initial_speed": 1.0},
        # the drag on the spins too: with friction, spins the drag did not reach fed the
        # spheres' motion through their contacts (3e-14 J a sphere for 1.1 million steps)
        material={"mu": c.mu, "mu_wall": 0.0, "gamma_t": c.drag, "gamma_r": c.drag},
        model={"friction": friction, "wall_friction": False, "rotation": friction},
        numerics={"contact_slots": 26, "steps_per_call": 10},
        run={"gravity": 0.0, "seed": c.seed, "steps": c.max_steps, "settle_ke": 0.0},
        walls=[{"wall": "top", "motion": "servo", "position": top,
                "target_force": c.squeeze_force, "gain": c.gain, "max_speed": 1.0}])


def compress(sim, c: ClosePacking, log=print) -> dict:
    """Squeeze, release, stop, come to rest (module docstring), as often as it takes to
    leave the packing jammed. The lid squeezes until it holds the squeeze force with the
    spheres at rest (their kinetic energy, spins' included, below ``squeeze_ke``; five
    checks running), is released to the hold
    force until it pushes within 5 % of that, then stops where it is, and the spheres come
    to rest in the box it closes. If the lid's push then fades below ``JAMMED`` of the hold
    force, the packing was not jammed: the lid squeezes again from there. (Held at the
    squeeze force while the spheres still moved, one of the first two placements lost its push at
    rest: that force was the flow's.) A lid left servoing instead keeps pushing the packing
    by a little, and the packing crept on under it (frictionless: 5e-8 J a sphere and the
    lid 1 - 2 % below its target 170,000 steps after the release; frictional: slips, 1e-12
    - 2e-10 J a sphere). Returns the steps of the last squeeze, stop and rest, the squeezes
    it took and the lid's force at rest. Raises SimulationError if ``max_steps`` pass
    first."""
    lid = sim.wall("top")
    phase, held, squeezes = "squeeze", 0, 1
    released = stopped = None
    while sim.step < c.max_steps:
        sim.advance(CHECK_EVERY)
        if phase == "squeeze":
            # held, and still: a force the flow still makes would fade once the lid stops
            held = held + 1 if (lid.force > 0.9 * c.squeeze_force and
                                sim.kinetic_energy() / sim.n < c.squeeze_ke) else 0
            if held >= 5:
                phase, released = "release", sim.step
                lid.servo(c.hold_force)
                log(f"step {sim.step}: the lid holds {lid.force:.4g} N at z = "
                    f"{lid.position:.5f} m; released to {c.hold_force:g} N")
            continue
        if (sim.step - released) % REST_EVERY:
            continue
        ke = sim.kinetic_energy() / sim.n
        log(f"step {sim.step}: kinetic energy {ke:.3e} J a sphere, lid {lid.force:.5g} N")
        if phase == "release" and abs(lid.force / c.hold_force - 1.0) < 0.05:
            phase, stopped = "rest", sim.step
            lid.stop()
            log(f"step {sim.step}: the lid stops at z = {lid.position:.5f} m")
        elif phase == "rest" and ke < c.rest_ke:
            if lid.force > JAMMED * c.hold_force:
                return {"squeezed_at": released, "stopped_at": stopped, "rest_at": sim.step,
                        "squeezes": squeezes, "lid_force": lid.force}
            log(f"step {sim.step}: at rest the lid pushes {lid.force:.3g} N: not jammed; "
                "squeezing again")
            phase, held, squeezes = "squeeze", 0, squeezes + 1
            # the lid touches the packing: no approach at full speed, which it takes while
            # it pushes nothing (a 1 m/s blow)
            lid.servo(c.squeeze_force, max_speed=RESQUEEZE_SPEED)
    raise SimulationError(f"close packing: not at rest after {c.max_steps} steps (the lid "
                          f"{phase}s, {lid.force:.4g} N; {squeezes} squeezes)")


def measure(state, c: ClosePacking) -> dict:
    """The core's packing fraction, contacts a non-rattler, rattler share and contact
    histogram; Maxwell's count on the backbone; the lid's pressure at rest and its
    rigid-limit number p d / k_n."""
    d = c.diameter
    core = bulk_core(state, c.margin * d, c.min_contacts)
    n = int(len(state["radius"]))
    wall_i = np.asarray(state["wall_contact_i"], dtype=np.int64)
    alive, live = backbone(n, np.asarray(state["contact_i"], dtype=np.int64),
                           np.asarray(state["contact_j"], dtype=np.int64), wall_i,
                           c.min_contacts)
    # Maxwell's count on the whole backbone: its contacts, walls' included, against 3 per
    # sphere (a frictionless packing in the rigid limit is isostatic: exactly 3 N, plus one
    # for the lid's own freedom)
    contacts = int(live.sum()) + int(alive[wall_i].sum())
    box = np.asarray(state["box"], dtype=float)
    wall_force = np.asarray(state["wall_force"], dtype=float)
    lid_force = -float(wall_force[np.asarray(state["wall_id"]) == WALL_TOP, 2].sum())
    pressure = lid_force / float(box[0] * box[1])
    k_n = scene(c).material.k_n
    return {"fraction": core.fraction, "contacts": core.contacts, "rattlers": core.rattlers,
            "n_core": core.n, "n": n, "histogram": list(core.histogram),
            "backbone": int(alive.sum()), "backbone_contacts": contacts,
            "maxwell_excess": (contacts / (3.0 * int(alive.sum())) - 1.0 if alive.any()
                               else float("nan")),
            "core_bounds": [list(b) for b in core.bounds], "pressure": pressure,
            "rigidity": pressure * d / k_n, "min_contacts": c.min_contacts}


def ensemble(runs: list[dict]) -> dict:
    """Mean and sample standard deviation (0 for one run) of the fraction and the contacts."""
    out = {"seeds": [r["seed"] for r in runs]}
    for key in ("fraction", "contacts", "rattlers"):
        v = np.array([r[key] for r in runs], dtype=float)
        out[key] = float(v.mean())
        out[f"{key}_sd"] = float(v.std(ddof=1)) if len(v) > 1 else 0.0
    return out


def settings(c: ClosePacking) -> dict:
    return {**asdict(c), "min_contacts": c.min_contacts,
            "placement_fraction": math.pi / 6.0 / c.pitch_factor ** 3}
