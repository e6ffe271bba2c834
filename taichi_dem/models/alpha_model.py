"""A vector (alpha-) model in the spirit of Socolar (PRE 57, 3204, 1998) on the brick lattice.

What Socolar's model is, from what could be read of it (his abstract; the full text was not
available here): a lattice model like the q-model that "ensures balance of all components of
forces and torques at each site", with "random variables at each site, consistent with the
assumption of cohesionless grains", generated layer by layer, fast. The rules below are this
project's own reconstruction under those constraints, not his paper's equations.

Rules implemented (lattice of :class:`taichi_dem.models.qmodel.BrickLattice`, disks of unit
diameter and unit weight, forces in grain weights, torques in units of force x radius):

1. Contacts. Each site touches its two lower neighbours at 60 degrees below the horizontal
   (unit normals n_L = (-1/2, -sqrt3/2), n_R = (1/2, -sqrt3/2), centre to contact) and its two
   neighbours in the same row. The reaction of a lower neighbour on the site is
   f_k = N_k (-n_k) + T_k t_k, t_k = perp(n_k) = (-n_ky, n_kx), with N_k >= 0 (no tension)
   and |T_k| <= mu N_k (Coulomb); its torque on the site is T_k, and on the neighbour below
   also T_k (friction turns both the same way). Same-row contacts are frictionless: a normal
   force H >= 0 through both centres.
2. Balance. With P = -(weight + forces from the upper neighbours) and tau = -(their torques),
   a site whose same-row contacts push it by h (x component, h = H_left - H_right) needs
   f_L + f_R = P - h e_x and T_L + T_R = tau: three equations, four lower unknowns and h.
   Solution: T_L = tau/2 - u, T_R = tau/2 + u,
   N_L,R = (P_y - u) / sqrt3 +- (P_x - h - sqrt3/2 tau); u and h are the free variables.
3. Admissible set. N >= 0 and Coulomb at both lower contacts are six linear inequalities in
   (u, h): a convex polygon. Eliminating u (Fourier-Motzkin) gives the interval of h.
   It is never empty when mu_wall >= mu: a site whose inputs obey Coulomb can always be
   balanced, with a margin of one grain weight (the vertex check in docs/MODELS.md).
4. Same-row forces. They are not drawn: they are the least non-negative forces that make
   every site admissible. With H_k the force on the left of site k (H_0 and H_n the wall
   contacts of a walled row, H_n = H_0 around a periodic row), site k is pushed by
   h_k = H_k - H_(k+1), and rule 3 asks lo_k <= H_k - H_(k+1) <= hi_k: difference
   constraints whose component-wise least solution H >= 0 is found by a vectorised
   Bellman-Ford iteration (it exists: no cycle gains weight, as lo_k <= hi_k; around a
   periodic row it needs sum lo <= 0 <= sum hi). So same-row contacts carry force only where
   the two lower contacts alone cannot hold a site, and only as far as needed.
5. Random choice. The *alpha* variable, uniform on [0, 1] (or drawn by a callable), picks
   u = u_lo + alpha (u_hi - u_lo) in the admissible interval of u at that h.
6. Boundaries (see BrickLattice). Walls are rough: the end sites of even rows rest on fixed
   wall grains (friction ``mu_wall``), and the ends of every row push on the wall
   horizontally (frictionless). The last row rests on fixed floor grains (friction mu).

Where this may differ from Socolar: his lattice, the contacts per grain, the distribution of
his random variables and whether same-row contacts exist are unknown here. Rule 1 with only
the two lower contacts (no same-row forces) is the literal reading of the issue, but it is not
closed: a lower contact with a weak partner cannot take the torque of an incoming frictional
force of one sign, and in practice some site's admissible interval is empty after 2 to about
300 rows for mu = 0.3, however alpha is drawn (measured, docs/MODELS.md). The frictionless
same-row contacts of rules 1 and 4 are the smallest addition that makes every site solvable.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from taichi_dem.core.errors import ConfigError, SimulationError
from taichi_dem.models.qmodel import FLOOR, ROW_PITCH, WALL_LEFT, WALL_RIGHT, BrickLattice

C = ROW_PITCH  # sqrt(3)/2
N_LOWER = np.array([[-0.5, -C], [0.5, -C]])  # centre -> contact, lower-left and lower-right
T_LOWER = np.stack([-N_LOWER[:, 1], N_LOWER[:, 0]], axis=1)  # perp(n): (c, -1/2), (c, 1/2)
WEIGHT = np.array([0.0, -1.0])  # one grain weight
_MU_MAX = 1.7  # the elimination needs mu < 2 C (the lower-bound rows keep their sign)
_REL_TOL = 1e-9  # an admissible interval may be empty by this much (round-off), times load
_ROUND_OFF = 1e-13  # convergence of the same-row iteration, relative to the row's loads

# Contact kinds in ContactTable.kind.
BOND, LATERAL, WALL_GRAIN, FLOOR_GRAIN, WALL_SIDE = 0, 1, 2, 3, 4

AlphaDistribution = str | Callable[[np.random.Generator, int], np.ndarray]


@dataclass(frozen=True)
class ContactTable:
    """Every contact of a realisation, one row each (K rows), for checks and drawing.

    a, b: flat site ids (d * L + i) of the two grains; b = -1 for a fixed grain or wall.
    kind: BOND, LATERAL, WALL_GRAIN, FLOOR_GRAIN, WALL_SIDE. point: contact point (K, 2);
    normal: unit vector from a's centre to the point; force: force on a (on b: minus it), in
    grain weights; mu: the friction coefficient that bounds it (0 for frictionless contacts).
    """

    a: np.ndarray
    b: np.ndarray
    kind: np.ndarray
    point: np.ndarray
    normal: np.ndarray
    force: np.ndarray
    mu: np.ndarray


def _draw(dist: AlphaDistribution, rng: np.random.Generator, size: int) -> np.ndarray:
    if callable(dist):
        x = np.asarray(dist(rng, size), dtype=float).reshape(-1)
        if x.shape != (size,) or not np.all((x >= 0.0) & (x <= 1.0)):
            raise ConfigError(f"an alpha distribution must return {size} values in [0, 1]")
        return x
    if dist == "uniform":
        return rng.random(size)
    raise ConfigError(f"alpha distribution {dist!r}: use 'uniform' or a callable")


def _constraints(P: np.ndarray, tau: np.ndarray, mu_l: np.ndarray, mu_r: np.ndarray):
    """Rows a_u u + a_h h <= b of rule 3, each (6, L): Coulomb +- at L, at R, N_L, N_R >= 0."""
    k_l, k_r = mu_l / (2 * C), mu_r / (2 * C)
    g = P[:, 0] - C * tau
    py = P[:, 1]
    one = np.ones_like(py)
    a_u = np.stack([k_l - 1, 1 + k_l, 1 + k_r, k_r - 1, one / (2 * C), one / (2 * C)])
    a_h = np.stack([mu_l, mu_l, -mu_r, -mu_r, one, -one])
    b = np.stack([k_l * py + mu_l * g - tau / 2, k_l * py + mu_l * g + tau / 2,
                  k_r * py - mu_r * g - tau / 2, k_r * py - mu_r * g + tau / 2,
                  py / (2 * C) + g, py / (2 * C) - g])
    return a_u, a_h, b


_UPPER, _LOWER = (1, 2, 4, 5), (0, 3)  # rows with a_u > 0 and a_u < 0 (mu < 2 C)


def _h_interval(a_u, a_h, b):
    """Projection of the admissible polygon on h (Fourier-Motzkin elimination of u)."""
    lo = np.full(b.shape[1], -np.inf)
    hi = np.full(b.shape[1], np.inf)
    for i in _UPPER:
        for j in _LOWER:
            K = -a_u[j] * b[i] + a_u[i] * b[j]  # >= gamma h
            gamma = -a_u[j] * a_h[i] + a_u[i] * a_h[j]
            with np.errstate(divide="ignore", invalid="ignore"):
                bound = K / gamma
            hi = np.where(gamma > 0, np.minimum(hi, bound), hi)
            lo = np.where(gamma < 0, np.maximum(lo, bound), lo)
    return lo, hi


def _u_interval(a_u, a_h, b, h):
    r = (b - a_h * h) / a_u
    return r[list(_LOWER)].max(axis=0), r[list(_UPPER)].min(axis=0)


def _relax(H: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """One leftward and one rightward max-plus scan over a chain of len(lo) + 1 contacts:
    H_k >= H_(k+1) + lo_k for all k at once (H_k = max over j >= k of H_j + sum_k^(j-1) lo),
    then H_(k+1) >= H_k - hi_k likewise. Never lowers H (round-off of the sums included)."""
    c = np.concatenate([[0.0], np.cumsum(lo)])
    H = np.maximum(H, np.maximum.accumulate((H + c)[::-1])[::-1] - c)
    e = np.concatenate([[0.0], np.cumsum(hi)])
    return np.maximum(H, np.maximum.accumulate(H + e) - e)


def _least_lateral(lo: np.ndarray, hi: np.ndarray, periodic: bool) -> np.ndarray:
    """Rule 4: least H >= 0 with lo_k <= H_k - H_(k+1) <= hi_k for the n sites of a row.

    Returns H_0 .. H_n (walls) or H_0 .. H_(n-1) (periodic, H_n = H_0). Bellman-Ford by
    whole-row scans (:func:`_relax`) from H = 0: H rises monotonically to the least solution;
    each round settles every binding chain that runs one way, so a few rounds suffice. A
    periodic row is unrolled twice (a binding chain goes round at most once) and folded.
    """
    n = len(lo)
    reps = 2 if periodic else 1
    lo_u, hi_u = np.tile(lo, reps), np.tile(hi, reps)
    H = np.zeros(n * reps + 1)
    # Converged when nothing rises by more than round-off (a cycle of zero weight, e.g. a
    # frictionless site with lo = hi, may creep by an ulp per round).
    tol = _ROUND_OFF * (1.0 + n * (np.max(np.abs(lo)) + np.max(np.abs(hi))))
    for _ in range(4 * n + 8):
        new = _relax(H, lo_u, hi_u)
        if periodic:  # contact k and k + n are the same one
            ring = np.maximum(new[:n], new[n : 2 * n])
            ring[0] = max(ring[0], new[2 * n])
            new = np.concatenate([ring, ring, ring[:1]])
        if np.all(new - H <= tol):
            return new[:n] if periodic else new
        H = new
    raise SimulationError("alpha-model: no non-negative same-row forces balance this periodic "
                          "row (sum of the lower bounds > 0); use sides='walls'")


@dataclass(frozen=True)
class AlphaModelResult:
    """Forces of one realisation (grain weights). normal, tangential: (D, L, 2) N_k and T_k of
    the lower-left (k = 0) and lower-right (k = 1) contacts; lateral: (D, L + 1) same-row
    normal forces, column k on the left of site k (column n: right of the last site);
    h: (D, L) net same-row push on each site (rule 4); alpha: (D, L) the drawn variable
    (rule 5). NaN at padding sites (odd rows between walls)."""

    lattice: BrickLattice
    mu: float
    mu_wall: float
    normal: np.ndarray
    tangential: np.ndarray
    lateral: np.ndarray
    h: np.ndarray
    alpha: np.ndarray

    @property
    def period(self) -> float | None:
        """Row period in diameters (periodic sides), else None: contact points of the bonds
        that wrap around lie beyond the row's end, next to the upper grain."""
        return float(self.lattice.width) if self.lattice.periodic else None

    def contacts(self, grain_diameter: float = 1.0) -> ContactTable:
        """All contacts with their geometry and forces (see :class:`ContactTable`)."""
        lat = self.lattice
        L = lat.width
        pos = lat.positions(grain_diameter)
        rows = []
        for d in range(lat.depth):
            n = lat.row_size(d)
            i = np.arange(n)
            centre = pos[d, :n]
            for k, child in enumerate(lat.children(d)):
                child = child[:n]
                force = (self.normal[d, :n, k, None] * -N_LOWER[k]
                         + self.tangential[d, :n, k, None] * T_LOWER[k])
                kind = np.where(child >= 0, BOND, np.where(child == FLOOR, FLOOR_GRAIN,
                                                           WALL_GRAIN))
                b = np.where(child >= 0, (d + 1) * L + child, -1)
                mu = np.where(kind == WALL_GRAIN, self.mu_wall, self.mu)
                rows.append((d * L + i, b, kind, centre + 0.5 * grain_diameter * N_LOWER[k],
                             np.tile(N_LOWER[k], (n, 1)), force, mu))
            # Same-row contacts: column k pushes site k to the right (+x) from its left side.
            n_cols = n if lat.periodic else n + 1
            k = np.arange(n_cols)
            right_end = k == n
            a = np.where(right_end, n - 1, k)
            b = np.where(k == 0, (n - 1) if lat.periodic else -1, k - 1)
            b = np.where(right_end, -1, b)
            sign = np.where(right_end, -1.0, 1.0)
            normal = np.stack([-sign, np.zeros(n_cols)], axis=1)
            force = np.stack([sign * self.lateral[d, :n_cols], np.zeros(n_cols)], axis=1)
            kind = np.where(b >= 0, LATERAL, WALL_SIDE)
            b = np.where(b >= 0, d * L + b, -1)
            rows.append((d * L + a, b, kind, pos[d, a] + 0.5 * grain_diameter * normal,
                         normal, force, np.zeros(n_cols)))
        return ContactTable(*(np.concatenate([r[j] for r in rows]) for j in range(7)))

    def segments(self, grain_diameter: float = 1.0, include_supports: bool = True):
        """(p0, p1, f) like :func:`taichi_dem.analysis.contact_segments`: site-site contacts
        centre to centre, contacts with fixed grains and walls centre to contact point; only
        contacts that carry a force (a contact at zero force is open)."""
        t = self.contacts(grain_diameter)
        f = np.linalg.norm(t.force, axis=1)
        centre = t.point - 0.5 * grain_diameter * t.normal
        fixed = t.b < 0
        p1 = np.where(fixed[:, None], t.point, centre + grain_diameter * t.normal)
        keep = (f > 0) & (include_supports | ~fixed)
        return centre[keep], p1[keep], f[keep]

    def forces(self, include_supports: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(f, y): |F| and contact-point height (diameters) of the contacts carrying force."""
        t = self.contacts()
        f = np.linalg.norm(t.force, axis=1)
        keep = (f > 0) & (include_supports | (t.b >= 0))
        return f[keep], t.point[keep, 1]

    def bottom_profile(self, grain_diameter: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """(x, fy) of the bottom row: the vertical force the floor grains exert on each."""
        d = self.lattice.depth - 1
        n = self.lattice.row_size(d)
        fy = (self.normal[d, :n] * -N_LOWER[:, 1] + self.tangential[d, :n] * T_LOWER[:, 1])
        return self.lattice.positions(grain_diameter)[d, :n, 0], fy.sum(axis=1)

    def support_loads(self) -> dict[str, float]:
        """Total vertical force carried by the floor grains and by the walls."""
        t = self.contacts()
        fy = t.force[:, 1]  # the support pushes the site up by fy: the load it carries
        return {"floor": float(fy[t.kind == FLOOR_GRAIN].sum()),
                "walls": float(fy[(t.kind == WALL_GRAIN) | (t.kind == WALL_SIDE)].sum())}


def run_alpha_model(width: int, depth: int, mu: float = 0.3, mu_wall: float | None = None,
                    sides: str = "walls", alpha: AlphaDistribution = "uniform",
                    seed: int | None = None,
                    rng: np.random.Generator | None = None) -> AlphaModelResult:
    """One realisation, row by row from the top (rules 1-6 of the module docstring).

    mu: grain-grain friction (0 <= mu < 1.7); mu_wall: friction with the wall grains (default
    mu); sides: "walls" or "periodic"; alpha: "uniform" or a callable ``alpha(rng, size)`` in
    [0, 1]; seed or rng: the random source (same seed, same forces). Raises SimulationError
    if a site cannot be balanced (not expected: rule 3).
    """
    mu_wall = mu if mu_wall is None else mu_wall
    for name, val in (("mu", mu), ("mu_wall", mu_wall)):
        if not 0.0 <= val < _MU_MAX:
            raise ConfigError(f"{name} = {val}: must be in [0, {_MU_MAX})")
    if sides not in ("periodic", "walls"):
        raise ConfigError(f"sides {sides!r}: use 'periodic' or 'walls'")
    lat = BrickLattice(int(width), int(depth), periodic=(sides == "periodic"))
    rng = rng if rng is not None else np.random.default_rng(seed)
    L, D = lat.width, lat.depth
    normal = np.zeros((D, L, 2))
    tangential = np.zeros((D, L, 2))
    lateral_f = np.full((D, L + 1), np.nan)
    hs = np.full((D, L), np.nan)
    alphas = np.full((D, L), np.nan)
    f_down = np.zeros((L, 2))  # force on each site of the row from the row above
    t_down = np.zeros(L)  # torque on it from the row above
    for d in range(D):
        n = lat.row_size(d)
        real = np.arange(L) < n
        P = np.where(real[:, None], -(f_down + WEIGHT), 0.0)
        tau = np.where(real, -t_down, 0.0)
        left_child, right_child = lat.children(d)
        mu_l = np.where(left_child == WALL_LEFT, mu_wall, mu)
        mu_r = np.where(right_child == WALL_RIGHT, mu_wall, mu)
        a_u, a_h, b = _constraints(P, tau, mu_l, mu_r)
        h_lo, h_hi = _h_interval(a_u, a_h, b)
        tol = _REL_TOL * (1.0 + np.abs(P).sum(axis=1) + np.abs(tau))
        if np.any(h_lo > h_hi + tol):
            bad = int(np.argmax(h_lo - h_hi))
            raise SimulationError(f"alpha-model: site ({d}, {bad}) has no admissible forces "
                                  f"(mu = {mu}, mu_wall = {mu_wall}); rule 3 guarantees one "
                                  "only for mu_wall >= mu")
        h_hi = np.maximum(h_hi, h_lo)
        H = _least_lateral(h_lo[:n], h_hi[:n], lat.periodic)
        h = np.zeros(L)
        h[:n] = H - np.roll(H, -1) if lat.periodic else H[:n] - H[1:]  # in [h_lo, h_hi]
        u_lo, u_hi = _u_interval(a_u, a_h, b, h)
        u_hi = np.maximum(u_hi, u_lo)  # round-off only: the h interval was not empty
        al = _draw(alpha, rng, L)
        u = np.where(real, u_lo + al * (u_hi - u_lo), 0.0)
        g = P[:, 0] - h - C * tau
        normal[d, :, 0] = np.where(real, (P[:, 1] - u) / (2 * C) + g, 0.0)
        normal[d, :, 1] = np.where(real, (P[:, 1] - u) / (2 * C) - g, 0.0)
        tangential[d, :, 0] = np.where(real, tau / 2 - u, 0.0)
        tangential[d, :, 1] = np.where(real, tau / 2 + u, 0.0)
        lateral_f[d, : len(H)] = H
        hs[d] = np.where(real, h, np.nan)
        alphas[d] = np.where(real, al, np.nan)
        if d + 1 < D:
            f_down, t_down = _to_next_row(lat, d, normal[d], tangential[d])
    return AlphaModelResult(lat, float(mu), float(mu_wall), normal, tangential, lateral_f,
                            hs, alphas)


def _to_next_row(lat: BrickLattice, d: int, normal: np.ndarray, tangential: np.ndarray):
    """Force and torque on each site of row d + 1 from its upper neighbours: the reaction
    f_k on a parent acts as -f_k on the child, with the same torque T_k (rule 1)."""
    upper_left, upper_right = lat.parents(d + 1)
    f_down = np.zeros((lat.width, 2))
    t_down = np.zeros(lat.width)
    for parent, k in ((upper_left, 1), (upper_right, 0)):  # the parent's k-side contact
        has = parent >= 0
        p = np.where(has, parent, 0)
        react = normal[p, k, None] * -N_LOWER[k] + tangential[p, k, None] * T_LOWER[k]
        f_down -= np.where(has[:, None], react, 0.0)
        t_down += np.where(has, tangential[p, k], 0.0)
    return f_down, t_down
