"""Elementwise powers, exponentials and logarithms whose bits do not depend on numpy's
choice of SIMD kernels.

numpy picks the kernels of ``power``, ``exp`` and ``log`` (also ``cbrt``, ``log10``,
...) at import time by the CPU: with AVX-512 its own vector code (partly Intel's SVML)
runs, without it the C library's scalar functions. The two differ in the last bit for a
few percent of the inputs (``u ** (1 / 3)`` of uniform_in_shell: about 6 % of the
centres), so ``radii**3``, ``np.exp`` or ``x ** (1 / 3)`` on an array gave different
agglomerates for the same seed on CPUs with and without AVX-512, and a study on a
cluster of mixed nodes would have mixed two sets of agglomerates. Here every element
goes through Python's ``math`` module, that is the C library's scalar
``pow``/``exp``/``log``: exactly what numpy computes without AVX-512
(``NPY_DISABLE_CPU_FEATURES``), so agglomerates generated before keep their bytes
wherever numpy used the scalar kernels (the pins of tests/test_general_model.py).

What is left to numpy is exact in IEEE arithmetic (``+ - * /``, ``sqrt``, ``x**2``, which
numpy evaluates as ``square``, ``min``/``max``) or summed in an order that does not depend
on the SIMD width (``cumsum``, ``bincount``, the pairwise ``sum``, ``einsum`` over three
coordinates). tests/test_cpu_independence.py checks the whole generator.

One dependence on the CPU remains, in the C library itself: on x86-64, glibc picks an FMA
or an SSE2 build of ``pow``/``exp``/``log`` by the CPU (about 0.07 % of the results of
``pow`` and ``exp`` differ; neither build is correctly rounded everywhere). Every CPU
with AVX2 and FMA (Intel since Haswell, AMD since Excavator/Zen) gets the FMA build,
which made the pins; older CPUs (or another C library) may give other bits.

The arrays on the generator's path are the spheres' radii and centres (thousands of
elements, a few times per agglomerate), so the scalar loop costs milliseconds.
"""

from __future__ import annotations

import math
from itertools import repeat
from typing import Callable

import numpy as np

__all__ = ["cube", "exp", "log", "power"]


def _elementwise(scalar: Callable[..., float], vector: Callable[..., np.ndarray], x, *args: float):
    """``scalar`` (a ``math`` function) on every element of ``x``: an array of its shape, or
    ``np.float64`` for a scalar or 0-d array (as numpy returns them)."""
    if not isinstance(x, float):  # (np.float64 is a float)
        a = np.asarray(x, dtype=float)
        if a.ndim:
            return _array(scalar, vector, a, *args)
        x = float(a)
    # a scalar (the bisections of the profiles' target medians): no loop
    try:
        return np.float64(scalar(x, *args))
    except (ValueError, OverflowError):
        with np.errstate(all="ignore"):
            return np.float64(vector(x, *args))


def _array(scalar: Callable[..., float], vector: Callable[..., np.ndarray], a: np.ndarray, *args: float) -> np.ndarray:
    flat = a.ravel().tolist()
    try:
        values = map(scalar, flat, *(repeat(v) for v in args))
        out = np.fromiter(values, dtype=float, count=len(flat))
    except (ValueError, OverflowError):
        # math raises where numpy returns inf or nan (log(0), pow(0, -1), overflow):
        # numpy's special values (the same on every CPU) for those elements only.
        def safe(v: float, *rest: float) -> float:
            try:
                return scalar(v, *rest)
            except (ValueError, OverflowError):
                with np.errstate(all="ignore"):
                    return float(vector(v, *rest))

        out = np.fromiter(map(safe, flat, *(repeat(v) for v in args)), dtype=float, count=len(flat))
    return out.reshape(a.shape)


def power(x, y: float) -> np.ndarray:
    """``x ** y`` elementwise for a scalar exponent ``y`` (the C library's ``pow``)."""
    return _elementwise(math.pow, np.power, x, float(y))


def cube(x) -> np.ndarray:
    """``x ** 3`` elementwise, as ``pow(x, 3)`` rounds it (not ``x * x * x``, which rounds
    twice and gives other bits)."""
    return _elementwise(math.pow, np.power, x, 3.0)


def exp(x) -> np.ndarray:
    """``exp(x)`` elementwise (the C library's)."""
    return _elementwise(math.exp, np.exp, x)


def log(x) -> np.ndarray:
    """Natural logarithm elementwise (the C library's)."""
    return _elementwise(math.log, np.log, x)
