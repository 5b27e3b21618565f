"""Statistics of a table of runs: means per agglomerate, relative breakage energies.

The table has one row per compression (see ``wrapper.campaign``'s study table) with at
least ``agglomerate`` (an id), ``broken`` and the characteristics
``breakage_energy`` [J], ``breakage_force`` [N], ``deformation_at_breakage`` [-].
Runs that did not break have NaN characteristics and are left out of the means (the
counts say how many there were).
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
import pandas as pd

from wrapper.errors import ParameterError

CHARACTERISTICS = ("breakage_energy", "breakage_force", "deformation_at_breakage")


def _require(table: pd.DataFrame, columns: Sequence[str]) -> None:
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ParameterError(f"the table lacks the column(s) {', '.join(missing)}")


def agglomerate_means(table: pd.DataFrame, keep: Sequence[str] = ()) -> pd.DataFrame:
    """Mean of each characteristic over the (broken) directions of each agglomerate.

    ``keep`` names columns constant per agglomerate (e.g. ``core_mixing``) to carry over.
    Adds ``n_directions`` (runs) and ``n_broken`` per agglomerate.
    """
    _require(table, ["agglomerate", "broken", *CHARACTERISTICS, *keep])
    broken = table[table["broken"].astype(bool)]
    means = broken.groupby("agglomerate")[list(CHARACTERISTICS)].mean()
    counts = table.groupby("agglomerate").agg(n_directions=("broken", "size"), n_broken=("broken", "sum"))
    out = counts.join(means, how="left")
    if keep:
        out = out.join(table.groupby("agglomerate")[list(keep)].first())
    return out.reset_index()


def relative_energies(table: pd.DataFrame) -> pd.Series:
    """Breakage energy of each broken run divided by its agglomerate's mean energy."""
    _require(table, ["agglomerate", "broken", "breakage_energy"])
    broken = table[table["broken"].astype(bool)]
    mean = broken.groupby("agglomerate")["breakage_energy"].transform("mean")
    return broken["breakage_energy"] / mean


def relative_energy_statistics(table: pd.DataFrame, group: str = "radius") -> pd.DataFrame:
    """The paper's Table 3: minimum, maximum and variance of the relative breakage energy.

    Relative energy = energy of a direction / mean energy of its agglomerate; the
    statistics pool all broken runs of the agglomerates of each ``group`` value. The
    variance is the sample variance (ddof = 1).
    """
    _require(table, [group])
    rel = relative_energies(table)
    frame = pd.DataFrame({group: table.loc[rel.index, group], "relative_energy": rel,
                          "agglomerate": table.loc[rel.index, "agglomerate"]})
    stats = frame.groupby(group).agg(
        minimum=("relative_energy", "min"),
        maximum=("relative_energy", "max"),
        variance=("relative_energy", lambda s: float(np.var(s, ddof=1)) if len(s) > 1 else np.nan),
        n_runs=("relative_energy", "size"),
        n_agglomerates=("agglomerate", "nunique"),
    )
    return stats.reset_index().astype({"n_runs": int, "n_agglomerates": int})

#: Formats of the Table 3 columns (three decimals, as in the paper).
TABLE3_FORMATS = {"minimum": ".3f", "maximum": ".3f", "variance": ".3f"}


def table_markdown(frame: pd.DataFrame, floatfmt: str = ".4g", formats: dict[str, str] | None = None) -> str:
    """A small Markdown table (no extra dependency); ``formats`` per column override."""
    formats = formats or {}
    cols = list(frame.columns)
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    for _, row in frame.iterrows():
        cells = []
        for c in cols:
            v = row[c]
            if isinstance(v, (bool, np.bool_)):
                cells.append(str(bool(v)))
            elif isinstance(v, (int, np.integer)):
                cells.append(str(int(v)))
            elif isinstance(v, (float, np.floating)):
                cells.append("" if np.isnan(v) else format(v, formats.get(c, floatfmt)))
            else:
                cells.append(str(v))
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
