"""Mutation check: does the suite fail on an engine that is wrong in a known way?

``python -m tests.mutants`` copies the package to a temporary folder once per mutant, makes
the mutant's one textual change there, and runs the tests named for it against that copy
(``PYTHONPATH`` first, so the copy is what they import). A mutant is *killed* when those tests
fail; the table says which test killed it. ``--only NAME`` runs one mutant, ``--list`` lists
them. The names and changes are those of docs/RELIABILITY.md, section 6: each was a wrong
engine the suite once let pass, or caught only through the golden states, which guard
refactors but validate nothing (so the killing tests here are physics tests).
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


# The physics tests, against analytic results (never the golden or exact states): every
# engine mutant must fail one of them. -x stops at the first that fails.
PHYSICS = ("tests/test_contact_law.py", "tests/test_analytic_motion.py",
           "tests/test_rotation.py", "tests/test_hertz_mindlin.py", "tests/test_history.py",
           "tests/test_friction_cap.py", "tests/test_rolling_resistance.py",
           "tests/test_energy.py")

@dataclass(frozen=True)
class Mutant:
    name: str
    path: str  # under taichi_dem/
    before: str  # the exact text, once in the file
    after: str
    tests: tuple[str, ...] = PHYSICS  # pytest files or node ids, one of which must fail


CONTACT_LAW = "engine/physics/contact_law.py"
FORCES = "engine/physics/forces.py"
ROLLING = "parts/rolling_epsd.py"
MUTANTS: tuple[Mutant, ...] = (
    # The three the suite let live (issue 29), and the two only the golden states caught.
    Mutant("auto-load-ignored", "engine/schedules/calibrate.py",
           "loaded = others == others and cores - others < team.threads - LOAD_SLACK",
           "loaded = False",
           ("tests/test_team.py::"
            "test_the_load_look_sees_a_busy_process_and_the_probe_picks_serial",)),
    Mutant("rolling-cap-no-abs", ROLLING, "if ti.abs(total) > cap:", "if total > cap:"),
    Mutant("wall-rolling-inertia-no-mR2", FORCES,
           "i_r = props.inertia[i] + m_i * r_i * r_i", "i_r = props.inertia[i]"),
    Mutant("m-eff-from-m-i-twice", "engine/neighbours/contacts.py",
           "ti.sqrt(m_i * m_j / (m_i + m_j))", "ti.sqrt(m_i * m_i / (m_i + m_i))"),
    Mutant("sliding-reset-no-dashpot", CONTACT_LAW,
           "xi = (f_t - b_t * v_t) / k_t", "xi = f_t / k_t"),
    # Others a wrong engine could plausibly have.
    Mutant("coulomb-cap-no-abs", CONTACT_LAW, "f_max = mu * ti.abs(f_n)", "f_max = mu * f_n"),
    Mutant("spring-not-projected", CONTACT_LAW,
           "xi = xi_old - xi_old.dot(n) * n + v_t * dt", "xi = xi_old + v_t * dt"),
    Mutant("normal-dashpot-half", "parts/damping_viscoelastic.py",
           "2.0 * material.zeta_n", "material.zeta_n"),
    Mutant("normal-not-clamped", CONTACT_LAW, "f_n = ti.max(f_n, 0.0)", "f_n = f_n"),
    Mutant("hertz-linear-in-delta", "parts/normal_hertz.py", "return p.hz_kn * a, a",
           "return p.hz_kn * delta, a"),
    Mutant("tsuji-stiffness-not-1.5", "parts/normal_hertz.py",
           "p.damp_c * ti.sqrt(1.5 * k_n) * s_m", "p.damp_c * ti.sqrt(k_n) * s_m"),
    Mutant("rolling-stiffness-one-r", ROLLING, "k_r = p.roll_k * r_star * r_star * k_n\n"
           "        damp = 2.0 * p.zeta_roll * ti.sqrt(inertia_roll * k_r) * w_rel\n",
           "k_r = p.roll_k * r_star * k_n\n"
           "        damp = 2.0 * p.zeta_roll * ti.sqrt(inertia_roll * k_r) * w_rel\n"),
    Mutant("spin-kick-half", "engine/physics/integrate.py",
           "state.omega[i] + h * state.torque[i] * props.inv_inertia[i]",
           "state.omega[i] + 0.5 * h * state.torque[i] * props.inv_inertia[i]"),
    Mutant("rotational-drag-sign", FORCES, "torque -= p.gamma_r * props.inertia[i] * w_i",
           "torque += p.gamma_r * props.inertia[i] * w_i"),
    Mutant("translational-drag-no-mass", FORCES, "force -= p.gamma_t * m_i * v_i",
           "force -= p.gamma_t * v_i"),
    Mutant("wall-friction-torque-sign", FORCES,
           "torque += r_i * lever_cross(n, f_t)\n    if ti.static(model.has_rolling):",
           "torque -= r_i * lever_cross(n, f_t)\n    if ti.static(model.has_rolling):"),
    Mutant("pair-torque-sign-gather", FORCES,
           "torque += r_i * lever_cross(n, f_t)\n            if ti.static(model.has_rolling",
           "torque -= r_i * lever_cross(n, f_t)\n            if ti.static(model.has_rolling"),
)


def _apply(m: Mutant, root: Path) -> None:
    target = root / "taichi_dem" / m.path
    text = target.read_text()
    count = text.count(m.before)
    if count != 1:
        raise SystemExit(f"mutant {m.name}: {m.before!r} is in {m.path} {count} times, not once: "
                         f"the source moved on; update the mutant")
    target.write_text(text.replace(m.before, m.after))


def run(m: Mutant, timeout: float) -> tuple[bool, str, float]:
    """(killed, the failing tests or the reason it lived, seconds)."""
    with tempfile.TemporaryDirectory(prefix=f"mutant_{m.name}_") as tmp:
        copy = Path(tmp)
        shutil.copytree(ROOT / "taichi_dem", copy / "taichi_dem",
                        ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copytree(ROOT / "tests", copy / "tests",
                        ignore=shutil.ignore_patterns("__pycache__"))
        shutil.copytree(ROOT / "assets", copy / "assets")
        shutil.copy(ROOT / "pyproject.toml", copy / "pyproject.toml")
        _apply(m, copy)
        env = dict(os.environ, PYTHONPATH=str(copy))
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                               "-o", "addopts=", "-x", *m.tests], cwd=copy, env=env,
                              capture_output=True, text=True, timeout=timeout)
        took = time.perf_counter() - start
        failed = [line.split(" ", 1)[1].split(" - ")[0] for line in done.stdout.splitlines()
                  if line.startswith("FAILED ")]
        if done.returncode == 1 and failed:
            return True, ", ".join(failed), took
        tail = done.stdout.strip().splitlines()[-1:] or ["no output"]
        return False, f"exit {done.returncode}: {tail[0]}", took


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--only", help="run this mutant alone")
    p.add_argument("--list", action="store_true", help="list the mutants and exit")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per mutant")
    args = p.parse_args(argv)
    chosen = [m for m in MUTANTS if args.only in (None, m.name)]
    if args.list or not chosen:
        for m in MUTANTS:
            print(f"{m.name}: {m.path}: {m.before!r} -> {m.after!r}")
        return 0 if args.list else 2
    print("| mutant | change | killed by | s |\n|---|---|---|---|")
    lived = 0
    for m in chosen:
        killed, why, took = run(m, args.timeout)
        lived += not killed
        verdict = why if killed else f"LIVED ({why})"
        before, after = (t.replace("\n", " / ").strip() for t in (m.before, m.after))
        print(f"| {m.name} | `{m.path}`: `{before}` -> `{after}` | "
              f"{verdict} | {took:.0f} |", flush=True)
    return 1 if lived else 0


if __name__ == "__main__":
    sys.exit(main())
