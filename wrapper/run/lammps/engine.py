"""The LAMMPS engine behind the one interface (``wrapper.run.engine``): both tests.

``prepare`` renders the deck (``deck``: the compression's or the impact's) and builds the
compiled models if the deck loads them, before anything is written; the job then writes
the deck, its data file and ``plan.json`` (the deck's parts as data, :class:`RunPlan`),
executes it through the driver (in this process, or on N MPI ranks through ``worker``)
and reads what the deck recorded into the run folder's CSVs (``wrapper.run.outputs``).

A compression's run folder: ``in.compress``, ``agglomerate.data``, ``force.txt`` ->
``force.csv`` (time [s], displacement [m], deformation, force_top [N], force_bottom [N],
bonds_intact), ``broken_bonds.txt`` -> ``broken_bonds.csv`` (time [s], i, j, the failure
mode, the two stresses and the regions of the two spheres: ``wrapper.run.outputs``), and
``run.json``. An impact's: ``in.impact``, ``agglomerate.data``, ``impact.txt`` ->
``impact.csv`` (time [s], force_target [N], target_contacts, kinetic_energy [J],
rotational_energy [J], bonds_intact), ``broken_bonds.txt`` -> ``broken_bonds.csv``,
``final.dump`` -> ``final_state.csv`` (every sphere's position [m], velocity [m/s] and
angular velocity [rad/s] at the end) and ``run.json`` (with ``stop_reason``: ``settled``
or ``max_time``). Both tests' decks record the energy budget too: ``energy.txt`` ->
``energy.csv`` (``wrapper.run.energy``).

With ``checkpoint_every`` N (> 0) the driver writes checkpoints into the stage every N
steps (``wrapper.run.lammps.checkpoint``); a run that finishes removes them. ``resume``
(``prepare``): the job continues the stage of a killed or stopped run from its last
checkpoint (``wrapper.run.resume``). Both are recorded in ``run.json``
(``checkpoint_every``, ``resumed_from``: one entry per resumption, its step and whether it
continued the run to the bit) and change nothing else of the run.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from wrapper.deck.settings import CompressionSettings, SimulationSettings
from wrapper.fileio import json_text, write_text_atomic
from wrapper.microstructure.agglomerate import Agglomerate
from wrapper.run.datafile import DATA_NAME
from wrapper.run.energy import ENERGY_CSV, ENERGY_RAW, write_energy_csv
from wrapper.run.engine import Job
from wrapper.run.folder import ANALYSIS_FILES, RUN_JSON, log_tail
from wrapper.errors import ParameterError
from wrapper.microstructure.parameters import check_integer
from wrapper.run.lammps.checkpoint import CHECKPOINT_FILES, Checkpoint, remove_checkpoints
from wrapper.run.lammps.deck import DECK_NAME, IMPACT_DECK, Deck, render_deck, render_impact
from wrapper.run.lammps.driver import LOG_NAME, Checkpoints, LammpsError, Measure, RunOutcome, RunPlan, execute
from wrapper.run.lammps.loader import mpiexec_executable
from wrapper.run.lammps.plugin_build import PLUGIN_NAME, plugin_library
from wrapper.run.outputs import (
    BROKEN_CSV,
    BROKEN_RAW,
    FINAL_CSV,
    FINAL_DUMP,
    FORCE_CSV,
    FORCE_RAW,
    IMPACT_CSV,
    IMPACT_RAW,
    region_names,
    write_csvs,
    write_impact_csvs,
)

TESTS = ("compression", "impact")
PLAN_JSON = "plan.json"
OUTCOME_JSON = "outcome.json"
#: What every LAMMPS run folder may hold; each test adds its own files.
_COMMON = {DATA_NAME, LOG_NAME, RUN_JSON, PLAN_JSON, OUTCOME_JSON, BROKEN_RAW, BROKEN_CSV, ENERGY_RAW, ENERGY_CSV,
           PLUGIN_NAME, "spheres.dump", *ANALYSIS_FILES, *CHECKPOINT_FILES}
RUN_FILES = {
    "compression": frozenset({DECK_NAME, FORCE_RAW, FORCE_CSV, "bonds.dump", *_COMMON}),
    "impact": frozenset({IMPACT_DECK, IMPACT_RAW, IMPACT_CSV, FINAL_DUMP, FINAL_CSV, *_COMMON}),
}


class ImpactError(LammpsError):
    """LAMMPS stopped with an error during an impact run."""


def run_files(test: str) -> frozenset[str]:
    """Every file a LAMMPS run folder of ``test`` may hold (a folder with anything else is
    never replaced)."""
    return RUN_FILES[test]


def _plan(deck: Deck, measure: Measure, **stop: Any) -> RunPlan:
    return RunPlan(deck=deck.name, setup_chars=len(deck.setup), chunk=deck.chunk, n_chunks=deck.n_chunks,
                   measure=measure, check=deck.check, final=deck.final, **stop)


def compression_plan(deck: Deck, compression: CompressionSettings) -> RunPlan:
    """The driver's plan of a compression deck: progress in deformation, the early stop
    if the settings ask for it."""
    meta = deck.meta
    measure = Measure(label="compress", desc="deformation", unit="%", scale=100.0, timestep=meta["timestep"],
                      rate=meta["speed"], length=meta["height"], total=compression.max_deformation)
    return _plan(deck, measure, early_stop_margin=compression.early_stop_margin if compression.early_stop else None)


def impact_plan(deck: Deck) -> RunPlan:
    """The driver's plan of an impact deck: progress in simulated time, the deck's own stop
    rule (its check sets ``settled``)."""
    meta = deck.meta
    measure = Measure(label="impact", desc="simulated", unit="us", scale=1e6, timestep=meta["timestep"],
                      rate=1.0, length=1.0, total=deck.n_chunks * deck.chunk * meta["timestep"])
    return _plan(deck, measure, stop_variable="settled",
                 state_variables=("touched", "last_active", "bonds_before", "settled"))


def _run_mpi(stage: Path, ranks: int, error: type[LammpsError]) -> RunOutcome:
    """Run the staged deck on ``ranks`` MPI ranks with the wheel's mpiexec."""
    cmd = [mpiexec_executable(), "-n", str(ranks), sys.executable, "-m", "wrapper.run.lammps.worker", str(stage)]
    proc = subprocess.run(cmd, cwd=stage, stdout=subprocess.PIPE, stderr=None, text=True)
    outcome_path = stage / OUTCOME_JSON
    if not outcome_path.exists():
        raise error(f"mpiexec exited with code {proc.returncode} without a result: {proc.stdout[-500:]}",
                    log_tail(stage / LOG_NAME))
    outcome = json.loads(outcome_path.read_text())
    outcome_path.unlink()
    if "error" in outcome:
        raise error(outcome["error"], outcome.get("log_tail", ""))
    return RunOutcome(**outcome)


class LammpsJob(Job):
    """One test's deck, run by the driver: see the module docstring."""

    log_name = LOG_NAME

    def __init__(self, test: str, deck: Deck, plan: RunPlan, *, ranks: int = 1,
                 progress: bool | str | None = None, regions: list[str] | None = None,
                 checkpoints: Checkpoints = Checkpoints(), resumed_from: list[dict[str, Any]] | None = None) -> None:
        self.test, self.deck, self.plan, self.ranks, self.progress = test, deck, plan, ranks, progress
        #: The region of every sphere (particles.csv's names), for broken_bonds.csv.
        self.regions = regions
        self.error = ImpactError if test == "impact" else LammpsError
        self.checkpoints = checkpoints
        #: The resumptions before this one (a run resumed again).
        self.resumed_before = list(resumed_from or [])
        self.record = {"deck": deck.meta, "units": "SI (m, s, N)"}
        if test == "impact":
            self.record.update(test="impact", units="SI (m, s, N, J)")
        else:
            self.record["ranks"] = ranks
        resumed = [{"step": checkpoints.resume.step}] if checkpoints.resume is not None else []
        self.record.update(checkpoint_every=checkpoints.every or None, resumed_from=self.resumed_before + resumed)

    def write(self, stage: Path) -> None:
        if self.checkpoints.resume is not None:  # the stage holds them, checked identical (wrapper.run.resume)
            from wrapper.run.lammps.plugin_build import install_plugin

            if self.deck.plugin and not (stage / PLUGIN_NAME).is_file():
                install_plugin(stage)
            return
        self.deck.write(stage)
        write_text_atomic(stage / PLAN_JSON, json_text(dataclasses.asdict(self.plan)))

    def execute(self, stage: Path) -> dict[str, Any]:
        if self.ranks > 1:
            outcome = _run_mpi(stage, self.ranks, self.error)
        else:
            outcome = execute(stage, self.deck.setup, self.plan, self.progress, self.error, self.checkpoints)
        fields = dict(steps_done=outcome.steps_done, wall_time=outcome.wall_time,
                      lammps_version=outcome.lammps_version)
        if outcome.resumed_from is not None:
            fields["resumed_from"] = [*self.resumed_before,
                                      {"step": outcome.resumed_from, "exact": bool(outcome.resumed_exactly)}]
        if self.test == "impact":
            return dict(fields, stop_reason="settled" if outcome.stopped_by_variable else "max_time",
                        simulated_time=outcome.steps_done * self.deck.meta["timestep"])
        return dict(fields, stopped_early=outcome.stopped_early, breakage_detected_at=outcome.breakage_detected_at)

    def read(self, stage: Path) -> dict[str, Any]:
        if self.test == "impact":
            write_impact_csvs(stage, self.deck.meta["timestep"], self.regions)
            write_energy_csv(stage, "impact")  # the energy budget (wrapper.run.energy)
        else:
            curve, _ = write_csvs(stage, self.regions)
            write_energy_csv(stage, "compression", curve)
        remove_checkpoints(stage)  # a finished run needs none (they are large)
        return {}


def check_checkpoints(every: Any, settings: SimulationSettings, ranks: int = 1) -> int:
    """``every`` as the checkpoint interval [steps] (None: 0, none), if this run can have
    checkpoints: a positive integer, one rank, the default model's compiled contacts and
    bond; else :class:`~wrapper.errors.ParameterError`."""
    if every is None:
        return 0
    every = check_integer("checkpoint_every", every, 1)
    if ranks > 1:
        raise ParameterError(f"checkpoints need a run on one rank, not {ranks} (a run resumed on several ranks "
                             f"would not be the run that never stopped)")
    if settings.compression.engine != "lammps":
        raise ParameterError("checkpoints are LAMMPS's: compression.engine must be lammps")
    if settings.contact.model != "musen/hertz-mindlin" or settings.binder.bond_model != "musen/elastic":
        raise ParameterError(
            "checkpoints need the default model (contact.model musen/hertz-mindlin, binder.bond_model musen/elastic): "
            "LAMMPS's granular contacts and walls recompute their forces in the setup of a resumed run, so it would "
            "not be the run that never stopped")
    return every


def prepare(test: str, agg: Agglomerate, settings: SimulationSettings, direction: Any, *, out_dir: Path,
            ranks: int = 1, progress: bool | str | None = None, checkpoint_every: int | None = None,
            resume: Checkpoint | None = None, resumed_from: list[dict[str, Any]] | None = None) -> LammpsJob:
    """The job of ``test`` for ``agg``: its deck rendered and what it needs checked (the
    wheel's mpiexec for ``ranks`` > 1, the compiled models, built now if the cache lacks
    them), nothing written. ``checkpoint_every``: see the module docstring; ``resume``:
    the checkpoint of the stage it continues (``resumed_from``: the record's resumptions
    so far)."""
    every = check_checkpoints(checkpoint_every, settings, ranks)
    if resume is not None and not every:
        raise ParameterError("a resumed run keeps its checkpoints: give checkpoint_every")
    render, plan_of = (render_impact, None) if test == "impact" else (render_deck, settings.compression)
    deck = render(agg, settings, direction)
    plan = impact_plan(deck) if test == "impact" else compression_plan(deck, plan_of)
    checkpoints = Checkpoints(every=every)
    if resume is not None:
        setup = render(agg, settings, direction, resume_slot=resume.slot).setup
        checkpoints = Checkpoints(every=every, resume=resume, resume_setup=setup)
    if ranks > 1:
        mpiexec_executable()  # fail before writing anything if it is missing
    if deck.plugin:
        plugin_library()  # build (or find) the compiled MUSEN models before writing anything
    return LammpsJob(test, deck, plan, ranks=ranks, progress=progress, regions=region_names(agg),
                     checkpoints=checkpoints, resumed_from=resumed_from)
