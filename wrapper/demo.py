"""The demo behind ``make demo``: a small end-to-end study with a Markdown report.

    python -m wrapper.demo --out demo

For a few core mixing ratios it generates the paper's agglomerate (r = 4 mm), writes each
agglomerate folder and its planar cut, and writes ``demo/REPORT.md`` with the measured
properties beside the model's targets.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from wrapper.errors import CoreShellError
from wrapper.fileio import write_text_atomic
from wrapper.microstructure import AgglomerateParameters, generate_agglomerate
from wrapper.microstructure.io import write_agglomerate
from wrapper.microstructure.plot import plot_cut

CORE_MIXING = (0.1, 0.3, 0.7, 0.9)
SEED = 20240601


def run(out: Path) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for k, mc in enumerate(CORE_MIXING):
        t0 = time.perf_counter()
        agg = generate_agglomerate(AgglomerateParameters(core_mixing=mc), SEED + k)
        elapsed = time.perf_counter() - t0
        folder = out / f"agglomerate_mC{mc:g}"
        write_agglomerate(agg, folder)
        plot_cut(agg, folder / "cut.png")
        rows.append((mc, agg, elapsed, folder))
        print(f"m_C = {mc:g}: {agg.n_particles} spheres, {len(agg.bonds)} bonds ({elapsed:.2f} s)")

    lines = [
        "# Demo report",
        "",
        "Paper's Table 2 agglomerates (r = 4 mm, eta = 0.56, r1 = 0.5 mm, r2 = 0.25 mm, m = 0.5,",
        "m_S = 1 - m_C, b = 0.1, r_B = 0.4), one per core mixing ratio. Regenerate with",
        "`coreshell generate --core-mixing M_C --seed SEED --out DIR`.",
        "",
        "| m_C | seed | spheres | large | bonds | density | m core | m shell | m core (by position) | binder b | l* [mm] | time [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, (mc, agg, elapsed, folder) in enumerate(rows):
        p = agg.properties
        lines.append(
            f"| {mc:g} | {SEED + k} | {p['n_particles']} | {p['n_large']} | {p['n_bonds']} | "
            f"{p['packing_density']:.4f} | {p['mixing_ratio_core']:.3f} | {p['mixing_ratio_shell']:.3f} | "
            f"{p['mixing_ratio_core_by_position']:.3f} | {p['binder_fraction']:.4f} | "
            f"{p['threshold'] * 1e3:.4f} | {elapsed:.2f} |"
        )
    lines += ["", "## Planar cuts through the centre", ""]
    for mc, _, _, folder in rows:
        lines.append(f"![m_C = {mc:g}]({folder.name}/cut.png)")
    report = out / "REPORT.md"
    write_text_atomic(report, "\n".join(lines) + "\n")
    return report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m wrapper.demo")
    parser.add_argument("--out", default="demo", help="output folder")
    args = parser.parse_args(argv)
    try:
        report = run(Path(args.out))
    except CoreShellError as exc:
        sys.stderr.write(f"demo: error: {exc}\n")
        return 2
    print(f"report: {report}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
