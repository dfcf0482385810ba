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

What they cost per control period is in ``trisphere bench --json`` (the loop against bare
``mj_step``).
"""

from __future__ import annotations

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


def tanh(x: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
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
