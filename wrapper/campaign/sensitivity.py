"""Sensitivity studies: which input that the paper leaves open moves which finding, by how much.

A study TOML may carry a ``[sensitivity]`` table beside its ``[agglomerate]`` (and any
sweep there, e.g. two core mixing ratios for Figure 5's trend)::

    [sensitivity]
    method = "morris"        # Morris's elementary effects (SALib's design and estimators)
    trajectories = 8         # r: the design has r (k + 1) points for k factors
    levels = 4               # p: the grid of each factor's range (even)
    seed = 1                 # of the design (default: the study's seed)

    [sensitivity.factors]
    "contact.friction" = [0.2, 0.7]                  # a range [low, high]
    "contact.rolling_friction" = [0.01, 0.05, 0.2]   # levels (three or more numbers)
    "contact.twisting_model" = ["marshall", "none"]  # categories (strings or booleans)
    "binder.strength" = { scale = [0.5, 2.0], log = true,
                          settings = ["binder.normal_strength", "binder.tangential_strength"] }
    "compression.speed" = { range = [0.1, 1.0] }

A factor's name is the setting it sets (any ``SECTION.KEY`` that ``study run --set``
takes, ``packing.KEY``, ``network.KEY``, or ``agglomerate.KEY`` for a parameter of the
paper's model), unless it has ``settings``: then it sets each of them, to its value
(``range``, ``values``) or to its base value times the factor (``scale``); ``log = true``
spaces a range's levels geometrically.

Each design point is a mini-study: the study as scaled and set (its agglomerates,
directions and swept values) with the point's factor values; every point's runs are
planned together and run once by the usual resumable machinery (a run two points share
is run once). Per point, from its finished runs: the mean breakage energy [J], force [N]
and deformation at breakage [-] of the broken runs, the mean peak force [N], the share
broken by the final deformation, the variance of the relative breakage energy (energy of a
direction / its agglomerate's mean, pooled: the paper's Table 3), and where the study
sweeps m_C, the slope of the agglomerate means' energy against m_C [J] and that slope over
the mean energy (Figure 5's trend, [-]). ``study report`` gives, per output and factor,
SALib's Morris estimates (``mu_star``, ``mu_star_conf``, ``sigma``; elementary effects
over a factor's whole range, in the output's units) in ``sensitivity.csv``, the points in
``sensitivity_points.csv`` and a mu*-sigma figure per output in REPORT.md. A partial study
reports from its complete trajectories.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np

from wrapper.errors import ParameterError
from wrapper.microstructure.parameters import check_integer, reject_unknown_keys

if TYPE_CHECKING:
    import pandas as pd

    from wrapper.campaign.study import Study

METHODS = ("morris",)
SPEC_KEYS = {"method", "trajectories", "levels", "seed", "factors"}
FACTOR_KEYS = {"range", "values", "scale", "settings", "log"}
#: The outputs of a design point (see the module docstring), SI units.
OUTPUTS = ("breakage_energy", "breakage_force", "deformation_at_breakage", "peak_force", "broken_share",
           "relative_energy_variance", "energy_slope_core_mixing", "relative_energy_slope_core_mixing")
OUTPUT_UNITS = {"breakage_energy": "J", "breakage_force": "N", "deformation_at_breakage": "-", "peak_force": "N",
                "broken_share": "-", "relative_energy_variance": "-", "energy_slope_core_mixing": "J",
                "relative_energy_slope_core_mixing": "-"}
#: The most factors one design takes (beyond, a screen is no screen: r (k + 1) points).
MAX_FACTORS = 40


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


@dataclass(frozen=True)
class Factor:
    """One factor of the screen: what it sets and the values it takes on [0, 1]."""

    name: str
    targets: tuple[str, ...]  # dotted settings
    kind: str  # "range" | "levels" | "categorical"
    values: tuple[Any, ...]  # (low, high) of a range, else the levels or categories
    scale: bool = False  # multiply the targets' base values by the factor
    log: bool = False  # a range spaced geometrically

    @classmethod
    def from_spec(cls, name: str, spec: Any) -> "Factor":
        where = f"[sensitivity.factors] {name!r}"
        if not isinstance(name, str) or not name:
            raise ParameterError("[sensitivity.factors]: a factor needs a name")
        targets: tuple[str, ...] = (name,)
        scale = log = False
        if isinstance(spec, Mapping):
            reject_unknown_keys(where, spec, FACTOR_KEYS)
            given = [k for k in ("range", "values", "scale") if k in spec]
            if len(given) != 1:
                raise ParameterError(f"{where}: give one of range, values or scale")
            if "settings" in spec:
                settings = spec["settings"]
                if (not isinstance(settings, list) or not settings
                        or not all(isinstance(s, str) and s for s in settings)):
                    raise ParameterError(f"{where}: settings must be a non-empty list of SECTION.KEY names")
                if len(set(settings)) != len(settings):
                    raise ParameterError(f"{where}: a setting is listed twice")
                targets = tuple(settings)
            log = spec.get("log", False)
            if not isinstance(log, bool):
                raise ParameterError(f"{where}: log must be true or false")
            scale = given[0] == "scale"
            values = spec[given[0]]
            if given[0] in ("range", "scale"):
                if not (isinstance(values, list) and len(values) == 2):
                    raise ParameterError(f"{where}: {given[0]} must be [low, high]")
                kind = "range"
            else:
                kind = None
        else:
            values, kind = spec, None
        if not isinstance(values, list) or not values:
            raise ParameterError(f"{where}: expected [low, high], a list of levels or categories, or a table")
        if kind is None:
            if all(_is_number(v) for v in values):
                kind = "range" if len(values) == 2 and not isinstance(spec, Mapping) else "levels"
            elif all(isinstance(v, (str, bool)) for v in values):
                kind = "categorical"
            else:
                raise ParameterError(f"{where}: values must be all numbers or all strings/booleans, got {values!r}")
        if kind == "range":
            if not all(_is_number(v) for v in values):
                raise ParameterError(f"{where}: a range's ends must be finite numbers, got {values!r}")
            low, high = float(values[0]), float(values[1])
            if not low < high:
                raise ParameterError(f"{where}: the range [{low:g}, {high:g}] is empty (low must be below high)")
            if (log or scale) and low <= 0:
                raise ParameterError(f"{where}: a {'scale' if scale else 'log'} range must be positive")
            values = [low, high]
        else:
            if scale:
                raise ParameterError(f"{where}: scale takes a range [low, high]")
            if log:
                raise ParameterError(f"{where}: log applies to a range")
            if len(values) < 2:
                raise ParameterError(f"{where}: a factor needs at least two values, got {values!r}")
            if len({repr(v) for v in values}) != len(values):
                raise ParameterError(f"{where}: a value is listed twice")
        return cls(name=name, targets=targets, kind=kind, values=tuple(values), scale=scale, log=log)

    def value(self, x: float) -> Any:
        """The factor's value at the design's normalised level ``x`` in [0, 1]."""
        if self.kind == "range":
            low, high = self.values
            if self.log:
                return float(math.exp(math.log(low) + x * (math.log(high) - math.log(low))))
            return float(low + x * (high - low))
        # Levels and categories: the p grid levels of [0, 1] spread evenly over them.
        n = len(self.values)
        return self.values[min(int(math.floor(x * n)), n - 1)]

    def assignments(self, x: float, base: Mapping[str, Any]) -> dict[str, Any]:
        """The settings the factor sets at ``x``; ``base`` gives the targets' base values
        (for ``scale``)."""
        v = self.value(x)
        if self.scale:
            return {t: float(base[t]) * v for t in self.targets}
        return {t: v for t in self.targets}

    def to_spec(self) -> dict[str, Any]:
        key = "scale" if self.scale else ("range" if self.kind == "range" else "values")
        spec: dict[str, Any] = {key: list(self.values)}
        if self.targets != (self.name,):
            spec["settings"] = list(self.targets)
        if self.log:
            spec["log"] = True
        return spec


@dataclass(frozen=True)
class SensitivitySpec:
    """A validated ``[sensitivity]`` table."""

    factors: tuple[Factor, ...]
    trajectories: int
    levels: int
    seed: int
    method: str = "morris"

    @classmethod
    def from_mapping(cls, table: Any, default_seed: int) -> "SensitivitySpec":
        if not isinstance(table, Mapping):
            raise ParameterError("[sensitivity] must be a table")
        reject_unknown_keys("[sensitivity]", table, SPEC_KEYS)
        method = table.get("method", "morris")
        if method not in METHODS:
            raise ParameterError(f"[sensitivity] method must be one of {', '.join(METHODS)}, got {method!r}")
        trajectories = check_integer("[sensitivity] trajectories", table.get("trajectories", 10), 2)
        levels = check_integer("[sensitivity] levels", table.get("levels", 4), 2)
        if levels % 2:
            raise ParameterError(f"[sensitivity] levels must be even (Morris's step of p / (2 (p - 1)) "
                                 f"levels), got {levels}")
        seed = check_integer("[sensitivity] seed", table.get("seed", default_seed), 0)
        factors_table = table.get("factors")
        if not isinstance(factors_table, Mapping) or not factors_table:
            raise ParameterError("[sensitivity.factors] must name at least one factor")
        # In name order: the design (and so every run) must not depend on the order of the
        # file's lines, nor on the JSON of study.json, which sorts its keys.
        factors = tuple(Factor.from_spec(name, spec) for name, spec in sorted(_flat_factors(factors_table).items()))
        if len(factors) > MAX_FACTORS:
            raise ParameterError(f"[sensitivity.factors]: {len(factors)} factors, at most {MAX_FACTORS}")
        seen: dict[str, str] = {}
        for f in factors:
            for t in f.targets:
                if t in seen:
                    raise ParameterError(f"[sensitivity.factors]: {t} is set by both {seen[t]!r} and {f.name!r}")
                seen[t] = f.name
        return cls(factors=factors, trajectories=trajectories, levels=levels, seed=seed, method=method)

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.method, "trajectories": self.trajectories, "levels": self.levels, "seed": self.seed,
                "factors": {f.name: f.to_spec() for f in self.factors}}

    @property
    def problem(self) -> dict[str, Any]:
        """SALib's problem: every factor on [0, 1] (its levels mapped by :meth:`Factor.value`)."""
        return {"num_vars": len(self.factors), "names": [f.name for f in self.factors],
                "bounds": [[0.0, 1.0]] * len(self.factors)}

    @property
    def n_points(self) -> int:
        return self.trajectories * (len(self.factors) + 1)

    def design(self) -> np.ndarray:
        """The Morris design: ``trajectories`` blocks of k + 1 rows, one column per factor,
        normalised levels in [0, 1] (SALib's ``morris.sample``; the same seed, the same design)."""
        from SALib.sample import morris as morris_sample

        if len(self.factors) == 1:
            # SALib's sampler wants two variables at least; the one factor's trajectory is
            # its own: a random start level and one step of Delta = p / (2 (p - 1)).
            rng = np.random.default_rng(self.seed)
            delta = self.levels / (2.0 * (self.levels - 1))
            starts = rng.integers(0, self.levels // 2, self.trajectories) / (self.levels - 1)
            rows = [[s, s + delta] if rng.random() < 0.5 else [s + delta, s] for s in starts]
            return np.array(rows, dtype=float).reshape(-1, 1)
        return np.asarray(morris_sample.sample(self.problem, self.trajectories, num_levels=self.levels,
                                               seed=self.seed), dtype=float)


def _flat_factors(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Factor names as dotted paths: an unquoted TOML key ``contact.friction`` arrives as a
    nested table (a factor itself is a list, or a table with range/values/scale)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and not (set(value) & {"range", "values", "scale"}):
            out.update(_flat_factors(value, name + "."))
        else:
            out[name] = value
    return out


# ---------------------------------------------------------------------- the design's studies
def base_values(study: "Study", targets: Sequence[str]) -> dict[str, Any]:
    """The values of ``targets`` in ``study`` (its settings, or the agglomerate's parameters)."""
    from wrapper.microstructure.parameters import AgglomerateParameters

    agglomerate_keys = {f.name for f in dataclasses.fields(AgglomerateParameters)}

    out: dict[str, Any] = {}
    for target in targets:
        section, _, key = target.partition(".")
        if section == "agglomerate":
            if study.model is not None:
                raise ParameterError(f"[sensitivity.factors] {target}: agglomerate.KEY factors are for the "
                                     "paper's parameters ([agglomerate]); this study has a [model]")
            if key not in agglomerate_keys:
                raise ParameterError(f"[sensitivity.factors] {target}: the agglomerate has no parameter {key!r}")
            values = study.sweep.get(key)
            if values is not None and len(values) > 1:
                raise ParameterError(f"[sensitivity.factors] {target}: the study sweeps {key}; a factor cannot")
            out[target] = values[0] if values else getattr(AgglomerateParameters(), key)
        elif section in ("packing", "network"):
            settings = dataclasses.asdict(study.packing if section == "packing" else study.network)
            if key not in settings:
                raise ParameterError(f"[sensitivity.factors] {target}: [{section}] has no setting {key!r}")
            out[target] = settings[key]
        else:
            from wrapper.deck.settings import SimulationSettings

            if section not in SimulationSettings._SECTIONS or not key:
                raise ParameterError(f"[sensitivity.factors] {target}: not a setting (SECTION.KEY with a section "
                                     f"of {', '.join(sorted(SimulationSettings._SECTIONS))}, packing, network "
                                     "or agglomerate)")
            current = getattr(study.simulation, section).to_dict()
            if key not in current:
                raise ParameterError(f"[sensitivity.factors] {target}: [{section}] has no setting {key!r}")
            if f"{section}.{key}" in study.settings_sweep:
                raise ParameterError(f"[sensitivity.factors] {target}: the study sweeps it; a factor cannot")
            out[target] = current[key]
    return out


def point_study(base: "Study", assignments: Mapping[str, Any]) -> "Study":
    """The base study (without its sensitivity table) with the settings of one point."""
    agglomerate = {k.partition(".")[2]: v for k, v in assignments.items() if k.startswith("agglomerate.")}
    overrides = {k: v for k, v in assignments.items() if not k.startswith("agglomerate.")}
    study = dataclasses.replace(base, sensitivity=None)
    if agglomerate:
        study = dataclasses.replace(study, sweep={**study.sweep, **{k: [v] for k, v in agglomerate.items()}})
    return study.scaled(overrides=overrides) if overrides else study.scaled()


def design_points(study: "Study") -> list[tuple[np.ndarray, dict[str, Any], "Study"]]:
    """(normalised levels, factor values by factor name, the point's study) per design point."""
    spec = study.sensitivity_spec
    if spec is None:
        raise ParameterError(f"study {study.name!r} has no [sensitivity] table")
    targets = [t for f in spec.factors for t in f.targets]
    base = base_values(study, targets)
    points = []
    for x in spec.design():
        values = {f.name: f.value(float(xj)) for f, xj in zip(spec.factors, x)}
        assignments: dict[str, Any] = {}
        for f, xj in zip(spec.factors, x):
            assignments.update(f.assignments(float(xj), base))
        points.append((x, values, point_study(study, assignments)))
    return points


def validate(study: "Study") -> None:
    """Every factor's every value must make a valid study (checked at its ends and levels)."""
    spec = study.sensitivity_spec
    if spec is None:
        return
    for f in spec.factors:
        base = base_values(study, f.targets)
        xs = (0.0, 1.0) if f.kind == "range" else tuple((i + 0.5) / len(f.values) for i in range(len(f.values)))
        for x in xs:
            try:
                point_study(study, f.assignments(x, base)).agglomerate_plan()
            except ParameterError as exc:
                raise ParameterError(f"[sensitivity.factors] {f.name!r} at {f.value(x)!r}: {exc}") from None


# ---------------------------------------------------------------------- outputs and estimates
def point_outputs(rows: "pd.DataFrame", core_mixing: bool) -> dict[str, float]:
    """The outputs of one design point from its runs' rows (study table columns; finished
    runs only), NaN where undefined (no broken run, fewer than two values of m_C)."""
    import pandas as pd

    from wrapper.statistics.summary import relative_energies

    nan = float("nan")
    out = dict.fromkeys(OUTPUTS, nan)
    if len(rows) == 0:
        return out
    broken = rows[rows["broken"].astype(bool)]
    out["broken_share"] = len(broken) / len(rows)
    out["peak_force"] = float(pd.to_numeric(rows["peak_force"], errors="coerce").mean())
    for key in ("breakage_energy", "breakage_force", "deformation_at_breakage"):
        if len(broken):
            out[key] = float(pd.to_numeric(broken[key], errors="coerce").mean())
    if len(broken) > 1:
        rel = relative_energies(rows)
        if len(rel) > 1:
            out["relative_energy_variance"] = float(np.var(rel.to_numpy(dtype=float), ddof=1))
    if core_mixing and len(broken):
        means = broken.groupby("agglomerate").agg(m=("core_mixing", "first"), e=("breakage_energy", "mean"))
        if means["m"].nunique() >= 2:
            slope = float(np.polyfit(means["m"].to_numpy(dtype=float), means["e"].to_numpy(dtype=float), 1)[0])
            out["energy_slope_core_mixing"] = slope
            out["relative_energy_slope_core_mixing"] = slope / float(means["e"].mean())
    return out


def morris_estimates(spec: SensitivitySpec, X: np.ndarray, Y: np.ndarray, *, seed: int | None = None,
                     num_resamples: int = 1000) -> dict[str, Any] | None:
    """SALib's Morris estimates from the complete trajectories of ``(X, Y)`` (a trajectory
    with a NaN output is left out: a point not yet run, or an undefined output). Returns
    ``mu_star``, ``mu_star_conf``, ``sigma``, ``mu`` (arrays over the factors) and
    ``trajectories`` (how many were used), or None if fewer than two are complete."""
    from SALib.analyze import morris as morris_analyze

    k = len(spec.factors)
    X = np.asarray(X, dtype=float).reshape(-1, k)
    Y = np.asarray(Y, dtype=float).ravel()
    block = k + 1
    n = len(Y) // block
    complete = [t for t in range(n) if np.all(np.isfinite(Y[t * block:(t + 1) * block]))]
    if len(complete) < 2:
        return None
    rows = np.concatenate([np.arange(t * block, (t + 1) * block) for t in complete])
    res = morris_analyze.analyze(spec.problem, X[rows], Y[rows], num_resamples=num_resamples, conf_level=0.95,
                                 num_levels=spec.levels, seed=spec.seed if seed is None else seed)
    return {"mu_star": np.asarray(res["mu_star"], dtype=float), "mu_star_conf": np.asarray(res["mu_star_conf"],
                                                                                             dtype=float),
            "sigma": np.asarray(res["sigma"], dtype=float), "mu": np.asarray(res["mu"], dtype=float),
            "trajectories": len(complete)}
