"""This tool's LAMMPS compression against MUSEN (the paper's engine), case by case.

Every case folder under ``--cases`` (default ``../shared/musen-reference``: the
agglomerate, ``case.json`` with direction, time step and speed, and MUSEN's result as a run
folder in ``run/``) is compressed in each mode at the case's direction, time step and speed
to 35 % deformation (no early stop), analysed with the paper's criterion and compared with
MUSEN's run (``wrapper.analysis.compare``): the force curve's RMS difference up to MUSEN's
peak relative to that peak, and the ratios (ours / MUSEN) of the peak force, the
deformation, force and energy at breakage and the bonds broken up to breakage; the cost per
step of each mode (wall time of the whole run / steps, on this machine, with --workers runs
side by side).

Prints JSON; ``--markdown FILE`` also writes the table (docs/musen.md). Runs land in
``--out`` and are reused when the script is run again (delete a run folder to redo it).
``--earlier FILE`` (this script's JSON output of an earlier session, e.g. docs/musen.json)
adds the rows of its modes that this run does not run, marked as earlier (their cost per
step is from another run of the machine).

    .venv/bin/python research/musen_compare.py --out /tmp/musen_cmp --workers 2 \\
        [--mode default=default --mode lammps=lammps \\
         --mode free=default,contact.twisting_model=none] [--earlier docs/musen.json] \\
        [--markdown docs/musen.md]

(The rows of the retired driver-side ``musen`` profile in docs/musen.json were made by the
code of commit e4aecd0 and earlier; ``--earlier`` carries them as data.)

The page of 2026-12-25 (the rolling cap in both models, beside the rows of 2026-12-21):

    .venv/bin/python research/musen_compare.py --out /work/runs/cmp_cap --workers 2 \
        --mode default_cap=default,contact.rolling_cap=true \
        --mode granular_cap=granular,contact.rolling_cap=true --earlier docs/musen.json \
        --markdown docs/musen.md --notes docs/musen_notes.md > docs/musen.json

The page of 2026-12-21 (MUSEN's contact law compiled, the default; the default before as
the profile granular):

    .venv/bin/python research/musen_compare.py --out /work/cmp31 --workers 2 --mode default=default \
        --mode granular=granular --earlier docs/musen.json --markdown docs/musen.md \
        --notes docs/musen_notes.md > docs/musen.json

The page of 2026-12-18 (the compiled MUSEN bond and rolling, then the default):

    .venv/bin/python research/musen_compare.py --out /work/cmp --workers 2 --mode default=default \\
        --mode musen_contact=default,contact.twisting_model=none,contact.tangential_damping=0.94 \\
        --earlier docs/musen.json --markdown docs/musen.md --notes docs/musen_notes.md > docs/musen.json
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")

from wrapper.analysis.compare import compare_runs, read_run_curves  # noqa: E402
from wrapper.analysis.run_analysis import analyze_run  # noqa: E402
from wrapper.cli import _parse_value  # noqa: E402
from wrapper.deck.records import settings_from_record  # noqa: E402
from wrapper.deck.settings import SimulationSettings  # noqa: E402
from wrapper.errors import ParameterError  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CASES = REPO.parent / "shared" / "musen-reference"
DEFAULT_MODES = ("default=default", "lammps=lammps")
RATIOS = ("peak_force", "deformation_at_breakage", "breakage_force", "breakage_energy", "broken_at_breakage",
          "deformation_at_peak", "energy_at_peak")
BREAKAGE_KEYS = tuple(k for k in RATIOS if k != "broken_at_breakage")
#: Targets of the compiled MUSEN models (issue 23): the force curve's RMS up to the peak in
#: every case; the mean peak force; the mean energy up to the peak; the mean breakage energy
#: and deformation at breakage; every case's breakage energy.
RMS_TARGET, PEAK_TARGET, PEAK_ENERGY_TARGET, MEAN_TARGET, CASE_TARGET = 0.03, 0.03, 0.05, 0.05, 0.25


def parse_mode(text: str) -> tuple[str, dict[str, Any]]:
    """``NAME=PROFILE[,SECTION.KEY=VALUE,...]`` -> (name, settings tables)."""
    name, sep, rest = text.partition("=")
    if not sep or not name.isidentifier():
        raise ParameterError(f"--mode {text!r}: expected NAME=PROFILE[,SECTION.KEY=VALUE,...]")
    profile, *items = rest.split(",")
    tables: dict[str, Any] = {"profile": profile}
    for item in items:
        key, sep, value = item.partition("=")
        section, _, field = key.partition(".")
        if not sep or not field:
            raise ParameterError(f"--mode {text!r}: {item!r} is not SECTION.KEY=VALUE")
        tables.setdefault(section, {})[field] = _parse_value(value)
    return name, tables


def case_settings(case: dict[str, Any], tables: dict[str, Any]) -> SimulationSettings:
    """The mode's settings at the case's time step and speed, to 35 %, no early stop."""
    tables = json.loads(json.dumps(tables))
    comp = tables.setdefault("compression", {})
    comp.update(timestep=float(case["timestep"]), speed=float(case["speed"]), max_deformation=0.35,
                early_stop=False)
    return SimulationSettings.from_mapping(tables)


def run_case(case_dir: str, mode: str, tables: dict[str, Any], out: str, ranks: int = 1) -> dict[str, Any]:
    """Compress one case in one mode on ``ranks`` MPI ranks (or reuse its finished run) and
    compare it with MUSEN."""
    from wrapper.run.compress import compress
    from wrapper.run.folder import read_run_record

    case_dir, run_dir = Path(case_dir), Path(out)
    case = json.loads((case_dir / "case.json").read_text())
    settings = case_settings(case, tables)
    done = (run_dir / "run.json").is_file() and (run_dir / "breakage.json").is_file()
    record = read_run_record(run_dir) if done else None
    # A finished run counts if its settings read back as these (keys added since take their
    # values from before; a run of a retired profile does not count).
    try:
        same = record is not None and settings_from_record(record["settings"]) == settings
    except ParameterError:
        same = False
    same = same and record.get("ranks", 1) == ranks
    if record is None or record.get("status") != "ok" or not same:
        record = compress(case_dir / "agglomerate", run_dir, settings, case["direction"], ranks=ranks,
                          progress=False)
        analyze_run(run_dir)
    ours = read_run_curves(run_dir)
    musen = read_run_curves(case_dir / "run")
    comparison = compare_runs(ours, musen)
    steps = record["steps_done"]
    return {
        "case": case_dir.name,
        "mode": mode,
        "comparison": comparison.to_dict(),
        "ours": {k: ours.breakage.get(k) for k in BREAKAGE_KEYS} | {"broken_at_breakage": ours.broken_at_breakage},
        "musen": {k: musen.breakage.get(k) for k in BREAKAGE_KEYS} | {"broken_at_breakage": musen.broken_at_breakage},
        "steps": steps,
        "ranks": ranks,
        "ms_per_step": 1e3 * record["wall_time"] / steps,
        "shear_check_share": record.get("shear_check_time", 0.0) / record["wall_time"],
        "shear_breaks": record.get("shear_breaks", 0),
    }


def summarise(rows: list[dict[str, Any]], modes: list[str]) -> dict[str, Any]:
    """Means over the cases per mode: of each ratio, of the RMS, and the ratio of the means."""
    out = {}
    for mode in modes:
        mine = [r for r in rows if r["mode"] == mode]
        if not mine:
            continue
        summary: dict[str, Any] = {"cases": len(mine)}
        for key in ("rms_to_peak", *RATIOS):
            values = [r["comparison"][key] for r in mine if r["comparison"].get(key) is not None]
            summary[f"{key}_mean"] = statistics.fmean(values) if values else None
            summary[f"{key}_worst"] = max(values, key=lambda v: abs(v - (0 if key == "rms_to_peak" else 1)),
                                          default=None)
        for key in ("peak_force", "breakage_energy", "energy_at_peak"):
            ours = [r["ours"].get(key) for r in mine if r["ours"].get(key) is not None]
            musen = [r["musen"][key] for r in mine if r["ours"].get(key) is not None]
            summary[f"{key}_ratio_of_means"] = statistics.fmean(ours) / statistics.fmean(musen) if ours else None
        summary["ms_per_step_median"] = statistics.median(r["ms_per_step"] for r in mine)
        summary["shear_check_share_median"] = statistics.median(r["shear_check_share"] for r in mine)
        def within(value, target):
            return value is not None and abs(value - 1) <= target

        summary["targets"] = {
            "rms_at_most_3pc_every_case": all(r["comparison"]["rms_to_peak"] <= RMS_TARGET for r in mine),
            "mean_peak_force_within_3pc": within(summary["peak_force_ratio_of_means"], PEAK_TARGET),
            "mean_energy_at_peak_within_5pc": within(summary["energy_at_peak_ratio_of_means"], PEAK_ENERGY_TARGET),
            "mean_breakage_energy_within_5pc": within(summary["breakage_energy_ratio_of_means"], MEAN_TARGET),
            "mean_deformation_at_breakage_within_5pc": within(summary["deformation_at_breakage_mean"], MEAN_TARGET),
            "no_case_breakage_energy_beyond_25pc": all(
                r["comparison"]["breakage_energy"] is not None and abs(r["comparison"]["breakage_energy"] - 1)
                <= CASE_TARGET for r in mine),
        }
        out[mode] = summary
    base = out.get(modes[0])
    if base:
        for mode, summary in out.items():
            summary["cost_per_step_vs_" + modes[0]] = summary["ms_per_step_median"] / base["ms_per_step_median"]
    return out


def _f(value: Any, digits: int = 3) -> str:
    return "" if value is None else f"{value:.{digits}f}"


def markdown(rows: list[dict[str, Any]], summary: dict[str, Any], modes: dict[str, str]) -> str:
    lines = [
        "# LAMMPS against MUSEN on the same agglomerates",
        "",
        "Generated by `research/musen_compare.py` (do not edit by hand). Each case of",
        "`../shared/musen-reference` (this project's agglomerates, run in MUSEN, the paper's engine)",
        "compressed at the case's direction, time step and speed to 35 %; ratios are ours / MUSEN's;",
        "RMS: the force curve's RMS difference from MUSEN's up to MUSEN's force peak, relative to",
        "that peak. Breakage: the paper's criterion (largest fragment <= 90 %, debris < 4 spheres",
        "ignored). Cost: wall time per step of the whole run on this 2-core machine, two runs side",
        "by side (noisy; `benchmarks/bench_compress.py --profiles` measures it alone).",
        "",
        "Modes: " + "; ".join(f"`{name}` = `{spec}`" for name, spec in modes.items()) + ".",
        "",
        "| case | mode | RMS to peak | peak force | deformation at breakage | force at breakage "
        "| energy at breakage | bonds broken at breakage | deformation at peak | energy at peak | ms / step "
        "| shear breaks |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in sorted(rows, key=lambda r: (r["case"], list(modes).index(r["mode"]))):
        c = r["comparison"]
        lines.append(f"| {r['case']} | {r['mode']}{' (earlier)' if r.get('earlier') else ''} | {_f(c['rms_to_peak'])} | {_f(c['peak_force'])} | "
                     f"{_f(c['deformation_at_breakage'])} | {_f(c['breakage_force'])} | "
                     f"{_f(c['breakage_energy'])} | {_f(c['broken_at_breakage'])} | "
                     f"{_f(c.get('deformation_at_peak'))} | {_f(c.get('energy_at_peak'))} | {_f(r['ms_per_step'], 2)} | "
                     f"{r['shear_breaks']} |")
    lines += ["", "Means over the cases (ratios of the means for peak force and energy in brackets):", "",
              "| mode | RMS | peak force | deformation | force | energy | bonds broken | energy at peak "
              "| cost / step | targets met |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for mode, s in summary.items():
        met = [k for k, v in s["targets"].items() if v]
        lines.append(
            f"| {mode} | {_f(s['rms_to_peak_mean'])} (worst {_f(s['rms_to_peak_worst'])}) | "
            f"{_f(s['peak_force_mean'])} [{_f(s['peak_force_ratio_of_means'])}] | "
            f"{_f(s['deformation_at_breakage_mean'])} | {_f(s['breakage_force_mean'])} | "
            f"{_f(s['breakage_energy_mean'])} [{_f(s['breakage_energy_ratio_of_means'])}] "
            f"(worst {_f(s['breakage_energy_worst'])}) | {_f(s['broken_at_breakage_mean'])} | "
            f"{_f(s['energy_at_peak_mean'])} [{_f(s['energy_at_peak_ratio_of_means'])}] | "
            f"{_f(s[next(k for k in s if k.startswith('cost_per_step_vs_'))], 2)}x | "
            f"{len(met)} of {len(s['targets'])}: {', '.join(met) or 'none'} |")
    absolute = ["", "MUSEN's own values (the reference):", "",
                "| case | peak force [N] | deformation at breakage | force at breakage [N] | energy at breakage [J] "
                "| bonds broken at breakage |", "|---|---|---|---|---|---|"]
    seen = set()
    for r in sorted(rows, key=lambda r: r["case"]):
        if r["case"] in seen:
            continue
        seen.add(r["case"])
        m = r["musen"]
        absolute.append(f"| {r['case']} | {_f(m['peak_force'], 1)} | {_f(m['deformation_at_breakage'])} | "
                        f"{_f(m['breakage_force'], 1)} | {_f(m['breakage_energy'])} | {m['broken_at_breakage']} |")
    return "\n".join(lines + absolute) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--cases", default=str(DEFAULT_CASES), help="folder of MUSEN case folders")
    parser.add_argument("--out", required=True, help="folder for the runs (reused when run again)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--mode", action="append", help="NAME=PROFILE[,SECTION.KEY=VALUE,...] (repeatable)")
    parser.add_argument("--only", help="comma-separated case names")
    parser.add_argument("--markdown", help="write the Markdown table here (e.g. docs/musen.md)")
    parser.add_argument("--notes", help="a Markdown file of findings to put under the tables")
    parser.add_argument("--earlier", help="JSON output of an earlier run: rows of modes not run now are added")
    parser.add_argument("--ranks", type=int, default=1,
                        help="MPI ranks per run (another summation order: another round-off realisation of a mode)")
    args = parser.parse_args(argv)
    specs = args.mode or list(DEFAULT_MODES)
    modes = dict(parse_mode(m) for m in specs)
    spec_text = {parse_mode(m)[0]: m.partition("=")[2] for m in specs}
    cases = sorted(p for p in Path(args.cases).iterdir() if (p / "case.json").is_file())
    if args.only:
        keep = set(args.only.split(","))
        cases = [c for c in cases if c.name in keep]
    if not cases:
        raise SystemExit(f"no case folders (with case.json) under {args.cases}")
    jobs = [(str(c), mode, tables, str(Path(args.out) / c.name / mode), args.ranks)
            for c in cases for mode, tables in modes.items()]
    rows = []
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        futures = [pool.submit(run_case, *job) for job in jobs]
        for future in as_completed(futures):
            row = future.result()
            rows.append(row)
            print(f"{row['case']} {row['mode']}: energy {row['comparison']['breakage_energy']}", file=sys.stderr)
    if args.earlier:
        earlier = json.loads(Path(args.earlier).read_text(encoding="utf-8"))
        names = [c.name for c in cases]
        for mode, spec in earlier["modes"].items():
            if mode in modes:
                continue
            spec_text[mode] = spec
            rows += [{**r, "earlier": True} for r in earlier["rows"] if r["mode"] == mode and r["case"] in names]
    summary = summarise(rows, list(spec_text))
    result = {"benchmark": "musen_compare", "cases": [c.name for c in cases], "modes": spec_text, "ranks": args.ranks,
              "rows": sorted(rows, key=lambda r: (r["case"], r["mode"])), "summary": summary}
    print(json.dumps(result, indent=2))
    if args.markdown:
        text = markdown(rows, summary, spec_text)
        if args.notes:
            text += "\n" + Path(args.notes).read_text(encoding="utf-8")
        Path(args.markdown).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
