"""Planar cut through the centre of an agglomerate (in the spirit of the paper's Figure 2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from wrapper.microstructure.agglomerate import Agglomerate
from wrapper.plotting import pyplot, save_png


def plot_cut(agg: Agglomerate, path: str | Path, *, normal: str = "z", offset: float = 0.0) -> Path:
    """Save a PNG of the spheres cut by the plane ``normal = offset`` [m].

    Each sphere that the plane cuts appears as the disc of the cut (radius
    ``sqrt(r^2 - d^2)``), coloured by size; the core radius and the agglomerate's outline
    are drawn as circles.
    """
    plt = pyplot()
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Circle

    axis = "xyz".index(normal)
    others = [k for k in range(3) if k != axis]
    dist = agg.positions[:, axis] - offset
    cut = np.abs(dist) < agg.radii
    disc = np.sqrt(agg.radii[cut] ** 2 - dist[cut] ** 2)
    centres = agg.positions[cut][:, others]
    large = agg.radii[cut] == agg.parameters.r_large

    mm = 1e3
    fig, ax = plt.subplots(figsize=(6, 6), dpi=150)
    for mask, colour, label in ((large, "tab:blue", "large"), (~large, "tab:orange", "small")):
        patches = [Circle(tuple(c * mm), r * mm) for c, r in zip(centres[mask], disc[mask])]
        ax.add_collection(PatchCollection(patches, facecolor=colour, edgecolor="k", linewidth=0.3, label=label))
    r = agg.parameters.radius
    ax.add_patch(Circle((0, 0), r * mm, fill=False, color="k", linewidth=1.0))
    ax.add_patch(Circle((0, 0), agg.core_radius * mm, fill=False, color="tab:red", linestyle="--", linewidth=1.2))
    ax.set_xlim(-1.05 * r * mm, 1.05 * r * mm)
    ax.set_ylim(-1.05 * r * mm, 1.05 * r * mm)
    ax.set_aspect("equal")
    names = "xyz"
    ax.set_xlabel(f"{names[others[0]]} [mm]")
    ax.set_ylabel(f"{names[others[1]]} [mm]")
    p = agg.parameters
    ax.set_title(
        f"cut {normal} = {offset * mm:g} mm: m_C = {p.core_mixing:g}, m_S = {p.shell_mixing:g}, "
        f"r_C = {agg.core_radius * mm:.3f} mm",
        fontsize=9,
    )
    from matplotlib.lines import Line2D

    ax.legend(
        handles=[
            Line2D([], [], marker="o", ls="", color="tab:blue", label=f"r1 = {p.r_large * mm:g} mm"),
            Line2D([], [], marker="o", ls="", color="tab:orange", label=f"r2 = {p.r_small * mm:g} mm"),
            Line2D([], [], ls="--", color="tab:red", label="core radius"),
        ],
        loc="upper right",
        fontsize=8,
    )
    fig.tight_layout()
    return save_png(fig, path)
