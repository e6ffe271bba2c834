"""Random close packing's picture (:mod:`taichi_dem.study.close_packing`): a slice through
each packing, the spheres it cuts coloured by their contacts, and the contact histograms of
the cores' non-rattlers."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import PatchCollection  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from ..files.io import atomic_savefig


def _slice(ax, state, core, title):
    pos, r = np.asarray(state["pos"]), np.asarray(state["radius"])
    box = np.asarray(state["box"])
    y = 0.5 * box[1]
    cut = np.abs(pos[:, 1] - y) < r
    n = len(r)
    degree = (np.bincount(state["contact_i"], minlength=n)
              + np.bincount(state["contact_j"], minlength=n))
    circles = [Circle((x, z), np.sqrt(rr * rr - (yy - y) ** 2))
               for (x, yy, z), rr in zip(pos[cut], r[cut], strict=True)]
    pc = PatchCollection(circles, cmap="viridis", edgecolor="k", linewidth=0.2)
    pc.set_array(degree[cut])
    pc.set_clim(0, 10)
    ax.add_collection(pc)
    lo, hi = core["core_bounds"]
    ax.add_patch(Rectangle((lo[0], lo[2]), hi[0] - lo[0], hi[2] - lo[2], fill=False,
                           edgecolor="r", linestyle="--", linewidth=1.0))
    top = float(np.asarray(state["wall_origin"])[3, 2])
    ax.axhline(top, color="0.3", lw=1.5)
    ax.set(xlim=(0, box[0]), ylim=(0, top * 1.03), aspect="equal", xlabel="x (m)",
           ylabel="z (m)", title=title)
    return pc


def figure(panels: list[tuple[dict, dict, str]], histograms: dict[str, list[list[int]]],
           path: str | Path, title: str = "") -> Path:
    """``panels``: (state, its measure(), title) of each slice; ``histograms``: {label:
    [histogram of each seed]}, drawn as the share of non-rattlers with k contacts."""
    fig, axes = plt.subplots(1, len(panels) + 1, figsize=(4.2 * (len(panels) + 1), 4.6),
                             constrained_layout=True)
    pc = None
    for ax, (state, core, t) in zip(axes[:-1], panels, strict=True):
        pc = _slice(ax, state, core, t)
    if pc is not None:
        fig.colorbar(pc, ax=axes[:-1], shrink=0.8, label="contacts (sphere-sphere)")
    h = axes[-1]
    for k, (label, hists) in enumerate(histograms.items()):
        width = max(len(x) for x in hists)
        total = np.zeros(width)
        for x in hists:
            total[:len(x)] += x
        share = total / total.sum()
        h.bar(np.arange(width) + (k - 0.5) * 0.4, share, width=0.4, label=label)
    h.axvline(6.0, color="0.4", lw=0.8, ls=":")
    h.set(xlabel="contacts of a core non-rattler", ylabel="share", title="contact numbers")
    h.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    atomic_savefig(fig, path, dpi=110)
    plt.close(fig)
    return Path(path)
