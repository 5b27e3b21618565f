"""Cost per step of this tool's default model against MUSEN itself (CMUSEN), same case.

Both engines compress the same agglomerate (the paper's kind, 3 mm, m_C = 0.5, seed 0:
about 500 spheres) in the same direction, with the same time step and platen speed, for
the same number of steps (to --deformation), one run at a time, alternating, --repeats
times. The cost per step is the wall time of the whole run (CMUSEN's includes writing its
scene and reading its results; ours the deck, the plugin copy and the analysis of the
folder) over its steps. Prints JSON: ms per step of each (medians), the ratio MUSEN / ours
(target >= 5) and, where CMUSEN is not on PATH, ``"skipped"`` with the reason (building it:
docs/musen.md, "Building CMUSEN on Linux").

    .venv/bin/python benchmarks/bench_cmusen.py [--repeats 3] [--deformation 0.05]
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")

from wrapper import AgglomerateParameters, generate_agglomerate  # noqa: E402
from wrapper.deck.settings import SimulationSettings  # noqa: E402
from wrapper.errors import ParameterError  # noqa: E402
from wrapper.microstructure.io import write_agglomerate  # noqa: E402
from wrapper.run import compress  # noqa: E402
from wrapper.run.musen.cmusen import find_cmusen  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--deformation", type=float, default=0.05)
    parser.add_argument("--direction", type=float, nargs=3, default=(0.0, 0.0, 1.0))
    args = parser.parse_args()
    result = {"benchmark": "cmusen_vs_default", "case": "r = 3 mm, m_C = 0.5, seed 0",
              "deformation": args.deformation, "target_musen_over_ours_at_least": 5.0}
    try:
        result["cmusen"] = find_cmusen()
    except ParameterError as exc:
        result["skipped"] = str(exc)
        print(json.dumps(result, indent=2))
        return
    work = Path(tempfile.mkdtemp(prefix="bench_cmusen."))
    try:
        # m_C = m_S = 0.5: any core radius fits; the studies then take the one that holds half
        # the volume (wrapper.campaign.study)
        agg = generate_agglomerate(AgglomerateParameters(radius=3e-3, core_mixing=0.5, core_radius=3e-3 * 0.5 ** (1 / 3)),
                                   0)
        write_agglomerate(agg, work / "agg")
        base = SimulationSettings().replace("compression", max_deformation=args.deformation)
        engines = {"default": base, "musen": base.replace("compression", engine="musen")}
        per_step: dict[str, list[float]] = {name: [] for name in engines}
        steps: dict[str, int] = {}
        for k in range(args.repeats):
            for name, settings in engines.items():
                out = work / f"{name}{k}"
                start = time.perf_counter()
                record = compress(work / "agg", out, settings, tuple(args.direction), progress=False)
                wall = time.perf_counter() - start
                steps[name] = int(record["steps_done"])
                per_step[name].append(wall / steps[name])
                shutil.rmtree(out)
        median = {name: statistics.median(v) for name, v in per_step.items()}
        result.update({
            "spheres": agg.n_particles, "bonds": len(agg.bonds), "steps": steps, "repeats": args.repeats,
            "ms_per_step_median": {name: 1e3 * v for name, v in median.items()},
            "ms_per_step_all": {name: [1e3 * x for x in v] for name, v in per_step.items()},
            "musen_over_ours": median["musen"] / median["default"],
        })
        print(json.dumps(result, indent=2))
    finally:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
