"""Checkpoints and resuming a killed run (issue 32, item 1: ``--checkpoint-every``, ``--resume``).

A compression of a small agglomerate (about 150 spheres) is killed with SIGKILL once a
checkpoint exists, resumed with ``coreshell compress --resume``, and compared with the run
that never stopped: the same files, the same curves and broken bonds, to the bit. So is a
run stopped by SIGTERM (its published folder resumed), and an impact killed between two
checkpoints. Checkpoints themselves change nothing of a run; bad use is one line on
stderr and exit code 2.
"""

from __future__ import annotations

import filecmp
import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from lammps_cases import SMALL
from wrapper import generate_agglomerate
from wrapper.deck.settings import SimulationSettings
from wrapper.errors import ParameterError
from wrapper.microstructure.io import write_agglomerate
from wrapper.run import compress
from wrapper.run.lammps.checkpoint import CHECKPOINT_FILES, CHECKPOINT_JSON

#: About 34,000 steps (2 s): the first checkpoint after 2000, the first bond breaks at ~23,000.
SLOW = ["--speed", "0.1", "--max-deformation", "0.1"]
EVERY = 2000
#: Every file whose content is the run's result (run.json and log.lammps are records of it).
RESULTS = ("force.csv", "broken_bonds.csv", "energy.csv", "force.txt", "broken_bonds.txt", "energy.txt",
           "in.compress", "agglomerate.data", "plan.json")
IMPACT_RESULTS = ("impact.csv", "broken_bonds.csv", "energy.csv", "final_state.csv", "impact.txt", "broken_bonds.txt",
                  "energy.txt", "in.impact", "agglomerate.data", "plan.json")
IMPACT = ["--velocity", "30", "--max-time", "4e-4", "--settle-time", "4e-5"]


def _cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "wrapper.cli", *args], capture_output=True, text=True, timeout=300,
                          **kwargs)


def _one_line_error(proc: subprocess.CompletedProcess, *words: str) -> None:
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("coreshell: error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    for word in words:
        assert word in proc.stderr, proc.stderr


def _wait_for_checkpoint(proc: subprocess.Popen, pattern: str, where: Path) -> Path:
    deadline = time.time() + 120
    while time.time() < deadline:
        found = list(where.glob(pattern))
        if found:
            return found[0]
        assert proc.poll() is None, "the run ended before a checkpoint was seen"
        time.sleep(0.005)
    raise AssertionError("no checkpoint appeared")


def _same(a: Path, b: Path, names=RESULTS) -> None:
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
    for name in names:
        assert filecmp.cmp(a / name, b / name, shallow=False), f"{name} differs"


@pytest.fixture(scope="module")
def uninterrupted(agg_dir):
    """The run that never stopped, with checkpoints, and the same without."""
    base = agg_dir.parent
    for name, extra in (("plain", []), ("checkpointed", ["--checkpoint-every", str(EVERY)])):
        done = _cli("compress", str(agg_dir), "--out", str(base / name), *SLOW, "--quiet", *extra)
        assert done.returncode == 0, done.stderr
    return base / "plain", base / "checkpointed"


def _record(folder: Path) -> dict:
    return json.loads((folder / "run.json").read_text())


def test_checkpoints_change_nothing_of_the_run(uninterrupted):
    plain, checkpointed = uninterrupted
    _same(plain, checkpointed, RESULTS[:6])
    assert (plain / "in.compress").read_text() == (checkpointed / "in.compress").read_text()
    a, b = _record(plain), _record(checkpointed)
    assert set(a) == set(b) and a["model"] == b["model"] and a["settings"] == b["settings"]
    assert (a["checkpoint_every"], b["checkpoint_every"]) == (None, EVERY)
    assert a["resumed_from"] == b["resumed_from"] == []
    assert not CHECKPOINT_FILES & {p.name for p in checkpointed.iterdir()}  # removed at the end


def test_a_killed_compression_resumes_to_the_bit(agg_dir, uninterrupted, tmp_path):
    _, reference = uninterrupted
    out = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, "-m", "wrapper.cli", "compress", str(agg_dir), "--out", str(out), *SLOW,
                             "--quiet", "--checkpoint-every", str(EVERY)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _wait_for_checkpoint(proc, f".run.*.tmp/{CHECKPOINT_JSON}", tmp_path)
    proc.kill()
    proc.wait()
    (stage,) = tmp_path.glob(".run.*.tmp")
    assert not out.exists() and _record(stage)["status"] == "running"
    step = json.loads((stage / CHECKPOINT_JSON).read_text())["step"]
    # at the first chunk boundary at or after a multiple of EVERY
    chunk = _record(stage)["deck"]["chunk"]
    assert step % chunk == 0 and (step - chunk) // EVERY < step // EVERY and step < _record(reference)["steps_done"]

    done = _cli("compress", "--resume", str(out))
    assert done.returncode == 0, done.stderr
    assert f"resumed at step {step} (to the bit)" in done.stdout
    assert not list(tmp_path.glob(".run.*"))
    _same(reference, out)
    record, ref = _record(out), _record(reference)
    assert record["status"] == "ok" and set(record) == set(ref)
    assert record["resumed_from"] == [{"step": step, "exact": True}] and record["checkpoint_every"] == EVERY
    assert record["steps_done"] == ref["steps_done"] and record["settings"] == ref["settings"]
    # the resumed part is where the bonds broke
    dt = ref["deck"]["timestep"]
    broken = (out / "broken_bonds.csv").read_text().splitlines()[1:]
    assert broken and min(float(line.split(",")[0]) for line in broken) > step * dt
    # and the analysis of the two is the same
    reference = shutil.copytree(reference, tmp_path / "reference")
    for folder in (out, reference):
        assert _cli("analyze", str(folder), "--no-plot").returncode == 0
    for name in ("breakage.json", "fragments.json"):
        assert json.loads((out / name).read_text()) == json.loads((reference / name).read_text())


@pytest.fixture(scope="module")
def interrupted(agg_dir):
    """A compression stopped by SIGTERM after its first checkpoint: its folder, published
    with status interrupted and the checkpoint in it."""
    base = agg_dir.parent / "stopped"
    base.mkdir()
    out = base / "run"
    proc = subprocess.Popen([sys.executable, "-m", "wrapper.cli", "compress", str(agg_dir), "--out", str(out), *SLOW,
                             "--quiet", "--checkpoint-every", str(EVERY)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_checkpoint(proc, f".run.*.tmp/{CHECKPOINT_JSON}", base)
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 143, stderr
    assert _record(out)["status"] == "interrupted" and (out / CHECKPOINT_JSON).is_file()
    return out


def _copy(folder: Path, tmp_path: Path) -> Path:
    shutil.copytree(folder, tmp_path / "run")
    return tmp_path / "run"


def test_a_stopped_compression_resumes_from_its_folder(interrupted, uninterrupted, tmp_path):
    out = _copy(interrupted, tmp_path)
    step = json.loads((out / CHECKPOINT_JSON).read_text())["step"]
    # the same command again, with --resume: its settings are the run's
    done = _cli("compress", str(interrupted.parents[1] / "agg"), "--out", str(out), *SLOW, "--quiet",
                "--checkpoint-every", str(EVERY), "--resume", str(out))
    assert done.returncode == 0, done.stderr
    _same(uninterrupted[1], out)
    assert _record(out)["resumed_from"] == [{"step": step, "exact": True}]
    assert not list(tmp_path.glob(".run.*"))


def test_bad_resumes_are_one_line_and_change_nothing(interrupted, uninterrupted, agg_dir, tmp_path):
    out = _copy(interrupted, tmp_path)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    _one_line_error(_cli("compress", "--resume", str(out), "--speed", "0.2"), "settings differ", "compression.speed")
    _one_line_error(_cli("compress", "--resume", str(out), "--direction", "1", "0", "0"), "direction differs")
    _one_line_error(_cli("impact", "--resume", str(out)), "compression run", "coreshell compress --resume")
    _one_line_error(_cli("compress", "--resume", str(out), "--ranks", "2"), "one rank")
    _one_line_error(_cli("compress", "--resume", str(out), "--out", str(tmp_path / "elsewhere")), "own folder")
    other = tmp_path / "other_agg"
    write_agglomerate(generate_agglomerate(SMALL, 2), other)
    _one_line_error(_cli("compress", str(other), "--resume", str(out)), "not the one")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before and not list(tmp_path.glob(".run.*"))
    # made by other code
    record = _record(out)
    (out / "run.json").write_text(json.dumps({**record, "model": {**record["model"], "simulation": "0" * 64}}))
    _one_line_error(_cli("compress", "--resume", str(out)), "other code")
    # no checkpoint: a run without them, and a finished one
    (out / "run.json").write_text(json.dumps(record))
    for name in CHECKPOINT_FILES:
        (out / name).unlink(missing_ok=True)
    _one_line_error(_cli("compress", "--resume", str(out)), "no checkpoint")
    _one_line_error(_cli("compress", "--resume", str(uninterrupted[0])), "nothing to resume")
    _one_line_error(_cli("compress", "--resume", str(tmp_path / "nowhere")), "does not exist")


@pytest.mark.parametrize("value", ["0", "-5", "ten", "1.5"])
def test_a_checkpoint_interval_must_be_a_positive_number_of_steps(agg_dir, tmp_path, value):
    _one_line_error(_cli("compress", str(agg_dir), "--out", str(tmp_path / "run"), "--checkpoint-every", value),
                    "checkpoint-every")
    assert not (tmp_path / "run").exists()


def test_checkpoints_need_the_default_model_on_one_rank(agg_dir, tmp_path):
    run = str(tmp_path / "run")
    _one_line_error(_cli("compress", str(agg_dir), "--out", run, "--checkpoint-every", "100", "--profile", "lammps"),
                    "default model")
    _one_line_error(_cli("compress", str(agg_dir), "--out", run, "--checkpoint-every", "100", "--ranks", "2"),
                    "one rank")
    _one_line_error(_cli("compress", "--out", run), "AGGLOMERATE")
    for bad in (0, -1, True, 2.0, "7"):
        with pytest.raises(ParameterError):
            compress(agg_dir, run, SimulationSettings(), checkpoint_every=bad)
    assert not Path(run).exists()


KILL_AFTER_FIRST_CHECKPOINT = """
import os, signal, sys
from wrapper.cli import main
from wrapper.run.lammps import checkpoint

write, due = checkpoint.Writer.write, checkpoint.Writer.due
def killing_due(self, before, done):
    if self.slot:  # a checkpoint exists: die, a chunk after it, without a word
        os.kill(os.getpid(), signal.SIGKILL)
    return due(self, before, done)
checkpoint.Writer.due = killing_due
sys.exit(main(sys.argv[1:]))
"""


def test_a_killed_impact_resumes_to_the_bit(agg_dir, tmp_path):
    ref = tmp_path / "ref"
    done = _cli("impact", str(agg_dir), "--out", str(ref), *IMPACT, "--quiet", "--checkpoint-every", "1")
    assert done.returncode == 0, done.stderr
    out = tmp_path / "run"
    killed = subprocess.run([sys.executable, "-c", KILL_AFTER_FIRST_CHECKPOINT, "impact", str(agg_dir), "--out",
                             str(out), *IMPACT, "--quiet", "--checkpoint-every", "1"], capture_output=True, text=True,
                            timeout=300)
    assert killed.returncode == -signal.SIGKILL, killed.stderr
    (stage,) = tmp_path.glob(".run.*.tmp")
    chunk = _record(stage)["deck"]["chunk"]
    assert json.loads((stage / CHECKPOINT_JSON).read_text())["step"] == chunk
    sizes = json.loads((stage / CHECKPOINT_JSON).read_text())["sizes"]
    assert (stage / "impact.txt").stat().st_size > sizes["impact.txt"]  # the chunk after it was written
    done = _cli("impact", "--resume", str(out), "--quiet")
    assert done.returncode == 0, done.stderr
    _same(ref, out, IMPACT_RESULTS)
    record, reference = _record(out), _record(ref)
    assert record["resumed_from"] == [{"step": chunk, "exact": True}]
    assert (record["stop_reason"], record["steps_done"]) == (reference["stop_reason"], reference["steps_done"])
    assert len((out / "broken_bonds.csv").read_text().splitlines()) > 1


def test_a_setup_that_breaks_a_bond_is_continued_to_round_off_and_says_so(interrupted, uninterrupted, tmp_path,
                                                                           monkeypatch):
    # The exact setup evaluates the bonds at the last build's positions; should one break
    # there (here made to seem so), the run goes on from LAMMPS's own setup instead.
    from wrapper.run.lammps import checkpoint
    from wrapper.run.resume import resume

    out = _copy(interrupted, tmp_path)
    step = json.loads((out / CHECKPOINT_JSON).read_text())["step"]
    counts = iter(range(10**6))
    monkeypatch.setattr(checkpoint, "_intact", lambda lmp: next(counts))
    record = resume(out, progress=False)
    assert record["status"] == "ok" and record["resumed_from"] == [{"step": step, "exact": False}]
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in uninterrupted[1].iterdir())
    ref = (uninterrupted[1] / "force.txt").read_text().splitlines()
    got = (out / "force.txt").read_text().splitlines()
    assert len(got) == len(ref)
    upto = next(k for k, line in enumerate(ref) if line.split()[0] == str(step))
    assert got[:upto + 1] == ref[:upto + 1]  # the samples before the checkpoint are the run's own
