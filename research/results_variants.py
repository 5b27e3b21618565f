"""docs/results.md, the sensitivity section: a paper study run again with some settings
changed, compared run by run (same agglomerate, same direction) with its base study."""

from __future__ import annotations

from typing import Any

from pathlib import Path

import numpy as np
import pandas as pd

from damage_location import MIXING_X as SLOPE_X
from results_tables import CHARS, SEED, interval, load_variants, value_text
from wrapper.deck.records import LATER_SETTINGS, RETIRED_SETTINGS
from wrapper.microstructure import NetworkSettings
from wrapper.statistics import paired_ratio
from wrapper.statistics.summary import table_markdown


def variants_section(tables: Path, data: dict[str, pd.DataFrame], infos: dict[str, dict],
                     resamples: int) -> list[str]:
    """Markdown lines of every variant table under ``tables``."""
    detail: list[str] = []
    variants = load_variants(tables)
    if variants:
        detail += ["## Sensitivity to settings the paper leaves open", "",
                   "The same agglomerates and directions as a paper study, run again with some settings "
                   "changed (`coreshell study run <study> --set ... --select ...`).", ""]
        for name, (runs, info) in variants.items():
            detail += variant_section(name, runs, info, data, infos, np.random.default_rng(SEED), resamples,
                                      variants)
    return detail


def setting_changes(base: dict, variant: dict) -> dict[str, tuple]:
    """``section.key -> (base value, variant value)`` where two studies' simulation settings
    differ. A setting one record lacks (written before it existed) had the default it had
    then (``LATER_SETTINGS``; a setting retired since, ``RETIRED_SETTINGS``, the value it had
    then): equal to that, it is no change."""
    changes = {}
    for section in sorted(set(base) | set(variant)):
        b, v = base.get(section, {}), variant.get(section, {})
        then = {**LATER_SETTINGS.get(section, {}), **RETIRED_SETTINGS.get(section, {})}
        for key in sorted(set(b) | set(v)):
            old, new = b.get(key, then.get(key, UNRECORDED)), v.get(key, then.get(key, UNRECORDED))
            if old != new:
                changes[f"{section}.{key}"] = (b[key] if key in b else unrecorded(then, key),
                                               v[key] if key in v else unrecorded(then, key))
    return changes


class _Unrecorded:
    """A setting missing from a study record written before it existed: its value then
    (``LATER_SETTINGS``) where known."""

    def __init__(self, value: Any = None, known: bool = False) -> None:
        self.value, self.known = value, known

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Unrecorded) and (self.value, self.known) == (other.value, other.known)

    def __hash__(self) -> int:
        return hash((repr(self.value), self.known))

    def __repr__(self) -> str:
        return f"{self.value!r} (unrecorded: the value then)" if self.known else "(unrecorded: the default then)"


UNRECORDED = _Unrecorded()


def unrecorded(then: dict, key: str) -> _Unrecorded:
    return _Unrecorded(then[key], True) if key in then else UNRECORDED


def study_settings(study: dict) -> dict:
    """The settings of a study's record, by section: simulation sections, ``packing`` and
    ``network`` (missing in records written before the network's choices were options,
    which had the defaults)."""
    return {**study["simulation"], "packing": study.get("packing", {}),
            "network": study.get("network", NetworkSettings().to_dict())}


def paired_runs(base: pd.DataFrame, variant: pd.DataFrame) -> pd.DataFrame:
    """The runs of the variant and of its base study from the same seed and in the same
    direction (the same agglomerate, or where the variant changes the generator, the one
    the same seed gives), both finished and broken; columns ``<c>_base`` and
    ``<c>_variant``, ``agglomerate`` the base's."""
    on = ["agglomerate_seed", "radius", "mixing", "core_mixing", "direction_index"]
    b = base[(base.status == "ok") & base.broken][["agglomerate", *on, *CHARS]]
    v = variant[(variant.status == "ok") & variant.broken][[*on, *CHARS]]
    return b.merge(v, on=on, suffixes=("_base", "_variant"))


def paired_ratios(pairs: pd.DataFrame, x: str) -> pd.DataFrame:
    """Per value of x: pairs, and for each characteristic the ratio of the variant's mean to
    the base's mean with its standard error (``paired_ratio``)."""
    rows = []
    for value, g in pairs.groupby(x):
        row = {x: value, "pairs": len(g)}
        for c in CHARS:
            p = paired_ratio(g[f"{c}_base"].to_numpy(), g[f"{c}_variant"].to_numpy())
            row[f"{c}_ratio"], row[f"{c}_se"] = p["ratio"], p["se"]
        rows.append(row)
    return pd.DataFrame(rows)


def relative_slopes(pairs: pd.DataFrame, x: str, c: str, rng: np.random.Generator, n: int = 2000) -> dict:
    """Least-squares slope of the agglomerate means of c against x, divided by the mean of
    those means [1/unit of x], for the base runs and the variant runs of the same pairs,
    and their difference; 95 % bootstrap intervals resample the directions of each
    agglomerate, the same draw for base and variant (so the difference is paired). A
    relative slope removes the change of scale a setting causes and keeps the trend."""
    groups = [(float(g[x].iloc[0]), g[f"{c}_base"].to_numpy(), g[f"{c}_variant"].to_numpy())
              for _, g in pairs.groupby("agglomerate")]
    xs = np.array([g[0] for g in groups])
    if len(np.unique(xs)) < 2:
        nan = float("nan")
        return {"base": nan, "variant": nan, "difference": nan, "low": {}, "high": {}, "n": len(groups)}

    def slopes(pick) -> tuple[float, float]:
        mb = np.array([b[i].mean() for (_, b, _), i in zip(groups, pick)])
        mv = np.array([v[i].mean() for (_, _, v), i in zip(groups, pick)])
        return np.polyfit(xs, mb, 1)[0] / mb.mean(), np.polyfit(xs, mv, 1)[0] / mv.mean()

    b0, v0 = slopes([np.arange(len(b)) for _, b, _ in groups])
    draws = np.array([slopes([rng.integers(0, len(b), len(b)) for _, b, _ in groups]) for _ in range(n)])
    draws = np.column_stack([draws, draws[:, 1] - draws[:, 0]])
    low, high = np.percentile(draws, 2.5, axis=0), np.percentile(draws, 97.5, axis=0)
    names = ("base", "variant", "difference")
    return {"base": float(b0), "variant": float(v0), "difference": float(v0 - b0),
            "low": dict(zip(names, map(float, low))), "high": dict(zip(names, map(float, high))),
            "n": len(groups)}


def variant_section(name: str, runs: pd.DataFrame, info: dict, data: dict[str, pd.DataFrame],
                    infos: dict[str, dict], rng: np.random.Generator, resamples: int,
                    variants: dict[str, tuple[pd.DataFrame, dict]] | None = None) -> list[str]:
    """Markdown for one variant: what changed, the paired ratios per value and the trends."""
    variants = variants or {}
    study_name = info["study"]["name"]
    base_name = info.get("base", study_name)
    if base_name in variants:
        base_runs, base_info = variants[base_name]
    elif base_name in data:
        base_runs, base_info = data[base_name], infos[base_name]
    else:
        return [f"### Variant `{name}`", "", f"Its base {base_name} has no table yet.", ""]
    changes = setting_changes(study_settings(base_info["study"]), study_settings(info["study"]))
    changed = ", ".join(f"`{k}` {value_text(b)} -> {value_text(v)}" for k, (b, v) in changes.items()) or "nothing"
    pairs = paired_runs(base_runs, runs)
    x = SLOPE_X.get(study_name, "radius")
    of = f"`{base_name}`" if base_name == study_name else f"`{study_name}` (against the variant `{base_name}`)"
    lines = [f"### Variant `{name}` of {of}", "",
             f"Changed: {changed}. {len(pairs)} runs paired with the base's runs of the same agglomerate "
             "(the same seed, where the variant changes the generator) and direction (both broken). Ratio: variant mean / base mean, with its standard error.", ""]
    if pairs.empty:
        return lines + ["No pairs yet.", ""]
    ratios = paired_ratios(pairs, x)
    lines += [table_markdown(ratios, ".3g", {x: "g", "pairs": ".0f"}), ""]
    if study_name in SLOPE_X:
        rows = []
        for c in CHARS:
            s = relative_slopes(pairs, x, c, rng, resamples)
            rows.append({"characteristic": c, "base": interval(s, "base"), "variant": interval(s, "variant"),
                         "variant - base": interval(s, "difference"), "agglomerates": s["n"]})
        lines += [f"Relative slope against {x} (slope of the agglomerate means / their mean, per unit of {x}; "
                  f"95 % paired bootstrap interval, {resamples} resamples):", "",
                  table_markdown(pd.DataFrame(rows)), ""]
    return lines
