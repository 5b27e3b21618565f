"""Core-shell agglomerates: steps 1-4 of the paper's Section 2.1 plus the bond network,
and the same stage by stage for a core and any number of shells (``MicrostructureModel``).

>>> from wrapper import AgglomerateParameters, generate_agglomerate
>>> agg = generate_agglomerate(AgglomerateParameters(radius=2e-3, core_mixing=0.7), seed=1)
>>> agg.properties["n_particles"] > 0
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wrapper.errors import ParameterError
import wrapper.microstructure.portable as portable
from wrapper.microstructure.bonds import BondNetwork, bond_network
from wrapper.microstructure.initial import ball_volume
from wrapper.microstructure.gradient import GradientModel
from wrapper.microstructure.model import MicrostructureModel, region_name
from wrapper.microstructure.models import Model
from wrapper.microstructure.packing import force_biased_packing, inner_ratio
from wrapper.microstructure.profiles import profiles
from wrapper.microstructure.parameters import AgglomerateParameters, NetworkSettings, PackingSettings

#: Region labels of the spheres: the region of the agglomerate they were generated in
#: (0 the core, then the shells outwards; names: ``model.region_name``).
CORE, SHELL = 0, 1

SeedLike = "int | np.random.SeedSequence | np.random.Generator"


@dataclass(frozen=True, eq=False)
class Agglomerate:
    """A packed, bonded core-shell agglomerate centred at the origin (SI units).

    Attributes
    ----------
    positions : (n, 3) sphere centres [m].
    radii : (n,) sphere radii [m] (the paper's model: each exactly ``r_large`` or ``r_small``).
    region : (n,) int16, the region the sphere was generated in: ``CORE`` (0), then the
        shells outwards (``SHELL`` = 1 for the paper's one shell).
    bonds : (m, 2) int64 sphere indices, ``i < j``.
    bond_radii : (m,) [m].
    bond_lengths : (m,) centre distances [m].
    bond_volumes : (m,) binder volume of each bond [m^3] (as ``network.binder_volume`` defines it).
    parameters, packing, network : the settings used; ``parameters`` is None for a
        general model.
    model : the microstructure model (for the paper's parameters, the core and the shell
        they describe).
    core_radius : r_C [m].
    threshold : optimal surface-distance threshold l* [m] (None: spanning tree alone).
    seed : the record that reproduces the randomness (an int, a SeedSequence's entropy
        and spawn key, or a Generator's bit-generator state).
    properties : measured properties (see :func:`measure`).
    """

    positions: np.ndarray
    radii: np.ndarray
    region: np.ndarray
    bonds: np.ndarray
    bond_radii: np.ndarray
    bond_lengths: np.ndarray
    bond_volumes: np.ndarray
    parameters: AgglomerateParameters | None
    packing: PackingSettings
    core_radius: float
    threshold: float | None
    seed: Any
    network: NetworkSettings = field(default_factory=NetworkSettings)
    properties: dict[str, Any] = field(default_factory=dict)
    model: Model | None = None

    def __post_init__(self) -> None:
        if self.model is None:
            if self.parameters is None:
                raise ParameterError("an agglomerate needs its parameters or its model")
            object.__setattr__(self, "model", MicrostructureModel.from_parameters(self.parameters))

    @property
    def radius(self) -> float:
        """Agglomerate radius [m]."""
        assert self.model is not None
        return self.model.radius

    @property
    def n_particles(self) -> int:
        return len(self.radii)

    def summary(self) -> dict[str, Any]:
        """Everything ``summary.json`` holds: the properties, the seed and all parameters."""
        return {
            **self.properties,
            "seed": self.seed,
            **({"parameters": self.parameters.to_dict()} if self.parameters is not None
               else {"model": self.model.to_dict()}),  # type: ignore[union-attr]
            "packing": self.packing.to_dict(),
            "network": self.network.to_dict(),
            "units": "SI (m, m^3)",
        }


def _seed_record(seed: SeedLike) -> Any:
    if isinstance(seed, np.random.Generator):
        return {"bit_generator_state": seed.bit_generator.state}
    if isinstance(seed, np.random.SeedSequence):
        return {"entropy": seed.entropy, "spawn_key": list(seed.spawn_key)}
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ParameterError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def mixing_ratio(radii: np.ndarray, r_large: float) -> float | None:
    """Volume fraction of large spheres in a set of spheres (None for an empty set)."""
    volume = portable.cube(radii)  # not radii**3: the same summary on every CPU (portable.py)
    total = float(volume.sum())
    if total == 0.0:
        return None
    return float(volume[radii == r_large].sum()) / total


def measure(
    positions: np.ndarray,
    radii: np.ndarray,
    region: np.ndarray,
    network: BondNetwork,
    parameters: AgglomerateParameters,
    core_radius: float,
) -> dict[str, Any]:
    """Measured properties of an agglomerate (SI units).

    Mixing ratios are given per region in two ways: by the region a sphere was generated
    in (``mixing_ratio_core``, ``mixing_ratio_shell``) and by whether its centre lies
    inside the core radius (``..._by_position``), since the final packing may move
    spheres across the core boundary.
    """
    in_core = np.linalg.norm(positions, axis=1) < core_radius
    return {
        **_packing_and_network(positions, radii, network, parameters.radius),
        "n_large": int(np.sum(radii == parameters.r_large)),
        "n_small": int(np.sum(radii == parameters.r_small)),
        "n_core": int(np.sum(region == CORE)),
        "n_shell": int(np.sum(region == SHELL)),
        "core_radius": core_radius,
        "mixing_ratio": mixing_ratio(radii, parameters.r_large),
        "mixing_ratio_core": mixing_ratio(radii[region == CORE], parameters.r_large),
        "mixing_ratio_shell": mixing_ratio(radii[region == SHELL], parameters.r_large),
        "mixing_ratio_core_by_position": mixing_ratio(radii[in_core], parameters.r_large),
        "mixing_ratio_shell_by_position": mixing_ratio(radii[~in_core], parameters.r_large),
    }


def _packing_and_network(positions: np.ndarray, radii: np.ndarray, network: BondNetwork,
                         radius: float) -> dict[str, Any]:
    """The properties every agglomerate reports: counts, packing density, binder,
    threshold and inner ratio (SI units)."""
    particle_volume = float(np.sum(4.0 / 3.0 * math.pi * portable.cube(radii)))  # CPU-independent
    ratio = inner_ratio(positions, radii, radius)
    return {
        "n_particles": len(radii),
        "n_bonds": len(network.pairs),
        "n_bonds_tree_only": network.n_tree_only,
        "packing_density": particle_volume / ball_volume(radius),
        "particle_volume": particle_volume,
        "binder_volume": network.binder_volume,
        "binder_fraction": network.binder_volume / particle_volume if len(radii) else 0.0,
        "threshold": network.threshold,
        "inner_ratio": ratio if math.isfinite(ratio) else None,
    }


def measure_model(
    positions: np.ndarray,
    radii: np.ndarray,
    region: np.ndarray,
    network: BondNetwork,
    model: Model,
) -> dict[str, Any]:
    """Measured properties of an agglomerate of a general model (SI units): counts, the
    packing density overall and per region or stage (the spheres generated in it over its
    volume), binder and threshold."""
    volume = 4.0 / 3.0 * math.pi * portable.cube(radii)  # not radii**3: CPU-independent
    regions = []
    bounds = model.bounds()
    for k, (inner, outer) in enumerate(bounds):
        mine = region == k
        regions.append({
            "region": region_name(k, len(bounds)),
            "inner_radius": inner,
            "outer_radius": outer,
            "n_particles": int(mine.sum()),
            "packing_density": float(volume[mine].sum()) / (ball_volume(outer) - ball_volume(inner)),
            "packing_density_target": float(model.target_density(np.array([inner, outer]))[0]),
        })
    out = {**_packing_and_network(positions, radii, network, model.radius), "regions": regions}
    mixing = getattr(model, "mixing", None)
    if mixing is not None:  # the overall share the model was built to (one outer radius from it)
        at_least, target = mixing
        out["mixing"] = {"radius_at_least": at_least, "volume_fraction_target": target,
                         "volume_fraction": float(volume[radii >= at_least].sum() / volume.sum())}
    return out


def _packed(model: MicrostructureModel | GradientModel, rng: np.random.Generator,
            packing: PackingSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[int]]:
    """(radii [m], region of each sphere, packed centres [m], packing iterations of each
    stage): the spheres drawn region by region, then packed stage by stage from the centre
    outwards, each stage with all inner ones (see :func:`generate_agglomerate`)."""
    radii, start, region = model.initial_configuration(rng)
    positions = np.empty((0, 3))
    iterations = []
    bounds = model.bounds()
    for k, (_, outer) in enumerate(bounds):
        n = int(np.searchsorted(region, k, side="right"))  # the spheres of stages <= k
        containment = "sphere" if k == len(bounds) - 1 else packing.core_containment
        packed = force_biased_packing(np.vstack([positions, start[len(positions):n]]), radii[:n], outer,
                                      packing, containment=containment)
        positions = packed.positions
        iterations.append(packed.iterations)
    return radii, region, positions, iterations


def generate_agglomerate(
    parameters: AgglomerateParameters | MicrostructureModel | GradientModel = AgglomerateParameters(),
    seed: SeedLike = 0,
    *,
    packing: PackingSettings = PackingSettings(),
    network: NetworkSettings = NetworkSettings(),
) -> Agglomerate:
    """Generate one agglomerate (paper, Sections 2.1 and 2.2).

    Parameters
    ----------
    parameters : the paper's core-shell parameters, or a general model (a core and any
        number of shells, each with its size distribution and density). SI units.
    seed : an int, a ``numpy.random.SeedSequence`` or a ``numpy.random.Generator``; all
        randomness comes from it and it is recorded in the result. The same seed gives
        the same agglomerate, bit for bit.
    packing : controls of the force-biased packing.
    network : the readings of the bond network's open choices (bond volume, spanning
        tree, rule for l*; :class:`NetworkSettings`).

    Returns
    -------
    Agglomerate
        Non-overlapping spheres inside the agglomerate sphere with a connected bond
        network whose binder volume is closest to ``binder`` x the particle volume.

    Raises
    ------
    ParameterError
        Bad seed (parameters are validated when they are built).
    PackingError
        When the force-biased packing cannot remove the overlaps.

    Notes
    -----
    Region by region from the centre outwards: the region's radii are drawn from its size
    distribution up to its density (steps 1 and 3), its centres uniformly in its shell,
    and the spheres of this and all inner regions are packed inside the region's outer
    radius (steps 2 and 4), the inner ones starting from their packed positions. Inner
    boundaries confine what ``packing.core_containment`` says (the centres by default:
    they are interfaces); the agglomerate's surface confines whole spheres.
    """
    record = _seed_record(seed)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    if isinstance(parameters, AgglomerateParameters):
        paper: AgglomerateParameters | None = parameters
        model = MicrostructureModel.from_parameters(parameters)
    elif isinstance(parameters, (MicrostructureModel, GradientModel)):
        paper, model = None, parameters
    else:
        raise ParameterError(f"expected AgglomerateParameters or MicrostructureModel, got {type(parameters).__name__}")

    radii, region, positions, iterations = _packed(model, rng, packing)
    bonds = bond_network(positions, radii, model.binder, model.bond_radius_ratio, network)
    rc = model.bounds()[0][1]
    if paper is not None:
        properties = measure(positions, radii, region, bonds, paper, rc)
        properties["packing_iterations_core"] = iterations[0]
        properties["packing_iterations_all"] = iterations[-1]
    else:
        properties = measure_model(positions, radii, region, bonds, model)
        properties["packing_iterations"] = iterations
    properties.update(profiles(positions, radii, region, bonds.pairs, model))
    return Agglomerate(
        positions=positions,
        radii=radii,
        region=region,
        bonds=bonds.pairs,
        bond_radii=bonds.radii,
        bond_lengths=bonds.lengths,
        bond_volumes=bonds.volumes,
        parameters=paper,
        packing=packing,
        core_radius=rc,
        threshold=bonds.threshold,
        seed=record,
        network=network,
        properties=properties,
        model=model,
    )
