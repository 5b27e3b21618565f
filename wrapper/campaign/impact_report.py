"""The report of an impact study: breakage probability, damage and fragment sizes.

Per group of agglomerates (the swept agglomerate parameters, e.g. m_C) and impact velocity:
runs, the share broken by the paper's criterion (the breakage probability S), and the
means of the damage ratio, the largest fragment's and the debris share and the rebound.
Per group, Vogel and Peukert's curve ``S = 1 - exp(-f_Mat x k (W_m - W_m,min))`` fitted
to the runs (x the agglomerate's diameter, k = 1; ``wrapper.statistics.impact_curves``),
with 95 % bootstrap intervals. Figures (PNG): S against W_m with the fitted curves, the
damage ratio against the velocity, and the fragment size distributions Q3 of the first
group at its lowest, middle and highest velocity. SI units.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from wrapper.campaign.store import read_result
from wrapper.plotting import pyplot, save_png
from wrapper.statistics.impact_curves import fit_master_curve, why_not_fitted
from wrapper.statistics.summary import table_markdown

SEED = 20261218  # bootstrap resampling of the master-curve fits


def group_keys(sweep: dict[str, list[Any]], ok: pd.DataFrame) -> list[str]:
    """The agglomerate parameters a study really sweeps (``sweep``: its ``Study.sweep``),
    which group its impacts."""
    return [k for k, v in sweep.items() if len(v) > 1 and k in ok]


def per_velocity(ok: pd.DataFrame, keys: list[str]) -> pd.DataFrame:
    """Per group and velocity: runs, S (the share broken), W_m [J/kg] and mean damage,
    largest and debris share, rebound."""
    return ok.groupby([*keys, "velocity"], sort=True).agg(
        runs=("run_id", "size"), breakage_probability=("broken", "mean"),
        mass_specific_energy=("mass_specific_energy", "first"), damage_ratio=("damage_ratio", "mean"),
        largest_share=("largest_share", "mean"), debris_share=("debris_share", "mean"),
        rebound_ratio=("rebound_ratio", "mean")).reset_index()


def master_curves(ok: pd.DataFrame, keys: list[str], rng: np.random.Generator) -> list[tuple[dict, Any, pd.DataFrame]]:
    """Per group: (table row, fitted curve or None, the group's runs)."""
    fits = []
    grouped = ok.groupby(keys, sort=True) if keys else [((), ok)]
    for name, group in grouped:
        label = name if isinstance(name, tuple) else (name,)
        size = 2.0 * float(group.radius.iloc[0])
        curve = fit_master_curve(group.mass_specific_energy.to_numpy(), group.broken.to_numpy(dtype=bool), size,
                                 rng=rng)
        row = dict(zip(keys, label))
        if curve is None:
            reason = why_not_fitted(group.mass_specific_energy.to_numpy(), group.broken.to_numpy(dtype=bool))
            row.update(runs=len(group), f_mat=np.nan, w_min=np.nan, note=f"not fitted: {reason}")
        else:
            row.update(runs=len(group), f_mat=curve.f_mat, f_mat_low=curve.f_mat_interval[0],
                       f_mat_high=curve.f_mat_interval[1], w_min=curve.w_min, w_min_low=curve.w_min_interval[0],
                       w_min_high=curve.w_min_interval[1], resamples=curve.converged_resamples, note="")
        fits.append((row, curve, group))
    return fits


def size_distributions(study, ok: pd.DataFrame, out: Path) -> pd.DataFrame:
    """The final fragment size distribution of every run, long form: run_id, velocity,
    diameter [m] (volume-equivalent), q3 (cumulative volume share), from the runs' results."""
    folders = {run.run_id: run.folder for run in study.run_plan()}
    rows = []
    for run_id, velocity in zip(ok.run_id, ok.velocity):
        result = read_result(out / folders[run_id]) or {}
        dist = (result.get("impact") or {}).get("size_distribution")
        if dist:
            rows += [{"run_id": run_id, "velocity": float(velocity), "diameter": float(d), "q3": float(q)}
                     for d, q in zip(dist["diameter"], dist["q3"])]
    return pd.DataFrame(rows, columns=["run_id", "velocity", "diameter", "q3"])


def impact_sections(study, ok: pd.DataFrame, out: Path, folder: Path) -> list[str]:
    """Markdown lines of the impact study's sections; writes the figures and CSVs."""
    keys = group_keys(study.sweep, ok)
    per = per_velocity(ok, keys)
    per.to_csv(folder / "impact_per_velocity.csv", index=False)
    lines = ["## Breakage probability, damage and rebound per impact velocity", "",
             "S: the share of the runs broken by the paper's criterion at the end; W_m = v^2/2 [J/kg]; the "
             "others are means over the runs.", "", table_markdown(per, ".4g"), ""]
    fits = master_curves(ok, keys, np.random.default_rng(SEED))
    table = pd.DataFrame([f[0] for f in fits])
    table.to_csv(folder / "master_curve.csv", index=False)
    lines += ["## Vogel and Peukert's master curve", "", MASTER_CURVE_TEXT, "",
              table_markdown(table, ".4g"), "", "![breakage probability](report/impact_probability.png)", "",
              "![damage ratio](report/impact_damage.png)", ""]
    plot_probability(fits, keys, folder / "impact_probability.png")
    plot_damage(per, keys, folder / "impact_damage.png")
    sizes = size_distributions(study, fits[0][2], out)
    if plot_sizes(sizes, folder / "impact_sizes.png"):
        lines += ["![fragment sizes](report/impact_sizes.png)", ""]
    return lines


MASTER_CURVE_TEXT = ("S = 1 - exp(-f_Mat x k (W_m - W_m,min)) fitted by maximum likelihood to the runs' outcomes "
                     "(x = the agglomerate's diameter, k = 1 impact); f_Mat [kg/(J m)] and W_m,min [J/kg] with 95 % "
                     "percentile bootstrap intervals (runs resampled within each velocity; `resamples`: of 500, those "
                     "whose outcomes do not separate at an energy: a resample that does has no finite f_Mat "
                     "and is left out).")


def _label(keys, row) -> str:
    return ", ".join(f"{k} = {row[k]:g}" for k in keys) or "all runs"


def plot_probability(fits, keys, path: Path) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=150)
    for n, (row, curve, group) in enumerate(fits):
        colour = f"C{n}"
        s = group.groupby("mass_specific_energy").broken.mean()
        ax.plot(s.index, s.to_numpy(), "o", color=colour, label=_label(keys, row))
        if curve is not None:
            w = np.linspace(0.0, float(group.mass_specific_energy.max()) * 1.05, 400)
            ax.plot(w, curve.probability(w), "-", color=colour, lw=1.0)
    ax.set_xlabel("mass-specific impact energy W_m [J/kg]")
    ax.set_ylabel("breakage probability S")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_png(fig, path)


def plot_damage(per: pd.DataFrame, keys, path: Path) -> Path:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=150)
    groups = per.groupby(keys, sort=True) if keys else [((), per)]
    for n, (name, group) in enumerate(groups):
        label = _label(keys, dict(zip(keys, name if isinstance(name, tuple) else (name,))))
        ax.plot(group.velocity, group.damage_ratio, "o-", color=f"C{n}", label=label)
    ax.set_xlabel("impact velocity [m/s]")
    ax.set_ylabel("damage ratio (broken / all bonds)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_png(fig, path)


def plot_sizes(sizes: pd.DataFrame, path: Path) -> bool:
    """Q3 of the runs at the lowest, middle and highest velocity of ``sizes`` (the long
    form of :func:`size_distributions`); False (nothing drawn) without any."""
    velocities = sorted(sizes.velocity.unique()) if len(sizes) else []
    if not velocities:
        return False
    chosen = sorted({velocities[0], velocities[len(velocities) // 2], velocities[-1]})
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=150)
    for n, v in enumerate(chosen):
        for k, (_, run) in enumerate(sizes[sizes.velocity == v].groupby("run_id", sort=False)):
            ax.step(run.diameter.to_numpy() * 1e3, run.q3.to_numpy(), where="post", color=f"C{n}", lw=0.8,
                    alpha=0.7, label=f"{v:g} m/s" if k == 0 else None)
    ax.set_xscale("log")
    ax.set_xlabel("fragment size, volume-equivalent diameter [mm]")
    ax.set_ylabel("cumulative volume share Q3")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    save_png(fig, path)
    return True
