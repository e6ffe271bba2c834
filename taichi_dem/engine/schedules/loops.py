"""Schedules: the loop order of the step's phases (:mod:`taichi_dem.engine.phases`), and nothing
else.

- ``serial``: K steps inside one kernel whose outer loop is serialized: one task, one thread,
  no dispatch per step (on a 2-core CPU each parallel loop costs 45-85 us to dispatch, more
  than a few thousand disks' arithmetic: docs/PERFORMANCE.md). Half table.
- ``team``: K steps inside one kernel on T persistent CPU threads met at spin barriers
  (:mod:`taichi_dem.engine.schedules.team`): the serial loop split over the threads. Half table.
- ``parallel``: one kernel launch per step, each phase a parallel loop; forces gathered. Full
  table. For large N and GPUs.

Each schedule offers ``prime(p)`` (build the table and evaluate the forces of the loaded
state, with no time step) and ``advance(k, p) -> steps done`` (stops early once a kernel has
raised an error flag).
"""

import taichi as ti

from ...core.errors import ConfigError
from ..flags import OK
from ..neighbours.contacts import FULL, HALF, RowsBefore
from ..physics.forces import DIRECT
from .team import FAIL as TEAM_FAIL
from .team import STRIDE as TEAM_STRIDE
from .team import make_team

TEAM_MAX_STEPS = 100_000_000  # up to 5 T barrier arrivals a step (rebuilds) count in an i32
# "auto" on the CPU: team mode from this many disks (on one thread it runs the serial mode),
# serial below (a team's barriers and cross-thread traffic do not pay for a few hundred).
TEAM_MIN_N = 2_000
TABLE_KIND = {"serial": HALF, "team": HALF, "parallel": FULL}


def choose(mode: str, rt, n: int) -> str:
    """The schedule wanted for numerics.mode on this runtime: ``auto`` is team on a CPU from
    TEAM_MIN_N disks, serial below, parallel off the CPU. (A team is made later, once the
    engine's fields exist: see :func:`team_or_serial`.)"""
    if mode == "team" or (mode == "auto" and rt.is_cpu and n >= TEAM_MIN_N):
        if not rt.is_cpu and mode == "team":
            raise ConfigError(f"numerics.mode = 'team' runs on the CPU only (arch {rt.arch}); "
                              "use 'parallel' or 'auto'")
        return "team"
    if mode == "auto":
        return "serial" if rt.is_cpu else "parallel"
    return mode


def team_or_serial(name: str, rt, n: int, dim: int = 2):
    """(name, Team or None): the team's threads for ``team`` if they meet (else serial, with
    a warning, or on one thread). Its handshake launches a kernel, which fixes the SNode tree:
    call it after every field of the engine exists."""
    if name != "team":
        return name, None
    team = make_team(rt, n, dim)
    return ("team", team) if team is not None else ("serial", None)


def build(name: str, ph, P, team, rt) -> "Schedule":
    if name == "team":
        return team_schedule(ph, P, team)
    return parallel(ph, P, rt.is_cpu) if name == "parallel" else serial(ph, P)


class Schedule:
    """``name``, ``table_kind`` (the contact table it needs), ``max_steps`` (per launch)."""

    def __init__(self, name, table_kind, advance, prime, max_steps=2**31 - 1, team=None):
        self.name, self.table_kind, self.max_steps, self.team = name, table_kind, max_steps, team
        self.advance, self.prime = advance, prime

    def failed(self) -> bool:
        """True once the team's threads lost each other (a barrier gave up)."""
        return self.team is not None and self.team.failed()


def serial(ph, P) -> Schedule:
    flags, n = ph.flags, ph.n

    @ti.kernel
    def advance(n_steps: ti.i32, p: P, moving: ti.i32) -> ti.i32:
        # One pass per disk does the previous step's kick, this step's drift, the rebuild
        # test and the body and wall forces (they need only the disk itself): the same
        # arithmetic as separate loops, one trip through memory. moving = 0 primes instead
        # (:func:`_primed`): no kick, drift or walls' step, a rebuild forced.
        if not moving:
            ph.table.need[None] = 1
        done = 0
        ti.loop_config(serialize=True)
        for s in range(n_steps):
            if flags.code[None] == OK:
                # One call of the body forces, not one per branch: each call site is its
                # own copy of the wall code for Taichi to transform and compile
                for i in range(n):
                    if moving:
                        if s > 0:
                            ph.kick(i, p)
                        ph.drift(i, p)
                    ph.body_forces(i, p)
                # Tested once here: the rebuild's loops over every grid cell each test the
                # request themselves (the parallel mode needs that), which cost a step 1.8 ns
                # a cell when nothing is due (a 3D box's cells outnumber its spheres)
                if ph.table.need[None]:
                    ph.rebuild()
                for i in range(n):
                    ph.pair_forces(i, p, DIRECT, 0, 0)
                if moving:
                    ph.move_walls(p)
                done += 1
        if done > 0 and moving:
            ti.loop_config(serialize=True)
            for i in range(n):
                ph.kick(i, p)
        return done

    return Schedule("serial", HALF, *_primed(advance))


def _primed(kernel):
    """(advance, prime) from one kernel ``kernel(n_steps, p, moving)``: its priming call
    (moving = 0, one step) builds the table and evaluates the forces of the loaded state
    with no motion, so no second kernel repeats the force code (a compile of about a
    second each, per scene variant, and a load from the kernel cache after)."""
    return (lambda k, p: kernel(k, p, 1)), (lambda p: kernel(1, p, 0))


def team_schedule(ph, P, team) -> Schedule:
    flags, table, n_team = ph.flags, ph.table, team.threads

    @ti.kernel
    def advance(n_steps: ti.i32, p: P, moving: ti.i32) -> ti.i32:
        # The serial step split over the team's threads: phase A (kicks, drift, rebuild test,
        # body and wall forces of the thread's own disks), barrier; if a rebuild is due:
        # thread 0 bins, barrier, all build their disks' rows, barrier, thread 0 ends the
        # build and rebalances, barrier; then phase B (pairs from the own disks' half table),
        # barrier. Only the rebuild writes flags, and every thread reads them after it: all
        # threads take the same branches, so none waits at a barrier alone. moving = 0
        # primes (_primed): phase A without kick or drift, a rebuild forced, and the split
        # kept (a fresh one, or a checkpoint's).
        for _ in range(1):
            team.reset()
            team.done[None] = 0
            team.find_windows(table)
            if not moving:
                table.need[None] = 1
        for u in range(n_team * TEAM_STRIDE):
            if u % TEAM_STRIDE == 0:
                t = u // TEAM_STRIDE
                lo, hi, recv = team.lo[t], team.lo[t + 1], team.recv_end(t)
                passed = 0
                s = 0
                go = flags.code[None] == OK and team.sync[TEAM_FAIL] == 0
                while go and s < n_steps:
                    for i in range(lo, hi):
                        if moving:
                            if s > 0:
                                if i < recv:
                                    team.fold(i, ph.state)
                                ph.kick(i, p)
                            ph.drift(i, p)
                        ph.body_forces(i, p)
                    passed = team.barrier(passed)
                    # Every thread reads the request; thread 0 clears it only two barriers
                    # later, and only phase A sets it: all take the same branch. Without a
                    # rebuild, phase B follows at once: the barrier above saw every phase A.
                    if table.need[None]:
                        if t == 0:
                            ph.bin_disks()
                        passed = team.barrier(passed)
                        for i in range(lo, hi):
                            team.note_touching(table, i)  # the old row, for the split
                            ph.build_slots(i, None)
                        passed = team.barrier(passed)
                        if t == 0:
                            table.finish_build()
                            if moving:
                                team.rebalance(table)
                            team.find_windows(table)
                        passed = team.barrier(passed)  # the new split, seen by all
                    lo, hi, recv = team.lo[t], team.lo[t + 1], team.recv_end(t)
                    go = flags.code[None] == OK and team.sync[TEAM_FAIL] == 0
                    for i in range(lo, hi):
                        ph.pair_forces(i, p, team, t, hi)
                    if t == 0 and moving:  # phase B reads no wall
                        ph.move_walls(p)
                    passed = team.barrier(passed)
                    s += 1
                if s > 0:
                    for i in range(lo, hi):
                        if i < recv:
                            team.fold(i, ph.state)
                        if moving:
                            ph.kick(i, p)
                if t == 0:
                    team.done[None] = s
        return team.done[None]

    advance_k, prime = _primed(advance)
    return Schedule("team", HALF, advance_k, prime, TEAM_MAX_STEPS, team)


def parallel(ph, P, serial_rebuild: bool) -> Schedule:
    """``serial_rebuild``: the rebuild as one serialized task (on a CPU, where every parallel
    loop of the rebuild would cost a dispatch)."""
    n = ph.n

    @ti.kernel
    def step(first: ti.i32, p: P, moving: ti.i32):
        # Three tasks a step: [kick of the last step, drift, rebuild test], [rebuild, only if
        # needed], [all forces, gathered]. The chunk's last kick is ``finish``. moving = 0
        # primes (schedules._primed): no kick, drift or walls' step, a rebuild forced.
        if not moving:
            ph.table.need[None] = 1
        for i in range(n):
            if moving:
                if not first:
                    ph.kick(i, p)
                ph.drift(i, p)
        if ti.static(serial_rebuild):
            ti.loop_config(serialize=True)
            for _ in range(1):
                if ph.table.need[None]:  # one test, not one per grid cell (the serial mode's)
                    ph.rebuild()
        else:
            ph.rebuild()
        for i in range(n):
            ph.all_forces(i, p)
        if ti.static(ph.walls.moving):
            ti.loop_config(serialize=True)
            for _ in range(1):
                if moving:
                    ph.move_walls(p)

    @ti.kernel
    def finish(p: P):
        for i in range(n):
            ph.kick(i, p)

    def run(k: int, p, moving: int) -> int:
        for s in range(k):
            step(int(s == 0), p, moving)
        if moving:
            finish(p)
        return k

    return Schedule("parallel", FULL, *_primed(run))


def convert_table(ph) -> None:
    """Rebuild the table from the current positions, carrying every spring over from either
    side of its pair: the way from a half table to a full one and back. The build reads
    other disks' old rows while it rewrites the table, so it reads them from a copy, freed
    after."""
    rows = RowsBefore(ph.table)

    @ti.kernel
    def convert():
        ph.table.need[None] = 1
        ph.rebuild_loops(rows)
        ph.table.finish_build()

    convert()
    rows.release()
