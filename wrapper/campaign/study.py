"""A study: agglomerate parameters to sweep, agglomerates per set, directions, settings.

A study is a TOML file::

    [study]
    name = "table2"
    seed = 20240601          # master seed: every agglomerate's seed derives from it
    agglomerates = 10        # per parameter set
    directions = 20          # per agglomerate, spread over the half sphere
    homogeneous = false      # true: core_mixing = shell_mixing = mixing (the paper's [14])

    [agglomerate]            # AgglomerateParameters keys; a list sweeps (Cartesian product)
    core_mixing = [0.0, 0.1, 0.2]
    radius = 4e-3

    [packing]                # optional PackingSettings
    [network]                # optional NetworkSettings (the bond network's open choices)
    [compression]            # optional sections of SimulationSettings:
    [particles]              #   particles, binder, contact, wall, compression
    ...

Instead of ``[agglomerate]``, a general model (``wrapper.microstructure.model``: regions, or
a gradient) in ``[model]``, and in ``[sweep]`` the dotted paths into it that vary, each with
its list of values (numbers, or whole tables; list items by index)::

    [model]
    radius = 4e-3
    [model.gradient]
    radii = [0.5e-3, 0.25e-3]
    volume_fractions = { step = 2.52e-3, width = 0.0, inside = [1.0, 0.0], outside = [0.0, 1.0] }
    density = 0.56
    [sweep]
    "gradient.volume_fractions.width" = [0.0, 0.5e-3, 1e-3]

The study table then has a column per swept path (a number, or the index of a table
value), and the report draws the breakage characteristics against each.

Seeds: agglomerate ``a`` of the parameter set whose swept values (keys with a list of
more than one value, in alphabetical order) have the indices ``(i1, i2, ...)`` in their
lists gets the seed drawn from
``SeedSequence(seed, spawn_key=(i1, i2, ..., a))``. A scaled-down study (fewer values,
agglomerates or directions) therefore builds exactly the same agglomerates as the full one.
Fewer directions are a nested, well spread subset of the full study's directions
(``spread_order``), so a scaled-down study's runs are runs of the full study: running the
full study later in the same folder only adds the missing runs. More directions than the
study's own ``directions`` are refused: a spread set of n directions shares no vector with
one of another size, so they would be new runs, none of them reused (raise ``directions``
in the study file and run it into a new folder instead).

Size: a study is counted before it is planned (``size``), after ``--select`` and the
scaling; one of more than :data:`MAX_RUNS` runs is refused (``study run --max-runs``).

Every run is identified by the hash of everything that determines it (agglomerate
parameters, packing, seed, simulation settings, direction, a schema version): a run whose
result exists with the same hash is not run again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping

import numpy as np

from wrapper.deck.records import settings_from_record, settings_identity
from wrapper.deck.settings import SimulationSettings
from wrapper.campaign.shipped import shipped_studies, shipped_study  # noqa: F401 (re-exported)
from wrapper.errors import ParameterError
from wrapper.microstructure.model import MicrostructureModel
from wrapper.microstructure.models import Model, model_from_mapping
from wrapper.microstructure.parameters import (
    AgglomerateParameters,
    NetworkSettings,
    PackingSettings,
    check_integer,
    reject_unknown_keys,
)
from wrapper.statistics.directions import directions as spread_directions
from wrapper.statistics.directions import spread_order

if TYPE_CHECKING:
    from wrapper.campaign.sensitivity import SensitivitySpec

SCHEMA = 1
#: The largest study planned without being asked (``study run --max-runs N``): 20x the
#: paper's 4,800 compressions, about two weeks on two cores, and a plan of ~100 MB.
MAX_RUNS = 100_000
STUDY_KEYS = {"name", "seed", "agglomerates", "directions", "homogeneous", "test"}
#: The stressing tests a study runs (``[study] test``).
TESTS = ("compression", "impact")
SECTIONS = {"study", "agglomerate", "model", "sweep", "packing", "network", "sensitivity",
            *SimulationSettings._SECTIONS}
AGGLOMERATE_KEYS = {f.name for f in dataclasses.fields(AgglomerateParameters)}


def digest(data: Any) -> str:
    """Short SHA-256 of the canonical JSON of ``data`` (sorted keys, exact floats)."""
    text = json.dumps(data, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class PlannedAgglomerate:
    key: str
    index: tuple[int, ...]  # value indices of the swept keys, then the agglomerate number
    values: dict[str, Any]  # the swept values of its parameter set
    parameters: "AgglomerateParameters | Model"  # the paper's parameters, or a general model
    seed: int
    # How it is packed and bonded (a sensitivity study's points may differ; None: the study's).
    packing: PackingSettings | None = None
    network: NetworkSettings | None = None

    @property
    def folder(self) -> str:
        return f"agglomerates/{self.key}"


@dataclass(frozen=True)
class PlannedRun:
    run_id: str
    agglomerate: PlannedAgglomerate
    direction_index: int
    direction: tuple[float, float, float]
    # The swept settings' values of this run ("impact.velocity" -> 20.0) and its settings.
    settings_values: dict[str, Any] = field(default_factory=dict)
    simulation: SimulationSettings | None = None

    @property
    def folder(self) -> str:
        return f"runs/{self.run_id}"


@dataclass(frozen=True)
class Study:
    """A validated study definition (see the module docstring)."""

    name: str
    seed: int
    agglomerates: int
    directions: int
    sweep: dict[str, list[Any]]
    homogeneous: bool = False
    packing: PackingSettings = field(default_factory=PackingSettings)
    network: NetworkSettings = field(default_factory=NetworkSettings)
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    selected: dict[str, list[int]] = field(default_factory=dict)  # key -> kept value indices
    # Kept indices of the ``directions`` directions (a scaled-down study), None: all of them.
    direction_subset: tuple[int, ...] | None = None
    # A general model ([model]: regions or a gradient) whose dotted paths ``sweep`` sets;
    # None: the paper's parameters ([agglomerate]).
    model: dict[str, Any] | None = None
    # The stressing test (TESTS) and the settings swept like parameters: "SECTION.KEY" ->
    # values (a list in a simulation section, e.g. [impact] velocity = [10, 20, 40]).
    test: str = "compression"
    settings_sweep: dict[str, list[Any]] = field(default_factory=dict)
    # A sensitivity screen ([sensitivity], wrapper.campaign.sensitivity): the runs are those
    # of its design points, each this study with the point's factor values. None: none.
    sensitivity: dict[str, Any] | None = None

    @property
    def sensitivity_spec(self) -> "SensitivitySpec | None":
        if self.sensitivity is None:
            return None
        from wrapper.campaign.sensitivity import SensitivitySpec

        return SensitivitySpec.from_mapping(self.sensitivity, self.seed)

    @property
    def direction_indices(self) -> list[int]:
        """Indices (into the study's full set of directions) of the directions run."""
        if self.direction_subset is None:
            return list(range(self.directions))
        return list(self.direction_subset)

    # ---------------------------------------------------------------- building
    @classmethod
    def from_mapping(cls, data: Mapping[str, Any]) -> "Study":
        reject_unknown_keys("study section", data, SECTIONS)
        head = data.get("study", {})
        if not isinstance(head, Mapping):
            raise ParameterError("[study] must be a table")
        reject_unknown_keys("[study]", head, STUDY_KEYS)
        name = head.get("name", "study")
        if not isinstance(name, str) or not name.replace("-", "").replace("_", "").isalnum():
            raise ParameterError("[study] name must be letters, digits, '-' or '_'")
        homogeneous = head.get("homogeneous", False)
        if not isinstance(homogeneous, bool):
            raise ParameterError("[study] homogeneous must be true or false")
        model = None
        if "model" in data:
            model, sweep = _model_sweep(data, homogeneous)
        else:
            if "sweep" in data:
                raise ParameterError("[sweep] goes with a [model]; the paper's parameters sweep in [agglomerate]")
            table = data.get("agglomerate", {})
            if not isinstance(table, Mapping):
                raise ParameterError("[agglomerate] must be a table")
            reject_unknown_keys("[agglomerate]", table, AGGLOMERATE_KEYS)
            sweep = {k: list(v) if isinstance(v, list) else [v] for k, v in sorted(table.items())}
            for key, values in sweep.items():
                if not values:
                    raise ParameterError(f"[agglomerate] {key} has an empty list")
        test = head.get("test", "compression")
        if test not in TESTS:
            raise ParameterError(f"[study] test must be one of {', '.join(TESTS)}, got {test!r}")
        sim: dict[str, Any] = {}
        settings_sweep: dict[str, list[Any]] = {}
        for section, table in data.items():
            if section not in SimulationSettings._SECTIONS:
                continue
            if not isinstance(table, Mapping):
                sim[section] = table  # refused with its own message below
                continue
            sim[section] = {}
            for key, value in table.items():
                if isinstance(value, list):
                    if not value:
                        raise ParameterError(f"[{section}] {key} has an empty list")
                    if any(_same(a, b) for i, a in enumerate(value) for b in value[i + 1:]):
                        # (the same run twice in the plan, and twice in the table)
                        raise ParameterError(f"[{section}] {key} lists a value twice: {value}")
                    settings_sweep[f"{section}.{key}"] = list(value)
                    value = value[0]
                sim[section][key] = value
        sensitivity = None
        if "sensitivity" in data:
            from wrapper.campaign.sensitivity import SensitivitySpec

            seed = check_integer("[study] seed", head.get("seed", 0), 0)
            sensitivity = SensitivitySpec.from_mapping(data["sensitivity"], seed).to_dict()
        study = cls(
            name=name,
            seed=check_integer("[study] seed", head.get("seed", 0), 0),
            agglomerates=check_integer("[study] agglomerates", head.get("agglomerates", 1), 1),
            directions=check_integer("[study] directions", head.get("directions", 1), 1),
            sweep=sweep,
            homogeneous=homogeneous,
            packing=PackingSettings.from_mapping(data.get("packing", {})),
            network=NetworkSettings.from_mapping(data.get("network", {})),
            simulation=SimulationSettings.from_mapping(sim),
            model=model,
            test=test,
            settings_sweep=settings_sweep,
            sensitivity=sensitivity,
        )
        if study.size() <= MAX_RUNS:  # (a larger one is refused by the run before it is planned)
            study.validate()
        return study

    def validate(self) -> None:
        """Every parameter set, swept setting and sensitivity factor value must be valid."""
        dataclasses.replace(self, sensitivity=None).agglomerate_plan()
        self.settings_sets()
        if self.sensitivity is not None:
            from wrapper.campaign.sensitivity import validate

            validate(self)

    @classmethod
    def from_toml(cls, path: str | Path) -> "Study":
        path = Path(path)
        if not path.is_file():
            shipped = shipped_study(str(path))
            if shipped is None:
                raise ParameterError(f"study file {path} does not exist (shipped: {', '.join(shipped_studies())})")
            path = shipped
        try:
            data = tomllib.loads(path.read_text(encoding="utf-8"))
        except tomllib.TOMLDecodeError as exc:
            raise ParameterError(f"{path} is not valid TOML: {exc}") from None
        return cls.from_mapping(data)

    def scaled(
        self,
        *,
        agglomerates: int | None = None,
        directions: int | None = None,
        select: Mapping[str, list[Any]] | None = None,
        overrides: Mapping[str, Any] | None = None,
        trajectories: int | None = None,
    ) -> "Study":
        """A smaller (or changed) study for a quick look; seeds stay those of the full study.

        ``trajectories``: of a sensitivity study, the first k of its Morris trajectories
        (SALib's design with k trajectories is the first k of the design with more: the
        same points and runs, so a larger run later in the same folder adds the rest)."""
        study = self
        if trajectories is not None:
            spec = study.sensitivity_spec
            if spec is None:
                raise ParameterError("--trajectories: the study has no [sensitivity] table")
            k = check_integer("trajectories", trajectories, 2)
            if k > spec.trajectories:
                raise ParameterError(f"--trajectories {k}: study {study.name!r} has {spec.trajectories}; give "
                                     "fewer, or raise [sensitivity] trajectories in the study file")
            study = dataclasses.replace(study, sensitivity={**study.sensitivity, "trajectories": k})
        if agglomerates is not None:
            study = dataclasses.replace(study, agglomerates=check_integer("agglomerates", agglomerates, 1))
        if directions is not None:
            k = check_integer("directions", directions, 1)
            if k > study.directions:
                raise ParameterError(
                    f"--directions {k}: study {study.name!r} has {study.directions} directions, and a larger set "
                    f"shares none of their vectors (its runs would all be new); give fewer, or raise [study] "
                    f"directions in the study file and run it into a new folder")
            if k < study.directions:
                # A nested, well spread subset of the study's own directions: the same runs
                # as the full study, so a later, larger run of the study reuses them.
                order = spread_order(spread_directions(study.directions))
                study = dataclasses.replace(study, direction_subset=tuple(sorted(int(i) for i in order[:k])))
            else:
                study = dataclasses.replace(study, direction_subset=None)
        if select:
            kept = dict(study.selected)
            for key, values in select.items():
                swept = study.sweep.get(key, study.settings_sweep.get(key))
                if swept is None:
                    raise ParameterError(f"--select {key}: the study does not sweep {key}")
                indexed = key in study.sweep and study.sweep_indexed(key)
                indices = []
                for v in values:
                    matches = [i for i, w in enumerate(swept) if _same(v, w)]
                    if not matches and indexed and isinstance(v, int) and not isinstance(v, bool) \
                            and 0 <= v < len(swept):
                        matches = [v]  # a table's value by its index (the study table's column)
                    if not matches:
                        if indexed:
                            raise ParameterError(f"--select {key}={v!r}: {key} sweeps tables; select them by "
                                                 f"index 0..{len(swept) - 1}")
                        raise ParameterError(f"--select {key}={v!r}: not among {swept}")
                    indices.append(matches[0])
                kept[key] = sorted(set(indices))
            study = dataclasses.replace(study, selected=kept)
        overrides = dict(overrides or {})
        for dotted in overrides:
            if dotted in study.settings_sweep:
                raise ParameterError(f"--set {dotted}: the study sweeps it ({study.settings_sweep[dotted]}); keep "
                                     f"some of its values with --select {dotted}=V1,V2")
            if dotted.partition(".")[0] == "impact" and study.test != "impact":
                raise ParameterError(f"--set {dotted}: study {study.name!r} compresses; [impact] settings "
                                     "belong to impact studies")
        spec = study.sensitivity_spec
        if spec is not None:
            targets = {t: f.name for f in spec.factors for t in f.targets}
            for dotted in overrides:
                if dotted in targets:
                    raise ParameterError(f"--set {dotted}: the sensitivity factor {targets[dotted]!r} sets it")
        if "compression.profile" in overrides:
            # First, so that the other --set values win over the new profile's.
            name = overrides.pop("compression.profile")
            if not isinstance(name, str):
                raise ParameterError(f"--set compression.profile: expected a profile name, got {name!r}")
            study = dataclasses.replace(study, simulation=study.simulation.with_profile(name))
        # All values of a section at once, validated together: the order of the --set
        # options does not matter (engine = "musen" needs early_stop = false, and each
        # alone, applied first, would be refused).
        by_section: dict[str, dict[str, Any]] = {}
        for dotted, value in overrides.items():
            section, _, key = dotted.partition(".")
            if not key or (section not in ("packing", "network") and section not in SimulationSettings._SECTIONS):
                raise ParameterError(f"--set {dotted}: expected SECTION.KEY with a section of "
                                     f"{', '.join(sorted(SimulationSettings._SECTIONS))}, packing or network")
            by_section.setdefault(section, {})[key] = value
        for section, changes in by_section.items():
            if section == "packing":
                study = dataclasses.replace(study, packing=PackingSettings.from_mapping({**study.packing.to_dict(), **changes}))
            elif section == "network":
                study = dataclasses.replace(study, network=NetworkSettings.from_mapping({**study.network.to_dict(), **changes}))
            else:
                study = dataclasses.replace(study, simulation=study.simulation.replace(section, **changes))
        if study.size() <= MAX_RUNS:
            study.validate()
        return study

    # ---------------------------------------------------------------- size
    def size(self) -> int:
        """The number of runs the study plans, counted without planning them (a sensitivity
        study: per design point, runs two points share counted twice)."""
        n = self.agglomerates * len(self.direction_indices)
        for key, values in (*self.sweep.items(), *self.settings_sweep.items()):
            n *= len(self.selected.get(key, values))
        spec = self.sensitivity_spec
        return n if spec is None else n * spec.n_points

    def check_size(self, max_runs: int = MAX_RUNS) -> None:
        """Refuse (ParameterError) a study of more than ``max_runs`` runs, then validate every
        parameter set and setting of it (deferred by :meth:`from_mapping` for large ones)."""
        max_runs = check_integer("max_runs", max_runs, 1)
        n = self.size()
        if n > max_runs:
            raise ParameterError(
                f"study {self.name!r} plans {n:,} runs, more than the limit of {max_runs:,}: scale it down "
                f"(--agglomerates, --directions, --select) or raise the limit (--max-runs)")
        self.validate()

    # ---------------------------------------------------------------- planning
    def parameter_sets(self) -> list[tuple[tuple[int, ...], dict[str, Any]]]:
        """(value indices of the keys that really sweep, values of all keys) per set."""
        keys = list(self.sweep)
        ranges = [self.selected.get(k, range(len(self.sweep[k]))) for k in keys]
        swept = [len(self.sweep[k]) > 1 for k in keys]
        sets = []
        for index in itertools.product(*ranges):
            key_index = tuple(i for i, s in zip(index, swept) if s)
            sets.append((key_index, {k: self.sweep[k][i] for k, i in zip(keys, index)}))
        return sets

    def _parameters(self, values: dict[str, Any]) -> "AgglomerateParameters | Model":
        if self.model is not None:
            data = json.loads(json.dumps(self.model))
            for path, value in values.items():
                _set_path(data, path, value)
            return model_from_mapping(data)
        values = dict(values)
        base = AgglomerateParameters()
        # Where any core radius fits (m_C = m_S), use the paper's r (1/2)^(1/3), the core
        # radius of all its core-shell agglomerates, so the generation procedure is the same.
        def paper_core_radius() -> Any:  # evaluated only once the radius is known to be used
            radius = values.get("radius", base.radius)
            return radius * 0.5 ** (1.0 / 3.0) if isinstance(radius, (int, float)) else radius

        if self.homogeneous:
            for key in ("core_mixing", "shell_mixing"):
                if key in values:
                    raise ParameterError(f"a homogeneous study sets {key} = mixing; do not give it")
            m = values.get("mixing", base.mixing)
            values.update(core_mixing=m, shell_mixing=m)
            values.setdefault("core_radius", paper_core_radius())
        elif "core_radius" not in values:
            mc = values.get("core_mixing", base.core_mixing)
            ms = values.get("shell_mixing", 1.0 - mc if isinstance(mc, (int, float)) else None)
            if isinstance(mc, (int, float)) and isinstance(ms, (int, float)) and math.isclose(mc, ms):
                values["core_radius"] = paper_core_radius()
        return AgglomerateParameters.from_mapping(values)

    def agglomerate_plan(self) -> list[PlannedAgglomerate]:
        if self.sensitivity is not None:  # the union of the design points' agglomerates
            from wrapper.campaign.sensitivity import design_points

            union: dict[str, PlannedAgglomerate] = {}
            for _, _, point in design_points(self):
                for agg in point.agglomerate_plan():
                    union.setdefault(agg.key, agg)
            return list(union.values())
        plan = []
        for index, values in self.parameter_sets():
            params = self._parameters(values)
            for a in range(self.agglomerates):
                key_index = (*index, a)
                ss = np.random.SeedSequence(self.seed, spawn_key=key_index)
                seed = int(ss.generate_state(1, np.uint64)[0] >> np.uint64(1))  # fits int64
                identity = {"schema": SCHEMA, "packing": self.packing.to_dict(), "seed": seed}
                identity["model" if self.model is not None else "parameters"] = params.to_dict()
                if not self.network.is_default:
                    # Only when set: the keys (and so every run id) of the studies run
                    # before the network's choices were options stay as they were.
                    identity["network"] = self.network.to_dict()
                key = digest(identity)
                plan.append(PlannedAgglomerate(key, key_index, values, params, seed, self.packing, self.network))
        return plan

    def settings_sets(self) -> list[tuple[dict[str, Any], SimulationSettings]]:
        """(swept values, settings) per combination of the swept settings (one, unswept)."""
        keys = sorted(self.settings_sweep)
        ranges = [self.selected.get(k, range(len(self.settings_sweep[k]))) for k in keys]
        sets = []
        for index in itertools.product(*ranges):
            values = {k: self.settings_sweep[k][i] for k, i in zip(keys, index)}
            settings = self.simulation
            for dotted, value in values.items():
                section, _, key = dotted.partition(".")
                settings = settings.replace(section, **{key: value})
            sets.append((values, settings))
        return sets

    def run_plan(self) -> list[PlannedRun]:
        if self.sensitivity is not None:
            # The union of the design points' runs, each once (its first point's factor
            # values in the table's factor columns).
            from wrapper.campaign.sensitivity import design_points

            union: dict[str, PlannedRun] = {}
            for _, values, point in design_points(self):
                for run in point.run_plan():
                    if run.run_id not in union:
                        union[run.run_id] = dataclasses.replace(run, settings_values={**run.settings_values,
                                                                                      **values})
            return list(union.values())
        dirs = spread_directions(self.directions)
        runs = []
        sets = [(values, settings, settings_identity(settings)) for values, settings in self.settings_sets()]
        for agg in self.agglomerate_plan():
            for values, settings, sim in sets:
                for k in self.direction_indices:
                    direction = tuple(float(c) for c in dirs[k])
                    identity = {"schema": SCHEMA, "agglomerate": agg.key, "simulation": sim,
                                "direction": list(direction)}
                    if self.test != "compression":  # (compression ids as they always were)
                        identity["test"] = self.test
                    runs.append(PlannedRun(digest(identity), agg, k, direction,  # type: ignore[arg-type]
                                           values, settings))
        return runs

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "seed": self.seed,
            "agglomerates": self.agglomerates,
            "directions": self.directions,
            "direction_subset": None if self.direction_subset is None else list(self.direction_subset),
            "homogeneous": self.homogeneous,
            "sweep": self.sweep,
            "selected": self.selected,
            "packing": self.packing.to_dict(),
            "network": self.network.to_dict(),
            "simulation": self.simulation.to_dict(),
            **({"model": self.model} if self.model is not None else {}),
            **({"test": self.test} if self.test != "compression" else {}),
            **({"settings_sweep": self.settings_sweep} if self.settings_sweep else {}),
            **({"sensitivity": self.sensitivity} if self.sensitivity is not None else {}),
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "Study":
        return cls(
            name=data["name"], seed=data["seed"], agglomerates=data["agglomerates"],
            directions=data["directions"], sweep={k: list(v) for k, v in data["sweep"].items()},
            homogeneous=data["homogeneous"], packing=PackingSettings.from_mapping(data["packing"]),
            network=NetworkSettings.from_mapping(data.get("network", {})),
            simulation=settings_from_record(data["simulation"]),
            selected={k: list(v) for k, v in data.get("selected", {}).items()},
            direction_subset=None if data.get("direction_subset") is None else tuple(data["direction_subset"]),
            model=data.get("model"),
            test=data.get("test", "compression"),
            settings_sweep={k: list(v) for k, v in data.get("settings_sweep", {}).items()},
            sensitivity=data.get("sensitivity"),
        )

    def sweep_indexed(self, path: str) -> bool:
        """Whether the table holds the index of a swept path's values (when any of them is
        not a number or a string) rather than the values."""
        return not all(isinstance(v, (int, float, str)) and not isinstance(v, bool) for v in self.sweep[path])

    def sweep_column(self, path: str, value: Any) -> Any:
        """What the study table holds for a swept value: the value, or its index in the
        sweep's list for a path whose values are not all numbers or strings (the report
        lists what each index is)."""
        if path not in self.sweep:
            raise ParameterError(f"{path} is not swept by study {self.name}")
        if not self.sweep_indexed(path):
            return value
        for i, v in enumerate(self.sweep[path]):
            if json.dumps(v, sort_keys=True) == json.dumps(value, sort_keys=True):
                return i
        raise ParameterError(f"{value!r} is not among the values of {path}")


def _model_sweep(data: Mapping[str, Any], homogeneous: bool) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """The base model and the sweep of a study with a [model]: ``[sweep]`` maps dotted
    paths into the model (``gradient.volume_fractions.width``, ``regions.1.sizes.sigma``;
    list items by their index) to lists of values."""
    if "agglomerate" in data:
        raise ParameterError("a study has [agglomerate] (the paper's parameters) or [model], not both")
    if homogeneous:
        raise ParameterError("[study] homogeneous is for the paper's parameters; a [model] says its regions")
    model = data["model"]
    if not isinstance(model, Mapping):
        raise ParameterError("[model] must be a table")
    model = json.loads(json.dumps(model))
    # b and r_B sweep like any other value, also where the model leaves them at their defaults
    model.setdefault("binder", MicrostructureModel.binder)
    model.setdefault("bond_radius_ratio", MicrostructureModel.bond_radius_ratio)
    model_from_mapping(model)  # the base model must be valid on its own
    table = data.get("sweep", {})
    if not isinstance(table, Mapping):
        raise ParameterError("[sweep] must be a table")
    table = _flatten(table)
    sweep: dict[str, list[Any]] = {}
    for path in table:
        outer = [other for other in table if path.startswith(other + ".")]
        if outer:
            raise ParameterError(f"[sweep] {path} lies inside the swept {outer[0]}: sweep one of them")
    for path, values in sorted(table.items()):
        if not isinstance(values, list) or not values:
            raise ParameterError(f"[sweep] {path} must be a non-empty list of values")
        _set_path(json.loads(json.dumps(model)), path, values[0])  # the path must exist
        sweep[path] = list(values)
    return model, sweep


def _flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Sweep keys as dotted paths: an unquoted TOML key ``regions.1.density`` arrives as
    nested tables (a swept value itself is always a list)."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(_flatten(value, path + "."))
        else:
            out[path] = value
    return out


def _set_path(data: Any, path: str, value: Any) -> None:
    """Set ``data[a][b]...`` for the dotted path ``a.b...`` (integers index lists); the
    path must name an existing entry of the model."""
    keys = path.split(".")
    node = data
    for depth, key in enumerate(keys):
        last = depth == len(keys) - 1
        if isinstance(node, list):
            if not (key.isascii() and key.isdigit()) or int(key) >= len(node):
                raise ParameterError(f"[sweep] {path}: {key!r} is not an index of a list of {len(node)}")
            key_ = int(key)
        elif isinstance(node, dict):
            if key not in node:
                raise ParameterError(f"[sweep] {path}: the model has no {'.'.join(keys[:depth + 1])}")
            key_ = key
        else:
            raise ParameterError(f"[sweep] {path}: {'.'.join(keys[:depth])} is a value, not a table")
        if last:
            node[key_] = value
        else:
            node = node[key_]


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return math.isclose(float(a), float(b), rel_tol=1e-12, abs_tol=1e-15)
    return a == b
