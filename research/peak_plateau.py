"""How flat is the force maximum? Per broken run of a study folder: the samples up to
breakage whose top-platen force is within x of the peak, and how far apart (deformation,
energy up to them) the first and last such samples are: the range over which
energy_at_peak can jump when the realisation reorders two nearly equal maxima.

    .venv/bin/python research/peak_plateau.py STUDY_FOLDER
"""

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

out = Path(sys.argv[1])
table = pd.read_csv(out / "results.csv")
rows = []
for _, r in table[(table.status == "ok") & table.broken.astype(bool)].iterrows():
    run = out / "runs" / r.run_id
    f = pd.read_csv(run / "force.csv")
    k = int(np.searchsorted(f.deformation.to_numpy(), r.deformation_at_breakage - 1e-12))
    d, x, F = f.deformation.to_numpy()[: k + 1], f.displacement.to_numpy()[: k + 1], f.force_top.to_numpy()[: k + 1]
    E = np.concatenate([[0.0], np.cumsum(0.5 * (F[1:] + F[:-1]) * np.diff(x))])
    p = int(np.argmax(F))
    assert np.isclose(E[p], r.energy_at_peak, rtol=1e-9), (r.run_id, E[p], r.energy_at_peak)
    row = {"direction_index": r.direction_index, "def_peak": d[p], "E_peak": E[p]}
    for x_ in (0.005, 0.01, 0.02):
        near = np.flatnonzero(F >= (1 - x_) * F[p])
        row[f"ddef_{x_:g}"] = d[near[-1]] - d[near[0]]
        row[f"dE/E_{x_:g}"] = (E[near[-1]] - E[near[0]]) / E[p]
    # the second-highest local maximum separated from the peak by a dip of > 1 %
    rows.append(row)
t = pd.DataFrame(rows).sort_values("direction_index")
print(t.to_string(index=False, float_format="%.4f"))
print("\nmedian:", t.median(numeric_only=True).round(4).to_dict())
print("mean:", t.mean(numeric_only=True).round(4).to_dict())
