"""Initial (overlapping) configurations: steps 1 and 3 of the paper's Section 2.1.

Points are drawn from the uniform distribution on a ball (the core) or a spherical shell,
each marked independently with a radius of the region's size distribution (for the
paper's two sizes: the large radius with probability ``a``, the number fraction, and the
small radius otherwise). Spheres are added until the next one would make the particle
volume exceed ``eta`` times the region's volume; that last one is discarded, so the
density is slightly below ``eta``.
"""

from __future__ import annotations

import math

from typing import TYPE_CHECKING

import numpy as np

import wrapper.microstructure.portable as portable

if TYPE_CHECKING:
    from wrapper.microstructure.distributions import SizeDistribution


def draw_radii(rng: np.random.Generator, region_volume: float, density: float, sizes: "SizeDistribution") -> np.ndarray:
    """Radii [m] drawn one by one from ``sizes`` until the next would push the particle
    volume above ``density`` times ``region_volume`` [m^3].

    The uniform numbers are drawn in batches (twice the expected count) and turned into
    radii by the distribution's inverse CDF; the result is that of a one-by-one draw.
    """
    budget = density * region_volume
    mean_volume = sizes.mean_sphere_volume()
    batch = max(16, int(2.0 * budget / mean_volume) + 16)
    chunks: list[np.ndarray] = []
    total = 0.0
    while True:
        radii = sizes.radii_from_uniform(rng.random(batch))
        # portable.cube(), not radii**3: numpy's power kernel rounds by the CPU's SIMD extensions
        # (portable.py); the cut below must not move from one CPU to another.
        cumulative = total + np.cumsum(4.0 / 3.0 * math.pi * portable.cube(radii))
        over = np.flatnonzero(cumulative > budget)
        if len(over):
            chunks.append(radii[: over[0]])
            return np.concatenate(chunks)
        chunks.append(radii)
        total = float(cumulative[-1])


def uniform_in_shell(
    rng: np.random.Generator, n: int, inner_radius: float, outer_radius: float
) -> np.ndarray:
    """``n`` points [m] uniform in the shell ``inner_radius <= |x| <= outer_radius``.

    ``inner_radius = 0`` gives the uniform distribution on the ball.
    """
    direction = rng.standard_normal((n, 3))
    direction /= np.linalg.norm(direction, axis=1)[:, None]
    u = rng.random(n)
    # portable.power(), not ** on the array: the same centres on every CPU (portable.py).
    radius = portable.power(inner_radius**3 + u * (outer_radius**3 - inner_radius**3), 1.0 / 3.0)
    return direction * radius[:, None]


def ball_volume(radius: float) -> float:
    return 4.0 / 3.0 * math.pi * radius**3
