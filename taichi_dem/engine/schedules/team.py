"""A team of persistent CPU threads inside one kernel, met at spin barriers ("team" mode).

Why: on a 2-core CPU each parallel top-level loop costs 45-85 us to dispatch (measured:
docs/PERFORMANCE.md),
as much as a whole step of the 3,600-disk scene, so the parallel mode cannot pay below tens of
thousands of disks and the serial mode leaves a core idle. Here one kernel launch runs K steps
on T threads that never return to the pool between phases: they meet at barriers built from
atomics (~0.1-1 us each) instead.

How the threads get started: Taichi's CPU backend splits a top-level loop into tasks of at
least 512 iterations (``loop_config(block_dim=...)`` is overridden by its adaptive block size),
so a loop over ``range(T * STRIDE)`` whose first iteration of each STRIDE runs the team body
gives T tasks, each on its own pool thread. The pool must have at least T threads, or the
first task would wait for a partner that never starts: :func:`handshake` checks that before a
simulation uses the mode, and every barrier gives up (setting ``fail``) after ``SPIN_LIMIT``
spins rather than hang.

Work split: thread t owns the disks [lo[t], lo[t+1]) (balanced by neighbour count at every
table build). In the half loop a pair's force goes to j directly when t owns j, else into
``cross_force[t, j]``, which j's owner folds into j's total after the next barrier: no atomics,
and the sums are in a fixed order, so a run is reproducible for a given thread count. A half
table lists only j > i, so only a lower thread's disks send shares, and only to their
partners: thread t folds just the disks [lo[t], recv_end[t]) up to the highest partner of a
lower thread's disk (in cell order a thin layer at the boundary, not its whole range). The
others' buffers hold zeros: skipping them changes no sum.
"""

import time
import warnings

import taichi as ti

from ...core.errors import ConfigError
from ..physics.geometry import spin_zero
from ..state import spin_field

STRIDE = 1024  # >= Taichi's largest adaptive CPU block (1024): one team member per task
SPIN_LIMIT = 2_000_000_000  # spins (tens of seconds, not forever) before a barrier gives up
HANDSHAKE_SPINS = 50_000_000  # ~1 s: the team's first meeting
BAR, FAIL, SPINS = 16, 17, 18  # entries of Team.sync: arrivals, timed out, spin limit


@ti.data_oriented
class Team:
    """Sync fields of a T-thread team over n disks."""

    def __init__(self, threads: int, n: int, real, dim: int = 2):
        self.threads = int(threads)
        self.n = n
        self.dim = dim
        # The spinning threads hammer the barrier's cache line: it must hold nothing that
        # working threads read (a shared 0-d field there made a step 1.7x slower). Entries
        # 16-18 of a 48-entry array sit 64 bytes from either end, on lines of their own.
        self.sync = ti.field(ti.i32, shape=48)  # [BAR]: arrivals since the launch, [FAIL]
        self.done = ti.field(ti.i32, shape=())  # steps done by the last launch
        self.sync[SPINS] = SPIN_LIMIT
        self.lo = ti.field(ti.i32, shape=self.threads + 1)
        # scratch, not state (registry: a leading underscore): found again at every launch
        self._recv_end = ti.field(ti.i32, shape=self.threads)
        self.cross_force = ti.Vector.field(dim, real, shape=(self.threads, n))
        self.cross_torque = spin_field(dim, real, (self.threads, n))
        # each disk's touching slots before the last build overwrote its row (the split)
        self.touching_before = ti.field(ti.i32, shape=n)
        self.split_evenly()

    def split_evenly(self) -> None:
        T, n = self.threads, self.n
        for t in range(T + 1):
            self.lo[t] = t * n // T

    @ti.func
    def reset(self):
        """At the launch, before the team loop (a separate top-level loop: no race)."""
        self.sync[BAR] = 0

    @ti.func
    def barrier(self, passed):
        """Wait until all T threads have arrived here (their ``passed``-th barrier); returns
        the new count; gives up after ``sync[SPINS]`` spins (:func:`_limited_barrier`)."""
        return _limited_barrier(self, passed, self.sync[SPINS])

    def failed(self) -> bool:
        return bool(self.sync[FAIL])

    @ti.func
    def share(self, state, t, own_end, j, f, tau_j, rotation: ti.template()):
        """The half loop's accumulator (forces.DirectSums on one thread): thread t adds the
        reaction -f and torque tau_j of a pair to j if it owns j (j < own_end: the half table
        has j > i >= the thread's first disk), else leaves them for j's owner to fold."""
        if j < own_end:
            state.force[j] = state.force[j] - f
            if ti.static(rotation):
                state.torque[j] = state.torque[j] + tau_j
        else:
            self.cross_force[t, j] = self.cross_force[t, j] - f
            if ti.static(rotation):
                self.cross_torque[t, j] = self.cross_torque[t, j] + tau_j

    @ti.func
    def fold(self, i, state):
        """Add the forces other threads left for disk i to its totals, and clear them."""
        f = state.force[i]
        tau = state.torque[i]
        for t in ti.static(range(self.threads)):
            f += self.cross_force[t, i]
            tau += self.cross_torque[t, i]
            self.cross_force[t, i] = f * 0.0
            self.cross_torque[t, i] = spin_zero(self.cross_force.dtype, self.dim)
        state.force[i] = f
        state.torque[i] = tau

    @ti.func
    def find_windows(self, table):
        """Each thread's fold window [lo[t], recv_end[t]): the disks of t listed by a lower
        thread's disk (half table: j > i). Serial; after every build and rebalance, and at
        every launch (a build by another kernel, a restored checkpoint, a renumbering)."""
        top = -1
        self._recv_end[0] = self.lo[0]
        for t in range(1, self.threads):
            for i in range(self.lo[t - 1], self.lo[t]):
                for k in range(table.count[i]):
                    top = ti.max(top, table.partner[i, k])
            self._recv_end[t] = ti.min(ti.max(top + 1, self.lo[t]), self.lo[t + 1])

    @ti.func
    def recv_end(self, t):
        return self._recv_end[t]

    @ti.func
    def note_touching(self, table, i):
        """Before disk i's row is rebuilt: how many of its pairs touch (for the split)."""
        self.touching_before[i] = table.touching_in_row(i)

    @ti.func
    def _cost(self, table, i):
        """Work of disk i in a step, in neighbour slots of the table just built: a touching
        pair (last step's, noted before the build) costs about three non-touching ones, a
        disk's integration and walls about two."""
        return table.count[i] + 2 * self.touching_before[i] + 2

    @ti.func
    def rebalance(self, table):
        """Split the disks into T index ranges of about the same cost (after a build whose
        disks all went through :meth:`note_touching`). Serial."""
        total = 0
        for i in range(self.n):
            total += self._cost(table, i)
        t = 1
        acc = 0
        self.lo[0] = 0
        for i in range(self.n):
            if t < self.threads and acc * self.threads >= t * total:
                self.lo[t] = i
                t += 1
            acc += self._cost(table, i)
        while t <= self.threads:
            self.lo[t] = self.n
            t += 1


def handshake(team: Team) -> bool:
    """True if T pool threads really run the team's tasks at once (they all pass a barrier)."""

    @ti.kernel
    def meet():
        for _ in range(1):
            team.reset()
            team.sync[FAIL] = 0
        for u in range(team.threads * STRIDE):
            if u % STRIDE == 0:
                passed = 0
                for _k in range(3):
                    passed = team.barrier(passed)

    team.sync[SPINS] = HANDSHAKE_SPINS
    meet()
    ok = team.sync[FAIL] == 0 and team.sync[BAR] == 3 * team.threads
    team.sync[FAIL] = 0
    team.sync[SPINS] = SPIN_LIMIT
    return bool(ok)


def make_team(rt, n: int, dim: int = 2):
    """A :class:`Team` of the CPU pool's threads over n disks, or None (with a warning when
    the threads did not meet) where the team mode cannot run: then the serial mode runs."""
    if not rt.is_cpu:
        raise ConfigError(f"numerics.mode = 'team' runs on the CPU only (arch {rt.arch}); use "
                          "'parallel' or 'auto'")
    threads = rt.threads or ti.lang.impl.current_cfg().cpu_max_num_threads
    if threads < 2:
        return None
    team = Team(threads, n, rt.real, dim)
    if not handshake(team):
        warnings.warn(f"numerics.mode = 'team': the {threads} CPU threads did not meet within "
                      "a second (a loaded machine?); running the serial mode", RuntimeWarning,
                      stacklevel=4)
        return None
    return team


@ti.func
def _limited_barrier(team: ti.template(), passed, limit):
    """Wait until the team's T threads have arrived at their ``passed``-th barrier, giving up
    (setting ``fail``) after ``limit`` spins; returns the new count. Atomic reads in the
    spin: plain loads could be hoisted out of it."""
    target = (passed + 1) * team.threads
    ti.atomic_add(team.sync[BAR], 1)
    spins = 0
    while (ti.atomic_add(team.sync[BAR], 0) < target
           and ti.atomic_add(team.sync[FAIL], 0) == 0):
        spins += 1
        if spins >= limit:
            team.sync[FAIL] = 1
    return passed + 1


def barrier_seconds(team: Team, barriers: int, spin_limit: int) -> float:
    """Wall seconds per barrier of the team passing ``barriers`` barriers with no work
    between them, each giving up after ``spin_limit`` spins (then inf: a thread was not
    running). The launch and the pool threads' wake-up (a first barrier with the usual
    limit) are taken out: the time of a call with no probe barrier is subtracted. On an
    idle machine a barrier costs 0.1 - 1 us; where another process holds a core, a thread
    is descheduled for a time slice (milliseconds) and the team waits for it."""

    @ti.kernel
    def meet(k: ti.i32, limit: ti.i32):
        for _ in range(1):
            team.reset()
            team.sync[FAIL] = 0
        for u in range(team.threads * STRIDE):
            if u % STRIDE == 0:
                passed = team.barrier(0)  # everyone awake
                for _k in range(k):
                    passed = _limited_barrier(team, passed, limit)

    def timed(k: int) -> float:
        start = time.perf_counter()
        meet(k, spin_limit)
        return time.perf_counter() - start

    meet(1, spin_limit)  # compile (or load) the kernel: untimed
    base = timed(0)
    elapsed = timed(barriers)
    stalled = bool(team.sync[FAIL])
    team.sync[FAIL] = 0
    return float("inf") if stalled else max(elapsed - base, 0.0) / barriers
