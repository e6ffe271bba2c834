"""Every number README.md and docs/ quote from a run, regenerated (issue 27, item 8).

    python -m taichi_dem.study.docs_numbers --check              # cheap runs; exit 1 if stale
    python -m taichi_dem.study.docs_numbers --write              # rewrite the stale quotes
    python -m taichi_dem.study.docs_numbers --check --expensive  # + the paper run, ensembles
    python -m taichi_dem.study.docs_numbers --write --expensive  # + docs/numbers_expensive.md
    python -m taichi_dem.study.docs_numbers --check --expensive --ensembles small8

A quote is a phrase of a doc with the numbers in it as regex groups (:data:`QUOTES`): the
file, the phrase (a space in it matches any run of whitespace, line breaks included, so a
reflowed paragraph still matches), the keys of the numbers and how each is printed. The
phrase must occur exactly once in its file: a quote that lost its phrase is reported, not
skipped. Each key names a *source* (the run that gives it, before the dot) and a value of
that run's results. The cheap sources (``small``: the README's first command, one deposition
of the ``small`` preset, 120,000 steps, seed 0, serial, compiled as production runs are;
``lattice`` and ``tails``: the NumPy checks of docs/MODELS.md) run in the suite
(tests/test_docs_numbers.py). The expensive one (``paper``: the paper scene, 300,000 steps,
seed 0, serial, the README's reference run) runs with ``--expensive``, with the
ensembles of docs/MODELS.md (``small8``, ``paper8``: 8 DEM seeds against 10 of each lattice
model, the doc's own commands run as subprocesses into ``--runs``; every row of the
ensemble's main table, regenerated from compare's comparison.json, must stand in the doc
verbatim, and ``--write`` lists the rows that moved instead of
rewriting them, since the prose beside each table reads it); ``--write --expensive`` writes
all of it to docs/numbers_expensive.md. Timings (speed, benchmarks) are never regenerated here:
the docs give them as measured, with date and machine.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
EXPENSIVE_TABLE = "docs/numbers_expensive.md"
CHEAP = ("small", "lattice", "tails", "restitution", "sizes", "scenes")
EXPENSIVE = ("paper", "janssen", "spheres", "periodic3d", "piston", "biaxial", "lammps3d")
SMALL_STEPS = 120_000
NUM = r"([+-]?\d[\d,]*(?:\.\d+)?(?:e[+-]?\d+)?)"  # one quoted number, the regex group


def fixed(digits: int) -> Callable[[float], str]:
    return lambda v: f"{v:.{digits}f}"


def signed(digits: int) -> Callable[[float], str]:
    return lambda v: f"{v:+.{digits}f}"


def sci1(v: float) -> str:
    """2.1e-3, -1.2e-2: one decimal, the exponent unpadded."""
    m, e = f"{v:.1e}".split("e")
    return f"{m}e{int(e)}"


def percent(digits: int, sign: bool = False) -> Callable[[float], str]:
    """A fraction printed as a percentage: 0.0243 -> 2.4 (the % is the doc's)."""
    return lambda v: f"{100 * v:{'+' if sign else ''}.{digits}f}"


def integer(v: float) -> str:
    return f"{int(round(v))}"


def grouped(v: float) -> str:
    return f"{int(round(v)):,}"


@dataclass(frozen=True)
class Quote:
    """One phrase of one doc with numbers in it: ``{}`` in ``phrase`` stands for each number
    (in the order of ``keys``), a space for any whitespace; the rest is literal text."""

    file: str
    phrase: str
    keys: tuple[str, ...]
    fmts: tuple[Callable[[float], str], ...]

    def pattern(self) -> re.Pattern:
        parts = [re.escape(p) for p in self.phrase.split("{}")]
        body = NUM.join(parts).replace(r"\ ", r"\s+").replace(" ", r"\s+")
        return re.compile(body)

    @property
    def sources(self) -> set[str]:
        return {k.split(".", 1)[0] for k in self.keys}


def q(file, phrase, *keys_fmts) -> Quote:
    return Quote(file, phrase, tuple(keys_fmts[0::2]), tuple(keys_fmts[1::2]))


R, MODELS, REL = "README.md", "docs/MODELS.md", "docs/RELIABILITY.md"
A, G = "docs/ANALYSIS.md", "docs/GALLERY.md"
QUOTES: tuple[Quote, ...] = (
    # README, deposition outputs: the force_chains.png title of the first command's run
    q(R, '"{} disk-disk contacts + {} wall contacts"', "small.n_contacts", integer,
      "small.n_wall_contacts", integer),
    q(R, "(this tree's CPU run: {} contacts, packing fraction {};", "small.n_contacts",
      integer, "small.packing_fraction", fixed(4)),
    # docs/RELIABILITY.md 5: the chaos table's column of this tree's serial run
    q(REL, "| disk-disk contacts | {} | 644 |", "small.n_contacts", integer),
    q(REL, "| mean coordination | {} | 3.22 |", "small.mean_coordination", fixed(3)),
    q(REL, "| packing fraction | {} | 0.8121 |", "small.packing_fraction", fixed(4)),
    q(REL, "| floor force, N (the weight is {} N in every run) | {} | 10.816 |",
      "small.total_weight", fixed(4), "small.bottom_wall_force_y", fixed(3)),
    q(REL, "| side-wall vertical force, N | {} | 0.190 |", "small.side_wall_force_y", fixed(3)),
    q(REL, "| (floor + side walls) / weight - 1 | {} | 2.1e-3 |", "small.balance", sci1),
    q(REL, "| force-tail exponent, global mean | {} | 0.86 |", "small.force_tail_beta",
      fixed(2)),
    q(REL, "| force-tail exponent, mean at each depth (this tree: bands 4 diameters tall; "
      "earlier: 8 equal layers) | {} | 1.43 |",
      "small.force_tail_beta_local", fixed(2)),
    q(REL, "| box-counting dimension | {} | 1.705 |", "small.fractal_dimension", fixed(3)),
    q(REL, "this tree's serial run is {} off", "small.balance_abs", sci1),
    # docs/MODELS.md: the lattice checks
    q(MODELS, "bond forces of one deep row, normalised, are {} (KS) from e^(-f) and {} from "
      "the site-load law", "lattice.q_bond_ks_exp", fixed(4), "lattice.q_bond_ks_site", fixed(2)),
    q(MODELS, "box show inner and outer halves more than 0.3 apart ({} against {})",
      "lattice.seg1000_inner", fixed(2), "lattice.seg1000_outer", fixed(2)),
    q(MODELS, "give D = {} (1000 segments, R^2 {}) and {} (2500, R^2 {})",
      "lattice.seg1000_d", fixed(2), "lattice.seg1000_r2", fixed(3),
      "lattice.seg2500_d", fixed(2), "lattice.seg2500_r2", fixed(3)),
    # docs/MODELS.md and MODEL.md 7.3: least squares against the MLE on synthetic tails
    q(MODELS, "(measured, 300 trials, beta = 1.2: {} against {} at N = 5000, {} against {} at "
      "N = 1500, where LS is biased by {} +- {} %;", "tails.rms_ls_5000", fixed(3),
      "tails.rms_mle_5000", fixed(3), "tails.rms_ls_1500", fixed(3), "tails.rms_mle_1500",
      fixed(3), "tails.ls_bias_pct_1500", signed(1), "tails.ls_bias_pct_err_1500", fixed(1)),
    q("docs/MODEL.md", "dropping empty bins biases it ({} +- {} % at 1500 samples in range",
      "tails.ls_bias_pct_1500", signed(1), "tails.ls_bias_pct_err_1500", fixed(1)),
    # README, Results: the paper reference run (serial, seed 0): expensive
    q(R, "The settled pile is {} m high; {} disk-disk contacts, mean coordination {} ({} "
      "without the {} rattlers), packing fraction {};",
      "paper.height", fixed(2), "paper.n_contacts", integer, "paper.mean_coordination",
      fixed(2), "paper.mean_coordination_no_rattlers", fixed(2), "paper.n_rattlers", integer,
      "paper.packing_fraction", fixed(3)),
    q(R, "largest overlap {} of a radius.", "paper.max_overlap_ratio", sci1),
    q(R, "The floor carries {} N and the side walls {} N of the {} N weight (balance to {})",
      "paper.bottom_wall_force_y", fixed(2), "paper.side_wall_force_y", fixed(2),
      "paper.total_weight", fixed(2), "paper.balance_abs", sci1),
    q(R, "`_local`): {} normalised by the global mean, {} by the mean in each depth band 4 "
      "diameters tall", "paper.force_tail_beta", fixed(2), "paper.force_tail_beta_local",
      fixed(2)),
    q(R, "measured on this branch's seed-0 pile, are {} and {}",
      "paper.force_tail_beta_mle", fixed(2), "paper.force_tail_beta_mle_depth", fixed(2)),
    q(R, "network {} (R^2 {}; this does not make it a fractal", "paper.fractal_dimension",
      fixed(2), "paper.fractal_r2", fixed(3)),
    q(R, "coefficient of variation of the floor forces {}.", "paper.bottom_cv", fixed(2)),
    q("docs/MODEL.md", "the pile weighs {} kg, {} N.", "paper.total_mass", fixed(2),
      "paper.total_weight", fixed(2)),
    # docs/MODEL.md 3.6-3.7 and README's deck notes: the head-on restitution, analytic
    q("docs/MODEL.md", "`e = {}` at `zeta = 0.175`", "restitution.dashpot_paper", fixed(3)),
    q("docs/MODEL.md", "the restitution is higher: {} in exact time",
      "restitution.clamped_paper", fixed(3)),
    q("docs/MODEL.md", "converging with the step), {} for e = 0.5, at 0.2 and 2 m/s alike",
      "restitution.clamped_half", fixed(4)),
    q(R, "dashpot ({} at zeta = 0.175); the clamp ends a bounce early, so a head-on one comes "
      "out at {} (analytic {};", "restitution.dashpot_paper", fixed(3),
      "restitution.clamped_paper", fixed(3), "restitution.clamped_paper", fixed(4)),
    q(R, "(analytic, clamped: {};", "restitution.clamped_paper", fixed(4)),
    # docs/ANALYSIS.md 5: Janssen's column over five seeds
    q(A, "(full mobilisation, as Janssen assumes): K = {} +- {} (rms residual {} % of the mean "
      "stress);", "janssen.k_full_mean", fixed(3), "janssen.k_full_sd", fixed(3),
      "janssen.rms_rel_pct_mean", fixed(1)),
    q(A, "k_direct = {} +- {}; from the walls' normal stress: k_wall = {} +- {};",
      "janssen.k_direct_mean", fixed(3), "janssen.k_direct_sd", fixed(3),
      "janssen.k_wall_mean", fixed(3), "janssen.k_wall_sd", fixed(3)),
    q(A, "at the side walls = {} +- {}, that is {} +- {} of `mu_w`. With the measured mobilised "
      "friction the fit gives K = {} +- {} (the same curve", "janssen.mobilised_mean",
      fixed(3), "janssen.mobilised_sd", fixed(3), "janssen.mobilised_ratio_mean", fixed(2),
      "janssen.mobilised_ratio_sd", fixed(2), "janssen.k_mobilised_mean", fixed(3),
      "janssen.k_mobilised_sd", fixed(3)),
    q(A, "the side walls carry {} +- {} % of the weight;", "janssen.side_share_pct_mean",
      fixed(1), "janssen.side_share_pct_sd", fixed(1)),
    q(A, "Over the fitted heights {} +- {} % of them do, and in depth bins of 20 mean diameters "
      "the largest fraction is {} +- {} %", "janssen.sliding_pct_mean", fixed(1),
      "janssen.sliding_pct_sd", fixed(1), "janssen.sliding_max_pct_mean", fixed(1),
      "janssen.sliding_max_pct_sd", fixed(1)),
    # README, 3D: the example's sphere pile (expensive)
    q(R, "The {} spheres settle in {} steps to a packing fraction of {} and a mean "
      "coordination of {} ({} rattlers);", "spheres.n_spheres", grouped, "spheres.steps",
      grouped, "spheres.packing_fraction", fixed(3), "spheres.mean_coordination", fixed(2),
      "spheres.n_rattlers", integer),
    # README, 3D, and docs/GALLERY.md: the sizes of the spheres preset and the 3D layer
    q(R, "the preset `spheres` grows the same pile to {} spheres ({} x {} on the floor, {} "
      "layers)", "scenes.spheres_n", grouped, "scenes.spheres_columns", integer,
      "scenes.spheres_depth", integer, "scenes.spheres_rows", integer),
    q(G, "onto a floor {} x {} spheres wide, {} layers,", "scenes.layer_columns", integer,
      "scenes.layer_depth", integer, "scenes.layer_rows", integer),
    # docs/GALLERY.md: the loaded lid over five seeds (expensive)
    q(G, "the lid pushes {} +- {} N (`top_fy`;", "piston.lid_mean", fixed(3), "piston.lid_sd",
      fixed(3)),
    q(G, "the floor carries {} +- {} N: the pile's weight ({} N) plus", "piston.floor_mean",
      fixed(2), "piston.floor_sd", fixed(2), "piston.weight", fixed(2)),
    q(G, "the side walls' friction holds up, {} +- {} N.", "piston.sides_mean", fixed(2),
      "piston.sides_sd", fixed(2)),
    # docs/GALLERY.md: the biaxial test, 64 x 64 disks, over three placements (expensive)
    *(q(G, f"| {sample} | {{}} +- {{}} | {{}} +- {{}} % | {{}} +- {{}} | {{}} +- {{}} % | "
           "{} +- {} % | {} |",
        f"biaxial.{sample}_mu0.5.phi_peak_deg_mean", fixed(1),
        f"biaxial.{sample}_mu0.5.phi_peak_deg_sd", fixed(1),
        f"biaxial.{sample}_mu0.5.strain_at_peak_mean", percent(1),
        f"biaxial.{sample}_mu0.5.strain_at_peak_sd", percent(1),
        f"biaxial.{sample}_mu0.5.phi_residual_deg_mean", fixed(1),
        f"biaxial.{sample}_mu0.5.phi_residual_deg_sd", fixed(1),
        f"biaxial.{sample}_mu0.5.strain_volumetric_end_mean", percent(1, sign=True),
        f"biaxial.{sample}_mu0.5.strain_volumetric_end_sd", percent(1),
        f"biaxial.{sample}_mu0.5.sigma_3_smoothed_max_departure_mean", percent(1),
        f"biaxial.{sample}_mu0.5.sigma_3_smoothed_max_departure_sd", percent(1),
        f"biaxial.{sample}_mu0.5.sigma_3_mean_ratio_mean", fixed(4))
      for sample in ("dense", "loose")),
    *(q(G, f"| {row} | {{}} +- {{}}{unit} | {{}} +- {{}}{unit} | {{}} +- {{}}{unit} | "
           f"{{}} +- {{}}{unit} |",
        *[x for mu in ("0.1", "0.3", "0.5", "0.9") for x in (
            f"biaxial.dense_mu{mu}.{key}_mean", fmt, f"biaxial.dense_mu{mu}.{key}_sd", sd)])
      for row, key, unit, fmt, sd in (
          ("phi peak (deg)", "phi_peak_deg", "", fixed(1), fixed(1)),
          ("phi residual (deg)", "phi_residual_deg", "", fixed(1), fixed(1)),
          ("eps_v at 15 %", "strain_volumetric_end", " %", percent(1, sign=True),
           percent(1)))),
    q(R, "at mu = 0.5, dense samples peak at {} +- {} deg and reach a residual {} +- {} deg, "
      "loose ones peak at {} +- {} deg and reach {} +- {} deg)",
      *[x for s in ("dense", "loose") for k in ("phi_peak_deg", "phi_residual_deg")
        for x in (f"biaxial.{s}_mu0.5.{k}_mean", fixed(1), f"biaxial.{s}_mu0.5.{k}_sd",
                  fixed(1))]),
    # README, the LAMMPS cross-check of spheres (expensive)
    *(q(R, f"| {code} (4) | {{}} +- {{}} | {{}} +- {{}} | {{}} +- {{}} |",
        f"lammps3d.{code}.n_contacts_mean", fixed(1), f"lammps3d.{code}.n_contacts_sd", fixed(1),
        f"lammps3d.{code}.packing_fraction_mean", fixed(4),
        f"lammps3d.{code}.packing_fraction_sd", fixed(4),
        f"lammps3d.{code}.floor_share_mean", fixed(4), f"lammps3d.{code}.floor_share_sd",
        fixed(4)) for code in ("taichi_dem", "lammps")),
    q(R, "| difference of the means / its standard error | {} | {} | {} |",
      "lammps3d.separation.n_contacts", fixed(2), "lammps3d.separation.packing_fraction",
      fixed(2), "lammps3d.separation.floor_share", fixed(2)),
    q(G, "| smoothed sigma_3 within 1 % of its target, share of the shear | {} % | {} % | {} % | "
      "{} % |", *[x for mu in ("0.1", "0.3", "0.5", "0.9")
                   for x in (f"biaxial.dense_mu{mu}.sigma_3_within_1pct_mean", percent(1))]),
    q(G, "and stays inside it over {} % of the shear (dense) and {} % (loose)",
      "biaxial.dense_mu0.5.sigma_3_within_1pct_mean", percent(1),
      "biaxial.loose_mu0.5.sigma_3_within_1pct_mean", percent(1)),
    q(G, "(inertial number I = eps_dot d sqrt(rho_2D / sigma_3) = {}:",
      "biaxial.all.inertial_number_max", sci1),
    q(G, "three checks running): {} - {} steps.", "biaxial.all.consolidation_steps_min",
      grouped, "biaxial.all.consolidation_steps_max", grouped),
    # docs/GALLERY.md: the 3D periodic layer (expensive)
    q(G, "after {} steps the {} spheres lie at a packing fraction of {} (mean coordination {}, "
      "{} rattlers);", "periodic3d.steps", grouped, "periodic3d.n_spheres", grouped,
      "periodic3d.packing_fraction", fixed(3), "periodic3d.mean_coordination", fixed(2),
      "periodic3d.n_rattlers", integer),
    q(G, "averaged over the next 0.1 s the floor carries {} of the weight ({} from 1)",
      "periodic3d.floor_share_mean", fixed(6), "periodic3d.floor_balance_abs", sci1),
    q(G, "At 1 s the trimmed kinetic energy is {} J a sphere;",
      "periodic3d.trimmed_ke_per_disk", sci1),
    # docs/MODEL.md 9: the 3D slot bound of the paper's sizes
    q("docs/MODEL.md", "(`taichi_dem/core/sizes.py`, `neighbour_bound_3d`): {} for the paper's "
      "sizes", "sizes.bound_spheres", integer),
    # docs/MODEL.md 7.2: the same run's tail exponents
    q("docs/MODEL.md", "the least-squares beta is {} globally against {} per depth (README's "
      "reference run,", "paper.force_tail_beta", fixed(2), "paper.force_tail_beta_local",
      fixed(2)),
    q("docs/MODEL.md", "the maximum-likelihood beta {} against {} (seed 0,",
      "paper.force_tail_beta_mle", fixed(2), "paper.force_tail_beta_mle_depth", fixed(2)),
)

# -- the sources -----------------------------------------------------------------------------

def deposition(preset: str, rt, steps: int | None = None, seed: int = 0) -> dict:
    """One deposition of a preset at ``seed``, serial mode, and its scalar results:
    summarise's keys, plus n_wall_contacts, floor_share and side_share (of the weight),
    balance ((floor + side walls) / weight - 1) and its size, height (the top of the highest
    disk, m) and max_overlap_ratio (the largest overlap over the radius, the run-time
    guard's) and total_mass (kg)."""
    from taichi_dem import config
    from taichi_dem.analysis import summarise
    from taichi_dem.engine.simulation import Simulation

    cfg = config.preset(preset).replace(numerics={"mode": "serial"}, run={"seed": seed})
    sim = Simulation(cfg, rt)
    sim.advance(cfg.run.steps if steps is None else steps)
    snap = sim.snapshot()
    out = dict(summarise(snap))
    out["max_overlap_ratio"] = float(sim.check().max_overlap)
    out["total_mass"] = float(np.asarray(snap["mass"]).sum())
    out["n_wall_contacts"] = len(np.asarray(snap["wall_contact_i"]))
    out["floor_share"] = out["bottom_wall_force_y"] / out["total_weight"]
    out["side_share"] = out["side_wall_force_y"] / out["total_weight"]
    out["balance"] = out["floor_share"] + out["side_share"] - 1.0
    out["balance_abs"] = abs(out["balance"])
    pos, radius = np.asarray(snap["pos"]).reshape(-1, 2), np.asarray(snap["radius"])
    out["height"] = float((pos[:, 1] + radius).max())
    return out


def spheres(rt) -> dict:
    """The 3D example's pile (``examples/spheres.toml``, seed 0, serial), run as the deposition
    runs it, to its settle test: summarise_spheres' keys, plus steps (taken to settle),
    n_spheres and balance ((floor + side walls) / weight - 1 at the end)."""
    from taichi_dem import config
    from taichi_dem.analysis import summarise
    from taichi_dem.engine.simulation import Simulation

    cfg = config.load_toml(ROOT / "examples" / "spheres.toml").replace(
        numerics={"mode": "serial"})
    sim = Simulation(cfg, rt)
    sim.run()
    out = dict(summarise(sim.snapshot()))
    out["steps"], out["n_spheres"] = sim.step, sim.n
    out["balance"] = ((out["bottom_wall_force_z"] + out["side_wall_force_z"])
                      / out["total_weight"] - 1.0)
    return out


def periodic_layer_3d(rt, samples: int = 100, every: int = 200) -> dict:
    """The 3D periodic layer (``examples/periodic_layer_3d.toml``, seed 0, serial) to its
    last step, then the floor's vertical push averaged over ``samples`` x ``every`` steps
    (0.1 s: a rattler's bounce moves it at an instant): summarise_spheres' keys at the end,
    plus steps (the run's fixed count), n_spheres, trimmed_ke_per_disk (at its end),
    floor_share_mean (the average over the weight) and its distance from 1,
    floor_balance_abs."""
    from taichi_dem import config
    from taichi_dem.analysis import summarise
    from taichi_dem.engine.simulation import Simulation

    cfg = config.load_toml(ROOT / "examples" / "periodic_layer_3d.toml").replace(
        numerics={"mode": "serial"})
    sim = Simulation(cfg, rt)
    sim.run()
    steps, trimmed = sim.step, sim.trimmed_ke_per_disk()
    carried = 0.0
    for _ in range(samples):
        sim.advance(every)
        carried += float(sim.wall("bottom").force_vector[2]) / samples  # no other wall
    out = dict(summarise(sim.snapshot()))
    out["steps"], out["n_spheres"], out["trimmed_ke_per_disk"] = steps, sim.n, trimmed
    out["floor_share_mean"] = carried / out["total_weight"]
    out["floor_balance_abs"] = abs(out["floor_share_mean"] - 1.0)
    return out


def piston(rt, seeds=range(5)) -> dict:
    """The loaded lid (``examples/piston.toml``) at each of ``seeds`` (other initial
    lattices), serial, to its last step: the vertical forces on the disks at the end, N, of
    the lid (``lid``, minus: downwards), the floor (``floor``) and the two side walls
    together (``sides``), each as ``<wall>_mean`` and ``<wall>_sd`` over the seeds, and the
    pile's weight (``weight``), the same at every seed."""
    from taichi_dem import config
    from taichi_dem.engine.simulation import Simulation

    base = config.load_toml(ROOT / "examples" / "piston.toml")
    got: dict[str, list[float]] = {"lid": [], "floor": [], "sides": []}
    weight = 0.0
    for seed in seeds:
        sim = Simulation(base.replace(numerics={"mode": "serial"}, run={"seed": seed,
                                                                         "frames": 0}), rt)
        sim.run()
        fy = {name: float(sim.wall(name).force_vector[1]) for name in sim.wall_names}
        got["lid"].append(fy["top"])
        got["floor"].append(fy["bottom"])
        got["sides"].append(fy["left"] + fy["right"])
        weight = float(np.sum(sim.state_view().mass)) * abs(sim.cfg.run.gravity)
    out = {"weight": weight, "seeds": float(len(got["lid"]))}
    for key, v in got.items():
        out[f"{key}_mean"], out[f"{key}_sd"] = float(np.mean(v)), float(np.std(v, ddof=1))
    return out


def lattice() -> dict:
    """The NumPy checks docs/MODELS.md quotes: the q-model's bond forces at one depth
    against e^(-f) and the site-load law (tests/test_models_qmodel.py's lattice), and box
    counting of random one-diameter segments in the paper's box (seed 0)."""
    from taichi_dem.analysis.fractal import box_counting, random_segments
    from taichi_dem.models import run_qmodel

    res = run_qmodel(10_000, 600, q="uniform", sides="periodic", seed=11)
    f = np.concatenate([res.to_left[-1], res.to_right[-1]])
    f = np.sort(f / f.mean())
    i = np.arange(1, f.size + 1) / f.size

    def ks(cdf):
        c = cdf(f)
        return float(max(np.max(i - c), np.max(c - (i - 1.0 / f.size))))

    out = {"q_bond_ks_exp": ks(lambda x: 1 - np.exp(-x)),
           "q_bond_ks_site": ks(lambda x: 1 - np.exp(-2 * x) * (1 + 2 * x))}
    d = 0.0165  # the paper's mean diameter, m
    for n in (1000, 2500):
        p0, p1 = random_segments(np.full(n, d), [0, 0], [1.188, 0.9],
                                 np.random.default_rng(0))
        bc = box_counting(p0, p1, min_box=d)
        out.update({f"seg{n}_d": bc.dimension, f"seg{n}_r2": bc.r2,
                    f"seg{n}_inner": bc.inner, f"seg{n}_outer": bc.outer})
    return out


def tails(trials: int = 300, beta: float = 1.2, seed: int = 3) -> dict:
    """The least squares through histogram densities (``fit_exponential_tail``, empty bins
    dropped) against the truncated-exponential MLE on samples of beta e^(-beta f) on [1, 4]
    (docs/MODELS.md "Tail exponents", MODEL.md 7.3): RMS errors and the LS bias in % of
    beta with its Monte Carlo standard error, ``trials`` sets of N = 5000 and of 1500, each
    N from a fresh ``default_rng(seed)``."""
    from taichi_dem.analysis.forces import fit_exponential_tail
    from taichi_dem.analysis.tails import fit_exponential_mle

    a, b = 1.0, 4.0
    out = {}
    for n in (5000, 1500):
        rng = np.random.default_rng(seed)
        err_mle, err_ls = np.empty(trials), np.empty(trials)
        for t in range(trials):
            u = rng.random(n)
            f = a - np.log1p(u * np.expm1(-beta * (b - a))) / beta  # inverse CDF
            err_mle[t] = fit_exponential_mle(f, n_boot=0).beta - beta
            err_ls[t] = fit_exponential_tail(f, lo=a, hi=b).beta - beta
        out[f"rms_mle_{n}"] = float(np.sqrt(np.mean(err_mle**2)))
        out[f"rms_ls_{n}"] = float(np.sqrt(np.mean(err_ls**2)))
        out[f"ls_bias_pct_{n}"] = float(100 * err_ls.mean() / beta)
        out[f"ls_bias_pct_err_{n}"] = float(100 * err_ls.std(ddof=1) / np.sqrt(trials) / beta)
    return out


def restitution() -> dict:
    """The linear law's head-on restitution (docs/MODEL.md 3.6, README's deck notes): the
    unclamped dashpot's at the paper's zeta_n = 0.175, and the clamped force's for it and
    for e = 0.5 (config.material: analytic; tests/test_contact_law.py and
    test_hertz_mindlin.py integrate them)."""
    from taichi_dem.config.material import clamped_restitution, restitution_from_damping_ratio

    e = restitution_from_damping_ratio(0.175)
    return {"dashpot_paper": e, "clamped_paper": clamped_restitution(e),
            "clamped_half": clamped_restitution(0.5)}


def scenes() -> dict:
    """The sizes of the presets and examples the docs describe, from their configuration (no
    run): the ``spheres`` preset's and the 3D periodic layer's spheres along x, y and z."""
    from taichi_dem import config

    big = config.preset("spheres").packing
    layer = config.load_toml(ROOT / "examples" / "periodic_layer_3d.toml").packing
    return {"spheres_n": big.n_columns * big.n_depth * big.n_rows,
            "spheres_columns": big.n_columns, "spheres_depth": big.n_depth,
            "spheres_rows": big.n_rows, "layer_columns": layer.n_columns,
            "layer_depth": layer.n_depth, "layer_rows": layer.n_rows}


def sizes() -> dict:
    """The neighbour table's slot bounds of the paper's sizes (diameters 16 and 18 mm, the
    default skin and overlap limit: docs/MODEL.md 1.7 and 9), disks and spheres."""
    from taichi_dem import config
    from taichi_dem.core.sizes import scene_bound

    cfg = config.preset("paper")
    return {"bound_disks": scene_bound(cfg.packing, cfg.numerics),
            "bound_spheres": scene_bound(config.Packing(dim=3), cfg.numerics)}


# The gallery's biaxial runs (docs/GALLERY.md, "Biaxial compression"): name -> (sample, mu),
# each `taichi-dem biaxial --out <runs>/biaxial/<name> --<sample>-only --mu <mu> --seeds
# 0,1,2`, the default 64 x 64 disks
BIAXIAL_RUNS = {"dense_mu0.5": ("dense", 0.5), "loose_mu0.5": ("loose", 0.5),
                "dense_mu0.1": ("dense", 0.1), "dense_mu0.3": ("dense", 0.3),
                "dense_mu0.9": ("dense", 0.9)}
BIAXIAL_SEEDS = (0, 1, 2)


def biaxial_runs(out: Path, log=print) -> dict:
    """``<run>.<key>_mean`` and ``_sd`` over the seeds of each of :data:`BIAXIAL_RUNS`, run
    into ``out/biaxial`` as subprocesses, as many at once as there are cores (about 5
    minutes a seed on one core); a run whose biaxial.json already holds these settings is
    kept. The angles are read again from each seed's curve (its csv), so a change of the
    analysis reaches them without a rerun."""
    import csv
    import json
    import os
    import subprocess

    from taichi_dem.study.biaxial import Biaxial, ensemble, friction_angles

    def report(name):
        path = out / "biaxial" / name / "biaxial.json"
        if not path.exists():
            return None
        got = json.loads(path.read_text())
        sample, mu = BIAXIAL_RUNS[name]
        settings = got.get("settings", {})
        ok = (settings.get("seeds") == list(BIAXIAL_SEEDS) and settings.get("mu") == mu
              and settings.get("n_columns") == Biaxial.n_columns)
        return got if ok and sample in got.get("ensemble", {}) else None

    todo = [n for n in BIAXIAL_RUNS if report(n) is None]
    running: list[subprocess.Popen] = []
    for name in todo:
        while len(running) >= (os.cpu_count() or 1):
            running.pop(0).wait()
        sample, mu = BIAXIAL_RUNS[name]
        log(f"biaxial: {name} into {out / 'biaxial' / name}")
        running.append(subprocess.Popen(
            [sys.executable, "-m", "taichi_dem.cli", "biaxial", "-q", "--out",
             str(out / "biaxial" / name), f"--{sample}-only", "--mu", str(mu),
             "--seeds", ",".join(map(str, BIAXIAL_SEEDS)), "--threads", "1"]))
    for p in running:
        p.wait()
    values, steps, inertial = {}, [], []
    for name in BIAXIAL_RUNS:
        got = report(name)
        if got is None:
            raise RuntimeError(f"biaxial run {name!r} did not finish: see "
                               f"{out / 'biaxial' / name / 'run.log'}")
        settings, per_seed = got["settings"], []
        for label in got["runs"]:
            with (out / "biaxial" / name / f"biaxial_{label}.csv").open() as fh:
                rows = [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]
            per_seed.append(friction_angles(rows, settings["smoothing"],
                                            settings["confining"]))
        for key, stat in ensemble(per_seed).items():
            values[f"{name}.{key}_mean"] = stat["mean"]
            values[f"{name}.{key}_sd"] = stat["sd"]
        steps += [r["consolidation_steps"] for r in got["runs"].values()]
        inertial += [r["inertial_number"] for r in got["runs"].values()]
    values["all.inertial_number_max"] = float(max(inertial))
    values["all.consolidation_steps_min"] = float(min(steps))
    values["all.consolidation_steps_max"] = float(max(steps))
    return values


# README's 3D LAMMPS cross-check: spheres-small, seeds 0-3, 200,000 steps in both codes
LAMMPS3D = {"scene": "spheres-small", "seeds": (0, 1, 2, 3), "steps": 200_000}


def lammps3d(out: Path) -> dict:
    """study.lammps_crosscheck of :data:`LAMMPS3D` into ``out/lammps_crosscheck`` (runs there
    already are kept): ``<code>.<key>_mean`` and ``_sd`` for code taichi_dem and lammps,
    and ``separation.<key>``."""
    from taichi_dem.study.lammps_crosscheck import crosscheck

    got = crosscheck(LAMMPS3D["scene"], LAMMPS3D["seeds"], LAMMPS3D["steps"],
                     out / "lammps_crosscheck")
    values = {f"separation.{k}": v for k, v in got["separation"].items()}
    for code in ("taichi_dem", "lammps"):
        for key, s in got[code].items():
            values[f"{code}.{key}_mean"], values[f"{code}.{key}_sd"] = s["mean"], s["sd"]
    return values


def compute(sources, rt=None, runs: Path = Path("out/docs_numbers")) -> dict[str, float]:
    """``source.key -> value`` for the named sources (``rt``: a Taichi runtime, needed by the
    depositions; the caller inits and resets Taichi; ``runs``: the folder of the runs kept
    between calls, the biaxial test's)."""
    values: dict[str, float] = {}
    for src in sources:
        if src == "lattice":
            got = lattice()
        elif src == "tails":
            got = tails()
        elif src == "restitution":
            got = restitution()
        elif src == "sizes":
            got = sizes()
        elif src == "scenes":
            got = scenes()
        elif src in ("small", "paper"):
            got = deposition(src, rt, SMALL_STEPS if src == "small" else None)
        elif src == "spheres":
            got = spheres(rt)
        elif src == "periodic3d":
            got = periodic_layer_3d(rt)
        elif src == "janssen":
            from taichi_dem.study import janssen_column

            got = janssen_column.summary(rt)
        elif src == "piston":
            got = piston(rt)
        elif src == "biaxial":
            got = biaxial_runs(runs)
        elif src == "lammps3d":
            got = lammps3d(runs)
        else:
            raise ValueError(f"unknown source {src!r}; known: {CHEAP + EXPENSIVE}")
        values.update({f"{src}.{k}": v for k, v in got.items()})
    return values


# -- the ensembles: the comparison tables of docs/MODELS.md, regenerated row by row ---------

# name -> (scene, DEM seeds, the doc whose tables they are). The runs are the commands the doc
# gives (apps/deposit.py one seed at a time, then apps/compare_models.py), as subprocesses.
ENSEMBLES = {"small8": ("small", 8, MODELS), "paper8": ("paper", 8, MODELS)}


# docs/MODELS.md's main table of an ensemble: (column key of comparison.json, decimals)
MAIN_COLUMNS = (("beta", 3), ("weak_fraction", 3), ("beta_global", 3),
                ("weak_fraction_global", 3), ("fractal_dimension", 3),
                ("fractal_minus_shuffled", 3), ("fractal_minus_layered", 3),
                ("correlation_dimension", 3), ("bottom_cv", 2))
MAIN_LABELS = {"dem": "DEM", "q_model": "q-model", "alpha_model": "alpha-model"}
MAIN_T = {"q_model": "q", "alpha_model": "alpha"}


def main_table_rows(comparison: dict) -> list[str]:
    """The rows of docs/MODELS.md's main table of an ensemble (mean +- sd over realisations,
    then t = |DEM - model| / combined standard error), from compare's comparison.json."""
    u, t = comparison["uncertainty"], comparison["dem_vs_model_t"]
    rows = []
    for key, label in MAIN_LABELS.items():
        n = u[key]["beta"]["n"]
        cells = []
        for col, dec in MAIN_COLUMNS:
            m, sd = u[key][col]["mean"], u[key][col]["std"]
            sign = "+" if col.startswith("fractal_minus") and m >= 0 else ""
            cells.append(f"{sign}{m:.{dec}f} +- {sd:.{dec}f}")
        rows.append(f"| {label} ({n}) | " + " | ".join(cells) + " |")
    for key, short in MAIN_T.items():
        rows.append(f"| t, DEM vs {short} | "
                    + " | ".join(f"{t[key][col]:.1f}" for col, _ in MAIN_COLUMNS) + " |")
    return rows


def ensemble_tables(name: str, out: Path, log=print) -> str:
    """The main table of one ensemble's comparison (markdown rows), run into ``out/name``
    (a deposition whose final.npz is there already is kept: an interrupted run goes on where
    it stopped); compare's own tables.md is in ``out/name/compare``."""
    import subprocess

    scene, seeds, _ = ENSEMBLES[name]
    py = [sys.executable, str(ROOT / "apps")]
    base = out / name
    states = []
    for s in range(seeds):
        folder = base / f"{scene}_s{s}"
        states.append(str(folder / "final.npz"))
        if not (folder / "final.npz").exists():
            log(f"{name}: deposition seed {s} into {folder}")
            # serial: auto's probe picks team or serial by the machine's load, and the two
            # differ at round-off, which a chaotic pile grows into other rows
            subprocess.run([py[0], f"{py[1]}/deposit.py", "--scene", scene, "--seed", str(s),
                            "--mode", "serial", "--frames", "0", "--out", str(folder),
                            "--overwrite", "--quiet"], check=True)
    cmp = base / "compare"
    log(f"{name}: comparison into {cmp}")
    subprocess.run([py[0], f"{py[1]}/compare_models.py", "--state", *states, "--out",
                    str(cmp), "--quiet"], check=True)
    import json

    return "\n".join(main_table_rows(json.loads((cmp / "comparison.json").read_text())))


def table_rows(tables: str) -> list[str]:
    """The data rows of the markdown tables in ``tables`` (not headers or rules)."""
    rows = [ln.strip() for ln in tables.splitlines() if ln.strip().startswith("|")]
    return [r for r in rows if not set(r) <= set("|-: ") and not r.startswith("| |")]


def stale_rows(tables: str, doc_text: str, file: str) -> list[str]:
    """Each regenerated row that the doc does not hold verbatim, with the doc's row of the
    same label (the first cell) when there is one."""
    doc_rows = table_rows(doc_text)
    out = []
    for row in table_rows(tables):
        if row in doc_rows:
            continue
        label = row.split("|")[1]
        near = [r for r in doc_rows if r.split("|")[1] == label]
        out.append(f"{file}: row not in the doc: {row}"
                   + "".join(f"\n    the doc has: {r}" for r in near))
    return out


# -- checking and writing --------------------------------------------------------------------

@dataclass(frozen=True)
class Stale:
    file: str
    line: int
    key: str
    quoted: str
    regenerated: str

    def __str__(self) -> str:
        return (f"{self.file}:{self.line}: {self.key} quoted {self.quoted!r}, "
                f"regenerated {self.regenerated!r}")


def _match(text: str, quote: Quote) -> re.Match:
    found = list(quote.pattern().finditer(text))
    if len(found) != 1:
        raise LookupError(f"{quote.file}: the phrase {quote.phrase!r} occurs {len(found)} "
                          "times (it must occur once): restore it or update docs_numbers.QUOTES")
    return found[0]


def check(values: dict, root: Path = ROOT, quotes=QUOTES, texts: dict | None = None):
    """Every quote whose sources are all in ``values``: the stale ones (file, line, key,
    quoted, regenerated). ``texts``: file -> text instead of reading ``root``."""
    stale = []
    for quote in quotes:
        if not all(k in values for k in quote.keys):
            continue
        text = texts[quote.file] if texts else (root / quote.file).read_text()
        m = _match(text, quote)
        for g, (key, fmt) in enumerate(zip(quote.keys, quote.fmts, strict=True), start=1):
            new = fmt(values[key])
            if m.group(g) != new:
                line = text.count("\n", 0, m.start(g)) + 1
                stale.append(Stale(quote.file, line, key, m.group(g), new))
    return stale


def rewrite(text: str, file: str, values: dict, quotes=QUOTES) -> str:
    """``text`` with every quote of ``file`` whose sources are in ``values`` regenerated."""
    edits = []
    for quote in quotes:
        if quote.file != file or not all(k in values for k in quote.keys):
            continue
        m = _match(text, quote)
        edits += [(m.start(g), m.end(g), fmt(values[key]))
                  for g, (key, fmt) in enumerate(zip(quote.keys, quote.fmts, strict=True), start=1)]
    for start, end, new in sorted(edits, reverse=True):
        text = text[:start] + new + text[end:]
    return text


def kept_sections(old: str, rerun) -> dict[str, tuple[str, str]]:
    """The ensemble sections of an earlier docs/numbers_expensive.md (``old``) for the
    ensembles not in ``rerun``: name -> (the date of the write that ran it, its markdown).
    An ensemble takes hours; a write that reran only the other sources keeps its table."""
    made = re.search(r"--write --expensive` \(([^,]+),", old)
    written = made.group(1) if made else "an earlier write"
    out = {}
    for m in re.finditer(r"^## `(\w+)`: docs/MODELS.md's table([^\n]*)\n(.*?)(?=^## |\Z)",
                         old, re.M | re.S):
        if m.group(1) not in rerun:
            earlier = re.search(r"\(kept from the write of ([^)]+)\)", m.group(2))
            out[m.group(1)] = (earlier.group(1) if earlier else written, m.group(3).strip())
    return out


def expensive_table(values: dict, tables: dict[str, str], when: str,
                    kept: dict[str, tuple[str, str]] | None = None) -> str:
    """docs/numbers_expensive.md: every value of the expensive sources and each ensemble's
    tables, as regenerated (``kept``: ensembles' sections carried over from an earlier write,
    name -> (its date, its markdown))."""
    runs = ", ".join(f"`{n}` ({ENSEMBLES[n][0]} scene, {ENSEMBLES[n][1]} DEM seeds against "
                     "10 of each lattice model)" for n in tables) or "none"
    lines = ["# Numbers of the expensive runs", "",
             "Written by `python -m taichi_dem.study.docs_numbers --write --expensive` "
             f"({when}). `paper`: the paper scene, 300,000 steps, seed 0, serial mode, f64, "
             "CPU (README.md, Results, and docs/MODEL.md 7.2 quote these); `janssen`: the "
             "`column` preset over seeds 0-4, floor lowered by 1e-4 m "
             "(taichi_dem/study/janssen_column.py; docs/ANALYSIS.md 5 quotes these); "
             "`spheres` and `periodic3d`: examples/spheres.toml to its settle test and "
             "examples/periodic_layer_3d.toml to its end, seed 0, serial (README.md "
             "and docs/GALLERY.md quote these); `piston`: examples/piston.toml at seeds "
             "0-4, serial, the walls' vertical forces at its end (docs/GALLERY.md); "
             "`biaxial`: the biaxial test, 64 x 64 disks, seeds 0-2, dense at mu 0.1, 0.3, "
             "0.5 and 0.9 and loose at 0.5, mean and sd over the seeds (docs/GALLERY.md "
             "quotes these); `lammps3d`: spheres-small in taichi_dem and in LAMMPS on 2 "
             "ranks, seeds 0-3, 200,000 steps (README.md quotes these). "
             "Ensembles run "
             f"this time: {runs}; their main tables are docs/MODELS.md's (compare's own "
             "tables.md and comparison.json are in the runs' folders). Not regenerated by this "
             "command yet: the rest of the gallery, whose commands are beside "
             "their tables.", ""]
    if any(k.split(".", 1)[0] in EXPENSIVE for k in values):
        lines += ["| run | value | regenerated |", "|---|---|---|"]
        for key in sorted(values):
            src, name = key.split(".", 1)
            if src in EXPENSIVE:
                lines.append(f"| {src} | `{name}` | {values[key]:.6g} |")
    header = ("| | beta per depth | weak fraction per depth | beta global | weak fraction "
              "global | D (box) | D - D(shuffled) | D - D(layered) | D2 (correlation) | "
              "floor CV |\n" + "|---" * (len(MAIN_COLUMNS) + 1) + "|")
    for name, text in tables.items():
        lines += ["", f"## `{name}`: docs/MODELS.md's table", "", header, text.strip()]
    for name, (made, body) in (kept or {}).items():
        lines += ["", f"## `{name}`: docs/MODELS.md's table (kept from the write of {made})",
                  "", body]
    return "\n".join(lines) + "\n"


def _cpu() -> str:
    """The CPU's model name (Linux), else 'unknown CPU'."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m taichi_dem.study.docs_numbers",
                                     description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="exit 1 listing each stale quote")
    mode.add_argument("--write", action="store_true", help="rewrite the stale quotes")
    parser.add_argument("--expensive", action="store_true",
                        help="also the paper scene's run (minutes) and the ensembles (hours)")
    parser.add_argument("--ensembles", nargs="*", choices=sorted(ENSEMBLES),
                        default=sorted(ENSEMBLES), help="with --expensive: which ensembles")
    parser.add_argument("--runs", default="out/docs_numbers",
                        help="with --expensive: folder of the ensembles' runs (kept: a "
                        "deposition already there is not run again)")
    args = parser.parse_args(argv)
    import datetime
    import os
    import platform

    import taichi as ti

    from taichi_dem.engine.backend import runtime

    sources = CHEAP + (EXPENSIVE if args.expensive else ())
    rt = runtime.init("cpu", "f64", threads=2)
    try:
        values = compute(sources, rt, Path(args.runs))
    finally:
        ti.reset()
    tables = ({n: ensemble_tables(n, Path(args.runs)) for n in args.ensembles}
              if args.expensive else {})
    rows = [r for n, t in tables.items() for r in
            stale_rows(t, (ROOT / ENSEMBLES[n][2]).read_text(), ENSEMBLES[n][2])]
    if args.write:
        for file in sorted({q.file for q in QUOTES}):
            path = ROOT / file
            old = path.read_text()
            new = rewrite(old, file, values)
            if new != old:
                path.write_text(new)
                print(f"rewrote {file}")
        if args.expensive:
            when = (f"{datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, "
                    f"{_cpu()}, {os.cpu_count()} cores, {platform.machine()}")
            old = ROOT / EXPENSIVE_TABLE
            kept = kept_sections(old.read_text() if old.exists() else "", set(tables))
            old.write_text(expensive_table(values, tables, when, kept))
            print(f"wrote {EXPENSIVE_TABLE}")
        for r in rows:  # the prose beside these tables reads them: a person updates both
            print(f"to update by hand (the prose beside the table reads it): {r}")
        return 0
    try:
        stale = check(values)
    except LookupError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    for s in stale:
        print(s)
    for r in rows:
        print(r)
    skipped = sum(1 for q in QUOTES if not q.sources <= set(sources))
    print(f"{len(stale)} stale of {len(QUOTES) - skipped} quotes checked"
          + (f" ({skipped} need --expensive)" if skipped else "")
          + (f"; {len(rows)} stale table rows" if tables else ""))
    return 1 if stale or rows else 0


if __name__ == "__main__":
    sys.exit(main())
