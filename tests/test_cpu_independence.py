"""The same seed gives the same agglomerate on every CPU: particles.csv, bonds.csv and
summary.json do not depend on the SIMD extensions numpy's kernels use.

numpy picks its ``power``/``exp``/``log`` kernels by the CPU at import (AVX-512 code rounds
differently from the scalar C library); the generator computes those elementwise
functions through ``wrapper.microstructure.portable`` instead. Each case is generated in
subprocesses with numpy's dispatch as the CPU allows, with AVX-512 switched off and with
every extension above numpy's baseline switched off (``NPY_DISABLE_CPU_FEATURES``); all must
give the same bytes. On a CPU without AVX-512 the default and the baseline-only runs are
still compared.
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

import wrapper
from wrapper.microstructure import AgglomerateParameters, generate_agglomerate
from wrapper.microstructure.distributions import DiscreteSizes, LognormalSizes
from wrapper.microstructure.gradient import GradientModel
from wrapper.microstructure.io import bonds_csv, particles_csv
from wrapper.microstructure.model import MicrostructureModel, Region

try:  # numpy >= 2
    from numpy._core import _multiarray_umath as _umath
except ImportError:  # pragma: no cover - numpy 1.x
    from numpy.core import _multiarray_umath as _umath  # type: ignore[no-redef]

LOGNORMAL = LognormalSizes(median=0.25e-3, sigma=0.3, r_min=0.1e-3, r_max=0.6e-3)
R = 2e-3


def cases() -> dict:
    """Small agglomerates of every kind of model, with their seeds."""
    return {
        # the paper's model (two of the pins of test_general_model.py)
        "paper core-shell": (AgglomerateParameters(radius=2.5e-3, core_mixing=0.7), 1),
        "paper one size": (AgglomerateParameters(radius=2e-3, core_mixing=0.0), 2),
        # a general model: lognormal sizes (exp, and the size classes of neighbours.py)
        "lognormal": (MicrostructureModel(radius=R, regions=(Region(R, 0.55, LOGNORMAL),)), 1),
        "three regions": (MicrostructureModel(radius=2.5e-3, regions=(
            Region(1.2e-3, 0.55, DiscreteSizes((0.4e-3, 0.2e-3), (1.0, 0.0))),
            Region(1.8e-3, 0.55, DiscreteSizes((3e-4, 2e-4, 1e-4), (0.5, 0.3, 0.2))),
            Region(2.5e-3, 0.55, LOGNORMAL))), 3),
        # continuous gradients (thinning: power, cube, log and exp of arrays)
        "gradient discrete": (GradientModel.from_mapping({"radius": R, "gradient": {
            "stages": 2, "radii": [0.4e-3, 0.2e-3],
            "volume_fractions": {"at": [0.0, R], "values": [[1.0, 0.0], [0.0, 1.0]]},
            "density": {"at": [0.0, R], "values": [0.58, 0.50]}}}), 5),
        "gradient lognormal": (GradientModel.from_mapping({"radius": R, "gradient": {
            "sizes": {"kind": "lognormal", "sigma": 0.3, "r_min": 0.1e-3, "r_max": 0.45e-3},
            "median": {"at": [0.0, R], "values": [0.3e-3, 0.15e-3]},
            "density": {"step": 1e-3, "width": 0.4e-3, "inside": 0.58, "outside": 0.5}}}), 5),
    }


def _sha(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


def digests() -> dict:
    """What the child process reports: the active dispatch features and, per case, the
    digests of particles.csv, bonds.csv and the summary."""
    out = {}
    for name, (model, seed) in cases().items():
        agg = generate_agglomerate(model, seed)
        out[name] = {"particles.csv": _sha(particles_csv(agg)), "bonds.csv": _sha(bonds_csv(agg)),
                     "summary": _sha(json.dumps(agg.summary(), sort_keys=True, default=repr))}
    active = [f for f in _umath.__cpu_dispatch__ if _umath.__cpu_features__.get(f)]
    return {"active": active, "wrapper": wrapper.__file__, "digests": out}


def _variants() -> dict[str, list[str]]:
    """Which of numpy's dispatchable features each run switches off."""
    dispatch = list(_umath.__cpu_dispatch__)
    avx512 = [f for f in dispatch if "512" in f or f == "X86_V4"]
    variants: dict[str, list[str]] = {"default": []}
    if avx512:
        variants["no AVX-512"] = avx512
    if dispatch:
        variants["baseline only"] = dispatch
    return variants


def _env(disabled: list[str]) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("NPY_DISABLE_CPU_FEATURES", "NPY_ENABLE_CPU_FEATURES")}
    if disabled:
        env["NPY_DISABLE_CPU_FEATURES"] = " ".join(disabled)
    # the child imports the same wrapper package as this process
    root = str(Path(wrapper.__file__).resolve().parent.parent)
    env["PYTHONPATH"] = os.pathsep.join([root, *filter(None, [os.environ.get("PYTHONPATH")])])
    return env


def test_same_bytes_with_and_without_simd_extensions():
    variants = _variants()
    if len(variants) < 2:
        pytest.skip("numpy has no runtime-dispatched CPU features here")
    children = {name: subprocess.Popen([sys.executable, __file__], env=_env(off), stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True)
                for name, off in variants.items()}
    results = {}
    for name, child in children.items():
        stdout, stderr = child.communicate(timeout=300)
        assert child.returncode == 0, f"{name}: {stderr}"
        results[name] = json.loads(stdout.strip().splitlines()[-1])
        assert results[name]["wrapper"] == wrapper.__file__
        # the switch took effect (else the comparison would prove nothing)
        assert not set(variants[name]) & set(results[name]["active"]), (name, results[name]["active"])
    reference = results["default"]["digests"]
    assert set(reference) == set(cases())
    for name, result in results.items():
        for case, files in result["digests"].items():
            for file, digest in files.items():
                assert digest == reference[case][file], (
                    f"{case}: {file} differs between numpy's default kernels "
                    f"({', '.join(results['default']['active']) or 'baseline'}) and {name!r} "
                    f"({', '.join(result['active']) or 'baseline'})")


if __name__ == "__main__":  # the child process of the test above
    print(json.dumps(digests()))
