"""Speed of the reference integrator (issue: a few hundred spheres, thousands of steps, in
seconds). Prints JSON: seconds per step for agglomerates of about 60, 150 and 300 spheres
(r = 0.45, 0.6 and 2.5 mm) being compressed (contacts, bonds and platens all active).

    .venv/bin/python benchmarks/bench_reference.py [--steps 1000]
"""

from __future__ import annotations

import argparse
import json
import time


import reference
from wrapper import AgglomerateParameters, generate_agglomerate
from wrapper.run.lammps.deck import render_deck
from wrapper.deck.settings import SimulationSettings

CASES = {
    "r = 0.45 mm": AgglomerateParameters(radius=0.45e-3, r_large=0.16e-3, r_small=0.08e-3, core_mixing=0.7),
    "r = 0.6 mm": AgglomerateParameters(radius=0.6e-3, r_large=0.16e-3, r_small=0.08e-3, core_mixing=0.7),
    "r = 2.5 mm": AgglomerateParameters(radius=2.5e-3, core_mixing=0.7),
}


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args()
    settings = SimulationSettings().replace("compression", speed=1.0)
    results = []
    for name, params in CASES.items():
        agg = generate_agglomerate(params, 3)
        meta = render_deck(agg, settings).meta
        s = settings.to_dict()
        pair, wall = reference.contact_models(s, float(agg.radii.min()))
        coeffs = reference.bond_coefficients(agg.radii, agg.bonds, agg.bond_radii, agg.bond_lengths, s)
        sim = reference.Simulation(agg.positions, agg.radii, agg.bonds, coeffs, pair, wall, 2500.0, meta["timestep"],
                                   meta["z_bottom"], meta["z_top"], 1.0)
        t0 = time.perf_counter()
        sim.run(args.steps, sample_every=100)
        elapsed = time.perf_counter() - t0
        results.append({"case": name, "spheres": agg.n_particles, "bonds": len(agg.bonds), "steps": args.steps,
                        "seconds": elapsed, "ms_per_step": 1e3 * elapsed / args.steps,
                        "seconds_per_1000_steps": 1e3 * elapsed / args.steps})
    print(json.dumps({"benchmark": "reference", "results": results}, indent=2))


if __name__ == "__main__":
    main()
