"""The same scene for LAMMPS: input deck and data file written from a SceneConfig and Disks.

``write_inputs(cfg, disks, steps, folder)`` writes ``in.bench`` and ``data.bench`` from the very
objects taichi_dem runs, so the two codes cannot drift apart; :func:`run` runs LAMMPS on them
and parses its log. Nothing here needs Taichi.

How taichi_dem's model (docs/MODEL.md, sections 2-5 and 8.15) maps onto LAMMPS's GRANULAR package:

- 2D disks with the mass and inertia of spheres: ``dimension 2``, ``atom_style sphere``
  (LAMMPS gives a sphere of diameter d the mass 4/3 pi (d/2)^3 rho in 2D too) and
  ``fix nve/sphere`` (velocity Verlet, taichi_dem's default integrator), ``fix enforce2d``.
  ``mass_model = "disc"``: a per-disk density giving rho pi R^2 h, and ``nve/sphere disc``.
- Pairs: ``pair_style gran/hooke/history k_n k_t gamma_n gamma_t mu 1 limit_damping``: the
  linear spring-dashpot, the Cundall-Strack spring with Coulomb limit and history, the normal
  force clamped at zero (taichi_dem's ``clamp_normal``). LAMMPS's dashpot is gamma m_eff v with
  one gamma (1/s) for every pair, taichi_dem's is 2 zeta sqrt(k m_eff): equal for one m_eff
  only. gamma is chosen for the most common pair (two disks of the most common radius: the
  16 mm disks of the paper); the other pairs get the effective damping ratio
  zeta sqrt(m_eff / m_eff,ref), listed by :func:`model_notes` (0.19 and 0.21 instead of 0.175
  for the paper's small-large and large-large pairs). It changes no cost.
  ``model(..., exact_damping=True)`` (the production export) makes the law exact per type
  pair instead: ``pair_style granular`` with one ``pair_coeff I J hooke k_n gamma_IJ damping
  mass_velocity tangential linear_history k_t x_t mu limit_damping`` per type pair, where
  gamma_IJ = 2 zeta_n sqrt(k_n / m_eff,IJ) and x_t = gamma_t / gamma_n (the granular style's
  tangential dashpot is x_t times the normal one: the same for every pair). The same linear
  law as ``gran/hooke/history``; a small-large collision and a large disk's floor bounce come
  out as taichi_dem's to 1e-8 (tests/test_bench_lammps.py).
- Walls (x = 0, x = W, y = 0): ``fix wall/gran``. LAMMPS 29Sep2021's ``hooke/history`` wall has
  no ``limit_damping`` (its normal force can pull at the end of a bounce), so the default is
  ``wall/gran granular hooke ... damping mass_velocity tangential linear_history ...
  limit_damping``, the same linear law with the clamp (``wall_style="hooke/history"`` writes
  the other). Wall m_eff = m_i, gamma for the most common disk, as for pairs; with
  ``exact_damping`` one pair of wall fixes per atom type (group ``type_T``, fixes
  ``floor_T`` and ``side_walls_T``), each with the gamma of its disks.
- Global damping -gamma_t m_i v_i: ``fix viscous`` (a force -gamma v, gamma in kg/s) with one
  atom type per radius and ``scale`` per type, so it is exact for every disk. The rotational
  drag -gamma_r I w (2e-5 1/s) has no fix in this LAMMPS version; it is left out (its effect
  over 1.5 s is a factor 1 - 3e-5 on spins).
- Physics switched off in ``[model]`` is switched off in the deck: no friction gives
  mu = mu_wall = 0, no wall friction mu_wall = 0, no tangential damping gamma_t = 0 (pairs and
  walls), no global damping no ``fix viscous``, no rotation ``fix nve`` (spins stay zero).
- Neighbour list: skin = numerics.skin * largest diameter with ``neigh_modify delay 0 every 1
  check yes``: rebuilt when a disk moved half the skin, as taichi_dem's table. One atom type
  per radius also makes LAMMPS's cutoffs R_i + R_j + skin per pair, as taichi_dem's.
- Domain: ``processors * 1 1`` splits the box along x only: a split along y would leave the
  upper rank with an empty box once the pile settles.
"""

from __future__ import annotations

import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import SceneConfig
from ..setup.scene import Disks, mass_and_inertia

WALL_STYLES = ("granular", "hooke/history")
MAX_TYPES = 16  # distinct radii mapped to their own atom type; more are binned


def lmp_path() -> str | None:
    """The LAMMPS executable (``$LMP`` or ``lmp`` on the PATH), or None."""
    exe = os.environ.get("LMP", "lmp")
    return shutil.which(exe)


def skip_reason() -> str | None:
    """Why LAMMPS runs are skipped here, or None if they can run."""
    if lmp_path() is None:
        return ("LAMMPS not found: no `lmp` on the PATH (set $LMP, or install Debian's "
                "`lammps` package); LAMMPS runs skipped")
    return None


@dataclass(frozen=True)
class LammpsModel:
    """The coefficients of the deck, derived from the scene (SI units)."""

    type_of: np.ndarray  # (N,) atom type of each disk, 1-based
    type_radius: np.ndarray  # (T,) radius of each type, m
    type_mass: np.ndarray  # (T,) mass of each type, kg
    ref_type: int  # the type whose pairs get taichi_dem's damping exactly
    k_n: float
    k_t: float
    gamma_n: float  # 1/s
    gamma_t: float
    mu: float
    k_wall: float
    gamma_wall: float
    gamma_wall_t: float
    mu_wall: float
    skin: float  # m
    notes: list[str] = field(default_factory=list)
    exact_damping: bool = False  # per type pair and per type on walls (pair_style granular)
    m_eff_type: np.ndarray | None = None  # (T, T) effective mass of each type pair, kg

    def pair_scale(self, a: int, b: int) -> float:
        """Factor on gamma_n, gamma_t for the 0-based type pair (a, b): 1 without
        ``exact_damping``, sqrt(m_eff,ref / m_eff,ab) with it (zeta exact for every pair)."""
        if not self.exact_damping:
            return 1.0
        r = self.ref_type - 1
        return math.sqrt(self.m_eff_type[r, r] / self.m_eff_type[a, b])

    def wall_scale(self, a: int) -> float:
        """Factor on the wall gammas for the 0-based type a (as :meth:`pair_scale`)."""
        if not self.exact_damping:
            return 1.0
        return math.sqrt(self.type_mass[self.ref_type - 1] / self.type_mass[a])


def model(cfg: SceneConfig, disks: Disks, exact_damping: bool = False) -> LammpsModel:
    """LAMMPS's coefficients for this scene (see the module docstring for the mapping).
    ``exact_damping``: taichi_dem's damping ratio for every type pair and wall (the export's
    deck); otherwise one gamma per pair style and wall fix (the benchmark's deck)."""
    m = cfg.material
    if cfg.run.integrator != "verlet":
        raise ValueError(f"run.integrator = {cfg.run.integrator!r}: LAMMPS's fix nve/sphere is "
                         f"velocity Verlet; only 'verlet' has a LAMMPS counterpart")
    # Not mapped yet: LAMMPS has both (pair granular: hertz/material with damping tsuji and
    # tangential mindlin, rolling sds), but its Tsuji dashpot and its rolling stiffness are
    # other formulas than ours (docs/MODEL.md, 3.7-3.8): a silent near-match would mislead.
    if m.law != "linear":
        raise ValueError(f"material.law = {m.law!r}: the LAMMPS export writes the linear law "
                         f"only (hertz_mindlin is not mapped to pair granular yet)")
    if cfg.packing.periodic_x:
        raise ValueError("packing.periodic_x: the LAMMPS export writes a walled box only "
                         "(periodic sides are not mapped to boundary p yet)")
    if m.rolling != "none":
        raise ValueError(f"material.rolling = {m.rolling!r}: the LAMMPS export has no rolling "
                         f"resistance yet (LAMMPS's rolling sds is another stiffness)")
    radius = np.asarray(disks.radius, dtype=np.float64)
    uniq, inverse, counts = np.unique(radius, return_inverse=True, return_counts=True)
    notes = []
    if len(uniq) > MAX_TYPES:
        edges = np.quantile(radius, np.linspace(0, 1, MAX_TYPES + 1))
        inverse = np.clip(np.searchsorted(edges, radius, side="right") - 1, 0, MAX_TYPES - 1)
        uniq = np.array([radius[inverse == t].max() for t in range(MAX_TYPES)])
        counts = np.bincount(inverse, minlength=MAX_TYPES)
        notes.append(f"{len(np.unique(radius))} distinct radii binned into {MAX_TYPES} atom "
                     f"types: global damping per type uses the type's mean mass"
                     + (", as do the dashpots" if exact_damping else ""))
    type_mass = np.array([float(np.mean(mass_and_inertia(radius[inverse == t], m)[0]))
                          for t in range(len(uniq))])
    ref = int(np.argmax(counts))
    m_ref = type_mass[ref]
    m_eff_ref = m_ref / 2.0
    gamma_n = 2.0 * m.zeta_n * math.sqrt(m.k_n / m_eff_ref)
    gamma_t = 2.0 * m.zeta_t * math.sqrt(m.k_t / m_eff_ref)
    gamma_w = 2.0 * m.zeta_n * math.sqrt(m.k_wall / m_ref)
    gamma_wt = 2.0 * m.zeta_t * math.sqrt(m.k_t / m_ref)
    d_max = 2.0 * float(radius.max())
    m_eff_type = type_mass[:, None] * type_mass[None, :] / (type_mass[:, None]
                                                            + type_mass[None, :])
    for a in range(len(uniq) if not exact_damping else 0):
        for b in range(a, len(uniq)):
            z = math.sqrt(m_eff_type[a, b] / m_eff_ref)
            if abs(z - 1.0) > 1e-12:
                notes.append(f"pairs R = {uniq[a] * 1e3:.4g} mm / {uniq[b] * 1e3:.4g} mm: "
                             f"LAMMPS damping ratio {m.zeta_n * z:.4g} normal, "
                             f"{m.zeta_t * z:.4g} tangential (taichi_dem {m.zeta_n:g}, "
                             f"{m.zeta_t:g})")
        z = math.sqrt(type_mass[a] / m_ref)
        if abs(z - 1.0) > 1e-12:
            notes.append(f"disk R = {uniq[a] * 1e3:.4g} mm on a wall: LAMMPS damping ratio "
                         f"{m.zeta_n * z:.4g} (taichi_dem {m.zeta_n:g})")
    sw = cfg.model  # physics switched off is set to zero here, exactly as taichi_dem drops it
    mu = m.mu if sw.friction else 0.0
    mu_wall = m.mu_wall if sw.friction and sw.wall_friction else 0.0
    if not (sw.friction and sw.tangential_damping):
        gamma_t = gamma_wt = 0.0
    if m.gamma_r > 0 and sw.global_damping and sw.rotation:
        notes.append(f"rotational global damping gamma_r = {m.gamma_r:g} 1/s left out (no "
                     f"rotational fix viscous in this LAMMPS)")
    return LammpsModel(
        type_of=inverse.astype(np.int64) + 1, type_radius=uniq, type_mass=type_mass,
        ref_type=ref + 1, k_n=m.k_n, k_t=m.k_t, gamma_n=gamma_n, gamma_t=gamma_t, mu=mu,
        k_wall=m.k_wall, gamma_wall=gamma_w, gamma_wall_t=gamma_wt, mu_wall=mu_wall,
        skin=cfg.numerics.skin * d_max, notes=notes, exact_damping=exact_damping,
        m_eff_type=m_eff_type)


def _g(x: float) -> str:
    return repr(float(x))


SIDE_WALLS_FIX, FLOOR_FIX = "side_walls", "floor"  # fix ids: their per-atom arrays are named so


def wall_fix_ids(lm: LammpsModel) -> tuple[list[str], list[str]]:
    """(floor fix ids, side-wall fix ids): one each, or one per atom type (``floor_T``) with
    ``exact_damping``. A disk is in one group, so it meets one floor fix and one side fix."""
    if not lm.exact_damping:
        return [FLOOR_FIX], [SIDE_WALLS_FIX]
    types = range(1, len(lm.type_radius) + 1)
    return [f"{FLOOR_FIX}_{t}" for t in types], [f"{SIDE_WALLS_FIX}_{t}" for t in types]


def setup_lines(cfg: SceneConfig, disks: Disks, data_file: str, newton: str = "on") -> list[str]:
    """Units, the 2D sphere atoms, boundaries, the x-only domain split and ``read_data``."""
    return [
        "units           si",
        "dimension       2",
        "atom_style      sphere",
        "boundary        f fm p",
        f"newton          {newton}",
        "comm_modify     vel yes",
        "processors      * 1 1",
        f"read_data       {data_file}",
    ]


def _wall_law(lm: LammpsModel, scale: float, wall_style: str, clamp: bool) -> str:
    """The ``fix wall/gran`` law with the wall gammas times ``scale``."""
    gamma_w, gamma_wt = lm.gamma_wall * scale, lm.gamma_wall_t * scale
    if wall_style == "granular":
        # This wall's tangential damping is a multiple of its normal one.
        if gamma_w == 0 and gamma_wt > 0:
            raise ValueError("material.zeta_n = 0 with zeta_t > 0: LAMMPS's granular wall "
                             "sets its tangential damping as a multiple of the normal one; "
                             "use wall_style='hooke/history'")
        ratio = gamma_wt / gamma_w if gamma_w > 0 else 0.0
        return (f"granular hooke {_g(lm.k_wall)} {_g(gamma_w)} damping mass_velocity "
                f"tangential linear_history {_g(lm.k_t)} {_g(ratio)} "
                f"{_g(lm.mu_wall)}" + (" limit_damping" if clamp else ""))
    # No limit_damping for this wall style in LAMMPS 29Sep2021: wall forces may pull.
    return (f"hooke/history {_g(lm.k_wall)} {_g(lm.k_t)} {_g(gamma_w)} "
            f"{_g(gamma_wt)} {_g(lm.mu_wall)} 1")


def law_lines(cfg: SceneConfig, disks: Disks, lm: LammpsModel, wall_style: str = "granular",
              wall_contacts: bool = False) -> list[str]:
    """The contact law, integrator, gravity, walls, global damping and ``enforce2d`` (the
    mapping in the module docstring). ``wall_contacts``: the walls keep a per-atom array of
    their force on each disk (``contacts`` keyword: column 1 the contact flag, 2-4 the force)."""
    if wall_style not in WALL_STYLES:
        raise ValueError(f"wall_style = {wall_style!r}: one of {', '.join(WALL_STYLES)}")
    m = cfg.material
    width = float(disks.box[0])
    gx, gy = cfg.run.gravity_vector
    g = math.hypot(gx, gy)
    limit = " limit_damping" if m.clamp_normal else ""
    if lm.exact_damping:
        # Granular's tangential dashpot is a multiple of its normal one, the same for all pairs.
        if lm.gamma_n == 0 and lm.gamma_t > 0:
            raise ValueError("material.zeta_n = 0 with zeta_t > 0: LAMMPS's pair_style "
                             "granular sets its tangential damping as a multiple of the "
                             "normal one; export with exact_damping=False")
        x_t = lm.gamma_t / lm.gamma_n if lm.gamma_n > 0 else 0.0
        pair = ["pair_style      granular"]
        for a in range(len(lm.type_radius)):
            for b in range(a, len(lm.type_radius)):
                pair.append(f"pair_coeff      {a + 1} {b + 1} hooke {_g(lm.k_n)} "
                            f"{_g(lm.gamma_n * lm.pair_scale(a, b))} tangential linear_history "
                            f"{_g(lm.k_t)} {_g(x_t)} {_g(lm.mu)} damping mass_velocity{limit}")
    else:
        pair = [f"pair_style      gran/hooke/history {_g(lm.k_n)} {_g(lm.k_t)} "
                f"{_g(lm.gamma_n)} {_g(lm.gamma_t)} {_g(lm.mu)} 1{limit}",
                "pair_coeff      * *"]
    lines = [
        "# Contact law (taichi_dem docs/MODEL.md, 3): linear spring-dashpot, Cundall-Strack "
        "history, f_n >= 0.",
        *pair,
        f"neighbor        {_g(lm.skin)} bin",
        "neigh_modify    delay 0 every 1 check yes",
        f"timestep        {_g(cfg.run.dt)}",
        "",
        # model.rotation = false: plain nve integrates no spins (omega stays 0, as ours).
        "fix             integrate all " + ("nve" if not cfg.model.rotation else
                                            "nve/sphere disc" if m.mass_model == "disc" else
                                            "nve/sphere"),
    ]
    if g > 0:
        lines.append(f"fix             gravity all gravity {_g(g)} vector {_g(gx / g)} "
                     f"{_g(gy / g)} 0.0")
    contacts = " contacts" if wall_contacts else ""
    floors, sides = wall_fix_ids(lm)
    for t, (floor, side) in enumerate(zip(floors, sides, strict=True)):
        group = "all"
        if lm.exact_damping:
            group = f"type_{t + 1}"
            lines.append(f"group           {group} type {t + 1}")
        law = _wall_law(lm, lm.wall_scale(t), wall_style, m.clamp_normal)
        lines += [
            f"fix             {side} {group} wall/gran {law} xplane 0.0 {_g(width)}{contacts}",
            f"fix             {floor} {group} wall/gran {law} yplane 0.0 NULL{contacts}",
        ]
    if m.gamma_t > 0 and cfg.model.global_damping:  # -gamma_t m_i v_i: gamma_t * m_type
        ref = lm.type_mass[0]
        scales = " ".join(f"scale {t + 1} {_g(lm.type_mass[t] / ref)}"
                          for t in range(len(lm.type_mass)))
        lines.append(f"fix             drag all viscous {_g(m.gamma_t * ref)} {scales}")
    lines.append("fix             plane all enforce2d")
    return lines


def deck_text(cfg: SceneConfig, disks: Disks, steps: int, data_file: str = "data.bench",
              dump_file: str | None = "final.dump", wall_style: str = "granular",
              newton: str = "on", thermo_every: int | None = None,
              lm: LammpsModel | None = None) -> str:
    """The LAMMPS input deck for ``steps`` steps of the scene (see the module docstring)."""
    if wall_style not in WALL_STYLES:
        raise ValueError(f"wall_style = {wall_style!r}: one of {', '.join(WALL_STYLES)}")
    lm = lm or model(cfg, disks)
    thermo_every = thermo_every or max(1, steps // 10)
    lines = [
        f"# taichi_dem benchmark: scene {cfg.name!r}, {disks.n} disks, {steps} steps.",
        "# Written by taichi_dem.interop.lammps_deck from the SceneConfig and Disks "
        "taichi_dem runs.",
        *setup_lines(cfg, disks, data_file, newton),
        "",
        *law_lines(cfg, disks, lm, wall_style),
        "",
        "compute         contacts all contact/atom",
        "compute         n_contacts all reduce sum c_contacts",
        "thermo_style    custom step atoms ke c_n_contacts",
        "thermo_modify   norm no",
        f"thermo          {thermo_every}",
        f"run             {steps}",
    ]
    if dump_file:
        lines.append(f"write_dump      all custom {dump_file} id type x y vx vy omegaz radius "
                     f"mass modify format float %.17g")
    return "\n".join(lines) + "\n"


def data_text_header(disks: Disks, n_types: int, name: str) -> str:
    w, h = disks.box
    z = 2.0 * float(np.max(disks.radius))
    return (f"LAMMPS data file: taichi_dem scene {name!r}, {disks.n} disks\n\n"
            f"{disks.n} atoms\n{n_types} atom types\n\n"
            f"0.0 {_g(w)} xlo xhi\n0.0 {_g(h)} ylo yhi\n{_g(-z)} {_g(z)} zlo zhi\n\n")


def write_data(path: str | Path, cfg: SceneConfig, disks: Disks,
               lm: LammpsModel | None = None) -> Path:
    """The data file: ``Atoms # sphere`` (id type diameter density x y z) and ``Velocities``
    (id vx vy vz wx wy wz), every value with 17 digits."""
    lm = lm or model(cfg, disks)
    m = cfg.material
    n = disks.n
    r = np.asarray(disks.radius, dtype=np.float64)
    if m.mass_model == "sphere":
        density = np.full(n, m.density)
    else:  # rho pi R^2 h given as the density of a sphere of the same mass
        density = m.density * 3.0 * m.thickness / (4.0 * r)
    ids = np.arange(1, n + 1)
    atoms = np.column_stack([ids, lm.type_of, 2.0 * r, density, disks.pos[:, 0],
                             disks.pos[:, 1], np.zeros(n)])
    vel = np.column_stack([ids, disks.vel[:, 0], disks.vel[:, 1], np.zeros(n), np.zeros(n),
                           np.zeros(n), disks.omega])
    path = Path(path)
    with path.open("w") as fh:
        fh.write(data_text_header(disks, len(lm.type_radius), cfg.name))
        fh.write("Atoms # sphere\n\n")
        np.savetxt(fh, atoms, fmt=["%d", "%d"] + ["%.17g"] * 5)
        fh.write("\nVelocities\n\n")
        np.savetxt(fh, vel, fmt=["%d"] + ["%.17g"] * 6)
    return path


def write_inputs(cfg: SceneConfig, disks: Disks, steps: int, folder: str | Path,
                 exact_damping: bool = False, **deck_options) -> tuple[Path, Path]:
    """Write ``in.bench`` and ``data.bench`` into ``folder``; returns their paths.
    ``exact_damping``: the export's law (see :func:`model`) instead of the benchmark's."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    lm = model(cfg, disks, exact_damping=exact_damping)
    data = write_data(folder / "data.bench", cfg, disks, lm)
    deck = folder / "in.bench"
    deck.write_text(deck_text(cfg, disks, steps, data_file=data.name, lm=lm, **deck_options))
    return deck, data
