"""docs/results.md generator (research/paper_results.py) on synthetic run tables.

The tables have the columns of a study table; their breakage characteristics are drawn
with known trends, so the page must reproduce exactly the findings that were built in,
and must not claim the ones that were not.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from wrapper.campaign.study import Study
from wrapper.statistics import directions

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "research"))
import paper_results  # noqa: E402

GRID = [round(0.1 * k, 1) for k in range(11)]


def write_study(folder: Path, name: str, values: list[float], n_agg: int, n_dir: int, rng: np.random.Generator,
                energy, radii=(4e-3,), field: float = 0.3) -> None:
    d = directions(n_dir)
    rows = []
    for radius in radii:
        for x in values:
            for a in range(n_agg):
                level = energy(x) * rng.lognormal(0.0, 0.03)
                for k in range(n_dir):
                    anis = 1.0 + field * (d[k] @ np.array([0.3, 0.5, 0.81])) ** 2
                    rows.append({
                        "run_id": f"{name}-{radius}-{x}-{a}-{k}", "study": name, "agglomerate": f"{radius}-{x}-{a}",
                        "agglomerate_seed": a, "radius": radius, "mixing": x if name == "homogeneous" else 0.5,
                        "core_mixing": x, "shell_mixing": x if name == "homogeneous" else 1 - x,
                        "core_radius": 3.175e-3, "direction_index": k, "direction_x": d[k, 0],
                        "direction_y": d[k, 1], "direction_z": d[k, 2], "status": "ok", "broken": True,
                        "breakage_energy": level * anis * rng.lognormal(0.0, 0.05),
                        "breakage_force": 200.0 + rng.normal(0.0, 3.0),  # flat: no finding about the force
                        "deformation_at_breakage": 0.15 + 0.05 * x + rng.normal(0.0, 0.005),
                        "energy_at_peak": 0.6 * level, "deformation_at_peak": 0.1,
                        "n_fragments": 3, "largest_fragment_fraction": 0.8, "peak_force": 210.0, "steps": 1000,
                        "stopped_early": True, "wall_time": 1.0, "error": ""})
    pd.DataFrame(rows).to_csv(folder / f"{name}.csv", index=False)
    info = {"study": Study.from_toml(name).to_dict(), "planned_runs": len(rows)}
    (folder / f"{name}.json").write_text(json.dumps(info))


@pytest.fixture()
def page(tmp_path):
    tables = tmp_path / "results"
    tables.mkdir()
    rng = np.random.default_rng(7)
    write_study(tables, "table2", GRID, 2, 4, rng, lambda x: 0.10 + 0.10 * x)
    write_study(tables, "homogeneous", GRID, 2, 4, rng, lambda x: 0.10 + 0.10 * x)
    write_study(tables, "anisotropy", [0.3], 1, 60, rng, lambda x: 0.13, field=1.0)
    write_study(tables, "radius", [0.3], 1, 20, rng, lambda x: 0.13, radii=(3e-3, 4e-3, 5e-3))
    # two variants of table2 on its end values: the trend reversed, and the scale alone changed
    variants = tables / paper_results.VARIANTS
    variants.mkdir()
    ends = [0.0, 0.1, 0.9, 1.0]
    for name, energy in (("reversed", lambda x: 0.30 - 0.10 * x), ("scaled", lambda x: 1.5 * (0.10 + 0.10 * x))):
        write_study(variants, "table2", ends, 2, 4, rng, energy)
        (variants / "table2.csv").rename(variants / f"{name}.csv")
        info = json.loads((variants / "table2.json").read_text())
        info["study"]["simulation"]["binder"]["tangential_strength"] = 1e12
        (variants / f"{name}.json").write_text(json.dumps(info))
        (variants / "table2.json").unlink()
    # the anisotropy and radius studies again in the other profile, with no directional field
    # in the energy (only its 5 % scatter from run to run)
    write_study(variants, "anisotropy", [0.3], 1, 60, rng, lambda x: 0.13, field=0.0)
    write_study(variants, "radius", [0.3], 1, 20, rng, lambda x: 0.13, radii=(3e-3, 4e-3, 5e-3), field=0.0)
    for study in ("anisotropy", "radius"):
        info = json.loads((variants / f"{study}.json").read_text())
        info["study"]["simulation"]["compression"]["profile"] = "default"
        (variants / f"{study}.json").write_text(json.dumps(info))
        for suffix in (".csv", ".json"):
            (variants / f"{study}{suffix}").rename(variants / f"{study}_other{suffix}")
    # a damage table where the energy grows with the number of broken bonds, which falls with x
    damage = [{"study": "table2", "mixing_ratio": x, "agglomerate": f"a{x}", "direction_index": k,
               "n_bonds": 1000, "broken_to_peak": 50, "broken_share_to_peak": 0.05, "radial_to_peak": 0.5,
               "axial_to_peak": 0.5, "fine_share_to_peak": 1.0, "broken_to_breakage": 400 - 100 * x + k,
               "broken_share_to_breakage": (400 - 100 * x + k) / 1000, "radial_to_breakage": 0.6,
               "axial_to_breakage": 0.45, "fine_share_to_breakage": 0.9,
               "breakage_energy": 1e-4 * (400 - 100 * x + k)} for x in GRID for k in range(3)]
    pd.DataFrame(damage).to_csv(tables / "damage.csv", index=False)
    out = tmp_path / "results.md"
    paper_results.build(tables, out, None, permutations=199, resamples=200)
    return out.read_text(encoding="utf-8"), tmp_path


def verdict(text: str, finding: str) -> str:
    row = next(line for line in text.splitlines() if line.startswith(f"| {finding}"))
    return row.rstrip(" |").rsplit("|", 1)[1].strip()


def test_built_in_trends_are_found(page):
    text, folder = page
    assert verdict(text, "breakage energy rises with m_C") == "reproduced"
    assert verdict(text, "deformation at breakage rises with m_C") == "reproduced"
    assert verdict(text, "mark correlation positive") == "reproduced"
    assert verdict(text, "homogeneous: breakage energy rises with m") == "reproduced"
    assert verdict(text, "energy against m_C (core-shell) like") == "reproduced"
    assert verdict(text, "m_C = 0.5 matches").startswith("consistent")
    for image in ("results_figure5.png", "results_figure6.png", "results_figure7.png", "results_figure8.png"):
        assert (folder / "images" / image).stat().st_size > 1000


def test_absent_effects_are_not_claimed(page):
    text, _ = page
    # the force was drawn flat and the deformation monotonic: neither may be 'reproduced'
    assert verdict(text, "breakage force higher") == "not resolved at this sample size"
    assert verdict(text, "homogeneous: deformation at breakage peaks") == "not resolved at this sample size"


def test_sample_sizes_are_stated(page):
    text, _ = page
    assert "| table2 | 2200 | 88 | 88 | 0 | 88 | 22 |" in text
    assert "| anisotropy | 100 | 60 | 60 | 0 | 60 | 1 |" in text


def slope_row(text: str, variant: str, characteristic: str) -> list[str]:
    section = text.split(f"### Variant `{variant}` of `table2`")[1].split("###")[0]
    row = next(line for line in section.splitlines() if line.startswith(f"| {characteristic} |"))
    return [cell.strip() for cell in row.strip("| ").split("|")]


def interval(cell: str) -> tuple[float, float, float]:
    value, rest = cell.split(" [")
    low, high = rest.rstrip("]").split(", ")
    return float(value), float(low), float(high)


def test_variants_are_compared_run_by_run(page):
    text, _ = page
    assert "`binder.tangential_strength` 5e+07 -> 1e+12" in text
    assert "32 runs paired" in text  # 4 values x 2 agglomerates x 4 directions
    # the reversed variant: base slope positive, variant negative, the difference excludes 0
    _, base, variant, diff, n = slope_row(text, "reversed", "breakage_energy")
    assert interval(base)[1] > 0 and interval(variant)[2] < 0 and interval(diff)[2] < 0 and n == "8"
    # a change of scale alone moves the ratio, not the relative slope
    _, base, variant, diff, _ = slope_row(text, "scaled", "breakage_energy")
    low, high = interval(diff)[1:]
    assert low < 0 < high
    section = text.split("### Variant `scaled` of `table2`")[1]
    ratio_row = next(line for line in section.splitlines() if line.startswith("| 0 |"))
    assert 1.3 < float(ratio_row.split("|")[3]) < 1.7  # energy ratio of the means at x = 0


def test_paired_slopes_of_identical_runs_agree():
    rows = [{"agglomerate": f"a{x}", "direction_index": k, "radius": 4e-3, "mixing": 0.5, "core_mixing": x,
             **{f"{c}_base": 1.0 + x + 0.1 * k for c in paper_results.CHARS},
             **{f"{c}_variant": 2.0 * (1.0 + x + 0.1 * k) for c in paper_results.CHARS}}
            for x in (0.0, 0.5, 1.0) for k in range(3)]
    s = paper_results.relative_slopes(pd.DataFrame(rows), "core_mixing", "breakage_energy",
                                      np.random.default_rng(0), 100)
    assert s["base"] == pytest.approx(1.0 / 1.6) and s["variant"] == pytest.approx(s["base"])
    assert s["low"]["difference"] == pytest.approx(0.0, abs=1e-12) == s["high"]["difference"]


def test_moment_of_breakage_is_compared(page):
    text, _ = page
    section = text.split("## The moment of breakage")[1].split("\n## ")[0]
    share = float(section.split("table2 ")[1].split(" ")[0])
    assert 0.3 < share < 0.6  # energy at the peak drawn as 0.6 of the level, breakage energy >= the level
    rows = {}
    for line in section.splitlines():
        cells = [c.strip() for c in line.strip("| ").split("|")]
        if cells[0] in ("table2", "homogeneous"):
            rows[cells[0], cells[1]] = cells
    assert len(rows) == 8
    # the energy at the peak was drawn rising with x, the deformation at the peak constant
    assert float(rows["table2", "energy_at_peak"][3]) > 0.9
    assert rows["table2", "deformation_at_peak"][3] == ""  # undefined, left empty


def test_table3_verdicts():
    def t3(variance, low, high):
        return pd.DataFrame({"variance": variance, "variance_low": low, "variance_high": high,
                             "variance_paper": [0.327, 0.277, 0.201]})

    assert paper_results.table3_verdict(t3([0.33, 0.27, 0.20], [0.28, 0.2, 0.15], [0.4, 0.35, 0.25])) == "reproduced"
    assert paper_results.table3_verdict(t3([0.33, 0.27, 0.20], [0.1, 0.1, 0.1], [0.5, 0.5, 0.5])) \
        == "same ordering, not resolved at this sample size"
    flat = paper_results.table3_verdict(t3([0.02, 0.021, 0.02], [0.01, 0.012, 0.011], [0.03, 0.032, 0.031]))
    assert flat == "not reproduced at this sample size; our spread is 13x smaller than the paper's"


def test_every_mark_is_tested_on_the_anisotropy_runs(page):
    text, _ = page
    section = text.split("Every characteristic as the mark")[1].split("\n## ")[0]
    rows = {c[0]: c for c in ([x.strip() for x in line.strip("| ").split("|")] for line in section.splitlines()
                              if line.startswith("| "))}
    assert float(rows["breakage_energy"][3]) < 0.05  # the energy was drawn with a directional field
    assert "energy_at_peak" not in rows  # drawn constant per agglomerate: no mark correlation to test
    assert float(rows["breakage_force"][3]) > 0.01  # drawn without one


def test_mark_correlation_and_table3_of_a_variant_in_another_profile(page):
    text, _ = page
    section = text.split("## Anisotropy of one agglomerate")[1].split("\n## ")[0]
    main, other = section.split("in the variant `anisotropy_other` (profile `default`)")
    assert main.rstrip().endswith("The same 60 directions")

    def energy_p(part: str) -> float:
        row = next(line for line in part.splitlines() if line.startswith("| breakage_energy |"))
        return float(row.strip("| ").split("|")[3])

    assert energy_p(main) < 0.05 < energy_p(other)  # only the base was drawn with a directional field
    table3 = text.split("## Relative breakage energy against the radius")[1].split("\n## ")[0]
    other = table3.split("in the variant `radius_other` (profile `default`)")[1]
    rows = [line for line in other.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert [row.split("|")[1].strip() for row in rows] == ["3", "4", "5"]
    variance = [float(row.split("|")[8]) for row in rows]  # relative variance of a 5 % lognormal: 0.0025
    assert all(0.0008 < v < 0.006 for v in variance)


def test_damage_table_is_summarised(page):
    text, _ = page
    section = text.split("## Where the bonds break")[1].split("\n## ")[0]
    assert "`table2` (33 runs): Spearman rho of the breakage energy with the number of bonds broken up to " \
           "breakage 1.00" in section
    assert "of that number with the mixing ratio -1.00" in section
    assert section.count("\n| ") == 1 + 11  # the header and one row per mixing ratio


def test_generator_variant_pairs_by_seed_against_a_variant_base(tmp_path):
    # A variant that changes the generator has other agglomerate keys: its runs pair with
    # the base's by seed, parameters and direction. Its base may be another variant.
    tables = tmp_path / "results"
    variants = tables / paper_results.VARIANTS
    variants.mkdir(parents=True)
    rng = np.random.default_rng(3)
    write_study(tables, "table2", GRID, 2, 4, rng, lambda x: 0.10 + 0.10 * x)
    ends = [0.0, 0.1, 0.9, 1.0]
    for name, energy in (("other_profile", lambda x: 0.20 + 0.20 * x), ("gap", lambda x: 0.40 - 0.10 * x)):
        write_study(variants, "table2", ends, 2, 4, rng, energy)
        frame = pd.read_csv(variants / "table2.csv")
        frame["agglomerate"] = name + "-" + frame["agglomerate"]  # keys of its own
        frame.to_csv(variants / f"{name}.csv", index=False)
        info = json.loads((variants / "table2.json").read_text())
        if name == "gap":
            info["study"]["network"]["binder_volume"] = "gap"
        (variants / f"{name}.json").write_text(json.dumps(info))
        (variants / "table2.json").unlink()
        (variants / "table2.csv").unlink()
    paper_results.set_variant_base("gap", "other_profile", tables)
    with pytest.raises(SystemExit):
        paper_results.set_variant_base("gap", "missing", tables)
    out = tmp_path / "results.md"
    paper_results.build(tables, out, None, permutations=99, resamples=100)
    text = out.read_text(encoding="utf-8")
    section = text.split("### Variant `gap` of `table2` (against the variant `other_profile`)")[1]
    assert "`network.binder_volume` 'exact' -> 'gap'" in section
    assert "32 runs paired" in section
    _, base, variant, diff, n = slope_row(text, "gap", "breakage_energy")
    assert interval(base)[1] > 0 and interval(variant)[2] < 0 and n == "8"


def test_gradient_section(tmp_path):
    tables = tmp_path / "results"
    tables.mkdir()
    rng = np.random.default_rng(5)
    write_study(tables, "table2", GRID, 2, 4, rng, lambda x: 0.10 + 0.10 * x)
    rows = []
    for variant, level in enumerate((0.30, 0.20, 0.12, 0.12)):  # a linear gradient 1.5x its step at m = 0.25
        for a in range(3):
            for k in range(2):
                rows.append({"run_id": f"g{variant}{a}{k}", "study": "gradient", "agglomerate": f"g{variant}-{a}",
                             "agglomerate_seed": 10 * variant + a, "radius": 4e-3, "gradient": variant,
                             "direction_index": k, "direction_x": 0.0, "direction_y": 0.0, "direction_z": 1.0,
                             "status": "ok", "broken": True, "breakage_energy": level * rng.lognormal(0, 0.03),
                             "breakage_force": 200.0 + rng.normal(0, 3), "deformation_at_breakage": 0.2 + rng.normal(0, 0.01),
                             "energy_at_peak": 0.5 * level,
                             "deformation_at_peak": 0.1, "n_fragments": 3, "largest_fragment_fraction": 0.8,
                             "peak_force": 210.0, "steps": 1000, "stopped_early": True, "wall_time": 1.0, "error": ""})
    pd.DataFrame(rows).to_csv(tables / "gradient.csv", index=False)
    info = {"study": Study.from_toml("gradient").to_dict(), "planned_runs": len(rows)}
    (tables / "gradient.json").write_text(json.dumps(info))
    out = tmp_path / "results.md"
    paper_results.build(tables, out, None, permutations=99, resamples=100)
    text = out.read_text(encoding="utf-8")
    section = text.split("## Beyond the paper: a radial gradient against the core-shell step")[1]
    row = next(line for line in section.splitlines() if line.startswith("| 0.25 | breakage_energy |"))
    ratio, p = (float(c) for c in row.strip("| ").split("|")[2:4])
    assert 1.4 < ratio < 1.6 and p < 0.01
    assert "| gradient | 800 | 24 | 24 |" in text  # the sample-size table knows the study


def test_core_shell_and_homogeneous_compared_only_in_one_profile(tmp_path):
    tables = tmp_path / "results"
    tables.mkdir()
    rng = np.random.default_rng(9)
    write_study(tables, "table2", GRID, 2, 4, rng, lambda x: 0.10 + 0.10 * x)
    write_study(tables, "homogeneous", GRID, 2, 4, rng, lambda x: 0.10 + 0.10 * x)
    for name, profile in (("table2", "musen"), ("homogeneous", "default")):
        info = json.loads((tables / f"{name}.json").read_text())
        info["study"]["simulation"]["compression"]["profile"] = profile
        if name == "homogeneous":  # a table from before the compiled model: the native one
            info["study"]["simulation"]["binder"].pop("bond_model", None)
        (tables / f"{name}.json").write_text(json.dumps(info))
    out = tmp_path / "results.md"
    paper_results.build(tables, out, None, permutations=99, resamples=100)
    text = out.read_text(encoding="utf-8")
    assert verdict(text, "m_C = 0.5 matches the homogeneous m = 0.5") == (
        "not compared: table2 ran in the musen profile, homogeneous in the lammps one (to be rerun)")
    assert "## Core-shell and homogeneous means side by side" not in text


def test_setting_changes_read_missing_settings_as_their_default_then():
    from results_variants import setting_changes, unrecorded

    old = {"contact": {"friction": 0.45}, "binder": {"damping_ratio": 0.1}}  # written before the later settings
    new = {"contact": {"friction": 0.45, "twisting_model": "marshall", "rolling_model": "musen"},
           "binder": {"damping_ratio": 0.0}}
    changes = setting_changes(old, new)
    assert changes == {"binder.damping_ratio": (0.1, 0.0),
                       "contact.rolling_model": (unrecorded({"rolling_model": "sds"}, "rolling_model"), "musen")}
    assert repr(changes["contact.rolling_model"][0]) == "'sds' (unrecorded: the value then)"


def test_impact_section_from_committed_tables(tmp_path):
    """The impact section rebuilds from docs/results/impact/ alone: per-velocity table,
    the master-curve rule (quasi-separated outcomes are not fitted), the figures."""
    import results_impact

    study = Study.from_toml("impact").scaled(agglomerates=1, directions=1)
    rows, sizes = [], []
    for run in study.run_plan():
        v = run.settings_values["impact.velocity"]
        m_c = run.agglomerate.values["core_mixing"]
        # m_C = 1 breaks from 40 m/s on, the others from 60 m/s on (one run per velocity)
        broken = v >= (40.0 if m_c == 1.0 else 60.0)
        rows.append({"run_id": run.run_id, "agglomerate": run.agglomerate.key, "agglomerate_seed": 1,
                     "radius": 4e-3, "mixing": 0.5, "core_mixing": m_c, "direction_index": 0, "status": "ok",
                     "velocity": v, "mass": 3.75e-4, "mass_specific_energy": v * v / 2, "broken": broken,
                     "damage_ratio": min(1.0, (v / 100.0) ** 2), "largest_share": 0.3 if broken else 0.99,
                     "debris_share": 0.1, "rebound_ratio": 0.5, "wall_time": 10.0})
        sizes += [{"run_id": run.run_id, "velocity": v, "diameter": d, "q3": q}
                  for d, q in ((5e-4, 0.2), (2e-3, 0.6), (6e-3, 1.0))]
    folder = tmp_path / "results" / results_impact.IMPACT
    folder.mkdir(parents=True)
    pd.DataFrame(rows).to_csv(folder / "impact.csv", index=False)
    pd.DataFrame(sizes).to_csv(folder / "impact_sizes.csv", index=False)
    (folder / "impact.json").write_text(json.dumps({"study": study.to_dict(), "planned_runs": len(rows),
                                                    "full_study_runs": 336}))
    images = tmp_path / "images"
    images.mkdir()
    text = "\n".join(results_impact.impact_section(tmp_path / "results", images))
    assert "## Beyond the paper: impact" in text and "21 finished runs (0 failed)" in text
    assert "| 1 | 40 | 1 | 1 | 800 |" in text  # m_C = 1 broken at 40 m/s, W_m = 800 J/kg
    # every group's outcomes separate cleanly at one energy step: no curve is claimed
    assert text.count("not fitted") == 3 and "W_m,min lies between" in text
    for name in ("probability", "damage", "sizes"):
        assert (images / f"results_impact_{name}.png").stat().st_size > 1000


def test_the_sensitivity_section_reads_its_committed_tables(tmp_path):
    """research/results_sensitivity.py on a real (tiny) screen: the estimates and points a
    `study report` wrote, copied as the page's tables, give the section's numbers."""
    from lammps_cases import TINY_STUDY
    from results_sensitivity import collect_sensitivity, sensitivity_section
    from wrapper.campaign.report import study_report
    from wrapper.campaign.runner import run_study

    text = TINY_STUDY.format(max_deformation=0.06) + (
        '[sensitivity]\ntrajectories = 2\nlevels = 4\n[sensitivity.factors]\n"contact.friction" = [0.2, 0.7]\n')
    (tmp_path / "screen.toml").write_text(text)
    out = tmp_path / "screen"
    run_study(Study.from_toml(tmp_path / "screen.toml"), out, workers=2, progress=False)
    study_report(out)
    tables, images = tmp_path / "tables", tmp_path / "images"
    images.mkdir()
    collect_sensitivity(out, tables)
    lines = "\n".join(sensitivity_section(tables, images))
    assert "2 complete trajectories of 2 design points (4 points, 16 runs" in lines
    points = pd.read_csv(tables / "sensitivity" / "tiny_sensitivity_points.csv")
    assert len(points) == 4 and (points.n_done == points.n_runs).all()
    # nothing breaks at 6 %: the spread and the trend are not estimable, and the page says so
    assert "Table 3's spread (variance of the relative energy): not estimable yet" in lines
    assert (images / "results_sensitivity_tiny.png").is_file()
