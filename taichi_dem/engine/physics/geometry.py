"""Contact geometry, written once for disks (2D) and spheres (3D): the separation of two
bodies, the normal and overlap of a contact (body-body or body-plane), and the relative
velocity at the contact point.

Conventions (docs/MODEL.md, section 3.1): ``n`` is the unit normal from disk i towards the other
body; ``delta`` the overlap (positive when touching); ``v_rel`` the velocity of the other body
relative to i at the contact point. A plane is the other body with zero radius and its own
velocity. The engine's force passes, the stability study's ensemble and the run-time guard
all take their geometry from here; the periodic minimum image is
:func:`periodic_separation` (the contact table's ``separation`` picks it for a periodic scene).
"""

import taichi as ti


@ti.func
def perp(a):
    """Rotate a 2D vector by +90 degrees: z x a."""
    return ti.Vector([-a[1], a[0]])


@ti.func
def cross2(a, b):
    """z component of a x b."""
    return a[0] * b[1] - a[1] * b[0]


@ti.func
def lever_cross(n, f):
    """n x f, the torque of f per unit lever arm along n: its z component (a scalar) in 2D,
    the vector in 3D."""
    if ti.static(n.n == 2):
        return cross2(n, f)
    else:
        return n.cross(f)


@ti.func
def spin_zero(real: ti.template(), dim: ti.template()):
    """A spin or torque of zero: a scalar in 2D, a 3-vector in 3D."""
    if ti.static(dim == 2):
        return ti.cast(0.0, real)
    else:
        return ti.Vector.zero(real, 3)


@ti.func
def spin_squared(w, dim: ti.template()):
    """|w|^2 of a spin (a scalar in 2D, a 3-vector in 3D)."""
    if ti.static(dim == 2):
        return w * w
    else:
        return w.dot(w)


@ti.func
def separation(x_i, x_j):
    """The vector from centre i to centre j (the place for a periodic minimum image)."""
    return x_j - x_i


@ti.func
def periodic_separation(x_i, x_j, period_x: ti.template(), period_y: ti.template() = 0.0):
    """:func:`separation` with the minimum image in x for a domain periodic over
    ``period_x`` m (a compile-time constant; 0: not periodic, the plain difference), for
    centres inside [0, period_x) (the drift wraps them there; the table's reference
    positions were); in 3D, in y as well over ``period_y`` m."""
    d = x_j - x_i
    if ti.static(period_x > 0.0):
        # Both centres lie in [0, W), so |dx| < W and one correction is the minimum image:
        # two compares, no division (measured: 6 % faster over the paper lattice's first
        # 20,000 steps than a division and a rounding)
        if d[0] > ti.static(0.5 * period_x):
            d[0] -= period_x
        elif d[0] < ti.static(-0.5 * period_x):
            d[0] += period_x
    if ti.static(period_y > 0.0):
        if d[1] > ti.static(0.5 * period_y):
            d[1] -= period_y
        elif d[1] < ti.static(-0.5 * period_y):
            d[1] += period_y
    return d


@ti.func
def pair_overlap(x_i, x_j, r_i, r_j):
    """Overlap R_i + R_j - |x_j - x_i| of two disks (negative when apart)."""
    d = separation(x_i, x_j)
    return r_i + r_j - d.norm()


@ti.func
def pair_contact(d, r_sum):
    """(n, delta) of two disks whose separation ``d`` is shorter than ``r_sum``: the unit
    normal from i to j and the overlap. The caller has tested d.d < r_sum^2 (no square root
    for the listed pairs that are apart)."""
    dist = ti.sqrt(d.dot(d))
    return d * (1.0 / dist), r_sum - dist


@ti.func
def plane_contact(x, r, origin, normal):
    """(n, delta) of a disk at ``x`` of radius ``r`` with the plane through ``origin`` whose
    unit ``normal`` points away from the disk's side: n = normal, delta = r - h."""
    return normal, r - (origin - x).dot(normal)


@ti.func
def relative_velocity(v_i, v_j, w_i, w_j, r_i, r_j, n):
    """Velocity of j relative to i at the contact point:
    (v_j - v_i) - (w_i R_i + w_j R_j) x n, which in 2D (spins along z) is
    (v_j - v_i) - (w_i R_i + w_j R_j) perp(n)."""
    if ti.static(n.n == 2):
        return (v_j - v_i) - (w_i * r_i + w_j * r_j) * perp(n)
    else:
        return (v_j - v_i) - (w_i * r_i + w_j * r_j).cross(n)
