"""docs/results.md, how and where core-shell agglomerates fail across m_C (issue 32, item 4),
with the energy budget's shares at breakage.

From the table2 run table (``docs/results/table2.csv``: the broken bonds per failure mode,
``n_broken_normal`` / ``n_broken_shear`` / ``n_broken_both``, and per region pair,
``n_broken_core_core`` / ``_core_shell`` / ``_shell_shell``, each at breakage and at the
force peak; the budget shares ``budget_breakage_<term>_share``) and the bond network of each
agglomerate per region pair (``docs/results/failure_network.csv``, written from the study
folder by ``network_table``: the bonds of each pair and their share of the network), so the
page rebuilds from committed tables.

    .venv/bin/python research/results_failure.py --study runs/table2    # failure_network.csv
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from results_tables import fmt
from results_tests import trend
from wrapper.fileio import write_text_atomic
from wrapper.statistics.summary import table_markdown

PAIRS = ("core_core", "core_shell", "shell_shell")
NETWORK = "failure_network.csv"
BUDGET = ("broken_bond_energy", "damping_tangential_sliding", "rolling", "damping_normal", "bond_elastic",
          "contact_elastic", "kinetic", "residual")


def network_table(study: Path) -> pd.DataFrame:
    """The bonds of each agglomerate of a study folder per region pair (counts, and bonds
    between two large, a large and a small, two small spheres within each)."""
    rows = []
    for folder in sorted((study / "agglomerates").iterdir()):
        if not (folder / "bonds.csv").is_file():
            continue
        spheres = pd.read_csv(folder / "particles.csv")
        bonds = pd.read_csv(folder / "bonds.csv")
        region = spheres.set_index("id").region
        radius = spheres.set_index("id").radius
        ri, rj = region.loc[bonds.i].to_numpy(), region.loc[bonds.j].to_numpy()
        pair = np.where(ri == rj, np.where(ri == "core", "core_core", "shell_shell"), "core_shell")
        small = radius.min()
        kind = (radius.loc[bonds.i].to_numpy() == small).astype(int) + (radius.loc[bonds.j].to_numpy() == small)
        row = {"agglomerate": folder.name, "bonds": len(bonds)}
        for p in PAIRS:
            row[f"bonds_{p}"] = int((pair == p).sum())
        for k, name in enumerate(("large_large", "large_small", "small_small")):
            row[f"bonds_{name}"] = int((kind == k).sum())
        rows.append(row)
    return pd.DataFrame(rows)


def _per_run(runs: pd.DataFrame, network: pd.DataFrame) -> pd.DataFrame:
    ok = runs[(runs.status == "ok") & runs.broken].merge(network, on="agglomerate", how="inner")
    out = pd.DataFrame({"core_mixing": ok.core_mixing, "agglomerate": ok.agglomerate})
    for when, suffix in (("breakage", ""), ("peak", "_at_peak")):
        total = ok[f"n_broken_bonds{suffix}"]
        out[f"broken_{when}"] = total / ok.bonds
        out[f"shear_share_{when}"] = (ok[f"n_broken_shear{suffix}"] + ok[f"n_broken_both{suffix}"]) / total
        for p in PAIRS:
            # the fraction of that pair's bonds broken, over the fraction of all bonds
            # broken: 1 where a region pair fails as often as the network does
            out[f"{p}_{when}"] = (ok[f"n_broken_{p}{suffix}"] / ok[f"bonds_{p}"]) / (total / ok.bonds)
    for term in BUDGET:
        out[term] = ok[f"budget_breakage_{term}_share"]
    out["breakage_energy"] = ok.breakage_energy
    return out


def failure_section(data: dict[str, pd.DataFrame], tables: Path) -> list[str]:
    runs = data.get("table2")
    path = tables / NETWORK
    if runs is None or not path.is_file() or "n_broken_core_shell" not in runs.columns:
        return []
    per = _per_run(runs, pd.read_csv(path))
    if per.empty:
        return []
    # agglomerate means first (the runs of one agglomerate are not independent), then per m_C
    agg = per.groupby(["core_mixing", "agglomerate"]).mean(numeric_only=True).reset_index()
    means = agg.groupby("core_mixing").mean(numeric_only=True).reset_index()
    modes = means[["core_mixing", "broken_peak", "broken_breakage", "shear_share_peak", "shear_share_breakage",
                   *(f"{p}_breakage" for p in PAIRS), *(f"{p}_peak" for p in PAIRS)]]
    budget = means[["core_mixing", *BUDGET, "breakage_energy"]]
    t_shear = trend(agg, "core_mixing", "shear_share_breakage")
    t_energy_roll = trend(agg, "rolling", "breakage_energy")
    t_energy_broken = trend(agg, "broken_breakage", "breakage_energy")
    interface = {p: float(agg[f"{p}_breakage"].mean()) for p in PAIRS}
    ends = agg[agg.core_mixing.isin([0.0, 1.0])]
    middle = agg[agg.core_mixing.between(0.3, 0.7)]
    n_runs, n_agg = len(per), agg.agglomerate.nunique()
    lines = [
        "## How and where core-shell agglomerates fail (issue 32)", "",
        f"From the `table2` runs in the default model that broke ({n_runs} runs of {n_agg} agglomerates; "
        "`broken_bonds.csv` of each run: the criterion of MUSEN's bond that broke it, `normal` for the normal "
        "stress with bending, `shear` for the shear stress with torsion, and the regions of its two spheres). "
        "Means over the agglomerates of each m_C (each agglomerate's runs averaged first). `broken_*`: the "
        "share of the network broken by the force peak and by breakage; `shear_share_*`: of those, the share "
        "broken in shear; `<pair>_*`: the share of that region pair's bonds broken over the share of all bonds "
        "broken (1: the pair fails as often as the network; above 1 it fails first). The bond networks per "
        "region pair are in `docs/results/failure_network.csv` (`research/results_failure.py`).", "",
        table_markdown(modes, ".3g", {"core_mixing": "g"}), "",
        f"- **Tension and bending break the agglomerates.** {fmt(100 * (1 - agg.shear_share_breakage.mean()), '.0f')} % "
        f"of the bonds broken by breakage failed in normal stress with bending "
        f"({fmt(100 * (1 - agg.shear_share_peak.mean()), '.0f')} % of those broken by the force peak); the shear "
        f"share against m_C: Spearman rho = {fmt(t_shear['rho'], '.2f')} (p = {fmt(t_shear['p'])}, "
        f"{t_shear['n']} agglomerates).",
        f"- **Where:** over all m_C the core-core bonds break at {fmt(interface['core_core'], '.2f')}, the "
        f"core-shell interface at {fmt(interface['core_shell'], '.2f')} and the shell-shell bonds at "
        f"{fmt(interface['shell_shell'], '.2f')} times the network's rate by breakage (at m_C = 0.5 core and "
        "shell are one mixture, so there the pairs differ only by position: the core lies on the platens' axis, "
        "where the load passes).",
        f"- **The share of the network broken** by breakage: {fmt(ends.broken_breakage.mean(), '.3f')} at m_C = 0 "
        f"and 1 against {fmt(middle.broken_breakage.mean(), '.3f')} at m_C = 0.3-0.7; the breakage energy rises "
        f"with it across agglomerates (rho = {fmt(t_energy_broken['rho'], '.2f')}, p = {fmt(t_energy_broken['p'])}).",
        "",
        "The energy budget at breakage (each term's share of the platen work there; the residual is what the "
        "account does not hold, docs/compression.md, \"The energy budget\"), and the breakage energy [J]:", "",
        table_markdown(budget, ".3g", {"core_mixing": "g"}), "",
        f"- **Where the breakage energy goes:** {fmt(100 * agg.broken_bond_energy.mean(), '.0f')} % leaves with "
        f"the broken bonds (their stored energy when they broke), {fmt(100 * agg.damping_tangential_sliding.mean(), '.0f')} % "
        f"in tangential damping and sliding, {fmt(100 * agg['rolling'].mean(), '.0f')} % in rolling resistance, "
        f"{fmt(100 * agg.damping_normal.mean(), '.0f')} % in normal damping; what is still stored (bonds, contacts) "
        f"or moving is {fmt(100 * (agg.bond_elastic + agg.contact_elastic + agg.kinetic).mean(), '.0f')} %. "
        f"Across agglomerates the breakage energy against the rolling share: rho = "
        f"{fmt(t_energy_roll['rho'], '.2f')} (p = {fmt(t_energy_roll['p'])}).",
        "",
    ]
    return lines


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--study", type=Path, required=True, help="the table2 study folder")
    p.add_argument("--tables", type=Path, default=Path("docs/results"))
    args = p.parse_args()
    table = network_table(args.study)
    out = args.tables / NETWORK
    write_text_atomic(out, table.to_csv(index=False))
    print(out, len(table), "agglomerates")


if __name__ == "__main__":
    main()
