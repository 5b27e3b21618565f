"""The energy budget of an analysed run: at the force peak and at breakage, and its figure.

The budget itself (``energy.csv``, its terms and their definitions) is
:mod:`wrapper.run.energy`. Here it is read at two moments of a run and summarised as
flat keys (breakage.json and result.json, the study table's columns):

``budget_<moment>_work``           the platen work there [J] (an impact's: its initial
                                   kinetic energy)
``budget_<moment>_<term>_share``   each term there over that work [-], for the terms of
                                   :data:`SHARE_TERMS` (``residual`` included); None where
                                   the model does not report the term

with ``<moment>`` ``peak`` (a compression's largest platen force before breakage; an
impact's largest target load) and ``breakage`` (a compression's breakage sample, the last
sample where it did not break), or ``end`` (an impact's last sample). A run folder without
energy.txt (runs from before the budget, MUSEN's own runs) has no budget: the keys are
absent (None in the table). ``energy.png``: the terms stacked against the deformation (a
compression) or the time (an impact), with the input as a line and the residual dashed.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from wrapper.errors import DataError
from wrapper.plotting import pyplot, save_png
from wrapper.run.energy import (ENERGY_CSV, ENERGY_PNG, SINKS, EnergyBudget, energy_budget, read_energy_csv,
                                read_energy_raw, write_energy_csv)

#: The terms given as shares of the platen work (the sinks, then the residual).
SHARE_TERMS = (*SINKS, "residual")
#: Their names in words (the analysis's printout, the figure's legend).
LABELS = {
    "bond_elastic": "bond elastic",
    "contact_elastic": "contact elastic",
    "kinetic": "kinetic",
    "damping_normal": "normal damping",
    "damping_tangential_sliding": "tangential damping + sliding",
    "rolling": "rolling",
    "broken_bond_energy": "broken bonds",
    "residual": "residual",
}
COLOURS = {
    "bond_elastic": "tab:blue",
    "broken_bond_energy": "tab:cyan",
    "contact_elastic": "tab:green",
    "kinetic": "tab:olive",
    "damping_normal": "tab:orange",
    "damping_tangential_sliding": "tab:red",
    "rolling": "tab:purple",
}


def budget_keys(prefix: str) -> tuple[str, ...]:
    """The keys of one moment's budget: ``budget_<prefix>_work`` and the shares."""
    return (f"budget_{prefix}_work", *(f"budget_{prefix}_{term}_share" for term in SHARE_TERMS))


#: A compression's keys (breakage.json, result.json, the study table) and an impact's.
COMPRESSION_KEYS = (*budget_keys("peak"), *budget_keys("breakage"))
IMPACT_KEYS = (*budget_keys("peak"), *budget_keys("end"))


def budget_at(budget: EnergyBudget, k: int | None, prefix: str) -> dict[str, float | None]:
    """The keys of ``budget_keys(prefix)`` at sample ``k`` (all None where ``k`` is None)."""
    keys = budget_keys(prefix)
    if k is None:
        return dict.fromkeys(keys)
    shares = budget.shares(k)
    return {keys[0]: float(budget.platen_work[k]), **{f"budget_{prefix}_{t}_share": shares[t] for t in SHARE_TERMS}}


def run_budget(run_dir: str | Path, test: str = "compression", curve=None) -> EnergyBudget | None:
    """The budget of ``run_dir`` from energy.txt (None where there is none), writing
    energy.csv where it is missing (a kept deck run by plain ``lmp``); ``curve``: a
    compression's force curve (for the deformation)."""
    run_dir = Path(run_dir)
    raw = read_energy_raw(run_dir)
    if raw is None:
        return None
    if not (run_dir / ENERGY_CSV).is_file():
        return write_energy_csv(run_dir, test, curve)
    read_energy_csv(run_dir)  # checked, as the other CSVs are
    deformation = None
    if test == "compression":
        from wrapper.run.energy import _deformation_at, _within
        from wrapper.run.outputs import read_force_raw

        curve = curve if curve is not None else read_force_raw(run_dir)
        raw = _within(raw, int(curve.step[-1]))
        deformation = _deformation_at(raw, curve)
    return energy_budget(raw, test, deformation)


def sample_of(budget: EnergyBudget, step: int | None) -> int | None:
    """The index of the budget's sample at ``step`` (None for None), else DataError."""
    if step is None:
        return None
    k = int(np.searchsorted(budget.step, step))
    if k >= len(budget) or budget.step[k] != step:
        raise DataError(f"the energy budget has no sample at step {step} (energy.txt and the force record were "
                        f"not sampled alike)")
    return k


def describe(values: dict[str, Any], prefix: str) -> str:
    """One moment's budget in words: ``W = ... J: bond elastic 61.0 %, ...``."""
    work = values.get(f"budget_{prefix}_work")
    if work is None:
        return "no budget"
    parts = []
    for term in SHARE_TERMS:
        share = values.get(f"budget_{prefix}_{term}_share")
        parts.append(f"{LABELS[term]} {'not reported' if share is None else f'{100 * share:.1f} %'}")
    return f"input {work:.4g} J: " + ", ".join(parts)


def plot_budget(budget: EnergyBudget, path: Path, *, marks: dict[str, int | None] | None = None,
                title: str = "") -> Path:
    """The budget's terms stacked against the deformation [%] (a compression) or the time
    [us] (an impact), the input as a black line and the residual dashed; ``marks``:
    labelled vertical lines at those samples (the peak, breakage)."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 4.2), dpi=150)
    if budget.deformation is not None:
        x, xlabel = budget.deformation * 100, "deformation [%]"
    else:
        x, xlabel = budget.time * 1e6, "time [us]"
    order = ("bond_elastic", "broken_bond_energy", "contact_elastic", "kinetic", "damping_normal",
             "damping_tangential_sliding", "rolling")
    shown = [t for t in order if not np.all(np.isnan(getattr(budget, t)))]
    ax.stackplot(x, *[np.nan_to_num(getattr(budget, t)) for t in shown], colors=[COLOURS[t] for t in shown],
                 labels=[LABELS[t] for t in shown], alpha=0.75, linewidth=0)
    ax.plot(x, budget.platen_work, color="black", lw=1.2, label="input (platen work)"
            if budget.deformation is not None else "input (initial kinetic energy)")
    ax.plot(x, budget.residual, color="black", lw=0.9, ls="--", label="residual")
    for name, k in (marks or {}).items():
        if k is not None:
            ax.axvline(x[k], color="gray", lw=0.8, ls=":")
            ax.text(x[k], 0.02, f" {name}", fontsize=7, va="bottom", color="gray", rotation=90,
                    transform=ax.get_xaxis_transform())
    missing = [LABELS[t] for t in budget.missing]
    note = f"not reported (in the residual): {', '.join(missing)}" if missing else ""
    ax.set_title("\n".join(s for s in (title, note) if s), fontsize=8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("energy [J]")
    ax.set_xlim(float(x[0]), float(x[-1]))
    ax.axhline(0.0, color="black", lw=0.5)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    return save_png(fig, path)


def compression_samples(budget: EnergyBudget, curve, result) -> tuple[int | None, int]:
    """The budget's samples at a compression's force peak (the largest force of
    ``result.platen`` before breakage; None where unbroken) and at breakage (the last
    sample where unbroken), for its analysis ``result``
    (:class:`~wrapper.analysis.breakage.Breakage`) of the force ``curve``."""
    from wrapper.analysis.breakage import platen_force

    if result.broken:
        k = int(np.flatnonzero(curve.time == result.time_at_breakage)[0])
        peak = int(np.argmax(platen_force(curve, result.platen)[: k + 1]))
    else:
        k, peak = len(curve) - 1, None
    return (sample_of(budget, int(curve.step[peak])) if peak is not None else None,
            sample_of(budget, int(curve.step[k])))


def compression_budget(budget: EnergyBudget, curve, result) -> dict[str, float | None]:
    """A compression's keys (COMPRESSION_KEYS): at the force peak and at breakage
    (:func:`compression_samples`)."""
    at_peak, at = compression_samples(budget, curve, result)
    return {**budget_at(budget, at_peak, "peak"), **budget_at(budget, at, "breakage")}


def impact_peak_sample(budget: EnergyBudget, time, force) -> int:
    """The budget's sample at an impact's largest target load (``force`` [N] at the
    samples ``time`` [s] of impact.csv), else DataError."""
    t = float(np.asarray(time)[int(np.argmax(force))])
    k = int(np.searchsorted(budget.time, t))
    if k >= len(budget) or not math.isclose(budget.time[k], t, rel_tol=1e-12, abs_tol=0.0):
        raise DataError("the energy budget has no sample at the time of the peak target load (energy.txt and "
                        "impact.txt were not sampled alike)")
    return k


def impact_budget(budget: EnergyBudget, time, force) -> dict[str, float | None]:
    """An impact's keys (IMPACT_KEYS): at the largest target load and at the last sample."""
    return {**budget_at(budget, impact_peak_sample(budget, time, force), "peak"),
            **budget_at(budget, len(budget) - 1, "end")}


__all__ = ["COMPRESSION_KEYS", "ENERGY_PNG", "IMPACT_KEYS", "LABELS", "SHARE_TERMS", "budget_at", "budget_keys",
           "compression_budget", "compression_samples", "describe", "impact_budget", "impact_peak_sample",
           "plot_budget", "run_budget", "sample_of"]
