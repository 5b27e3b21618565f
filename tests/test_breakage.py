"""Breakage analysis on synthetic bond-break sequences with known answers."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from wrapper.analysis.breakage import analyze_breakage, breakage_energy, fragment_history
from wrapper.analysis.fragments import fragment_labels, fragment_state
from wrapper.analysis.run_analysis import analyze_run
from wrapper.run.outputs import BrokenBonds, ForceCurve

# Two clusters of six spheres, A = 0..5 and B = 6..11, joined by two bonds, and a
# two-sphere tail D = 12, 13 hanging from B.
A_BONDS = [(0, 1), (1, 2), (2, 3), (3, 4), (4, 5), (5, 0), (1, 4)]
B_BONDS = [(6, 7), (7, 8), (8, 9), (9, 10), (10, 11), (11, 6), (7, 10)]
BONDS = np.array(A_BONDS + B_BONDS + [(5, 6), (4, 7), (11, 12), (12, 13)])
N = 14
STEPS = np.arange(0, 110, 10)  # samples at steps 0, 10, ..., 100
DT = 1e-6
SPEED = 0.1
HEIGHT = 1e-3
K = 2000.0  # N/m: a linear force curve F = K * displacement


def curve(force=None):
    disp = STEPS * DT * SPEED
    force = K * disp if force is None else force
    return ForceCurve(step=STEPS, time=STEPS * DT, displacement=disp, deformation=disp / HEIGHT,
                      force_top=force, force_bottom=force, bonds_intact=np.zeros(len(STEPS), int))


def broken(rows):
    rows = np.array(rows, dtype=np.int64).reshape(-1, 3)
    return BrokenBonds(step=rows[:, 0], time=rows[:, 0] * DT, i=rows[:, 1], j=rows[:, 2])


def test_debris_does_not_count_and_breakage_time_is_exact():
    events = [(15, 11, 12), (35, 5, 6), (52, 4, 7)]
    result, history = analyze_breakage(curve(), broken(events), BONDS, np.ones(N))
    # The tail (2 spheres) is debris: after step 15 still one fragment, not broken.
    assert history.n_fragments[2] == 1 and not history.broken[2]
    assert history.largest_fraction[2] == pytest.approx(12 / 14)
    # A and B part at step 52: first recorded at the sample of step 60.
    assert list(history.broken) == [False] * 6 + [True] * 5
    assert result.broken
    assert result.time_at_breakage == pytest.approx(60 * DT)
    assert result.displacement_at_breakage == pytest.approx(60 * DT * SPEED)
    assert result.deformation_at_breakage == pytest.approx(60 * DT * SPEED / HEIGHT)
    assert result.n_fragments == 2
    assert result.largest_fragment_fraction == pytest.approx(6 / 14)
    assert result.n_broken_bonds == 3


def test_energy_and_force_of_a_linear_curve():
    result, _ = analyze_breakage(curve(), broken([(52, 4, 7), (53, 5, 6)]), BONDS, np.ones(N))
    d = 60 * DT * SPEED
    assert result.breakage_force == pytest.approx(K * d)
    assert result.breakage_energy == pytest.approx(0.5 * K * d**2)  # trapezoid is exact


def test_breakage_force_is_maximum_before_breakage():
    force = np.array([0, 1, 3, 7, 5, 4, 6, 9, 2, 1, 0], dtype=float)
    result, _ = analyze_breakage(curve(force), broken([(52, 4, 7), (53, 5, 6)]), BONDS, np.ones(N))
    assert result.breakage_force == 7.0  # up to sample 6 (step 60); the 9 comes later
    assert result.peak_force == 9.0
    # the force peak before breakage: sample 3; the work up to it by the trapezoid rule
    step_d = 10 * DT * SPEED
    assert result.deformation_at_peak == pytest.approx(3 * step_d / HEIGHT)
    assert result.energy_at_peak == pytest.approx(step_d * (0.5 + 2 + 5))
    assert result.breakage_energy == pytest.approx(step_d * (0.5 + 2 + 5 + 6 + 4.5 + 5))


def test_energy_of_known_curve():
    d = np.linspace(0, 1e-3, 1001)
    f = 5.0 * np.sin(np.pi * d / 1e-3)
    assert breakage_energy(d, f, 1000) == pytest.approx(5.0 * 2e-3 / np.pi, rel=1e-6)
    assert breakage_energy(d, f, 500) == pytest.approx(5.0 * 1e-3 / np.pi, rel=1e-5)


def test_unbroken_run_reports_none_not_zero():
    result, _ = analyze_breakage(curve(), broken([(15, 11, 12)]), BONDS, np.ones(N))
    assert not result.broken
    assert result.breakage_energy is None and result.breakage_force is None
    assert result.energy_at_peak is None and result.deformation_at_peak is None
    assert result.deformation_at_breakage is None
    assert result.n_fragments == 1
    assert result.final_deformation == pytest.approx(100 * DT * SPEED / HEIGHT)


def test_largest_fragment_above_90_percent_is_not_broken():
    # A four-sphere fragment leaves a 41-sphere body: 41/45 > 0.9.
    chain = [(k, k + 1) for k in range(44)]
    volumes = np.ones(45)
    result, _ = analyze_breakage(curve(), broken([(25, 3, 4)]), np.array(chain), volumes)
    assert not result.broken and result.n_fragments == 2
    assert result.largest_fragment_fraction == pytest.approx(41 / 45)
    # Weighted by volume the same cut can count: make the small piece heavy.
    volumes[:4] = 2.0  # 8 of 49 -> largest 41/49 = 0.837
    result, _ = analyze_breakage(curve(), broken([(25, 3, 4)]), np.array(chain), volumes)
    assert result.broken and result.largest_fragment_fraction == pytest.approx(41 / 49)


@pytest.mark.parametrize("volume", [0.1, 0.3, 4 / 3 * np.pi * (0.2e-3) ** 3])
def test_largest_fragment_of_exactly_90_percent_is_broken(volume):
    # 36 of 40 equal spheres: exactly 0.9, which the float sums put a few ulps above 0.9
    # for these volumes; the paper's "at most 90 %" holds it, in both code paths.
    n = 40
    chain = np.array([(k, k + 1) for k in range(n - 1)])
    volumes = np.full(n, volume)
    history = fragment_history(n, chain, volumes, np.where(np.arange(n - 1) == 35, 2, 5), 5)
    assert history.largest_fraction[2] == pytest.approx(0.9, rel=1e-14)
    assert history.broken[2] and not history.broken[1]
    cut = np.delete(chain, 35, axis=0)
    state = fragment_state(fragment_labels(n, cut), volumes)
    assert state.broken and state.n_fragments == 2
    # a share 1e-6 above the limit is beyond it
    heavier = volumes.copy()
    heavier[0] *= 1.0 + 1e-5
    assert not fragment_state(fragment_labels(n, cut), heavier).broken
    assert not fragment_history(n, chain, heavier, np.where(np.arange(n - 1) == 35, 2, 5), 5).broken[2]


def test_first_time_is_reported_even_if_second_fragment_later_crumbles():
    events = [(52, 4, 7), (53, 5, 6), (72, 6, 7), (72, 8, 9), (72, 10, 11), (72, 11, 6), (72, 7, 10),
              (72, 9, 10), (72, 7, 8), (72, 11, 12)]
    result, history = analyze_breakage(curve(), broken(events), BONDS, np.ones(N))
    assert history.broken[6] and not history.broken[8]  # B became debris
    assert result.time_at_breakage == pytest.approx(60 * DT)


@pytest.mark.parametrize("seed", range(5))
def test_history_equals_direct_recomputation(seed):
    rng = np.random.default_rng(seed)
    n = 60
    pairs = np.array(sorted({tuple(sorted(rng.choice(n, 2, replace=False))) for _ in range(150)}))
    volumes = rng.choice([1.0, 8.0], n)
    n_samples = 30
    sample = rng.integers(0, n_samples + 5, len(pairs))  # some never break
    history = fragment_history(n, pairs, volumes, sample, n_samples)
    for k in range(n_samples):
        state = fragment_state(fragment_labels(n, pairs[sample > k]), volumes)
        assert history.n_fragments[k] == state.n_fragments
        assert history.largest_fraction[k] == pytest.approx(state.largest_fraction)
        assert history.broken[k] == state.broken


def test_unknown_broken_bond_is_an_error():
    from wrapper.errors import ParameterError

    with pytest.raises(ParameterError, match="not a bond"):
        analyze_breakage(curve(), broken([(15, 0, 13)]), BONDS, np.ones(N))


def _write_run(folder, events):
    """A run folder as a deck run by plain lmp leaves it (raw files only)."""
    folder.mkdir()
    radii = np.full(N, 1e-4)
    atoms = "\n".join(f"{k + 1} 1 2 {float(2 * r)!r} 2500.0 {k * 2.1e-4!r} 0.0 0.0" for k, r in enumerate(radii))
    bonds = "\n".join(f"{k + 1} {k + 1} {i + 1} {j + 1}" for k, (i, j) in enumerate(BONDS))
    (folder / "agglomerate.data").write_text(
        f"test\n\n{N} atoms\n{len(BONDS)} bonds\n2 atom types\n{len(BONDS)} bond types\n\n"
        "-1 1 xlo xhi\n-1 1 ylo yhi\n-1 1 zlo zhi\n\n"
        f"Atoms # bpm/sphere\n\n{atoms}\n\nBonds\n\n{bonds}\n"
    )
    c = curve()
    rows = [f"{s} {float(t)!r} {float(d)!r} {float(e)!r} {float(f)!r} {float(f)!r} 0" for s, t, d, e, f in
            zip(c.step, c.time, c.displacement, c.deformation, c.force_top)]
    # Chunk boundaries print twice in a chunked run; the parser must keep one.
    rows.insert(5, rows[4])
    (folder / "force.txt").write_text("# step time displacement deformation force_top force_bottom bonds_intact\n"
                                      + "\n".join(rows) + "\n")
    (folder / "broken_bonds.txt").write_text("".join(f"{s} {j + 1} {i + 1}\n" for s, i, j in events))


def test_analyze_run_folder_from_plain_lmp(tmp_path):
    run = tmp_path / "run"
    _write_run(run, [(15, 11, 12), (35, 5, 6), (52, 4, 7), (52, 4, 7)])
    result = analyze_run(run)
    assert result.broken and result.time_at_breakage == pytest.approx(60 * DT)
    data = json.loads((run / "breakage.json").read_text())
    for key in ("broken", "deformation_at_breakage", "breakage_force", "breakage_energy",
                "displacement_at_breakage", "n_fragments", "largest_fragment_fraction"):
        assert key in data
    assert data["breakage_energy"] == pytest.approx(0.5 * K * (60 * DT * SPEED) ** 2)
    assert (run / "force.csv").exists() and (run / "broken_bonds.csv").exists()
    assert (run / "force.png").read_bytes()[:4] == b"\x89PNG"
    assert len((run / "force.csv").read_text().splitlines()) == len(STEPS) + 1


def test_cli_analyze(tmp_path):
    run = tmp_path / "run"
    _write_run(run, [(15, 11, 12)])
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", "analyze", str(run), "--no-plot"],
                          capture_output=True, text=True)
    assert proc.returncode == 0 and "not broken" in proc.stdout
    assert json.loads((run / "breakage.json").read_text())["breakage_energy"] is None
    proc = subprocess.run([sys.executable, "-m", "wrapper.cli", "analyze", str(tmp_path / "none")],
                          capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1
