"""The run tables behind docs/results.md: written from study folders, read back, averaged.

``docs/results/<study>.csv`` holds one row per finished or failed run of a paper study
(``research/paper_results.py --study FOLDER``); ``docs/results/variants/<name>.csv`` the
same for a paper study run again with some settings changed. Constants shared by the
sections of the page live here too.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd

from wrapper.campaign.runner import load_study
from wrapper.campaign.table import fill_peak_characteristics, study_table
from wrapper.fileio import write_text_atomic
from wrapper.statistics import agglomerate_means

STUDIES = ("table2", "homogeneous", "anisotropy", "radius", "gradient")


CHARS = ("breakage_energy", "breakage_force", "deformation_at_breakage")


KEEP = ["run_id", "study", "agglomerate", "agglomerate_seed", "radius", "mixing", "core_mixing",
        "shell_mixing", "core_radius", "direction_index", "direction_x", "direction_y", "direction_z",
        "status", "broken", *CHARS, "deformation_at_peak", "energy_at_peak", "n_fragments",
        "largest_fragment_fraction", "peak_force", "steps", "stopped_early", "wall_time", "error"]


PAPER_TABLE3 = pd.DataFrame({"radius": [3e-3, 4e-3, 5e-3], "minimum": [0.253, 0.227, 0.123],
                             "maximum": [2.054, 2.524, 2.372], "variance": [0.327, 0.277, 0.201]})


ALPHA = 0.05


SEED = 20261214  # permutation test and bootstrap


VARIANTS = "variants"  # subfolder of the tables: the same study with some settings changed


# ------------------------------------------------------------------ tables
def collect(folders: list[Path], tables: Path) -> None:
    """Write docs/results/<study>.csv (and its settings) from study folders."""
    for folder in folders:
        write_table(folder, tables, None)


def write_table(folder: Path, out: Path, name: str | None) -> None:
    """The finished and failed runs of a study folder as ``out/<name>.csv`` (name: the
    study's own unless given), its settings and planned size as ``out/<name>.json``."""
    study = load_study(folder)
    if study.name not in STUDIES:
        raise SystemExit(f"{folder}: study {study.name!r} is not one of {', '.join(STUDIES)}")
    name = name or study.name
    table = study_table(study, folder)
    table = table[table.status.isin(["ok", "failed"])].copy()
    fill_peak_characteristics(table, study, folder)
    # and, where the runs have them, the failure modes and the energy budget at breakage
    # (issue 32: counts of the broken bonds per mode and region pair; budget shares)
    extra = [c for c in table.columns if c.startswith(("n_broken", "budget_breakage_"))]
    table = table[[c for c in [*KEEP, *extra, *(study.sweep if study.model is not None else ())] if c in table]]
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f".{name}.csv.tmp"
    table.to_csv(tmp, index=False)
    tmp.replace(out / f"{name}.csv")
    info = {"study": study.to_dict(), "planned_runs": len(study.run_plan())}
    write_text_atomic(out / f"{name}.json", json.dumps(info, indent=1, sort_keys=True) + "\n")


def collect_variant(name: str, folder: Path, tables: Path) -> None:
    """Write docs/results/variants/<name>.csv (and .json) from the folder of a paper study
    run with changed settings (``coreshell study run table2 --set ... --select ...``)."""
    if not re.fullmatch(r"[a-z0-9_-]+", name):
        raise SystemExit(f"--variant {name!r}: the name must be lower-case letters, digits, '-' or '_'")
    write_table(folder, tables / VARIANTS, name)


def set_variant_base(name: str, base: str, tables: Path) -> None:
    """Record in variants/<name>.json that the variant is compared with the variant table
    ``base`` (itself compared with its own base) instead of its paper study's table; an
    empty ``base`` returns it to the paper study."""
    path = tables / VARIANTS / f"{name}.json"
    if not path.is_file():
        raise SystemExit(f"--variant-base {name}: no variant table {path}")
    if base and not (tables / VARIANTS / f"{base}.csv").is_file():
        raise SystemExit(f"--variant-base {name}={base}: no variant table {base}")
    info = json.loads(path.read_text(encoding="utf-8"))
    if base:
        info["base"] = base
    else:
        info.pop("base", None)
    write_text_atomic(path, json.dumps(info, indent=1, sort_keys=True) + "\n")


def profile_of(info: dict) -> str:
    """The compression profile a run table's settings (``<name>.json``) were run in; tables
    from before profiles existed ran in the LAMMPS-native model, which was called
    ``default`` until the compiled MUSEN models became the default (those tables name no
    ``bond_model``): ``lammps`` now. Runs of MUSEN itself (``engine = "musen"``) say so."""
    simulation = info["study"]["simulation"]
    if simulation["compression"].get("engine", "lammps") == "musen":
        return "MUSEN itself (CMUSEN)"
    profile = simulation["compression"].get("profile", "default")
    if profile == "default" and "bond_model" not in simulation.get("binder", {}):
        return "lammps"
    # the compiled bond with LAMMPS's granular contacts was the default until MUSEN's
    # contact law was compiled (2026-12-21, issue 31): profile granular now
    if profile == "default" and simulation.get("contact", {}).get("model", "granular") == "granular":
        return "granular"
    return profile


#: The driver-side profile ``musen`` (MUSEN's rules applied by the Python driver), retired
#: after commit 00818fe; the tables it made stay as data, each shown with the commit that
#: made it (today's code cannot run them again).
RETIRED_PROFILE = "musen"
MADE_AT = {"anisotropy": "d43d86d", "gradient": "ab63582", "homogeneous_musen": "642bf9f",
           "network_free_length": "055dde3", "network_gap": "055dde3", "network_sphere": "913ed0a",
           "radius_musen": "ae13fb7", "table2_musen": "ab8d6d6"}


def profile_label(name: str, info: dict) -> str:
    """The profile of the table ``name`` as the page shows it: a retired one with the
    commit that made the table."""
    profile = profile_of(info)
    if profile != RETIRED_PROFILE:
        return profile
    return f"{profile}, retired; made at {MADE_AT.get(name, 'an earlier commit')}"


def load_variants(tables: Path) -> dict[str, tuple[pd.DataFrame, dict]]:
    out = {}
    for path in sorted((tables / VARIANTS).glob("*.csv")):
        frame = pd.read_csv(path)
        frame["broken"] = frame.broken.astype(bool)
        out[path.stem] = (frame, json.loads(path.with_suffix(".json").read_text(encoding="utf-8")))
    return out


def load(tables: Path) -> dict[str, pd.DataFrame]:
    out = {}
    for name in STUDIES:
        path = tables / f"{name}.csv"
        if path.exists():
            frame = pd.read_csv(path)
            frame["broken"] = frame.broken.astype(bool)
            out[name] = frame
    return out


def means_of(runs: pd.DataFrame) -> pd.DataFrame:
    ok = runs[runs.status == "ok"]
    return agglomerate_means(ok, keep=["radius", "mixing", "core_mixing"])


def per_value(means: pd.DataFrame, runs: pd.DataFrame, x: str) -> pd.DataFrame:
    """Per value of x: agglomerates, runs, broken runs, mean and standard error of the
    agglomerate means (the standard error over agglomerates, NaN with one agglomerate) and
    the standard error over the runs (``_se_runs``: the scatter over directions alone)."""
    ok = runs[runs.status == "ok"]
    rows = []
    for value, g in means.groupby(x):
        r = ok[np.isclose(ok[x], value)]
        row = {x: value, "agglomerates": len(g), "runs": len(r), "broken": int(r.broken.sum())}
        for c in CHARS:
            v = g[c].dropna()
            row[c] = v.mean()
            row[f"{c}_se"] = v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else float("nan")
            w = r.loc[r.broken, c].dropna()  # over the runs: direction scatter only
            row[f"{c}_se_runs"] = w.std(ddof=1) / math.sqrt(len(w)) if len(w) > 1 else float("nan")
        rows.append(row)
    return pd.DataFrame(rows)


# ------------------------------------------------------------------ formatting
def fmt(v: float, f: str = ".3g") -> str:
    return "n/a" if v is None or not np.isfinite(v) else format(v, f)


def interval(s: dict, key: str) -> str:
    return f"{fmt(s[key])} [{fmt(s['low'].get(key))}, {fmt(s['high'].get(key))}]"


def value_text(v) -> str:
    return format(v, "g") if isinstance(v, float) else repr(v)
