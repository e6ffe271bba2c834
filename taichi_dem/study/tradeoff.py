"""Speed against accuracy on the real scene: a grid of settings, each a whole deposition, its
cost and its error against a reference, and the Pareto front.

A :class:`Setting` is one choice of integrator, precision, time step, stiffness scale,
neighbour rebuild policy, model switches, mass model and seed. :func:`run_setting` runs the
deposition for a fixed simulated time in serial mode on one thread (``threads=1``: the same
arithmetic on every machine, and process CPU time that another process's load does not
inflate) and returns its cost (``cpu_s`` from ``time.process_time``, ``wall_s`` from
``time.perf_counter``; compile time excluded: the first step is taken before the clocks start)
and its outcomes (:func:`outcomes`). A run that the engine's guards stop (SimulationError,
e.g. an unstable step) is a failure, recorded with its message.

Errors (:func:`errors`) are measured against the reference: the smallest dt in f64 velocity
Verlet, run with several seeds. Depositions are chaotic (a round-off difference grows into a
different pile), so each outcome is compared with the mean over the reference seeds, and the
spread of the seeds is the noise floor: an error below it is not a measured effect.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import asdict, dataclass, field

import numpy as np

from ..analysis import force_magnitudes, normalise_global, summarise
from ..config import SceneConfig

# Scalar outcomes compared as relative errors; the force PDF is compared by KS distance.
SCALARS = ("packing_fraction", "mean_coordination", "force_tail_beta",
           "force_tail_beta_local", "bottom_cv", "floor_share")
OUTCOMES = SCALARS + ("pdf_ks",)
LABELS = {"packing_fraction": "packing fraction", "mean_coordination": "mean coordination",
          "force_tail_beta": "tail exponent beta (global)",
          "force_tail_beta_local": "tail exponent beta (per depth)",
          "bottom_cv": "floor-force CV", "floor_share": "floor share of the weight",
          "pdf_ks": "force-PDF distance (KS)", "worst": "worst outcome"}
TOLERANCE = 0.02  # the "within 2 % of the reference"


@dataclass(frozen=True)
class Setting:
    """One point of the grid. ``stiffness`` scales k_n, k_t and k_wall; ``model``,
    ``material`` and ``packing`` are (key, value) pairs of config ``[model]``, ``[material]``
    and ``[packing]``."""

    label: str
    group: str
    integrator: str = "verlet"
    precision: str = "f64"
    dt: float = 5.0e-6
    stiffness: float = 1.0
    rebuild: str = "skin"
    model: tuple = ()
    material: tuple = ()
    seed: int = 0
    packing: tuple = ()  # (key, value) pairs of config [packing] (periodic_x)

    def config(self, base: SceneConfig, sim_time: float) -> SceneConfig:
        m = base.material
        mat = {"k_n": m.k_n * self.stiffness, "k_t": m.k_t * self.stiffness,
               "k_wall": m.k_wall * self.stiffness, **dict(self.material)}
        return base.replace(
            material=mat, model=dict(self.model), packing=dict(self.packing),
            run={"dt": self.dt, "integrator": self.integrator, "seed": self.seed,
                 "steps": steps_for(sim_time, self.dt), "frames": 0, "settle_ke": 0.0,
                 "allow_unstable_dt": True},
            numerics={"mode": "serial", "rebuild": self.rebuild})


def steps_for(sim_time: float, dt: float) -> int:
    return max(2, int(round(sim_time / dt)))


@dataclass
class Result:
    """What one run gave: ``status`` "ok" or "failed" (``message`` says why), ``cpu_s`` and
    ``wall_s`` of the timed steps, ``steps``, ``sim_time`` (s), ``dt_over_dt_crit``,
    ``steps_per_contact`` (duration of a small-small contact / dt), ``warnings`` (their
    categories and first lines), ``outcomes`` (dict), ``f_norm`` (disk-disk |F| / <|F|>,
    for the PDF distance), ``kinetic_energy`` at the end (J), ``final`` (the final disks)."""

    setting: Setting
    status: str = "ok"
    message: str = ""
    cpu_s: float = math.nan
    wall_s: float = math.nan
    steps: int = 0
    sim_time: float = 0.0
    dt_over_dt_crit: float = math.nan
    steps_per_contact: float = math.nan
    warnings: list = field(default_factory=list)
    outcomes: dict = field(default_factory=dict)
    f_norm: np.ndarray = field(default_factory=lambda: np.zeros(0))
    kinetic_energy: float = math.nan
    final: dict | None = None  # pos, vel, radius, box of the final state (NumPy)

    @property
    def cpu_per_sim_s(self) -> float:
        return self.cpu_s / self.sim_time if self.sim_time > 0 else math.nan

    @property
    def wall_per_sim_s(self) -> float:
        return self.wall_s / self.sim_time if self.sim_time > 0 else math.nan


def outcomes(snap: dict) -> tuple[dict, np.ndarray]:
    """The outcomes users care about, from a snapshot: ``summarise``'s packing fraction, mean
    coordination, tail exponents (global and per-depth normalisation) and floor-force CV,
    plus ``floor_share`` (floor's vertical force / weight); and the normalised force sample."""
    s = summarise(snap)
    out = {k: s[k] for k in SCALARS if k in s}
    out["floor_share"] = (s["bottom_wall_force_y"] / s["total_weight"]
                          if s["total_weight"] > 0 else math.nan)
    f, _ = force_magnitudes(snap, include_walls=False, pushing_only=True)
    return out, normalise_global(f)


def run_setting(base: SceneConfig, setting: Setting, sim_time: float,
                arch: str = "cpu") -> Result:
    """One deposition of ``sim_time`` simulated seconds with its own Taichi runtime."""
    import taichi as ti

    from ..core.errors import ConfigError, SimulationError
    from ..engine.backend import runtime
    from ..engine.simulation import Simulation
    from ..setup.stability import contact_duration

    cfg = setting.config(base, sim_time)
    res = Result(setting)
    rt = runtime.init(arch, setting.precision, threads=1)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            sim = Simulation(cfg, rt)
        res.warnings = [f"{w.category.__name__}: {str(w.message).splitlines()[0]}"
                        for w in caught]
        m_small = float(np.min(sim.state_view().mass))
        res.dt_over_dt_crit = sim.dt_ratio
        res.steps_per_contact = contact_duration(cfg.material.k_n, m_small / 2.0,
                                                 cfg.material.zeta_n) / cfg.run.dt
        sim.advance(1)  # compiles the stepping kernel outside the clocks
        c0, w0 = time.process_time(), time.perf_counter()
        sim.run(cfg.run.steps - 1)
        res.cpu_s, res.wall_s = time.process_time() - c0, time.perf_counter() - w0
        res.steps = cfg.run.steps
        res.sim_time = (cfg.run.steps - 1) * cfg.run.dt
        snap = sim.snapshot()
        res.outcomes, res.f_norm = outcomes(snap)
        res.kinetic_energy = sim.kinetic_energy()
        res.final = {k: snap[k] for k in ("pos", "vel", "radius", "box")}
    except (SimulationError, ConfigError) as exc:
        res.status, res.message = "failed", f"{type(exc).__name__}: {exc}"
        res.steps = sim.step if "sim" in locals() else 0
    finally:
        ti.reset()
    return res


def time_settled(base: SceneConfig, settings, final: dict, steps: int, repeats: int = 3,
                 log=None) -> dict:
    """CPU s per simulated s of each setting on the same settled pile (``final``: a
    Result's final state; spins zeroed), ``steps`` steps each, the settings interleaved
    and the whole round repeated, so that a slow drift of the machine's load shifts them all
    alike. {label: [one value per repeat]}. One thread, serial mode, compile excluded."""
    import taichi as ti

    from ..engine.backend import runtime
    from ..engine.simulation import Simulation
    from ..setup.scene import Disks

    disks = Disks(final["pos"], final["vel"], np.zeros(len(final["radius"])),
                  final["radius"], tuple(float(b) for b in final["box"]))
    out = {s.label: [] for s in settings}
    for rep in range(repeats):
        for s in settings:
            cfg = s.config(base, steps * s.dt)
            rt = runtime.init("cpu", s.precision, threads=1)
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    sim = Simulation(cfg, rt, disks)
                sim.advance(1)
                c0 = time.process_time()
                sim.advance(steps)
                out[s.label].append((time.process_time() - c0) / (steps * s.dt))
            finally:
                ti.reset()
            if log:
                log(f"timing round {rep + 1}/{repeats} {s.label:24s} "
                    f"{out[s.label][-1]:6.1f} CPU s/sim s")
    return out


# -- errors against the reference -----------------------------------------------------------

def ks_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Two-sample Kolmogorov-Smirnov distance: the largest gap between the empirical CDFs."""
    a, b = np.sort(np.asarray(a, float)), np.sort(np.asarray(b, float))
    if a.size == 0 or b.size == 0:
        return math.nan
    x = np.concatenate([a, b])
    return float(np.max(np.abs(np.searchsorted(a, x, side="right") / a.size
                               - np.searchsorted(b, x, side="right") / b.size)))


@dataclass(frozen=True)
class Reference:
    """Mean and seed-to-seed spread of each outcome at the reference setting: ``mean`` and
    ``noise`` (relative standard deviation over the seeds, ddof = 1; for ``pdf_ks`` the mean
    KS distance of one seed to the pool of the others), ``f_pool`` (all seeds' forces)."""

    mean: dict
    noise: dict
    f_pool: np.ndarray
    n_seeds: int


def _rel(value: float, ref: float) -> float:
    """|value - ref| / |ref|, NaN where ref is 0 or not finite."""
    return abs(value - ref) / abs(ref) if math.isfinite(ref) and ref != 0 else math.nan


def reference(results: list[Result]) -> Reference:
    ok = [r for r in results if r.status == "ok"]
    if not ok:
        raise ValueError("no reference run finished: nothing to measure errors against")
    mean, noise = {}, {}
    for key in SCALARS:
        v = np.array([r.outcomes[key] for r in ok], dtype=float)
        mean[key] = float(np.mean(v))
        noise[key] = _rel(mean[key] + float(np.std(v, ddof=1)), mean[key]) if len(v) > 1 \
            else math.nan
    pool = np.concatenate([r.f_norm for r in ok])
    if len(ok) > 1:
        noise["pdf_ks"] = float(np.mean([
            ks_distance(r.f_norm, np.concatenate([o.f_norm for o in ok if o is not r]))
            for r in ok]))
    else:
        noise["pdf_ks"] = math.nan
    return Reference(mean, noise, pool, len(ok))


def errors(res: Result, ref: Reference) -> dict:
    """Relative error of each scalar outcome against the reference mean, the KS distance of
    the force PDF, and ``worst`` (the largest of them); NaN for a failed run."""
    if res.status != "ok":
        return {k: math.nan for k in OUTCOMES + ("worst",)}
    err = {k: _rel(res.outcomes[k], ref.mean[k]) for k in SCALARS}
    err["pdf_ks"] = ks_distance(res.f_norm, ref.f_pool)
    err["worst"] = float(np.nanmax(list(err.values()))) if np.isfinite(
        list(err.values())).any() else math.nan
    return err


def pareto_front(cost, error) -> np.ndarray:
    """Indices of the points no other point beats on both cost and error (NaNs excluded),
    sorted by cost."""
    cost, error = np.asarray(cost, float), np.asarray(error, float)
    idx = [i for i in np.flatnonzero(np.isfinite(cost) & np.isfinite(error))]
    front = [i for i in idx if not any(
        (cost[j] <= cost[i] and error[j] <= error[i]) and (cost[j] < cost[i] or error[j] <
                                                            error[i]) for j in idx)]
    return np.array(sorted(front, key=lambda i: cost[i]), dtype=np.int64)


def row(res: Result, ref: Reference | None) -> dict:
    """One CSV row: the setting, its cost, its outcomes and its errors."""
    s = res.setting
    out = {k: v for k, v in asdict(s).items() if k not in ("model", "material")}
    out["model"] = ";".join(f"{k}={v}" for k, v in s.model)
    out["material"] = ";".join(f"{k}={v}" for k, v in s.material)
    out.update(status=res.status, dt_over_dt_crit=res.dt_over_dt_crit,
               steps_per_contact=res.steps_per_contact, steps=res.steps,
               sim_time=res.sim_time, cpu_s=res.cpu_s, wall_s=res.wall_s,
               cpu_per_sim_s=res.cpu_per_sim_s, wall_per_sim_s=res.wall_per_sim_s,
               kinetic_energy=res.kinetic_energy, n_forces=int(res.f_norm.size))
    for k in SCALARS:
        out[k] = res.outcomes.get(k, math.nan)
    if ref is not None:
        for k, v in errors(res, ref).items():
            out[f"err_{k}"] = v
    out["warnings"] = " | ".join(res.warnings)
    out["message"] = res.message.replace("\n", " ")[:300]
    return out


# -- summaries of the rows ------------------------------------------------------------------

def _ok(rows, group=None):
    return [r for r in rows if r["status"] == "ok" and (group is None or r["group"] == group)]


def signed_changes(r: dict, ref: Reference) -> dict:
    """(value - reference mean) / reference mean of each scalar outcome of a row."""
    return {k: (r[k] - ref.mean[k]) / abs(ref.mean[k]) if ref.mean[k] else math.nan
            for k in SCALARS}


def noise_floor(ref: Reference) -> dict:
    """Per outcome, the error below which a single run is indistinguishable from the
    reference: 2 % or twice the spread of one run about a mean of n seeds,
    2 sqrt(1 + 1/n) sigma, whichever is larger."""
    n = ref.n_seeds
    return {k: max(TOLERANCE, 2.0 * ref.noise[k] * math.sqrt(1.0 + 1.0 / n))
            if math.isfinite(ref.noise[k]) else TOLERANCE for k in OUTCOMES}


def feature_table(rows: list[dict], ref: Reference, timing: dict | None = None) -> list[dict]:
    """One row per switched-off feature: the signed change of each scalar outcome against
    the reference, the force-PDF distance, the largest error, the CPU cost relative to the
    full model (``cost_ratio``: from ``timing``, :func:`time_settled`, the best of the
    repeats over the full model's best, on the settled pile; ``run_cost_ratio``: the whole
    deposition over the mean of the paper-setting seeds), and a verdict: "changes the answer"
    when some outcome moves by more than the noise floor (:func:`noise_floor`) *and* by more
    than any unchanged run showed (the reference runs and the paper-setting seeds)."""
    paper = _ok(rows, "paper")
    base_cost = float(np.mean([r["cpu_per_sim_s"] for r in paper])) if paper else math.nan
    unchanged = paper + _ok(rows, "reference")
    floor = noise_floor(ref)
    seen = {k: max([r[f"err_{k}"] for r in unchanged] + [floor[k]]) for k in OUTCOMES}
    out = []
    for r in rows:
        if r["group"] != "feature":
            continue
        entry = {"feature": r["label"], "status": r["status"]}
        if r["status"] == "ok":
            entry.update({f"change_{k}": v for k, v in signed_changes(r, ref).items()})
            entry["pdf_ks"] = r["err_pdf_ks"]
            entry["worst_change"] = r["err_worst"]
            entry["run_cost_ratio"] = r["cpu_per_sim_s"] / base_cost
            entry["cost_ratio"] = (min(timing[r["label"]]) / min(timing["full model"])
                                   if timing and r["label"] in timing and
                                   timing.get("full model") else entry["run_cost_ratio"])
            moved = [k for k in OUTCOMES if r[f"err_{k}"] > seen[k]]
            entry["changes"] = ", ".join(moved)
            entry["verdict"] = "changes the answer" if moved else "no measurable change"
        entry["noise"] = max(seen.values())
        out.append(entry)
    return out


def key_numbers(rows: list[dict], ref: Reference) -> dict:
    """The closing note's numbers: the paper setting's errors and cost, the reference's noise,
    the fastest run within 2 % on every outcome (or None), the fastest within the noise."""
    ok = _ok(rows)
    paper = [r for r in ok if r["group"] == "paper"]
    paper0 = next((r for r in paper if int(r["seed"]) == 0), None)

    def passes(r, limit):
        return all(r[f"err_{k}"] <= limit(k) for k in OUTCOMES)

    candidates = [r for r in ok if r["group"] != "reference"]
    within = sorted((r for r in candidates if passes(r, lambda k: TOLERANCE)),
                    key=lambda r: r["cpu_per_sim_s"])
    own = {k: max(r[f"err_{k}"] for r in paper) if paper else math.nan for k in OUTCOMES}
    # "Within 2 % or within the noise": an error below the noise floor is no measured effect.
    floor = noise_floor(ref)
    within_noise = sorted((r for r in candidates if passes(r, lambda k: floor[k])),
                          key=lambda r: r["cpu_per_sim_s"])
    return {
        "reference_noise": ref.noise, "reference_mean": ref.mean, "reference_seeds": ref.n_seeds,
        "paper": paper0 and {k: paper0[k] for k in ("cpu_per_sim_s", "wall_per_sim_s",
                                                   "steps_per_contact", "dt_over_dt_crit")}
        | {f"err_{k}": paper0[f"err_{k}"] for k in OUTCOMES + ("worst",)},
        "paper_seed_worst_errors": [r["err_worst"] for r in paper],
        "fastest_within_2pct": within[0]["label"] if within else None,
        "fastest_within_2pct_cpu_per_sim_s": within[0]["cpu_per_sim_s"] if within else None,
        "within_2pct": [r["label"] for r in within],
        "noise_floor": floor,
        "within_2pct_or_noise": [(r["label"], r["cpu_per_sim_s"]) for r in within_noise],
        "paper_setting_max_errors": own,
        "failed": [r["label"] for r in rows if r["status"] != "ok"],
    }
