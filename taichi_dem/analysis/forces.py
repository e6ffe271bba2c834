"""Contact-force statistics of a state: magnitudes, depth normalisation, PDF, exponential tail.

A *state* is a dict of NumPy arrays with the keys of ``docs/FORMATS.md`` (SI units). Missing
contact keys are read as empty lists, so a state without contacts is valid input everywhere.

The tail of the force PDF is the paper's Fig. 9b result (docs/MODEL.md, 7.3): forces above the
mean decay exponentially, P(f) ~ A exp(-beta f) with f = |F| / <|F|>. Because the mean force
grows with depth under gravity, a global normalisation mixes scales and fattens the tail
(docs/MODEL.md, 7.2); :func:`normalise_by_depth` removes that trend layer by layer.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.walls import WALL_NAMES, WALL_NAMES_3D, planes_of, wall_points
from .periodic import pair_separation

# Default (empty) values for the contact keys, so states without contacts need not carry them.
_EMPTY = {
    "contact_i": np.zeros(0, dtype=np.int64),
    "contact_j": np.zeros(0, dtype=np.int64),
    "contact_force": np.zeros((0, 2)),
    "wall_contact_i": np.zeros(0, dtype=np.int64),
    "wall_id": np.zeros(0, dtype=np.int64),
    "wall_force": np.zeros((0, 2)),
}



def state_array(state, key: str) -> np.ndarray:
    """``state[key]`` as an array; an absent contact key reads as an empty array of the right
    shape ((0,) indices, (0, 2) forces), any other absent key raises KeyError."""
    if key in state:
        arr = np.asarray(state[key])
        # (0,) force arrays written by some writers lose their second axis: restore it.
        if key in ("contact_force", "wall_force") and arr.size == 0:
            return np.zeros((0, 2))
        return arr
    if key in _EMPTY:
        return _EMPTY[key].copy()
    raise KeyError(f"state has no key {key!r}; docs/FORMATS.md lists the keys a state carries")


def dimension(state) -> int:
    """2 for a state of disks, 3 for one of spheres (its box's sides)."""
    return len(np.asarray(state["box"]).ravel())


def wall_contact_points(state) -> np.ndarray:
    """Contact point on the wall plane of each wall contact, shape (K, 2), m ((K, 3) for
    spheres: the centre's foot on the plane).

    The point is the disk centre projected on the wall's plane (:func:`taichi_dem.core.walls.
    wall_points`): (0, y) on the left wall, (W, y) on the right wall with W = ``box[0]``,
    (x, 0) on the floor, (x, top) on a lid; on the walls where the state has them
    (``wall_origin``: moved walls) or else the box's. It differs from "centre minus radius
    along the normal" only by the overlap (about 1e-7 m in a settled pile).
    """
    wall_i = state_array(state, "wall_contact_i").astype(np.int64)
    wall_id = state_array(state, "wall_id").astype(np.int64)
    centres = np.asarray(state["pos"], dtype=float)[wall_i].reshape(-1, dimension(state))
    origins = planes_of(state)[0]
    bad = (wall_id < 0) | (wall_id >= len(origins))
    if bad.any():
        known = WALL_NAMES_3D if dimension(state) == 3 else WALL_NAMES
        names = ", ".join(f"{k} ({v})" for k, v in known.items() if k < len(origins))
        raise ValueError(f"wall_id must be one of {names}; got {np.unique(wall_id[bad])}")
    return wall_points(wall_id, centres, state["box"], origins)


def pair_pulls(state) -> np.ndarray:
    """Which disk-disk contacts pull, shape (M,) bool: those whose force on i points towards
    j, F . (x_j - x_i) > 0 (the minimum image across a periodic seam), a tensile normal
    force. None in a dry pile; a cohesive contact (docs/MODEL.md 3.10) or an unclamped
    dashpot's (``material.clamp_normal = false``) may pull. Disks or spheres."""
    ci = state_array(state, "contact_i").astype(np.int64)
    cj = state_array(state, "contact_j").astype(np.int64)
    dim = dimension(state)
    f = state_array(state, "contact_force").reshape(-1, dim)
    return np.einsum("ij,ij->i", f, pair_separation(state, ci, cj).reshape(-1, dim)) > 0.0


def wall_pulls(state) -> np.ndarray:
    """Which wall contacts pull, shape (K,) bool: the force on the disk (sphere) points
    towards its contact point on the wall (:func:`wall_contact_points`)."""
    dim = dimension(state)
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, dim)
    wi = state_array(state, "wall_contact_i").astype(np.int64)
    towards = wall_contact_points(state) - pos[wi]
    f = state_array(state, "wall_force").reshape(-1, dim)
    return np.einsum("ij,ij->i", f, towards) > 0.0


def force_magnitudes(state, include_walls: bool = True,
                     pushing_only: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """|F| of each contact and the height of its contact point.

    Returns ``(f, y)``, both shape (M,) (M disk-disk contacts, then the K wall contacts when
    ``include_walls``): f in N is the norm of normal plus tangential force (the paper's Fig. 7
    measure); y in m is the midpoint of the two centres for a pair, the wall contact point
    (:func:`wall_contact_points`) for a wall contact: its y in 2D, its z (up) for spheres.
    ``pushing_only``: without the contacts that pull (:func:`pair_pulls`,
    :func:`wall_pulls`), whose |F| is a tension: a force PDF of a cohesive pile is the
    compressive contacts' (the same as all of them in a dry pile).
    """
    dim = dimension(state)
    up = dim - 1
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, dim)
    ci = state_array(state, "contact_i").astype(np.int64)
    cj = state_array(state, "contact_j").astype(np.int64)
    f = np.linalg.norm(state_array(state, "contact_force").reshape(-1, dim), axis=1)
    y = 0.5 * (pos[ci, up] + pos[cj, up])
    keep = ~pair_pulls(state) if pushing_only else np.ones(len(f), bool)
    f, y = f[keep], y[keep]
    if include_walls:
        fw = np.linalg.norm(state_array(state, "wall_force").reshape(-1, dim), axis=1)
        yw = wall_contact_points(state)[:, up]
        keep = ~wall_pulls(state) if pushing_only else np.ones(len(fw), bool)
        f, y = np.concatenate([f, fw[keep]]), np.concatenate([y, yw[keep]])
    return f, y


def normalise_global(f: np.ndarray) -> np.ndarray:
    """f / mean(f), shape of f. An empty input gives an empty output; a zero mean gives NaN."""
    f = np.asarray(f, dtype=float)
    if f.size == 0:
        return f.copy()
    mean = f.mean()
    return f / mean if mean > 0 else np.full_like(f, np.nan)


def normalise_by_depth(f: np.ndarray, y: np.ndarray, n_layers: int = 8) -> np.ndarray:
    """f divided by the mean force of its horizontal layer, shape (M,).

    The ``n_layers`` layers have equal height between min(y) and max(y) (the top edge belongs
    to the top layer). Under gravity <f> grows about linearly with depth, so this turns the
    force field into one of unit mean at every depth. A layer whose forces are all zero gives
    zeros (nothing to normalise). Few contacts in a layer make its mean noisy: keep
    ``n_layers`` well below (number of contacts) / 100.
    """
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    if f.shape != y.shape:
        raise ValueError(f"f and y must have the same shape; got {f.shape} and {y.shape}")
    if n_layers < 1:
        raise ValueError(f"n_layers must be >= 1; got {n_layers}")
    if f.size == 0:
        return f.copy()
    y_lo, y_hi = y.min(), y.max()
    span = y_hi - y_lo
    if span <= 0:
        return normalise_global(f)
    layer = np.minimum(((y - y_lo) / span * n_layers).astype(np.int64), n_layers - 1)
    return _by_layer_means(f, layer, n_layers)


def _by_layer_means(f: np.ndarray, layer: np.ndarray, n_layers: int) -> np.ndarray:
    """f divided by the mean force of its layer (``layer``: each contact's index in
    [0, n_layers)); a layer whose forces are all zero gives zeros."""
    total = np.bincount(layer, weights=f, minlength=n_layers)
    count = np.bincount(layer, minlength=n_layers)
    mean = np.divide(total, count, out=np.zeros(n_layers), where=count > 0)
    per_contact = mean[layer]
    return np.divide(f, per_contact, out=np.zeros_like(f), where=per_contact > 0)


def _bands(f, y, band: float):
    """(f, y, band index of each contact, number of bands), checked: the depth bands of
    height ``band`` counted from min(y)."""
    f = np.asarray(f, dtype=float)
    y = np.asarray(y, dtype=float)
    if f.shape != y.shape:
        raise ValueError(f"f and y must have the same shape; got {f.shape} and {y.shape}")
    if not (np.isfinite(band) and band > 0):
        raise ValueError(f"depth band must be > 0; got {band}")
    if f.size == 0:
        return f, y, np.zeros(0, dtype=np.int64), 0
    layer = np.floor((y - y.min()) / band).astype(np.int64)
    return f, y, layer, int(layer.max()) + 1


def normalise_by_bands(f: np.ndarray, y: np.ndarray, band: float) -> np.ndarray:
    """f divided by the mean force of its depth band, bands of height ``band`` (same unit as
    y: m, or grain diameters) counted from min(y); shape (M,).

    The primary normalisation of the comparison (docs/MODELS.md): under gravity <f> grows
    with depth, and a global mean mixes the depth scales into the PDF. A band is a fixed
    height (say 4 grain diameters), not a fixed fraction of the pile, so piles and lattices
    of different heights are normalised on the same scale; the result should not hang on
    ``band`` (docs/MODELS.md shows 2, 4 and 8 diameters). A band whose forces are all zero
    gives zeros. ValueError for a non-positive band.
    """
    f, y, layer, n_layers = _bands(f, y, band)
    if f.size == 0:
        return f.copy()
    return _by_layer_means(f, layer, n_layers)


def normalise_by_depth_profile(f: np.ndarray, y: np.ndarray, band: float) -> np.ndarray:
    """f divided by the mean-force profile at its height, shape (M,): the primary
    normalisation of the comparison (docs/MODELS.md).

    The profile is the mean force of each band of height ``band`` (from min(y), as
    :func:`normalise_by_bands`) placed at the mean height of its contacts and interpolated
    linearly in between (held at the end values beyond the outer bands). Plain band means
    leave the gradient inside each band (largest near the top, where the mean force changes
    fastest), which fattens the tail more the wider the band; the profile removes it to
    first order, so the result hangs much less on ``band`` (on the paper pile, seed 0, the
    tail exponent moves by 1.1 % from 1 to 8 diameters against 8.5 % with plain bands). A
    profile value <= 0 gives 0. ValueError for a non-positive band.
    """
    f, y, layer, n_layers = _bands(f, y, band)
    if f.size == 0:
        return f.copy()
    count = np.bincount(layer, minlength=n_layers)
    used = count > 0
    mean = np.bincount(layer, weights=f, minlength=n_layers)[used] / count[used]
    centre = np.bincount(layer, weights=y, minlength=n_layers)[used] / count[used]
    profile = np.interp(y, centre, mean)
    return np.divide(f, profile, out=np.zeros_like(f), where=profile > 0)


def contact_midpoints(state) -> np.ndarray:
    """(M, 2) midpoints of the disk-disk contacts, m (across a periodic seam: i's centre plus
    half the minimum-image separation), in the order of :func:`force_magnitudes`."""
    pos = np.asarray(state["pos"], dtype=float).reshape(-1, 2)
    ci = state_array(state, "contact_i").astype(np.int64)
    cj = state_array(state, "contact_j").astype(np.int64)
    return pos[ci] + 0.5 * pair_separation(state, ci, cj)


def force_pdf(
    f_norm: np.ndarray, bins: int = 40, f_max: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Histogram estimate of the PDF of ``f_norm`` on [0, f_max] (f_max defaults to max).

    Returns ``(centres, density)``, both shape (bins,). The density is count / (N * width)
    with N *all* finite samples, so a truncated range still shows the true PDF (it integrates
    to the fraction of samples inside the range, not to 1).
    """
    f_norm = np.asarray(f_norm, dtype=float)
    f_norm = f_norm[np.isfinite(f_norm)]
    if f_max is None:
        f_max = float(f_norm.max()) if f_norm.size else 1.0
    if not f_max > 0:
        f_max = 1.0
    counts, edges = np.histogram(f_norm, bins=bins, range=(0.0, f_max))
    width = np.diff(edges)
    density = counts / (max(f_norm.size, 1) * width)
    return 0.5 * (edges[1:] + edges[:-1]), density


@dataclass(frozen=True)
class TailFit:
    """P(f) ~ amplitude * exp(-beta * f) fitted on [lo, hi].

    beta: decay rate (1 / unit of f); amplitude: A, in PDF units; r2: coefficient of
    determination of the fit of log P; n_samples: samples that fall in [lo, hi].
    """

    beta: float
    amplitude: float
    r2: float
    n_samples: int
    lo: float
    hi: float

    def pdf(self, f: np.ndarray) -> np.ndarray:
        """The fitted line A exp(-beta f) at f (for plots)."""
        return self.amplitude * np.exp(-self.beta * np.asarray(f, dtype=float))


def fit_exponential_tail(
    f_norm: np.ndarray, lo: float = 1.0, hi: float = 4.0, bins: int = 24, weighted: bool = False
) -> TailFit:
    """Least-squares line through the log of histogram densities on [lo, hi]: log P = log A
    - beta f, over the non-empty ones of ``bins`` equal bins (empty bins are dropped).

    This is *not* a maximum-likelihood fit and gives no error bar: dropping empty bins biases
    beta upwards on small samples, and the unweighted fit gives the sparse far-tail bins as
    much pull as the full ones. On samples of a truncated exponential with beta = 1.2 and
    5000 samples in [1, 4] its RMS error is 1.5 times the MLE's (tests/test_analysis_tails.py).
    Prefer :func:`taichi_dem.analysis.tails.fit_exponential_mle` (truncated-exponential MLE
    with a bootstrap interval); this fit stays for comparison and for
    :func:`taichi_dem.analysis.summarise`. P is the histogram density of :func:`force_pdf`
    (normalised by all samples); ``weighted=True`` weights each bin by its count (the inverse
    Poisson variance of log count). Raises ValueError when fewer than 3 bins are non-empty.
    """
    f_norm = np.asarray(f_norm, dtype=float)
    f_norm = f_norm[np.isfinite(f_norm)]
    if not hi > lo:
        raise ValueError(f"tail range needs hi > lo; got lo={lo}, hi={hi}")
    counts, edges = np.histogram(f_norm, bins=bins, range=(lo, hi))
    used = counts > 0
    if used.sum() < 3:
        raise ValueError(
            f"exponential tail fit needs >= 3 non-empty bins in [{lo}, {hi}]; got {used.sum()} "
            f"from {f_norm.size} samples ({counts.sum()} in range): use more contacts, fewer "
            "bins or a narrower range"
        )
    width = edges[1] - edges[0]
    centres = 0.5 * (edges[1:] + edges[:-1])[used]
    log_p = np.log(counts[used] / (f_norm.size * width))
    w = counts[used].astype(float) if weighted else np.ones(used.sum())
    slope, intercept = np.polyfit(centres, log_p, 1, w=np.sqrt(w))
    resid = log_p - (slope * centres + intercept)
    mean_w = np.average(log_p, weights=w)
    ss_tot = np.sum(w * (log_p - mean_w) ** 2)
    r2 = 1.0 - np.sum(w * resid**2) / ss_tot if ss_tot > 0 else float("nan")
    return TailFit(
        beta=float(-slope),
        amplitude=float(np.exp(intercept)),
        r2=float(r2),
        n_samples=int(counts.sum()),
        lo=float(lo),
        hi=float(hi),
    )
