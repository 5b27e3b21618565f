"""coreshell: core-shell agglomerates from stochastic microstructure to breakage statistics.

The package follows the pipeline, one sub-package per stage:

``microstructure``  core-shell sphere packings (force-biased algorithm) and bond networks
``deck``            the compression as a model: settings, profiles, physics (any engine)
``run``             the engines (LAMMPS: Jinja decks, the driver, the compiled MUSEN models;
                    MUSEN), and the run folder they all leave
``analysis``        fragments, breakage criterion, breakage deformation, force, energy
``statistics``      directions, mark correlation, means per agglomerate, the paper's figures
``campaign``        studies of thousands of runs: local pool or Dask, resumable
``validation``      the decks against the independent ``reference`` integrator

The whole pipeline from Python (docs/python.md)::

    import numpy as np
    import wrapper as cs

    params = cs.AgglomerateParameters(radius=2.5e-3, core_mixing=0.7)
    agg = cs.generate_agglomerate(params, seed=1)
    cs.write_agglomerate(agg, "agg")
    cs.compress("agg", "run", cs.SimulationSettings(), direction=(0, 0, 1))  # MUSEN's models
    native = cs.SimulationSettings.from_mapping({"profile": "lammps"})       # LAMMPS's own
    result = cs.analyze_run("run")            # breakage.json, force.png
    study = cs.Study.from_toml("table2").scaled(agglomerates=1, directions=2)
    cs.run_study(study, "study", workers=2)
    table = cs.study_results("study")         # a pandas DataFrame, one row per run

All quantities are in SI units (m, kg, s, N, J, Pa). The names below load their stage on
first use, so ``import wrapper`` stays cheap.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from wrapper.errors import CoreShellError, DataError, PackingError, ParameterError

__version__ = "0.2.0"

#: public name -> the module that defines it
_API = {
    # microstructure
    "Agglomerate": "wrapper.microstructure.agglomerate",
    "AgglomerateParameters": "wrapper.microstructure.parameters",
    "PackingSettings": "wrapper.microstructure.parameters",
    "NetworkSettings": "wrapper.microstructure.parameters",
    "generate_agglomerate": "wrapper.microstructure.agglomerate",
    "write_agglomerate": "wrapper.microstructure.io",
    "read_agglomerate": "wrapper.microstructure.io",
    "plot_cut": "wrapper.microstructure.plot",
    "bond_graph": "wrapper.microstructure.graph",
    # deck
    "SimulationSettings": "wrapper.deck.settings",
    "PROFILES": "wrapper.deck.profiles",
    "render_deck": "wrapper.run.lammps.deck",
    # run
    "compress": "wrapper.run.compress",
    "impact": "wrapper.run.impact",
    "read_run_record": "wrapper.run.folder",
    "LammpsError": "wrapper.run.lammps.driver",
    # analysis
    "Breakage": "wrapper.analysis.breakage",
    "analyze_run": "wrapper.analysis.run_analysis",
    "read_breakage": "wrapper.analysis.run_analysis",
    "compare_runs": "wrapper.analysis.compare",
    # statistics
    "directions": "wrapper.statistics.directions",
    "agglomerate_means": "wrapper.statistics.summary",
    "mark_correlation": "wrapper.statistics.mark_correlation",
    # campaign
    "Study": "wrapper.campaign.study",
    "run_study": "wrapper.campaign.runner",
    "load_study": "wrapper.campaign.runner",
    "study_counts": "wrapper.campaign.runner",
    "study_results": "wrapper.campaign.runner",
    "study_report": "wrapper.campaign.report",
}

__all__ = sorted([*_API, "CoreShellError", "DataError", "PackingError", "ParameterError"])


def __getattr__(name: str) -> Any:
    module = _API.get(name)
    if module is None:
        raise AttributeError(f"module 'wrapper' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # once loaded, a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # the same names, for type checkers and editors
    from wrapper.analysis.breakage import Breakage
    from wrapper.analysis.compare import compare_runs
    from wrapper.analysis.run_analysis import analyze_run, read_breakage
    from wrapper.campaign.report import study_report
    from wrapper.campaign.runner import load_study, run_study, study_counts, study_results
    from wrapper.campaign.study import Study
    from wrapper.deck.profiles import PROFILES
    from wrapper.run.lammps.deck import render_deck
    from wrapper.deck.settings import SimulationSettings
    from wrapper.microstructure.agglomerate import Agglomerate, generate_agglomerate
    from wrapper.microstructure.graph import bond_graph
    from wrapper.microstructure.io import read_agglomerate, write_agglomerate
    from wrapper.microstructure.parameters import AgglomerateParameters, NetworkSettings, PackingSettings
    from wrapper.microstructure.plot import plot_cut
    from wrapper.run.compress import compress
    from wrapper.run.folder import read_run_record
    from wrapper.run.impact import impact
    from wrapper.run.lammps.driver import LammpsError
    from wrapper.statistics.directions import directions
    from wrapper.statistics.mark_correlation import mark_correlation
    from wrapper.statistics.summary import agglomerate_means
