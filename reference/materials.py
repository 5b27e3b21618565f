"""From the project's settings (the TOML sections of a compression) to model coefficients.

Written independently of the deck code: the same physics, derived again here, so that a
mistake in either shows up as a disagreement. SI units.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from reference.bond import BondCoefficients
from reference.contact import ContactModel
from reference.musen_bond import MusenBondCoefficients
from reference.musen_contact import MusenInteraction

DEFAULTS: dict[str, dict[str, Any]] = {
    "particles": {"density": 2500.0, "youngs_modulus": 6e10, "poisson_ratio": 0.21},
    "binder": {"youngs_modulus": 4e8, "poisson_ratio": 0.3, "normal_strength": 5e7,
               "tangential_strength": 5e7, "damping_ratio": 0.1, "breakage_rule": "sum"},
    "contact": {"restitution": 0.9, "friction": 0.45, "rolling_friction": 0.05,
                "rolling_stiffness": 1e5, "rolling_damping_ratio": 0.5, "spin_drag": 0.0,
                "twisting_model": "marshall", "tangential_damping": 1.0, "rolling_model": "sds"},
    "wall": {"youngs_modulus": 2.1e11, "poisson_ratio": 0.3},
}


def section(settings: Mapping[str, Any], name: str) -> dict[str, Any]:
    return {**DEFAULTS[name], **dict(settings.get(name, {}))}


def contact_models(settings: Mapping[str, Any], smallest_radius: float) -> tuple[ContactModel, ContactModel]:
    """(sphere-sphere, sphere-platen) contact models.

    The platen contact uses the true particle-platen E* = ((1-nu_p^2)/E_p + (1-nu_w^2)/E_w)^-1
    for the normal force; like LAMMPS's wall fix it takes the particle's nu for the shear
    modulus. The rolling torque limit is 2 mu_r R* |Fn| (MUSEN's mu_r r |Fn| for equal
    spheres); the rolling spring's damping is a fraction of critical for the smallest
    sphere (effective mass I / R*^2 = 1.6 m).
    """
    p, c, w = section(settings, "particles"), section(settings, "contact"), section(settings, "wall")
    m_small = p["density"] * 4.0 / 3.0 * math.pi * smallest_radius**3
    gamma_roll = 2.0 * c["rolling_damping_ratio"] * math.sqrt(c["rolling_stiffness"] * 1.6 * m_small)
    common = dict(restitution=c["restitution"], mu=c["friction"], k_roll=c["rolling_stiffness"],
                  gamma_roll=gamma_roll, mu_roll=2.0 * c["rolling_friction"],
                  tangential_damping=c["tangential_damping"], twisting=c["twisting_model"] == "marshall")
    pair = ContactModel.from_material(p["youngs_modulus"], p["poisson_ratio"], **common)
    e_star = 1.0 / ((1.0 - p["poisson_ratio"] ** 2) / p["youngs_modulus"]
                    + (1.0 - w["poisson_ratio"] ** 2) / w["youngs_modulus"])
    wall = ContactModel.from_material(2.0 * (1.0 - p["poisson_ratio"] ** 2) * e_star, p["poisson_ratio"], **common)
    return pair, wall


def bond_coefficients(radii: np.ndarray, bonds: np.ndarray, bond_radius: np.ndarray, length: np.ndarray,
                      settings: Mapping[str, Any]) -> BondCoefficients:
    """A cylinder of binder between two spheres as a beam, with breakage limits and damping.

    A = pi R^2, I = pi R^4 / 4, J = 2 I; Kr = E A/L, Ks = G A/L, Kb = E I/L, Kt = G J/L;
    Fcr = sigma A, Fcs = tau A, Tcb = sigma I/R, Tct = tau J/R; damping zeta of critical
    with the pair's reduced mass m* and moment of inertia I*: gn = 2 zeta sqrt(Kr m*),
    gs = 2 zeta sqrt(Ks m*), gr = 4 zeta sqrt(Kb I*)/L, gt = 4 zeta sqrt(Kt I*).
    """
    b, p = section(settings, "binder"), section(settings, "particles")
    e, nu = b["youngs_modulus"], b["poisson_ratio"]
    g = e / (2.0 * (1.0 + nu))
    area = math.pi * bond_radius**2
    second = math.pi * bond_radius**4 / 4.0
    polar = 2.0 * second
    bonds = np.asarray(bonds, dtype=np.int64).reshape(-1, 2)
    m = p["density"] * 4.0 / 3.0 * math.pi * radii**3
    m1, m2 = m[bonds[:, 0]], m[bonds[:, 1]]
    i1, i2 = 0.4 * m1 * radii[bonds[:, 0]] ** 2, 0.4 * m2 * radii[bonds[:, 1]] ** 2
    m_red, i_red = m1 * m2 / (m1 + m2), i1 * i2 / (i1 + i2)
    kr, ks, kb, kt = e * area / length, g * area / length, e * second / length, g * polar / length
    zeta = b["damping_ratio"]
    return BondCoefficients(
        kr=kr, ks=ks, kt=kt, kb=kb,
        fcr=b["normal_strength"] * area, fcs=b["tangential_strength"] * area,
        tct=b["tangential_strength"] * polar / bond_radius, tcb=b["normal_strength"] * second / bond_radius,
        gn=2 * zeta * np.sqrt(kr * m_red), gs=2 * zeta * np.sqrt(ks * m_red),
        gr=4 * zeta * np.sqrt(kb * i_red) / length, gt=4 * zeta * np.sqrt(kt * i_red),
    )


def breakage_rule(settings: Mapping[str, Any]) -> str:
    """The bond breakage rule of the settings: ``"sum"`` (LAMMPS's) or ``"musen"``."""
    return str(section(settings, "binder")["breakage_rule"])


def spin_drag(settings: Mapping[str, Any]) -> float:
    """The spin drag fraction c of the settings (torque -c I / dt omega on every sphere)."""
    return float(section(settings, "contact")["spin_drag"])


def musen_bond_coefficients(bond_radius: np.ndarray, length: np.ndarray, settings: Mapping[str, Any],
                            consider_breakage: int = 1) -> MusenBondCoefficients:
    """MUSEN's elastic bond from the binder settings: E, G = E/(2 (1 + nu)), sigma, tau.

    ``bond_radius`` [m] per bond (the diameter is twice it), ``length`` [m] per bond: the
    initial length L0 (the generator's centre distance); ``consider_breakage``: MUSEN's
    ``CONSIDER_BREAKAGE`` (1 standard, 2 alternative, 0 none).
    """
    b = section(settings, "binder")
    radius = np.asarray(bond_radius, dtype=float)
    ones = np.ones_like(radius)
    e, nu = float(b["youngs_modulus"]), float(b["poisson_ratio"])
    return MusenBondCoefficients(
        youngs_modulus=e * ones, shear_modulus=e / (2.0 * (1.0 + nu)) * ones, diameter=2.0 * radius,
        initial_length=np.asarray(length, dtype=float).copy(), normal_strength=float(b["normal_strength"]) * ones,
        tangential_strength=float(b["tangential_strength"]) * ones, consider_breakage=consider_breakage)


def rolling_model(settings: Mapping[str, Any]) -> str:
    """The rolling model of the settings (``contact.rolling_model``): ``"sds"`` or ``"musen"``."""
    return str(section(settings, "contact")["rolling_model"])


def rolling_friction(settings: Mapping[str, Any]) -> float:
    """MUSEN's rolling friction mu_r of the settings (``contact.rolling_friction``) [-]."""
    return float(section(settings, "contact")["rolling_friction"])


def musen_interactions(settings: Mapping[str, Any]) -> tuple[MusenInteraction, MusenInteraction]:
    """(sphere-sphere, sphere-platen) interaction properties of MUSEN's Hertz-Mindlin.

    E* and G* from the two materials with MUSEN's formulas (the platen: the wall's E and nu
    with the particles'), the restitution e, sliding friction mu_s (``contact.friction``)
    and rolling friction mu_r (``contact.rolling_friction``) of the settings, the same for
    both contacts.
    """
    p, c, w = section(settings, "particles"), section(settings, "contact"), section(settings, "wall")
    common = (float(c["restitution"]), float(c["friction"]), float(c["rolling_friction"]))
    pair = MusenInteraction.from_materials(p["youngs_modulus"], p["poisson_ratio"], p["youngs_modulus"],
                                           p["poisson_ratio"], *common)
    wall = MusenInteraction.from_materials(w["youngs_modulus"], w["poisson_ratio"], p["youngs_modulus"],
                                           p["poisson_ratio"], *common)
    return pair, wall
