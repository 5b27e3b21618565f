"""How much of a mode's match with MUSEN is round-off: several realisations side by side.

A DEM compression with breakage is chaotic: the same model with its sums in another order
(another MPI decomposition, another neighbour-list order, another compiler) gives a force
curve that agrees to round-off for the first percent of deformation and then its own
sequence of breaks. Each ``research/musen_compare.py`` output (``FILE:MODE``, e.g. one run
on 1 rank and one with ``--ranks 2``) is one realisation of a mode on the same cases; this
prints, per characteristic, the six-case mean of the ratio ours / MUSEN in every
realisation, their mean, and their spread (max - min), and per case the range over the
realisations. Prints JSON; ``--markdown FILE`` writes the table.

    .venv/bin/python research/musen_realisations.py docs/musen.json:default \\
        /tmp/cmp_r1.json:default /tmp/cmp_r2.json:default_r2 [--markdown FILE]

MUSEN's own run of each case is one realisation too, so no ratio can be trusted closer
than the spread printed here.
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path
from typing import Any

KEYS = ("rms_to_peak", "peak_force", "breakage_energy", "deformation_at_breakage", "energy_at_peak")


def load(spec: str) -> tuple[str, dict[str, dict[str, Any]]]:
    """``FILE:MODE`` -> (label, {case: comparison})."""
    path, sep, mode = spec.rpartition(":")
    if not sep:
        raise SystemExit(f"{spec!r}: expected FILE:MODE")
    data = json.loads(Path(path).read_text(encoding="utf-8"))
    rows = {r["case"]: r["comparison"] for r in data["rows"] if r["mode"] == mode}
    if not rows:
        raise SystemExit(f"{spec!r}: no rows of mode {mode!r}")
    return f"{Path(path).name}:{mode}", rows


def summarise(realisations: list[tuple[str, dict[str, dict[str, Any]]]]) -> dict[str, Any]:
    cases = sorted(set.intersection(*(set(rows) for _, rows in realisations)))
    out: dict[str, Any] = {"cases": cases, "realisations": [label for label, _ in realisations], "means": {},
                           "per_case": {}}
    for key in KEYS:
        means = []
        for _, rows in realisations:
            values = [rows[c][key] for c in cases if rows[c].get(key) is not None]
            means.append(statistics.fmean(values) if values else None)
        known = [m for m in means if m is not None]
        out["means"][key] = {"per_realisation": means, "mean": statistics.fmean(known) if known else None,
                             "spread": (max(known) - min(known)) if known else None}
        out["per_case"][key] = {c: [rows[c].get(key) for _, rows in realisations] for c in cases}
    return out


def markdown(summary: dict[str, Any]) -> str:
    labels = summary["realisations"]
    lines = ["| mean over the cases | " + " | ".join(labels) + " | mean | spread |",
             "|---|" + "---|" * (len(labels) + 2)]

    def cell(v):
        return "" if v is None else f"{v:.3f}"

    for key, m in summary["means"].items():
        cells = [cell(v) for v in m["per_realisation"]] + [cell(m["mean"]), cell(m["spread"])]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("specs", nargs="+", help="FILE:MODE of a musen_compare.py output (two or more)")
    parser.add_argument("--markdown", help="write the table here")
    args = parser.parse_args(argv)
    if len(args.specs) < 2:
        raise SystemExit("give two or more realisations")
    summary = summarise([load(s) for s in args.specs])
    print(json.dumps(summary, indent=2))
    if args.markdown:
        Path(args.markdown).write_text(markdown(summary), encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
