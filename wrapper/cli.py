"""The ``coreshell`` command line.

Every user error (bad option, bad config, impossible parameters, missing data) and every
OSError (an unwritable or full disk, missing permissions, a file where a folder belongs)
prints one line ``coreshell: error: ...`` on stderr and exits with code 2, having written
nothing (outputs are built in stage folders or temporary files and renamed into place).
"""

from __future__ import annotations

import argparse
import re
import sys
import tomllib
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from wrapper.deck.profiles import PROFILES
from wrapper.deck.settings import ENGINES
from wrapper.errors import CoreShellError, Interrupted, ParameterError
from wrapper.microstructure.model import MicrostructureModel
from wrapper.microstructure.models import model_from_mapping
from wrapper.microstructure.parameters import (
    BINDER_VOLUMES,
    BOND_RADIUS_RULES,
    CONNECTIVITY_METRICS,
    THRESHOLD_RULES,
    AgglomerateParameters,
    NetworkSettings,
    PackingSettings,
    check_integer,
    reject_unknown_keys,
)

EXIT_USAGE = 2


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line on stderr and exit code 2."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # argparse takes "-1e-4" for an option; accept negative numbers in any notation so
        # that the value reaches validation and gets its own clear message.
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"coreshell: error: {message}\n")
        raise SystemExit(EXIT_USAGE)


def read_toml(path: str | Path) -> dict[str, Any]:
    path = Path(path)
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ParameterError(f"config file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"config file {path} is not valid TOML: {exc}") from None


# Options of `generate`: CLI flag -> AgglomerateParameters field.
_GENERATE_OPTIONS = {
    "radius": ("--radius", "agglomerate radius r [m]"),
    "mixing": ("--mixing", "overall mixing ratio m (volume fraction of large spheres)"),
    "core_mixing": ("--core-mixing", "core mixing ratio m_C"),
    "shell_mixing": ("--shell-mixing", "shell mixing ratio m_S (default 1 - m_C)"),
    "r_large": ("--r-large", "large sphere radius r1 [m]"),
    "r_small": ("--r-small", "small sphere radius r2 [m]"),
    "density": ("--density", "packing density eta"),
    "binder": ("--binder", "relative binder volume b"),
    "bond_radius_ratio": ("--bond-radius-ratio", "bond radius / smaller sphere radius r_B"),
    "core_radius": ("--core-radius", "core radius r_C [m] (only when m_C = m_S = m)"),
}


# Options of `generate` for the bond network's open choices: flag -> NetworkSettings field.
_NETWORK_OPTIONS = {
    "binder_volume": ("--binder-volume", BINDER_VOLUMES, "what a bond's binder volume is"),
    "connectivity": ("--connectivity", CONNECTIVITY_METRICS, "length the connectivity bonds keep minimal"),
    "threshold": ("--threshold-rule", THRESHOLD_RULES, "how l* is chosen"),
    "bond_radius": ("--bond-radius", BOND_RADIUS_RULES, "whose radius r_B multiplies: the smaller sphere's or the mean"),
}


def _sizes_from_flags(args: argparse.Namespace) -> dict[str, Any] | None:
    """The size distribution of ``--lognormal MEDIAN SIGMA R_MIN R_MAX`` or ``--uniform
    R_MIN R_MAX`` (one region filling the agglomerate), or None."""
    lognormal, uniform = getattr(args, "lognormal", None), getattr(args, "uniform", None)
    if lognormal is not None and uniform is not None:
        raise ParameterError("--lognormal and --uniform exclude each other")
    if lognormal is not None:
        return dict(zip(("kind", "median", "sigma", "r_min", "r_max"), ("lognormal", *lognormal)))
    if uniform is not None:
        return dict(zip(("kind", "r_min", "r_max"), ("uniform", *uniform)))
    return None


#: The options a general model ([[regions]] in the config) shares with the paper's.
_MODEL_OPTIONS = ("radius", "binder", "bond_radius_ratio")


def generation_inputs(
    args: argparse.Namespace,
) -> tuple[AgglomerateParameters | MicrostructureModel, PackingSettings, NetworkSettings, int]:
    """Merge the config file (if any) and the command line; the command line wins. A
    config with ``[[regions]]`` is a general model (``wrapper.microstructure.model``)."""
    config: dict[str, Any] = read_toml(args.config) if args.config else {}
    known = set(_GENERATE_OPTIONS) | {"seed", "packing", "network", "regions", "gradient"}
    reject_unknown_keys("config", config, known)
    values = {k: v for k, v in config.items() if k in _GENERATE_OPTIONS}
    for name in _GENERATE_OPTIONS:
        given = getattr(args, name)
        if given is not None:
            values[name] = given
    parameters: AgglomerateParameters | MicrostructureModel
    in_config = [key for key in ("regions", "gradient") if key in config]
    if len(in_config) == 2:
        raise ParameterError("a config has [[regions]] or [gradient], not both")
    flag_sizes = _sizes_from_flags(args)
    if flag_sizes is not None and in_config:
        raise ParameterError("--lognormal / --uniform make a one-region model; the config already has one")
    if flag_sizes is None and not in_config:
        parameters = AgglomerateParameters.from_mapping(values)
    else:
        # A general model: the flags' one region (at --density) or the config's own.
        allowed = {*_MODEL_OPTIONS, "density"} if flag_sizes is not None else set(_MODEL_OPTIONS)
        if in_config == ["regions"] and isinstance(values.get("mixing"), dict):
            allowed.add("mixing")  # the model's overall mixing table (one outer radius from it)
        paper_only = sorted(set(values) - allowed)
        if paper_only:
            source = "--lognormal / --uniform" if flag_sizes is not None else "a model with [[regions]] or [gradient]"
            raise ParameterError(f"{', '.join(paper_only)}: options of the paper's two-size model, not of "
                                 f"{source} (it gives the sizes and densities)")
        if flag_sizes is not None:
            region = {"density": values.pop("density", AgglomerateParameters.density), "sizes": flag_sizes}
            model = {"radius": AgglomerateParameters.radius, **values, "regions": [region]}
        else:
            model = {**values, in_config[0]: config[in_config[0]]}
        parameters = model_from_mapping(model)
    packing_table = config.get("packing", {})
    if not isinstance(packing_table, dict):
        raise ParameterError("config key 'packing' must be a table")
    packing = PackingSettings.from_mapping(packing_table)
    network_table = config.get("network", {})
    if not isinstance(network_table, dict):
        raise ParameterError("config key 'network' must be a table")
    network_values = dict(network_table)
    for name in _NETWORK_OPTIONS:
        given = getattr(args, name, None)
        if given is not None:
            network_values[name] = given
    network = NetworkSettings.from_mapping(network_values)
    if args.seed is not None:
        seed = args.seed
    elif "seed" in config:
        seed = config["seed"]
    else:
        # A fresh seed from the OS, recorded in summary.json so the result is reproducible.
        seed = int(np.random.SeedSequence().entropy)
    seed = check_integer("seed", seed, 0)
    return parameters, packing, network, seed


AGGLOMERATE_HELP = "agglomerate folder written by `coreshell generate`"
CONFIG_HELP = "TOML file: [particles] [binder] [contact] [wall] [compression], direction"
QUIET_HELP = ("no progress (default: a bar on a terminal, otherwise a line per finished run or "
              "every 30 s of a compression)")


def cmd_generate(args: argparse.Namespace) -> int:
    from wrapper.microstructure.agglomerate import generate_agglomerate
    from wrapper.microstructure.io import write_agglomerate

    parameters, packing, network, seed = generation_inputs(args)
    agg = generate_agglomerate(parameters, seed, packing=packing, network=network)
    write_agglomerate(agg, args.out)
    p = agg.properties
    if agg.parameters is None:
        print(
            f"{args.out}: {p['n_particles']} spheres in {len(p['regions'])} region(s) or stage(s), {p['n_bonds']} bonds, "
            f"density {p['packing_density']:.4f}, binder {p['binder_fraction']:.4f}, seed {seed}"
        )
        return 0
    print(
        f"{args.out}: {p['n_particles']} spheres ({p['n_large']} large), {p['n_bonds']} bonds, "
        f"density {p['packing_density']:.4f}, binder {p['binder_fraction']:.4f}, "
        f"r_C {p['core_radius'] * 1e3:.3f} mm, seed {seed}"
    )
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from wrapper.microstructure.io import read_agglomerate
    from wrapper.microstructure.plot import plot_cut, plot_profile

    agg = read_agglomerate(args.folder)
    out = Path(args.out) if args.out else Path(args.folder) / "cut.png"
    plot_cut(agg, out, normal=args.normal, offset=args.offset)
    profile = out.with_name(out.stem.replace("cut", "profile") if "cut" in out.stem else out.stem + "_profile").with_suffix(".png")
    plot_profile(agg, profile)
    print(out)
    print(profile)
    return 0


def _config(args: argparse.Namespace, direction: tuple[float, float, float]) -> tuple[dict[str, Any], Any]:
    """The settings tables of ``--config`` (if any) with ``--profile`` applied, and the
    direction they give (or ``direction``)."""
    config: dict[str, Any] = read_toml(args.config) if args.config else {}
    direction = config.pop("direction", direction)
    if getattr(args, "profile", None) is not None:
        # --profile wins over a profile named in the config; the config's values stay explicit.
        config.pop("profile", None)
        table = config.get("compression", {})
        config["compression"] = {**table, "profile": args.profile} if isinstance(table, dict) else table
    return config, direction


def _test_inputs(args: argparse.Namespace, direction: tuple[float, float, float],
                 options: dict[str, dict[str, Any]]):
    """Settings and direction from the config file (if any) and the command line:
    ``options`` are the command line's values by section (None: not given), each section
    changed at once (validated together)."""
    from wrapper.deck.settings import SimulationSettings, unit_direction

    config, direction = _config(args, direction)
    settings = SimulationSettings.from_mapping(config)
    for section, values in options.items():
        changes = {name: value for name, value in values.items() if value is not None}
        if changes:
            settings = settings.replace(section, **changes)
    if args.direction is not None:
        direction = args.direction
    return settings, unit_direction(direction)


def compression_inputs(args: argparse.Namespace):
    """Settings and direction of a compression from the config file (if any) and the command line."""
    given = {name: getattr(args, name) for name in ("speed", "max_deformation", "timestep", "dump_every")}
    # (--early-stop only switches it on: without it, the config's value stays.)
    return _test_inputs(args, (0.0, 0.0, 1.0), {"compression": {
        **given, "early_stop": True if args.early_stop else None, "engine": getattr(args, "engine", None)}})


def cmd_compress(args: argparse.Namespace) -> int:
    from wrapper.run.compress import compress
    from wrapper.run.folder import EngineError
    from wrapper.run.lammps.driver import LammpsError

    if args.resume is not None:
        return cmd_resume(args)
    required_run_arguments(args)
    settings, direction = compression_inputs(args)
    try:
        record = compress(args.agglomerate, args.out, settings, direction, ranks=args.ranks,
                          progress=False if args.quiet else None, checkpoint_every=checkpoint_every(args))
    except EngineError as exc:
        message = " ".join(str(exc).split())
        log = "log.lammps" if isinstance(exc, LammpsError) else "run.json"
        sys.stderr.write(f"coreshell: error: {message} (log: {args.out}/{log})\n")
        return 1
    except Interrupted as exc:
        raise _kept_run(exc, args.out) from None
    deck = record["deck"]
    print(
        f"{args.out}: {record['steps_done']} of {deck['steps']} steps, dt {deck['timestep']:.3e} s, "
        f"{record['wall_time']:.1f} s wall{' (stopped early)' if record['stopped_early'] else ''}"
    )
    return 0


def _kept_run(exc: Interrupted, out: str) -> Interrupted:
    """The stop of one run, saying where what it did is kept (a run folder marked
    ``interrupted``, published by ``wrapper.run.folder.build_run_folder``)."""
    from wrapper.analysis.run_state import read_run_json

    try:
        kept = (read_run_json(out) or {}).get("status") == "interrupted"
    except CoreShellError:  # (a record that cannot be read: nothing it says is kept)
        kept = False
    where = f"{out} keeps the run so far (status interrupted; analyze --partial reads it)" if kept else "nothing kept"
    return Interrupted(exc.signum, f"stopped by {exc.signal_name}: {where}")


def impact_inputs(args: argparse.Namespace):
    """Settings and direction of an impact from the config file (if any) and the command line."""
    names = ("velocity", "angle", "gravity", "max_time", "settle_time", "timestep")
    return _test_inputs(args, (0.0, 0.0, -1.0), {"impact": {name: getattr(args, name) for name in names},
                                                  "compression": {"dump_every": args.dump_every}})


def cmd_impact(args: argparse.Namespace) -> int:
    from wrapper.run.impact import impact
    from wrapper.run.lammps.driver import LammpsError

    if args.resume is not None:
        return cmd_resume(args)
    required_run_arguments(args)
    settings, direction = impact_inputs(args)
    try:
        record = impact(args.agglomerate, args.out, settings, direction, progress=False if args.quiet else None,
                        checkpoint_every=checkpoint_every(args))
    except LammpsError as exc:
        sys.stderr.write(f"coreshell: error: {' '.join(str(exc).split())} (log: {args.out}/log.lammps)\n")
        return 1
    except Interrupted as exc:
        raise _kept_run(exc, args.out) from None
    deck = record["deck"]
    print(f"{args.out}: {deck['velocity']:g} m/s at {deck['angle']:g} degree, {record['steps_done']} steps "
          f"({1e6 * record['simulated_time']:.1f} us, {record['stop_reason']}), dt {deck['timestep']:.3e} s, "
          f"{record['wall_time']:.1f} s wall")
    return 0


# ------------------------------------------------------------------ checkpoints, --resume
#: The settings options of each command, by the section they set (as compression_inputs
#: and impact_inputs apply them): given with --resume, each must be the run's own.
_RUN_OPTIONS = {
    "compression": {"compression": ("speed", "max_deformation", "timestep", "dump_every", "early_stop", "engine")},
    "impact": {"impact": ("velocity", "angle", "gravity", "max_time", "settle_time", "timestep"),
               "compression": ("dump_every",)},
}


def add_checkpoint_options(parser: argparse.ArgumentParser, test: str) -> None:
    """``--checkpoint-every N`` and ``--resume RUN_FOLDER`` of ``compress`` and ``impact``
    (``test``). With --resume the agglomerate and --out come from the run folder, so both
    become optional here; :func:`required_run_arguments` asks for them without it."""
    parser.add_argument("--checkpoint-every", type=int, metavar="N",
                        help="write a checkpoint (a LAMMPS restart file) into the run folder every N steps, so that "
                             "a killed run can be resumed; the finished run removes them (default model, one rank)")
    parser.add_argument("--resume", metavar="RUN_FOLDER",
                        help="continue the killed or stopped run RUN_FOLDER from its last checkpoint, with its own "
                             "settings (settings given too must be the same); the result is the run that never stopped")
    for action in parser._actions:
        if action.dest == "agglomerate":
            action.nargs, action.required = "?", False
        elif action.dest == "out":
            action.required = False
    parser.set_defaults(run_test=test)


def required_run_arguments(args: argparse.Namespace) -> None:
    """Without --resume a run needs its agglomerate folder and --out."""
    missing = [name for name, value in (("AGGLOMERATE", args.agglomerate), ("--out", args.out)) if value is None]
    if missing:
        raise ParameterError(f"the following arguments are required: {', '.join(missing)} (or --resume RUN_FOLDER)")


def checkpoint_every(args: argparse.Namespace) -> int | None:
    every = args.checkpoint_every
    if every is not None and every < 1:
        raise ParameterError(f"--checkpoint-every must be a positive number of steps, got {every}")
    return every


def cmd_resume(args: argparse.Namespace) -> int:
    """``compress --resume RUN_FOLDER`` (and ``impact``): the run continued from its last
    checkpoint (wrapper.run.resume)."""
    from wrapper.run.folder import EngineError
    from wrapper.run.lammps.driver import LammpsError
    from wrapper.run.resume import resume

    test = args.run_test
    every = checkpoint_every(args)
    if args.out is not None and Path(args.out).resolve() != Path(args.resume).resolve():
        raise ParameterError(f"--out {args.out} is not --resume {args.resume}: a resumed run stays in its own folder")
    if getattr(args, "ranks", 1) != 1:
        raise ParameterError("a resumed run runs on one rank (its checkpoints are of one)")
    settings = direction = None
    if args.config is not None or args.profile is not None:
        # a config file or profile makes the settings as for a new run: they must be the run's own
        settings, direction = (compression_inputs if test == "compression" else impact_inputs)(args)
    else:
        from wrapper.deck.records import settings_from_record
        from wrapper.run.resume import find_resumable

        changes = {section: {name: getattr(args, name) for name in names if getattr(args, name) not in (None, False)}
                   for section, names in _RUN_OPTIONS[test].items()}
        if any(changes.values()):  # the options given, on the run's own settings
            settings = settings_from_record(find_resumable(args.resume).record["settings"])
            for section, values in changes.items():
                settings = settings.replace(section, **values) if values else settings
        direction = args.direction
    try:
        record = resume(args.resume, test=test, agglomerate_dir=args.agglomerate, settings=settings,
                        direction=direction, checkpoint_every=every, progress=False if args.quiet else None)
    except EngineError as exc:
        log = "log.lammps" if isinstance(exc, LammpsError) else "run.json"
        sys.stderr.write(f"coreshell: error: {' '.join(str(exc).split())} (log: {args.resume}/{log})\n")
        return 1
    except Interrupted as exc:
        raise _kept_run(exc, args.resume) from None
    last = record["resumed_from"][-1]
    how = "to the bit" if last.get("exact") else "to round-off (see run.json)"
    print(f"{args.resume}: resumed at step {last['step']} ({how}), finished at step {record['steps_done']}, "
          f"{record['wall_time']:.1f} s wall")
    return 0


def add_compression_options(parser: argparse.ArgumentParser, *, musen: bool = False) -> None:
    """The settings options of `compress`; the MUSEN commands take the same (``musen``: the
    same names, so that `compression_inputs` reads them alike; some only accepted)."""
    parser.add_argument("--direction", type=float, nargs=3, metavar=("X", "Y", "Z"),
                        help="compression direction in the agglomerate's frame (default 0 0 1)")
    parser.add_argument("--speed", type=float, help="platen speed [m/s] (default 0.5)")
    parser.add_argument("--max-deformation", type=float, help="final deformation (default 0.35)")
    parser.add_argument("--timestep", type=float,
                        help="time step [s] (default: automatic, as for compress)" if musen
                        else "time step [s] (default: automatic)")
    parser.add_argument("--early-stop", action="store_true",
                        help="accepted as for compress; MUSEN always runs to --max-deformation" if musen
                        else "stop soon after breakage")
    parser.add_argument("--dump-every", type=int,
                        help="accepted as for compress; MUSEN writes no dumps" if musen
                        else "sphere and bond dumps every N steps")


def add_musen_settings_options(parser: argparse.ArgumentParser) -> None:
    """The settings options of `compress`, for the MUSEN commands."""
    add_compression_options(parser, musen=True)
    parser.add_argument("--profile", default=None, choices=tuple(PROFILES),
                        help="named settings to start from, as for compress (MUSEN uses the "
                             "material and contact values only)")
    parser.add_argument("--config", help=CONFIG_HELP)


def cmd_export_musen(args: argparse.Namespace) -> int:
    from wrapper.run.musen.scene import DEFAULT_SAVING_STEP, export_musen

    settings, direction = compression_inputs(args)
    saving_step = DEFAULT_SAVING_STEP if args.saving_step is None else args.saving_step
    musen = export_musen(args.agglomerate, args.out, settings, direction, saving_step=saving_step)
    deck, job = musen.meta["deck"], musen.meta["musen"]
    print(
        f"{args.out}: {deck['n_atoms']} spheres, {deck['n_bonds']} bonds, {job['steps']} steps of "
        f"{job['timestep']:.3e} s to {job['end_time']:.4e} s; run `CMUSEN -script=script.txt` in that folder"
    )
    return 0


def cmd_import_musen(args: argparse.Namespace) -> int:
    from wrapper.run.musen.outputs import import_musen

    settings, direction = compression_inputs(args)
    record = import_musen(args.musen_dir, args.agglomerate, args.out, settings, direction)
    job = record["musen"]
    print(
        f"{args.out}: {job['n_samples']} samples to step {job['steps_done']} of {job['steps']}, "
        f"{job['n_broken_bonds']} broken bonds; next: coreshell analyze {args.out}"
    )
    return 0


def cmd_analyze(args: argparse.Namespace) -> int:
    from wrapper.analysis.fragment_analysis import analyze_fragments, record_density
    from wrapper.analysis.run_analysis import analyze_run
    from wrapper.analysis.run_state import check_finished, read_run_json

    record = read_run_json(args.run)  # None: a kept deck run by plain lmp
    note = " (partial: the run did not finish)" if check_finished(args.run, record, args.partial) else ""
    if record is not None and record.get("test") == "impact":
        res = analyze_fragments(args.run, plot=not args.no_plot, partial=args.partial)
        end = res["end"]
        print(f"{args.run}: impact at {res['velocity']:g} m/s (W_m {res['mass_specific_energy']:.4g} J/kg): "
              f"{'broken' if end['broken'] else 'not broken'}, {end['n_fragments']} fragments (largest "
              f"{end['largest_share']:.3f}, debris {end['debris_share']:.3f}), damage ratio {end['damage_ratio']:.3f}, "
              f"rebound {res['rebound_ratio']:.3f} of the impact velocity{note}")
        if "budget_end_work" in res:
            from wrapper.analysis.energy import describe

            print(f"  energy budget at the peak load (shares of the initial kinetic energy): {describe(res, 'peak')}")
            print(f"  energy budget at the end: {describe(res, 'end')}")
        return 0
    if record is not None:
        record_density(args.run, record)  # what fragments.json needs, before breakage.json is written
    result = analyze_run(args.run, platen=args.platen, plot=not args.no_plot, partial=args.partial)
    if record is not None:
        analyze_fragments(args.run, plot=not args.no_plot, partial=args.partial)
    if result.broken:
        print(
            f"{args.run}: broken at deformation {result.deformation_at_breakage:.4f}, "
            f"force {result.breakage_force:.4g} N, energy {result.breakage_energy:.4g} J, "
            f"{result.n_fragments} fragments (largest {result.largest_fragment_fraction:.3f}){note}"
        )
        print(f"  broken bonds at the peak: {_failures(result, '_at_peak')}")
        print(f"  broken bonds at breakage: {_failures(result)}")
    else:
        print(f"{args.run}: not broken up to deformation {result.final_deformation:.4f}{note}")
        print(f"  broken bonds at the end: {_failures(result)}")
    if result.budget is not None:
        from wrapper.analysis.energy import describe

        if result.broken:
            print(f"  energy budget at the peak (shares of the platen work): {describe(result.budget, 'peak')}")
        at = "breakage" if result.broken else "the end"
        print(f"  energy budget at {at} (shares of the platen work): {describe(result.budget, 'breakage')}")
    return 0


def _failures(result: Any, suffix: str = "") -> str:
    """``N (normal a, shear b, both c; core-core x, core-shell y, shell-shell z)`` of a
    breakage result's counts (``suffix`` "_at_peak": at the force peak); "?" unknown."""
    from wrapper.analysis.breakage import FAILURE_MODES, REGION_PAIRS

    def count(key: str) -> str:
        value = getattr(result, f"n_broken_{key}{suffix}")
        return "?" if value is None else str(value)

    modes = ", ".join(f"{mode} {count(mode)}" for mode in FAILURE_MODES)
    pairs = ", ".join(f"{pair.replace('_', '-')} {count(pair)}" for pair in REGION_PAIRS)
    return f"{count('bonds')} ({modes}; {pairs})"


def _parse_value(text: str) -> Any:
    """A --set / --select value: a TOML value if it parses as one, else the text."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        pass
    try:  # numbers TOML does not take: ".5", "5.", "1e-3" without a digit before the point
        value = float(text)
    except ValueError:
        return text
    return value if text.strip().lower() not in ("nan", "inf", "-inf", "+inf", "infinity") else text


def cmd_study_run(args: argparse.Namespace) -> int:
    from wrapper.campaign.runner import run_study
    from wrapper.campaign.study import MAX_RUNS, Study

    select = {}
    for item in args.select or []:
        key, sep, values = item.partition("=")
        if not sep:
            raise ParameterError(f"--select {item!r}: expected KEY=V1,V2,...")
        select[key] = [_parse_value(v) for v in values.split(",")]
    overrides = {}
    for item in args.set or []:
        key, sep, value = item.partition("=")
        if not sep:
            raise ParameterError(f"--set {item!r}: expected SECTION.KEY=VALUE")
        overrides[key] = _parse_value(value)
    study = Study.from_toml(args.study).scaled(
        agglomerates=args.agglomerates, directions=args.directions, select=select, overrides=overrides,
        trajectories=args.trajectories,
    )
    if args.workers is not None and args.workers < 1:
        raise ParameterError("--workers must be >= 1")
    counts = run_study(study, args.out, workers=args.workers, scheduler=args.scheduler,
                       retry_failed=args.retry_failed, rerun_stale=args.rerun_stale, accept_stale=args.accept_stale,
                       run_timeout=args.run_timeout,
                       max_runs=MAX_RUNS if args.max_runs is None else args.max_runs, progress=False if args.quiet else None)
    ran = counts["ran_now"]["finished"] + counts["ran_now"]["failed"]
    elsewhere = f", {counts['done_elsewhere']} by another process" if counts["done_elsewhere"] else ""
    stale = f"; {counts['stale_kept']} made by other code kept" if counts["stale_kept"] else ""
    print(f"{args.out}: {counts['finished']} finished, {counts['failed']} failed, "
          f"{counts['missing']} missing of {counts['planned']} runs ({ran} run now{elsewhere}{stale})")
    if counts["failed"]:
        sys.stderr.write(f"coreshell: {counts['failed']} runs failed; `coreshell study status {args.out}` lists them "
                         "(--retry-failed runs them again)\n")
    # 0: every run finished; 1: some failed or are missing (a script must not take this for success)
    return 0 if counts["missing"] == 0 and counts["failed"] == 0 else 1


def cmd_study_status(args: argparse.Namespace) -> int:
    from wrapper.campaign.runner import load_study, stale_items, study_counts
    from wrapper.identity import code_identity, describe

    study = load_study(args.folder)
    counts = study_counts(study, Path(args.folder))
    print(f"planned {counts['planned']}, finished {counts['finished']}, failed {counts['failed']}, "
          f"missing {counts['missing']}")
    stale = stale_items(study, Path(args.folder))
    print(f"model of this code: {describe(code_identity())}")
    if stale["runs"] or stale["agglomerates"]:
        parts = ", ".join(f"{n} {part}" for part, n in sorted(stale["by_part"].items()))
        print(f"made by other code: {len(stale['runs'])} runs ({parts or 'none'}), "
              f"{len(stale['agglomerates'])} agglomerates (study run --rerun-stale runs them again)")
        for run_id, differing in stale["runs"].items():
            print(f"other code {run_id}: {', '.join(differing)}")
        for key, differing in stale["agglomerates"].items():
            print(f"other code agglomerate {key}: {', '.join(differing)}")
    else:
        print("made by other code: none")
    for run_id, err in counts["failed_runs"]:
        print(f"failed {run_id}: {err[0] if err else ''}")
    return 0


def cmd_study_reanalyze(args: argparse.Namespace) -> int:
    from wrapper.campaign.reanalyze import reanalyze_study

    report = reanalyze_study(args.folder, progress=False if args.quiet else None)
    print(f"{args.folder}: {report['finished']} finished runs re-analysed: {report['changed']} changed, "
          f"{report['unchanged']} unchanged ({report['busy']} busy, left alone; {report['failed']} failed and "
          f"{report['missing']} missing, not touched); the breakage decision flipped in "
          f"{len(report['broken_flipped'])}")
    for key, change in report["changes"].items():
        print(f"  {key}: changed in {change['runs']} runs, by at most {100 * change['max_relative_change']:.3g} %, "
              f"{100 * change['mean_relative_change']:.3g} % on average")
    return 0


def cmd_study_report(args: argparse.Namespace) -> int:
    from wrapper.campaign.report import study_report

    print(study_report(args.folder, compare=args.compare))
    return 0


def cmd_validate(args: argparse.Namespace) -> int:
    from wrapper.validation.cases import CASES
    from wrapper.validation.report import validate

    cases = args.cases.split(",") if args.cases else None
    for name in cases or []:
        if name not in CASES:
            raise ParameterError(f"unknown case {name!r} (cases: {', '.join(CASES)})")
    if args.report:
        _check_writable_folder(Path(args.report).parent / "images")  # before minutes of cases
    rows = validate(cases, Path(args.report) if args.report else None)
    failed = [r for r in rows if not r.passed]
    print(f"{len(rows) - len(failed)} passed, {len(failed)} failed")
    return 0 if not failed else 1


def _check_writable_folder(folder: Path) -> None:
    """Create ``folder`` (as the command would) and make sure a file can be written in it:
    an OSError now rather than after the work."""
    import tempfile

    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryFile(dir=folder):
        pass


# A temporary file or stage folder beside an output: ``.NAME.xxxxxxxx.tmp`` (or ``.old``).
_TEMPORARY = re.compile(r"^\.(?P<name>.+?)(\.[a-z0-9_]{8})?\.(tmp|old)$")


def _shown_path(path: Any) -> str:
    """The path as the user knows it: the output a temporary name stands in for."""
    path = Path(str(path))
    match = _TEMPORARY.match(path.name)
    return str(path.with_name(match["name"]) if match else path)


def os_error_line(exc: OSError) -> str:
    """An OSError as one line: on which path(s), what failed."""
    what = exc.strerror or str(exc) or type(exc).__name__
    paths = list(dict.fromkeys(_shown_path(p) for p in (exc.filename, exc.filename2) if p is not None))
    if isinstance(exc, FileExistsError) and len(paths) == 1 and Path(paths[0]).is_file():
        what = "a file where a folder belongs"
    text = f"{' -> '.join(paths)}: {what}" if paths else what
    return " ".join(text.split())


def _generate_parser(sub) -> None:
    """`generate` and `plot`: the microstructure."""
    gen = sub.add_parser("generate", help="generate a core-shell agglomerate")
    gen.add_argument("--out", required=True, help="output folder")
    gen.add_argument("--seed", type=int, help="random seed (default: fresh, recorded)")
    for name, (flag, text) in _GENERATE_OPTIONS.items():
        gen.add_argument(flag, dest=name, type=float, help=text)
    gen.add_argument("--lognormal", type=float, nargs=4, metavar=("MEDIAN", "SIGMA", "R_MIN", "R_MAX"),
                     help="one region of radii lognormal by number (median [m], sigma of ln r), truncated to "
                          "[R_MIN, R_MAX] [m], at --density; instead of the paper's two sizes")
    gen.add_argument("--uniform", type=float, nargs=2, metavar=("R_MIN", "R_MAX"),
                     help="one region of radii uniform in [R_MIN, R_MAX] [m], at --density")
    for name, (flag, choices, text) in _NETWORK_OPTIONS.items():
        gen.add_argument(flag, dest=name, choices=choices, help=f"{text} (default {choices[0]}; docs/microstructure.md)")
    gen.add_argument("--config", help="TOML file with the same keys (and [packing], [network] tables), or a "
                                      "general model: radius, binder, bond_radius_ratio and [[regions]] "
                                      "(docs/microstructure.md)")
    gen.set_defaults(func=cmd_generate)

    plot = sub.add_parser("plot", help="planar cut through an agglomerate as PNG")
    plot.add_argument("folder", help=AGGLOMERATE_HELP)
    plot.add_argument("--out", help="PNG path (default FOLDER/cut.png)")
    plot.add_argument("--normal", choices=("x", "y", "z"), default="z", help="normal of the cut")
    plot.add_argument("--offset", type=float, default=0.0, help="position of the cut [m]")
    plot.set_defaults(func=cmd_plot)


def _test_parsers(sub) -> None:
    """The two tests (`compress`, `impact`) and MUSEN's way in and out."""
    comp = sub.add_parser("compress", help="compress an agglomerate between two platens in LAMMPS")
    comp.add_argument("agglomerate", help=AGGLOMERATE_HELP)
    comp.add_argument("--out", required=True, help="run folder")
    add_compression_options(comp)
    comp.add_argument("--ranks", type=int, default=1, help="MPI ranks (mpiexec of the wheel)")
    comp.add_argument("--engine", choices=ENGINES,
                      help="DEM engine: lammps (default) or musen (MUSEN's CMUSEN, if on PATH)")
    comp.add_argument("--profile", choices=tuple(PROFILES),
                      help="named settings to start from: default (MUSEN's bond and rolling, compiled into "
                           "LAMMPS) or lammps (LAMMPS's stock bond, no compiler needed); explicit settings win")
    comp.add_argument("--config", help=CONFIG_HELP)
    comp.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    add_checkpoint_options(comp, "compression")
    comp.set_defaults(func=cmd_compress)

    imp = sub.add_parser("impact", help="throw an agglomerate at a fixed plane target in LAMMPS")
    imp.add_argument("agglomerate", help=AGGLOMERATE_HELP)
    imp.add_argument("--out", required=True, help="run folder")
    imp.add_argument("--velocity", type=float, help="impact velocity [m/s] (default 20)")
    imp.add_argument("--direction", type=float, nargs=3, metavar=("X", "Y", "Z"),
                     help="the agglomerate's direction (its own frame) that points at the target (default 0 0 -1)")
    imp.add_argument("--angle", type=float, help="angle of the velocity from the target's normal [degree] (default 0)")
    imp.add_argument("--gravity", type=float, help="gravity towards the target [m/s^2] (default 0: off)")
    imp.add_argument("--max-time", type=float, help="longest simulated time [s] (default 2e-3)")
    imp.add_argument("--settle-time", type=float,
                     help="stop once no sphere touched the target and no bond broke for this long [s] (default 1e-4)")
    imp.add_argument("--timestep", type=float, help="time step [s] (default: automatic)")
    imp.add_argument("--dump-every", type=int, help="sphere dumps every N steps")
    imp.add_argument("--config", help="TOML file: [particles], [binder], [contact], [wall] (the target), [impact]")
    imp.add_argument("--profile", choices=tuple(PROFILES),
                     help="named model settings (default: MUSEN's models compiled into LAMMPS)")
    imp.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    add_checkpoint_options(imp, "impact")
    imp.set_defaults(func=cmd_impact)

    exm = sub.add_parser("export-musen", help="write MUSEN's text scene and CMUSEN job script for a compression")
    exm.add_argument("agglomerate", help=AGGLOMERATE_HELP)
    exm.add_argument("--out", required=True, help="MUSEN folder (scene.txt, script.txt, bondmap.csv)")
    add_musen_settings_options(exm)
    exm.add_argument("--saving-step", type=float, help="MUSEN's saving interval [s] (default 4e-6)")
    exm.set_defaults(func=cmd_export_musen)

    imm = sub.add_parser("import-musen", help="turn CMUSEN's outputs into a run folder for `coreshell analyze`")
    imm.add_argument("musen_dir", metavar="MUSEN_DIR", help="MUSEN folder after CMUSEN ran its script")
    imm.add_argument("--agglomerate", required=True, help="the exported agglomerate folder")
    imm.add_argument("--out", required=True, help="run folder")
    add_musen_settings_options(imm)
    imm.set_defaults(func=cmd_import_musen)

    ana = sub.add_parser("analyze", help="breakage of a run folder: breakage.json and force.png")
    ana.add_argument("run", help="run folder (from `coreshell compress` or a kept deck run by lmp)")
    ana.add_argument("--platen", choices=("top", "bottom", "mean"), default="top",
                     help="whose force gives breakage force and energy (default: the moving top)")
    ana.add_argument("--no-plot", action="store_true", help="skip force.png")
    ana.add_argument("--partial", action="store_true",
                     help="analyse an unfinished, failed or interrupted run as far as it got")
    ana.set_defaults(func=cmd_analyze)


def _study_parsers(sub) -> None:
    """`study run | status | reanalyze | report`."""
    from wrapper.campaign.shipped import shipped_studies

    study = sub.add_parser("study", help="run, inspect and report studies (campaigns of runs)")
    ssub = study.add_subparsers(dest="study_command", required=True, parser_class=_Parser)
    srun = ssub.add_parser("run", help="run (or resume) a study")
    srun.add_argument("study", help="study TOML file, or a shipped study: " + ", ".join(shipped_studies()))
    srun.add_argument("--out", required=True, help="study folder")
    srun.add_argument("--workers", type=int, help="local worker processes (default: CPU count)")
    srun.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://head:8786")
    srun.add_argument("--agglomerates", type=int, help="agglomerates per parameter set (scale down)")
    srun.add_argument("--directions", type=int, help="directions per agglomerate (scale down)")
    srun.add_argument("--trajectories", type=int,
                      help="of a sensitivity study: its first N Morris trajectories (scale down)")
    srun.add_argument("--select", action="append", metavar="KEY=V1,V2",
                      help="keep only these values of a swept key (repeatable)")
    srun.add_argument("--set", action="append", metavar="SECTION.KEY=VALUE",
                      help="override a setting, e.g. compression.speed=0.5 (repeatable)")
    srun.add_argument("--retry-failed", action="store_true", help="run failed runs again")
    srun.add_argument("--rerun-stale", action="store_true",
                      help="run again the runs (and regenerate the agglomerates) made by other code than this; "
                           "without it or --accept-stale such a folder is refused")
    srun.add_argument("--accept-stale", action="store_true",
                      help="keep runs made by other code than this in the table (their model is in result.json)")
    srun.add_argument("--run-timeout", type=float, metavar="SECONDS",
                      help="wall-time limit of one run; a run past it is stopped and recorded as failed")
    srun.add_argument("--max-runs", type=int, default=None,
                      help="refuse a study of more runs than this (default 100,000), counted before planning")
    srun.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    srun.set_defaults(func=cmd_study_run)
    sstat = ssub.add_parser("status", help="finished, failed and missing runs of a study folder")
    sstat.add_argument("folder")
    sstat.set_defaults(func=cmd_study_status)
    sre = ssub.add_parser("reanalyze", help="re-analyse the finished runs of a study folder from their files "
                          "(after an analysis change); rebuild its table")
    sre.add_argument("folder")
    sre.add_argument("--quiet", action="store_true", help=QUIET_HELP)
    sre.set_defaults(func=cmd_study_reanalyze)
    srep = ssub.add_parser("report", help="figures, tables and REPORT.md of a study folder")
    srep.add_argument("folder")
    srep.add_argument("--compare", help="a core-shell study folder to draw over a homogeneous one")
    srep.set_defaults(func=cmd_study_report)


def _validate_parser(sub) -> None:
    val = sub.add_parser("validate", help="compare the LAMMPS decks with the reference integrator")
    val.add_argument("--cases", help="comma-separated: collision,tension,modes,platen,cluster,energy,plugin,impact,contact")
    val.add_argument("--report", help="write a Markdown report with plots (e.g. docs/validation.md)")
    val.set_defaults(func=cmd_validate)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="coreshell", description="Core-shell agglomerates: microstructure, LAMMPS compression, breakage statistics (SI units).")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for add in (_generate_parser, _test_parsers, _study_parsers, _validate_parser):
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    from wrapper.signals import stop_signals_raise

    args = build_parser().parse_args(argv)
    try:
        # SIGINT, SIGTERM, SIGHUP: a clean stop (what was done kept), one line, 128 + N.
        with stop_signals_raise():
            return int(args.func(args))
    except Interrupted as exc:
        sys.stderr.write(f"coreshell: {exc}\n")
        return exc.exit_code
    except KeyboardInterrupt:  # (Ctrl-C before the handlers were in place)
        sys.stderr.write("coreshell: interrupted by SIGINT\n")
        return 130
    except CoreShellError as exc:
        sys.stderr.write(f"coreshell: error: {exc}\n")
        return EXIT_USAGE
    except OSError as exc:  # unwritable or full disk, missing permissions, a file for a folder
        sys.stderr.write(f"coreshell: error: {os_error_line(exc)}\n")
        return EXIT_USAGE


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
