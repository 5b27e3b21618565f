"""The energy budget of a run: what the deck records in ``energy.txt``, and ``energy.csv``.

Every sample (the deck's ``sample_every``) a compression or impact deck prints the raw
terms of the budget to ``energy.txt`` (SI units, J), under a title line that names the
columns it wrote (``templates/compress.lmp.j2``, ``templates/impact.lmp.j2``):

``platen_work``            compression: the work the platens have done on the spheres so far
                           (``fix musen/wall``'s per-plane work, both planes; with LAMMPS's
                           granular walls the deck sums the upper platen's force on the
                           spheres times its velocity every step)
``target_work``            impact: the work of the target (a fixed plane: 0)
``gravity_potential``      impact with gravity: M g z of the centre of mass
``bond_elastic``           the intact bonds' stored elastic energy (``ebond``; MUSEN's bond
                           only: ``bpm/rotational`` tallies none)
``contact_elastic``        the contacts' elastic energy, sphere pairs and walls (MUSEN's
                           Hertz-Mindlin only)
``kinetic_translation``, ``kinetic_rotation``  the spheres' kinetic energy
``damping_normal``, ``damping_tangential``, ``sliding``, ``rolling``  the energy the
                           contacts (pairs and walls) dissipated so far by normal damping,
                           tangential damping, sliding and rolling resistance (MUSEN's
                           Hertz-Mindlin only)
``broken_bond_energy``     the elastic energy the broken bonds stored at the step each broke,
                           summed (MUSEN's bond: ``f_broken``, ``docs/plugin/bond_musen_elastic.md``)

``energy.csv`` (:data:`BUDGET_COLUMNS`; a compression has ``deformation`` [-] as its second
column, from force.txt at the same steps): one row per sample, [J] but ``time`` [s]:

``platen_work``            the energy put in: a compression's platen work; an impact's
                           initial kinetic energy (the first sample's, step 0) plus the
                           target's work and, with gravity, the work gravity did so far
``bond_elastic``, ``contact_elastic``, ``broken_bond_energy``  as recorded
``kinetic``                translation and rotation
``damping_normal``         as recorded
``damping_tangential_sliding``  tangential damping and sliding together
``rolling``                as recorded
``residual``               ``platen_work`` minus all the others

A term the model does not report is empty (NaN in :class:`EnergyBudget`); the residual is
then ``platen_work`` minus the terms that are known, so it holds the missing ones too
(profile ``granular``: the contacts' elastic energy and all dissipation; profile ``lammps``
also the bonds' energy). A folder without ``energy.txt`` (runs from before the budget,
MUSEN's own runs) has no budget: :func:`write_energy_csv` writes nothing and
:func:`read_energy_csv` returns None.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from wrapper.errors import DataError
from wrapper.fileio import fmt_all, write_text_atomic
from wrapper.run.outputs import _row, disk_full_hint, read_force_raw

ENERGY_RAW = "energy.txt"
ENERGY_CSV = "energy.csv"
ENERGY_PNG = "energy.png"

#: The raw terms a deck may print after ``step time`` (energy.txt's title names those it did).
RAW_TERMS = ("platen_work", "target_work", "gravity_potential", "bond_elastic", "contact_elastic",
             "kinetic_translation", "kinetic_rotation", "damping_normal", "damping_tangential", "sliding",
             "rolling", "broken_bond_energy")
#: The terms of the budget [J], in energy.csv's order: the input, then where it went.
STORED = ("bond_elastic", "contact_elastic", "kinetic")
DISSIPATED = ("damping_normal", "damping_tangential_sliding", "rolling")
TERMS = ("platen_work", *STORED, *DISSIPATED, "broken_bond_energy", "residual")
#: Where the input went (residual = platen_work - their sum).
SINKS = (*STORED, *DISSIPATED, "broken_bond_energy")
BUDGET_COLUMNS = ("time", *TERMS)
COMPRESSION_COLUMNS = ("time", "deformation", *TERMS)
TESTS = ("compression", "impact")


@dataclass(frozen=True)
class EnergyRaw:
    """energy.txt as recorded: the steps, times [s] and each recorded term [J] by name."""

    step: np.ndarray
    time: np.ndarray
    terms: dict[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.step)


@dataclass(frozen=True)
class EnergyBudget:
    """A run's energy budget, one entry per sample (time [s], the terms [J]; NaN where the
    model does not report a term; ``deformation`` [-] for a compression, else None)."""

    time: np.ndarray
    platen_work: np.ndarray
    bond_elastic: np.ndarray
    contact_elastic: np.ndarray
    kinetic: np.ndarray
    damping_normal: np.ndarray
    damping_tangential_sliding: np.ndarray
    rolling: np.ndarray
    broken_bond_energy: np.ndarray
    residual: np.ndarray
    deformation: np.ndarray | None = None
    step: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.time)

    @property
    def missing(self) -> tuple[str, ...]:
        """The terms the model does not report (all NaN)."""
        return tuple(name for name in SINKS if len(self) and np.all(np.isnan(getattr(self, name))))

    def at(self, k: int) -> dict[str, float | None]:
        """The terms at sample ``k`` [J] (None where not reported)."""
        values = {}
        for name in TERMS:
            v = float(getattr(self, name)[k])
            values[name] = None if math.isnan(v) else v
        return values

    def shares(self, k: int) -> dict[str, float | None]:
        """The terms at sample ``k`` as shares of the platen work there [-] (None where
        not reported, or where no work has been done)."""
        work = float(self.platen_work[k])
        out = {}
        for name in (*SINKS, "residual"):
            v = float(getattr(self, name)[k])
            out[name] = None if math.isnan(v) or not work > 0 else v / work
        return out


def _title(path: Path, text: str) -> tuple[str, ...]:
    """The column names of energy.txt's title line (``# step time ...``), checked."""
    for line in text.splitlines():
        if line.startswith("#"):
            names = tuple(line[1:].split())
            if names[:2] != ("step", "time") or len(names) < 3:
                raise DataError(f"{path}: the title must name the columns, starting with step time")
            unknown = [n for n in names[2:] if n not in RAW_TERMS]
            if unknown or len(set(names)) != len(names):
                raise DataError(f"{path}: unknown or repeated columns in the title: {' '.join(unknown) or names}")
            return names
        if line.strip():
            break
    raise DataError(f"{path}: no title line naming its columns")


def read_energy_raw(folder: Path) -> EnergyRaw | None:
    """energy.txt of ``folder`` (None where there is none), each step once (the last
    print: a chunked run may print a boundary step twice), in step order; a malformed or
    non-finite number, or a row of another length than the title, raises DataError."""
    path = Path(folder) / ENERGY_RAW
    if not path.is_file():
        return None
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise DataError(f"{path} is corrupt: not UTF-8 text") from None
    names = _title(path, text)
    rows = [_row(path, number, line.split(), names) for number, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.startswith("#")]
    if not rows:
        raise DataError(f"{path} holds no sample{disk_full_hint(folder)}")
    data = np.array(rows, dtype=float)
    step = data[:, 0].astype(np.int64)
    order = np.lexsort((np.arange(len(step)), step))
    keep = np.append(step[order][1:] != step[order][:-1], True)
    data = data[order][keep]
    return EnergyRaw(step=data[:, 0].astype(np.int64), time=data[:, 1],
                     terms={name: data[:, k] for k, name in enumerate(names) if k >= 2})


def energy_budget(raw: EnergyRaw, test: str = "compression", deformation: np.ndarray | None = None) -> EnergyBudget:
    """The budget of a run's recorded terms (module docstring); ``test``: ``compression``
    or ``impact`` (whose input is the first sample's kinetic energy: that sample must be
    step 0); ``deformation`` [-] at the same samples, for a compression."""
    if test not in TESTS:
        raise ValueError(f"test must be one of {', '.join(TESTS)}, got {test!r}")
    t = raw.terms
    n = len(raw)
    nan = np.full(n, np.nan)

    def term(name: str) -> np.ndarray:
        return t.get(name, nan)

    kinetic = t["kinetic_translation"] + t["kinetic_rotation"]
    if test == "compression":
        if "platen_work" not in t:
            raise DataError(f"{ENERGY_RAW}: a compression's budget needs platen_work")
        work = t["platen_work"]
    else:
        if raw.step[0] != 0:
            raise DataError(f"{ENERGY_RAW}: an impact's budget starts from the kinetic energy at step 0, but the "
                            f"first sample is step {raw.step[0]}")
        work = kinetic[0] + t.get("target_work", np.zeros(n))
        if "gravity_potential" in t:
            work = work + (t["gravity_potential"][0] - t["gravity_potential"])
    tangential = term("damping_tangential") + term("sliding")
    sinks = dict(bond_elastic=term("bond_elastic"), contact_elastic=term("contact_elastic"), kinetic=kinetic,
                 damping_normal=term("damping_normal"), damping_tangential_sliding=tangential,
                 rolling=term("rolling"), broken_bond_energy=term("broken_bond_energy"))
    residual = work - np.nansum(np.stack(list(sinks.values())), axis=0)
    if deformation is not None and len(deformation) != n:
        raise DataError(f"{ENERGY_RAW}: {n} samples, but {len(deformation)} deformations")
    return EnergyBudget(time=raw.time, platen_work=work, residual=residual, deformation=deformation,
                        step=raw.step, **sinks)


def _deformation_at(raw: EnergyRaw, curve) -> np.ndarray:
    """The force curve's deformation at the energy samples' steps (both files are printed
    at the same steps), else DataError."""
    k = np.searchsorted(curve.step, raw.step)
    if np.any(k >= len(curve.step)) or not np.array_equal(curve.step[np.minimum(k, len(curve.step) - 1)], raw.step):
        raise DataError(f"{ENERGY_RAW} and the force curve were not sampled at the same steps")
    return curve.deformation[k]


def _within(raw: EnergyRaw, last_step: int) -> EnergyRaw:
    """``raw`` up to ``last_step`` (the force curve's last: a run cut off between its two
    prints of a step may have the energy's and not the force's)."""
    keep = raw.step <= last_step
    if keep.all():
        return raw
    return EnergyRaw(step=raw.step[keep], time=raw.time[keep], terms={k: v[keep] for k, v in raw.terms.items()})


def write_energy_csv(folder: Path, test: str = "compression", curve=None) -> EnergyBudget | None:
    """energy.txt of ``folder`` -> energy.csv (atomically); None, and nothing written,
    where there is no energy.txt. ``curve``: the compression's force curve
    (:class:`~wrapper.run.outputs.ForceCurve`, for the deformation column; read from
    force.txt where not given)."""
    folder = Path(folder)
    raw = read_energy_raw(folder)
    if raw is None:
        return None
    deformation = None
    if test == "compression":
        if curve is None:
            curve = read_force_raw(folder)
        raw = _within(raw, int(curve.step[-1]))
        deformation = _deformation_at(raw, curve)
    budget = energy_budget(raw, test, deformation)
    columns = COMPRESSION_COLUMNS if test == "compression" else BUDGET_COLUMNS
    # column by column (a NaN, a term the model does not report, is left empty)
    texts = [["" if t == "nan" else t for t in fmt_all(getattr(budget, name))] for name in columns]
    lines = [",".join(columns)] + [",".join(row) for row in zip(*texts)]
    write_text_atomic(folder / ENERGY_CSV, "\n".join(lines) + "\n")
    return budget


def read_energy_csv(folder: Path) -> EnergyBudget | None:
    """energy.csv of ``folder`` (None where there is none: a run from before the budget),
    checked: the header COMPRESSION_COLUMNS or BUDGET_COLUMNS, every field a finite number
    or empty (a term the model does not report; time and platen_work are always given),
    else :class:`~wrapper.errors.DataError` naming the line."""
    path = Path(folder) / ENERGY_CSV
    if not path.is_file():
        return None
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except UnicodeDecodeError:
        raise DataError(f"{path} is corrupt: not UTF-8 text") from None
    header = tuple(c.strip() for c in lines[0].split(",")) if lines else ()
    if header not in (COMPRESSION_COLUMNS, BUDGET_COLUMNS):
        raise DataError(f"{path}: header must be {','.join(COMPRESSION_COLUMNS)} (a compression) or "
                        f"{','.join(BUDGET_COLUMNS)} (an impact)")
    required = {"time", "deformation", "platen_work", "kinetic", "residual"}
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        if not line.strip():
            continue
        parts = [p.strip() for p in line.split(",")]
        if len(parts) != len(header):
            raise DataError(f"{path}: line {number} has {len(parts)} fields, expected {len(header)}")
        row = []
        for name, text in zip(header, parts):
            if not text:
                if name in required:
                    raise DataError(f"{path}: line {number}: {name} is empty")
                row.append(math.nan)
                continue
            try:
                value = float(text)
            except ValueError:
                raise DataError(f"{path}: line {number}: {name} is not a number: {text!r}") from None
            if not math.isfinite(value):
                raise DataError(f"{path}: line {number} holds a non-finite number: {name} = {text}")
            row.append(value)
        rows.append(row)
    if not rows:
        raise DataError(f"{path} holds no sample (only its header)")
    data = np.array(rows, dtype=float)
    columns = {name: data[:, k] for k, name in enumerate(header)}
    return EnergyBudget(**{name: columns[name] for name in BUDGET_COLUMNS}, deformation=columns.get("deformation"))
