"""The network's arithmetic, the same bits on every CPU.

numpy chooses its SIMD kernels when it is imported, by what the CPU offers: ``np.tanh``
under AVX2 and FMA gives other last bits than its baseline kernel (23 % of values differ, by
up to 3 ulp), and a matrix product goes to OpenBLAS, whose kernels (picked by CPU as well)
sum in other orders and with or without fused multiply-adds. A closed loop with contacts
amplifies such a last bit into another trajectory within seconds, so two machines running
the same seeded trial would disagree.

The two operations the controller repeats every period are therefore built here from
additions, multiplications, divisions and exact scalings only, which IEEE 754 rounds the same
on every CPU and in every SIMD width, one elementwise ufunc at a time (numpy never fuses
them):

* :func:`tanh`: range reduction by ``ln 2`` (Cody and Waite's split constant), a degree-13
  Taylor polynomial of ``expm1`` on ``|r| <= ln(2)/2`` and ``tanh(x) = e / (e + 2)`` with
  ``e = expm1(2|x|)``; within 4 ulp of the C library's ``tanh`` (numpy's is within 3);
* :func:`weighted_sums`: ``sum_j w_ij o_j`` as products summed one source at a time, in the
  sources' order, by a reduction over a non-contiguous axis, which numpy carries out as
  elementwise additions of whole rows.

and :func:`layer`, one synchronous update of a network (or a batch of them) from the two.

:func:`tanh` and :func:`layer` are compiled by numba (``nogil``: the batch engine's physics
threads run beside them) from the same operations in the same order as their numpy
references (``reference_tanh``; ``reference_layer``, which sums with :func:`weighted_sums`),
with which they agree bit for bit
(``tests/robot/test_cpu_independence.py``; numba never contracts a multiplication and an
addition into a fused one unless asked to, and compiling for another CPU changes no bit,
``scripts/cpu_emulation.py``). One call replaces the reference's few dozen ufunc calls, whose
cost for a few dozen neurons is the call; without numba the references do the work.
What they cost per control period is in ``trisphere bench --json`` (the loop against bare
``mj_step``).
"""

from __future__ import annotations

import math
import threading
from types import SimpleNamespace
from typing import Any

import numpy as np

_LN2_HI = 6.93147180369123816490e-01  # ln 2 to 32 bits: k * _LN2_HI is exact for |k| < 2**20
_LN2_LO = 1.90821492927058770002e-10  # ln 2 - _LN2_HI
_INV_LN2 = 1.44269504088896338700e00
# 1/n! for n = 13..2: Horner's scheme for expm1(r) = r (1 + r (1/2! + r (1/3! + ...))).
_COEFFS = tuple(1.0 / float(np.prod(np.arange(1, n + 1, dtype=float))) for n in range(13, 1, -1))
_SATURATE = 19.1
"""Above this |x|, tanh(x) rounds to +-1 in double precision (1 - tanh(19.1) < 2**-54)."""
# The same constants as 0-d arrays: a ufunc takes one without converting a Python float.
_C_SATURATE, _C_TWO, _C_ONE = np.array(_SATURATE), np.array(2.0), np.array(1.0)
_C_INV_LN2, _C_LN2_HI, _C_LN2_LO = np.array(_INV_LN2), np.array(_LN2_HI), np.array(_LN2_LO)
_C_COEFFS = tuple(np.array(c) for c in _COEFFS)


def reference_tanh(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """Hyperbolic tangent of ``x`` (any shape), the same bits on every CPU; NaN stays NaN.

    ``out`` (same shape, float64) receives the result, as for a ufunc; it may be ``x``.
    The constants are 0-d arrays and every step writes in place: for the few dozen neurons
    of one network a ufunc's cost is its call, which a Python float operand makes larger.
    """
    x = np.asarray(x, dtype=np.float64)
    y = np.abs(x)
    np.fmin(y, _C_SATURATE, out=y)  # fmin: a NaN becomes 19.1 here and NaN again below
    np.multiply(y, _C_TWO, out=y)
    k = np.multiply(y, _C_INV_LN2)
    np.rint(k, out=k)
    r = np.multiply(k, _C_LN2_HI)
    np.subtract(y, r, out=r)
    np.multiply(k, _C_LN2_LO, out=y)
    np.subtract(r, y, out=r)
    # Horner's scheme from the highest coefficient: c13 r + c12, times r, + c11, ...
    p: np.ndarray = np.multiply(r, _C_COEFFS[0])
    for c in _C_COEFFS[1:]:
        np.add(p, c, out=p)
        np.multiply(p, r, out=p)
    np.add(p, _C_ONE, out=p)
    np.multiply(p, r, out=p)  # expm1(r)
    ki = k.astype(np.int64)
    # expm1(y) = 2**k expm1(r) + (2**k - 1), both terms exact scalings or exact integers.
    np.ldexp(p, ki, out=p)
    np.ldexp(_C_ONE, ki, out=y)
    np.subtract(y, _C_ONE, out=y)
    np.add(p, y, out=p)  # e = expm1(2|x|)
    np.add(p, _C_TWO, out=y)
    np.divide(p, y, out=p)
    np.copysign(p, x, out=p)
    nan = np.isnan(x)
    if nan.any():
        p[nan] = np.nan
    if out is None:
        return p
    out[...] = p
    return out


def weighted_sums(
    weights_t: np.ndarray,
    o: np.ndarray,
    out: np.ndarray | None = None,
    products: np.ndarray | None = None,
) -> np.ndarray:
    """``sum_j w_ij o_j`` for every neuron ``i``, summed in the order of the sources ``j``.

    Args:
        weights_t: the weights transposed, ``(sources, neurons)`` for one network or
            ``(batch, sources, neurons)`` for a batch (C-contiguous).
        o: the sources' outputs, ``(sources,)`` or ``(batch, sources)``.
        out: ``(neurons,)`` or ``(batch, neurons)``, receives the sums.
        products: scratch of ``weights_t``'s shape for the products (a network that steps
            every control period keeps one rather than allocate it each time).

    Returns:
        ``(neurons,)`` or ``(batch, neurons)``; a batch row equals the single network's sums
        bit for bit.
    """
    products = np.multiply(weights_t, o[..., :, None], out=products)
    return np.add.reduce(products, axis=-2, out=out)


def reference_layer(
    weights_t: np.ndarray, o: np.ndarray, bias: np.ndarray, tanh_mask: np.ndarray, n_in: int
) -> None:
    """One synchronous update in place: ``o[..., n_in:] = f(sum_j w_ij o_j + b_i)``, ``f``
    :func:`tanh` where ``tanh_mask`` is set and the identity elsewhere.

    ``weights_t``: ``(sources, neurons)``, or ``(batch, sources, neurons)`` for a batch of
    other networks; ``o``: ``(sources,)`` or ``(batch, sources)``; ``bias``: ``(neurons,)`` or
    ``(batch, neurons)``; ``tanh_mask``: ``(neurons,)`` booleans.
    """
    a = weighted_sums(weights_t, o)
    a += bias
    if tanh_mask.all():
        reference_tanh(a, out=a)
    else:
        a[..., tanh_mask] = reference_tanh(a[..., tanh_mask])
    o[..., n_in:] = a


# ------------------------------------------------------------------ the compiled kernels
# The references' operations, one element at a time, in their order.
_COEFF_ARRAY = np.array(_COEFFS)


def _tanh_one(x: float) -> float:
    if math.isnan(x):
        return math.nan
    y = min(abs(x), _SATURATE) * 2.0
    k = np.rint(y * _INV_LN2)
    r = y - k * _LN2_HI
    r = r - k * _LN2_LO
    p = r * _COEFF_ARRAY[0]
    for i in range(1, _COEFF_ARRAY.shape[0]):
        p = (p + _COEFF_ARRAY[i]) * r
    p = (p + 1.0) * r
    ki = int(k)
    e = math.ldexp(p, ki) + (math.ldexp(1.0, ki) - 1.0)
    return math.copysign(e / (e + 2.0), x)


def _tanh_into(x: np.ndarray, out: np.ndarray) -> None:
    for i in range(x.shape[0]):
        out[i] = _tanh_one(x[i])


def _sum_into(w: np.ndarray, o: np.ndarray, out: np.ndarray) -> None:
    """``out[i] = sum_j w[j, i] o[j]``, the products rounded, then added from ``j = 0``."""
    for i in range(w.shape[1]):
        s = w[0, i] * o[0]
        for j in range(1, w.shape[0]):
            s = s + w[j, i] * o[j]
        out[i] = s


def _layer_one(
    w: np.ndarray, o: np.ndarray, bias: np.ndarray, tanh_mask: np.ndarray, n_in: int
) -> None:
    """One network (see :func:`reference_layer`): every sum before any output changes."""
    n = w.shape[1]
    a = np.empty(n)
    _sum_into(w, o, a)
    for i in range(n):
        v = a[i] + bias[i]
        o[n_in + i] = _tanh_one(v) if tanh_mask[i] else v


def _layer_into(
    w: np.ndarray, o: np.ndarray, bias: np.ndarray, tanh_mask: np.ndarray, n_in: int
) -> None:
    """A batch: ``w`` ``(1 or batch, sources, neurons)``, ``o`` ``(batch, sources)``, ``bias``
    ``(batch, neurons)``."""
    for b in range(o.shape[0]):
        _layer_one(w[0] if w.shape[0] == 1 else w[b], o[b], bias[b], tanh_mask, n_in)


_kernels: Any = None  # the compiled kernels (a namespace), False without numba
_kernels_lock = threading.Lock()


def _compiled() -> Any:
    """The compiled kernels, built on first use (a :class:`neuro.Controller` asks for them
    when it is made): importing numba and starting its compiler
    take about 1.5 s, which a process that never updates a network does not pay (the
    kernels themselves come from numba's cache in ``__pycache__`` after the first run)."""
    global _kernels, _tanh_one, _sum_into
    if _kernels is not None:
        return _kernels
    with _kernels_lock:
        if _kernels is None:
            try:
                import numba
            except ImportError:  # pragma: no cover - a dependency; the references still work
                _kernels = False
                return _kernels
            jit = numba.njit(cache=True, nogil=True, error_model="numpy")
            # The callees first: the kernels that call them are typed against these.
            _tanh_one, _sum_into = jit(_tanh_one), jit(_sum_into)
            one = jit(_layer_one)
            globals()["_layer_one"] = one
            from numba import types as t

            # One network's update is compiled (or loaded from the cache) here, not in a
            # first period that a clock may time (a batch's and tanh's types vary: on use).
            f1, f2 = t.float64[::1], t.float64[:, ::1]
            one.compile((f2, f1, f1, t.boolean[::1], t.int64))
            _kernels = SimpleNamespace(
                tanh_into=jit(_tanh_into),
                layer_one=one,
                layer_into=jit(_layer_into),
            )
    return _kernels


def compiled() -> bool:
    """Whether :func:`tanh` and :func:`layer` run compiled kernels
    (numba is installed); the first call loads them (one network's update compiled)."""
    return bool(_compiled())


def _as_batch(a: np.ndarray, ndim: int) -> np.ndarray:
    return a.reshape((1, *a.shape)) if a.ndim == ndim else a


def tanh(x: Any, out: np.ndarray | None = None) -> np.ndarray:
    """Hyperbolic tangent of ``x`` (any shape), the same bits on every CPU; NaN stays NaN.

    ``out`` (same shape, float64) receives the result, as for a ufunc; it may be ``x``.
    """
    kernels = _kernels or _compiled()
    if not kernels:
        return reference_tanh(x, out)
    x = np.ascontiguousarray(x, dtype=np.float64)
    target = out if out is not None and out.flags.c_contiguous else np.empty_like(x)
    kernels.tanh_into(x.reshape(-1), target.reshape(-1))
    if out is not None and target is not out:
        out[...] = target
        return out
    return target


def layer(
    weights_t: np.ndarray, o: np.ndarray, bias: np.ndarray, tanh_mask: np.ndarray, n_in: int
) -> None:
    """One synchronous update of a network, or a batch, in place (see :func:`reference_layer`;
    ``o``, ``bias`` and ``weights_t`` C-contiguous float64 arrays, ``tanh_mask`` booleans)."""
    kernels = _kernels or _compiled()
    if not kernels:
        reference_layer(weights_t, o, bias, tanh_mask, n_in)
    elif o.ndim == 1:
        kernels.layer_one(weights_t, o, bias, tanh_mask, n_in)
    else:
        kernels.layer_into(
            _as_batch(weights_t, 2),
            o,
            np.broadcast_to(bias, o.shape[:1] + bias.shape[-1:]),
            tanh_mask,
            n_in,
        )
