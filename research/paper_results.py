"""docs/results.md: the paper's findings beside ours (issue 7).

    .venv/bin/python research/paper_results.py --study runs/table2 --study runs/homogeneous \
        --study runs/anisotropy --study runs/radius --notes docs/results_notes.md --out docs/results.md

``--study`` (repeatable): a study folder of ``coreshell study run``; which of the paper's
studies it is comes from its study.json (``table2``, ``homogeneous``, ``anisotropy``,
``radius``). The finished runs of each are written to ``docs/results/<name>.csv``
(committed, one row per run); without ``--study`` the page is rebuilt from those tables, so
it can grow over several sessions as the resumable studies grow.

``--impact FOLDER`` (repeatable): an impact study (the shipped ``impact``,
``impact_homogeneous``); its runs go to ``docs/results/impact/`` and the page gains the
section "Beyond the paper: impact" (``results_impact``).

``--sensitivity FOLDER`` (repeatable): a sensitivity study (the shipped ``open_choices``)
after ``coreshell study report FOLDER``; its estimates and points go to
``docs/results/sensitivity/`` and the page gains the section "Beyond the paper: what the
paper leaves open, screened" (``results_sensitivity``).

``--variant NAME=FOLDER`` (repeatable): a paper study run again with some settings changed
(``--set``, usually on a ``--select``-ed part of it); its table goes to
``docs/results/variants/NAME.csv`` and the page compares it run by run (same agglomerate,
same direction) with its base study: ratios per value and the relative slopes of the
trends, with paired bootstrap intervals.

Every statement is a test on our runs with its sample size: Spearman's rank correlation of
the agglomerate means with the mixing ratio, Welch's t-test between groups of agglomerate
means, a quadratic fit for where a characteristic peaks, a permutation test for the mark
correlation at small angles, bootstrap intervals for Table 3. SI units (the figures show
mJ and %).

The page is assembled here from one module per section: ``results_core_shell`` (Figures 5
and 6), ``results_anisotropy`` (Figures 7 and 8), ``results_radius`` (Table 3),
``results_damage`` (where and when the bonds break), ``results_variants`` (sensitivity to
settings); ``results_tables`` reads and writes the run tables, ``results_tests`` holds the
statistical tests.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pandas as pd

from results_anisotropy import anisotropy_section
from results_core_shell import mixing_sections
from results_gradient import gradient_section
from results_impact import collect_impact, impact_section
from results_damage import damage_section, moment_section
from results_failure import failure_section
from results_sensitivity import collect_sensitivity, sensitivity_section
from results_radius import radius_section, table3_beside_paper, table3_verdict  # noqa: F401 (API)
from results_tables import ALPHA, CHARS, VARIANTS, collect, collect_variant, load, load_variants, profile_label, profile_of, set_variant_base  # noqa: F401 (API)
from results_variants import relative_slopes, variants_section  # noqa: F401 (API)
from wrapper.campaign.study import Study
from wrapper.fileio import write_text_atomic
from wrapper.statistics.summary import table_markdown


def sample_section(data: dict[str, pd.DataFrame], infos: dict[str, dict]) -> list[str]:
    """How many runs each table holds, of how many the full study plans, and how they ran."""
    sample = []
    for name, runs in data.items():
        info = infos[name]
        ok = runs[runs.status == "ok"]
        sim = info["study"]["simulation"]
        comp = sim["compression"]
        sample.append({"study": name, "planned (full study)": _full_size(name), "in this table": info["planned_runs"],
                       "finished": len(ok), "failed": int((runs.status == "failed").sum()),
                       "broken": int(ok.broken.sum()), "agglomerates": ok.agglomerate.nunique(),
                       "profile": profile_label(name, info),
                       "speed_m_per_s": comp["speed"], "timestep_factor": comp["timestep_factor"]})
    if not sample:
        return []
    return ["## Sample sizes", "",
            "`profile`: the compression model (docs/compression.md): `default` is MUSEN's model compiled into "
            "LAMMPS (docs/musen.md), `lammps` LAMMPS's stock one (a table from before the compiled model says "
            "`default` for it: shown as `lammps`), `musen` the driver-side MUSEN rules, a profile since retired "
            "(its tables are data of the commit named).", "",
            table_markdown(pd.DataFrame(sample), ".3g"), ""]


def build(tables: Path, out: Path, notes: Path | None, *, permutations: int = 999, resamples: int = 2000) -> None:
    data = load(tables)
    images = out.parent / "images"
    images.mkdir(parents=True, exist_ok=True)
    infos = {name: json.loads((tables / f"{name}.json").read_text(encoding="utf-8")) for name in data}
    sections = [HEADER]
    if notes is not None:
        sections.append(notes.read_text(encoding="utf-8"))
    sections += sample_section(data, infos)

    findings: list[dict] = []
    detail: list[str] = []
    profiles = {name: profile_of(info) for name, info in infos.items()}
    variants = load_variants(tables)
    for part in (mixing_sections(data, images, profiles), anisotropy_section(data, images, permutations, variants),
                 radius_section(data, resamples, variants)):
        findings += part[0]
        detail += part[1]
    detail += moment_section(data)
    detail += damage_section(tables)
    detail += failure_section(data, tables)
    detail += variants_section(tables, data, infos, resamples)
    detail += gradient_section(data, images)
    detail += impact_section(tables, images)
    detail += sensitivity_section(tables, images)

    if findings:
        sections += ["## The paper's findings and ours", "",
                     f"Tests at the {int(ALPHA * 100)} % level on our runs; 'not resolved' means the sample "
                     "does not decide either way.", "", table_markdown(pd.DataFrame(findings)), ""]
    sections += detail
    write_text_atomic(out, "\n".join(sections) + "\n")
    print(out)


def _full_size(name: str) -> int:
    return len(Study.from_toml(name).run_plan())


HEADER = """# Results: the paper's findings reproduced?

Generated by `research/paper_results.py` from the run tables in `docs/results/` (one row
per compression; the bulky run folders are not committed). The studies are the shipped
`table2`, `homogeneous`, `anisotropy` and `radius` studies (and, beyond the paper,
`gradient`), run resumably and scaled down
(`--agglomerates`, `--directions`: nested subsets, the same runs as the full studies) as
far as this machine allowed so far. SI units in the tables (J, N, -); the figures use mJ
and %.
"""


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--study", type=Path, action="append", default=[], help="a study folder (repeatable)")
    p.add_argument("--variant", action="append", default=[], metavar="NAME=FOLDER",
                   help="a paper study run with changed settings, compared run by run with its base (repeatable)")
    p.add_argument("--variant-base", action="append", default=[], metavar="NAME=BASE",
                   help="compare variant NAME with the variant table BASE instead of its paper study "
                        "(e.g. a variant of the study as run in another profile; repeatable)")
    p.add_argument("--impact", type=Path, action="append", default=[],
                   help="an impact study folder (repeatable): its table goes to docs/results/impact/")
    p.add_argument("--sensitivity", type=Path, action="append", default=[],
                   help="a sensitivity study folder after `study report` (repeatable): to docs/results/sensitivity/")
    p.add_argument("--tables", type=Path, default=Path("docs/results"))
    p.add_argument("--notes", type=Path, help="Markdown discussion to put after the header")
    p.add_argument("--out", type=Path, default=Path("docs/results.md"))
    args = p.parse_args()
    if args.study:
        collect(args.study, args.tables)
    for folder in args.impact:
        collect_impact(folder, args.tables)
    for folder in args.sensitivity:
        collect_sensitivity(folder, args.tables)
    for item in args.variant:
        name, sep, folder = item.partition("=")
        if not sep:
            raise SystemExit(f"--variant {item!r}: expected NAME=FOLDER")
        collect_variant(name, Path(folder), args.tables)
    for item in args.variant_base:
        name, sep, base = item.partition("=")
        if not sep:
            raise SystemExit(f"--variant-base {item!r}: expected NAME=BASE")
        set_variant_base(name, base, args.tables)
    build(args.tables, args.out, args.notes)


if __name__ == "__main__":
    main()
