"""Synthetic photoelastic images of a DEM state (dark-field circular polariscope).

A photoelastic disk seen between crossed circular polarisers shows the intensity
I = sin^2(pi C (sigma_1 - sigma_2)): sigma_1 - sigma_2 the principal stress difference (in-plane
stress per unit thickness, N/m) and C the stress-optic scale (m/N, fringes per N/m). Two
stress models are offered:

* ``method="flamant"`` (default): the per-pixel stress of a disk loaded by point forces on its
  rim, as in the photoelastic force inversion of Behringer's group (Majmudar & Behringer 2005;
  Daniels et al., Rev. Sci. Instrum. 88, 051808, 2017). Each contact force F_k (on the disk, at
  rim point p_k) contributes the Flamant half-plane field, radial from p_k:
  sigma = -(2 / pi) (F_k . e) / r  e e^T,  r = |x - p_k|,  e = (x - p_k) / r.
  On the rim that field leaves the traction -(1 / (pi R)) e e^T F_k (chord geometry:
  e . n = r / (2R)); summed over a load set with zero net force and torque it is
  -(sum_k P_k) / (2 pi R) n, P_k the inward normal part of F_k, which the uniform stress
  (sum_k P_k) / (2 pi R) I cancels. Flamant sum plus that term is the exact traction-free
  solution of a disk under balanced point loads (for two opposite diametral forces it is the
  Brazilian-test solution). The disk's weight and any residual imbalance of a DEM state are
  left out (the weight is small against the contact forces below the top rows).
* ``method="uniform"``: one mean stress per disk, sigma = (1 / A) sum_k sym(r_k (x) F_k),
  A = pi R^2, r_k the branch vector centre -> contact: each disk is drawn in one shade.

Rendering is vectorised over the pixels of blocks of disks; the image covers the box width
and the pile height, row 0 at the top, values in [0, 1] (0: dark background).
"""

from __future__ import annotations

import numpy as np

from taichi_dem.analysis.forces import state_array
from taichi_dem.analysis.periodic import pair_separation, period_x, seam_images
from taichi_dem.core.walls import MAX_WALLS, box_planes

# outward unit normals by wall id, the lid's too (the width and height are moot)
_WALL_NORMALS = box_planes(1.0, 1.0)[1]
_BLOCK_ELEMENTS = 4_000_000  # pixels x contacts per block of disks (memory ~ 100 MB at f8)


def disk_loads(state, include_walls: bool = True):
    """Contact forces on each disk at its rim, padded to the most contacts of any disk.

    Returns ``(points, forces, valid)``: (N, K, 2) rim points (centre + R n, n towards the
    partner or the wall), (N, K, 2) forces on the disk (N), (N, K) bool.
    """
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 2)
    radius = np.asarray(state["radius"], dtype=float)
    ci = state_array(state, "contact_i").astype(np.int64)
    cj = state_array(state, "contact_j").astype(np.int64)
    fij = state_array(state, "contact_force").reshape(-1, 2).astype(float)
    d = pair_separation(state, ci, cj)  # to j's nearest image across a periodic seam
    n = d / np.maximum(np.linalg.norm(d, axis=1), 1e-300)[:, None]
    owner = [ci, cj]
    normal = [n, -n]
    force = [fij, -fij]
    if include_walls:
        wi = state_array(state, "wall_contact_i").astype(np.int64)
        wid = state_array(state, "wall_id").astype(np.int64)
        owner.append(wi)
        normal.append(_WALL_NORMALS[np.clip(wid, 0, MAX_WALLS - 1)].reshape(-1, 2))
        force.append(state_array(state, "wall_force").reshape(-1, 2).astype(float))
    owner = np.concatenate(owner)
    normal = np.concatenate(normal)
    force = np.concatenate(force)
    order = np.argsort(owner, kind="stable")
    owner, normal, force = owner[order], normal[order], force[order]
    counts = np.bincount(owner, minlength=len(pos))
    k_max = max(int(counts.max()) if counts.size else 0, 1)
    slot = np.arange(len(owner)) - np.repeat(np.cumsum(counts) - counts, counts)
    points = np.zeros((len(pos), k_max, 2))
    forces = np.zeros((len(pos), k_max, 2))
    valid = np.zeros((len(pos), k_max), dtype=bool)
    points[owner, slot] = pos[owner] + radius[owner, None] * normal
    forces[owner, slot] = force
    valid[owner, slot] = True
    return points, forces, valid


def mean_stress(state, include_walls: bool = True) -> np.ndarray:
    """Per-disk mean stress (1 / (pi R^2)) sum_k sym(r_k (x) F_k), (N, 2, 2), N/m, tension
    positive as in the Flamant field: the Love-Weber stress of
    :func:`taichi_dem.analysis.stress.love_weber` over the disk's own area, symmetrised."""
    from taichi_dem.analysis.stress import love_weber

    sigma = -love_weber(state, area="disk", include_walls=include_walls)
    return 0.5 * (sigma + np.swapaxes(sigma, 1, 2))


def flamant_stress(x: np.ndarray, centre: np.ndarray, radius: np.ndarray, points: np.ndarray,
                   forces: np.ndarray, valid: np.ndarray | None = None,
                   r_min: float = 0.0) -> np.ndarray:
    """Stress (per unit thickness) at points x of disks under rim point loads.

    Broadcasting shapes: x (..., 2) for disks (...): centre (B, 2), radius (B,), points and
    forces (B, K, 2), valid (B, K); x (B, *S, 2) gives (B, *S, 2, 2). ``r_min`` caps the
    1 / r singularity at the load points (use about half a pixel when rendering).
    """
    x = np.asarray(x, dtype=float)
    n_space = x.ndim - 2
    if valid is None:
        valid = np.ones(points.shape[:2], dtype=bool)
    rel = x[:, None] - points.reshape(points.shape[:2] + (1,) * n_space + (2,))  # (B, K, *S, 2)
    r = np.maximum(np.linalg.norm(rel, axis=-1), r_min)
    e = rel / np.maximum(r, 1e-300)[..., None]
    f = forces.reshape(forces.shape[:2] + (1,) * n_space + (2,))
    mag = -(2.0 / np.pi) * np.sum(f * e, axis=-1) / r
    mag = mag * valid.reshape(valid.shape + (1,) * n_space)
    sigma = np.einsum("bk...,bk...i,bk...j->b...ij", mag, e, e)
    inward = (centre[:, None, :] - points) / radius[:, None, None]
    p_total = np.sum(np.sum(forces * inward, axis=-1) * valid, axis=1)  # (B,)
    iso = p_total / (2.0 * np.pi * radius)
    return sigma + iso.reshape((-1,) + (1,) * n_space + (1, 1)) * np.eye(2)


def principal_difference(sigma: np.ndarray) -> np.ndarray:
    """sigma_1 - sigma_2 = sqrt((s_xx - s_yy)^2 + 4 s_xy^2), shape sigma.shape[:-2]."""
    return np.hypot(sigma[..., 0, 0] - sigma[..., 1, 1], 2.0 * sigma[..., 0, 1])


def fringe_intensity(delta_sigma: np.ndarray, stress_optic: float) -> np.ndarray:
    """Dark-field circular polariscope: I = sin^2(pi C (sigma_1 - sigma_2))."""
    return np.sin(np.pi * stress_optic * np.asarray(delta_sigma)) ** 2


def default_stress_optic(state, fringes: float = 1.0) -> float:
    """C (m/N) such that a mean disk squeezed diametrically by the mean contact force shows
    ``fringes`` fringe orders at its centre (there sigma_1 - sigma_2 = 4 f / (pi R))."""
    f = np.linalg.norm(state_array(state, "contact_force").reshape(-1, 2), axis=1)
    f_mean = float(f.mean()) if f.size else 1.0
    r_mean = float(np.mean(np.asarray(state["radius"], dtype=float)))
    return fringes * np.pi * r_mean / (4.0 * max(f_mean, 1e-300))


def photoelastic_image(state, pixel_size: float, stress_optic: float | None = None,
                       method: str = "flamant", include_walls: bool = True,
                       outline: float = 0.0, oversample: int = 2,
                       height: float | None = None) -> np.ndarray:
    """Grey image (H, W) in [0, 1] of the state's disks (see the module docstring).

    pixel_size: m per pixel; stress_optic: C in m/N (default :func:`default_stress_optic`);
    method: "flamant" or "uniform"; outline: intensity of a one-pixel rim drawn under the
    fringes (0: none), so unloaded disks stay visible; oversample: sub-pixels per pixel side
    (the fringes near the load points are finer than a pixel); height: image height in m
    (default: top of the highest disk). Column 0 is x = 0, row 0 the top of the image. In a
    periodic state a disk straddling the seam is painted on both sides (its image too), so
    the image tiles.
    """
    if method not in ("flamant", "uniform"):
        raise ValueError(f"method {method!r}: use 'flamant' or 'uniform'")
    if not pixel_size > 0 or int(oversample) < 1:
        raise ValueError(f"pixel_size must be > 0 and oversample >= 1; got {pixel_size}, "
                         f"{oversample}")
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 2)
    radius = np.asarray(state["radius"], dtype=float)
    width = float(np.asarray(state["box"])[0])
    if height is None:
        height = float((pos[:, 1] + radius).max()) if len(pos) else pixel_size
    C = default_stress_optic(state) if stress_optic is None else float(stress_optic)
    os_ = int(oversample)
    px = pixel_size / os_
    nx, ny = int(np.ceil(width / pixel_size)) * os_, int(np.ceil(height / pixel_size)) * os_
    image = np.zeros((ny, nx))  # row 0 at y = 0 while rendering; flipped at the end
    if len(pos):
        points, forces, valid = disk_loads(state, include_walls)
        sigma_mean = mean_stress(state, include_walls) if method == "uniform" else None
        side = int(np.ceil(2.0 * radius.max() / px)) + 2
        block = max(1, _BLOCK_ELEMENTS // (side * side * points.shape[1]))
        for start in range(0, len(pos), block):
            sl = slice(start, min(start + block, len(pos)))
            _render_block(image, px, side, pos[sl], radius[sl], points[sl], forces[sl],
                          valid[sl], None if sigma_mean is None else sigma_mean[sl], C, outline)
        which, centres = seam_images(pos, radius, period_x(state))
        if which.size:  # the images, their loads moved with them
            shift = (centres - pos[which])[:, None, :]
            _render_block(image, px, side, centres, radius[which], points[which] + shift,
                          forces[which], valid[which],
                          None if sigma_mean is None else sigma_mean[which], C, outline)
    if os_ > 1:
        image = image.reshape(ny // os_, os_, nx // os_, os_).mean(axis=(1, 3))
    return image[::-1].copy()


def _render_block(image, px, side, centre, radius, points, forces, valid, sigma_mean, C,
                  outline):
    """Paint the disks of one block into ``image`` (rows from y = 0), in place."""
    ix0 = np.floor((centre[:, 0] - radius) / px).astype(np.int64)
    iy0 = np.floor((centre[:, 1] - radius) / px).astype(np.int64)
    off = np.arange(side)
    ix = ix0[:, None, None] + off[None, None, :]  # (B, side, side): [b, row, col]
    iy = iy0[:, None, None] + off[None, :, None]
    ix, iy = np.broadcast_arrays(ix, iy)
    xy = np.stack([(ix + 0.5) * px, (iy + 0.5) * px], axis=-1)
    dist = np.linalg.norm(xy - centre[:, None, None, :], axis=-1)
    inside = dist < radius[:, None, None]
    if sigma_mean is None:
        sigma = flamant_stress(xy, centre, radius, points, forces, valid, r_min=0.5 * px)
        value = fringe_intensity(principal_difference(sigma), C)
    else:
        value = np.broadcast_to(fringe_intensity(principal_difference(sigma_mean), C)
                                [:, None, None], inside.shape)
    if outline > 0:
        rim = inside & (dist > radius[:, None, None] - px)
        value = np.where(rim, np.maximum(value, outline), value)
    ok = inside & (ix >= 0) & (ix < image.shape[1]) & (iy >= 0) & (iy < image.shape[0])
    image[iy[ok], ix[ok]] = value[ok]


def to_rgb(image: np.ndarray, tint=(1.0, 0.96, 0.82)) -> np.ndarray:
    """(H, W) intensities in [0, 1] to (H, W, 3) uint8, tinted like a white-light polariscope."""
    rgb = np.clip(image, 0.0, 1.0)[..., None] * np.asarray(tint, dtype=float)
    return np.round(255.0 * rgb).astype(np.uint8)
