r"""Elementary functions with fixed algorithms: the same bits on every x86-64 machine.

Why not numpy's or the C library's functions
--------------------------------------------
numpy picks its ``exp``, ``log``, ``log1p``, ``expm1``, ``sin``, ``cos`` and ``power`` loops at
run time from the CPU's SIMD features (its own AVX-512F code and Intel's SVML on AVX-512
machines, the C library's elsewhere), and the C library picks FMA or SSE2 variants; each
rounds a few results differently in the last bit. The event-driven packing is chaotic: one
ulp in one drawn radius or velocity grows into another packing, other pores and another k.
So every input of the packing, the pores and the solver that needs one of these functions
takes it from here.

How
---
Only correctly rounded IEEE operations (``+ - * /``, ``sqrt``, exact scaling by powers of
two with ``frexp``/``ldexp``) in a fixed order, compiled by numba without fast-math (so LLVM
neither reorders nor contracts them into FMAs, on any target):

* ``exp``: :math:`x = k \ln 2 + r`, :math:`|r| \le \ln 2 / 2` (Cody--Waite: :math:`\ln 2`
  in two parts, the first with 32 trailing zero bits so that :math:`k \ln 2_{hi}` is exact),
  :math:`e^r - 1` by its Taylor series to :math:`r^{13}` (truncation :math:`< 10^{-17}`),
  then :math:`2^k (1 + (e^r - 1))`.
* ``log``: :math:`x = 2^e m`, :math:`m \in [\sqrt{1/2}, \sqrt 2)`, :math:`f = m - 1`,
  :math:`s = f / (2 + f)`, :math:`\ln(1 + f) = 2\,\mathrm{artanh}\,s = f - s (f - R)` with
  :math:`R = 2 \sum_{j \ge 1} s^{2j} / (2j + 1)` to :math:`s^{22}` (:math:`|s| < 0.172`),
  plus :math:`e \ln 2` in two parts (as fdlibm's ``e_log.c``).
* ``log1p``: :math:`u = 1 + x`; :math:`\ln(u) \cdot x / (u - 1)` (Goldberg's correction of
  the rounding of :math:`u`; exact :math:`x` where :math:`u = 1`).
* ``expm1``: the Taylor series to :math:`x^{21}` for :math:`|x| < 1`, else
  :math:`e^x - 1`.
* ``sin``/``cos``: :math:`x = k \pi/2 + r` with :math:`\pi/2` in three parts (the first two
  with 33 significant bits, exact products for :math:`|k| < 2^{20}`), Taylor series of sin to
  :math:`r^{19}` and cos to :math:`r^{20}` on :math:`|r| \le \pi/4`, the quadrant from
  :math:`k \bmod 4`. Accurate for :math:`|x| < 10^5`; beyond, still deterministic but with
  an absolute error growing like :math:`|x| \cdot 10^{-22}`.
* ``cos_sin_scalar`` (both at once, for loops over many arguments: the texture field): the
  same reduction, Taylor series of sin to :math:`r^{15}` and cos to :math:`r^{16}` (truncation
  :math:`< 10^{-16}`) in Horner form with the coefficients rounded once to doubles (no
  divisions) and the quadrant chosen without branches, so that numba vectorises a loop of
  them (each lane does the same IEEE operations: the same bits with any vector width).
* ``cbrt``: :math:`y_0 = \exp(\ln|x| / 3)`, then two Newton steps
  :math:`y \leftarrow (2y + x / y^2) / 3`.

The results are within 3 ulp of the correctly rounded values (tests compare against the C
library over wide ranges) and their bits are pinned by a golden hash (tests).

References
----------
W. J. Cody and W. Waite, *Software Manual for the Elementary Functions*, Prentice-Hall, 1980;
Sun Microsystems, fdlibm 5.3 (``e_exp.c``, ``e_log.c``, ``k_rem_pio2.c``); D. Goldberg,
"What every computer scientist should know about floating-point arithmetic", ACM Computing
Surveys 23 (1991), theorem 4.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_LN2_HI = 6.93147180369123816490e-01  # 32 trailing zero bits: k * _LN2_HI is exact
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_EXP_MAX = 709.782712893384
_EXP_MIN = -745.1332191019412
_SQRT_HALF = 0.7071067811865476
_PIO2_1 = 1.5707963267341256  # pi/2 = _PIO2_1 + _PIO2_2 + _PIO2_3 (33, 33, 53 bits)
_PIO2_2 = 6.077100506303966e-11
_PIO2_3 = 2.0222662487959506e-21
_TWO_OVER_PI = 0.6366197723675814


@njit(cache=True)
def exp_scalar(x: float) -> float:
    if x != x:
        return x
    if x > _EXP_MAX:
        return math.inf
    if x < _EXP_MIN:
        return 0.0
    k = math.floor(x * _INV_LN2 + 0.5)
    r = (x - k * _LN2_HI) - k * _LN2_LO
    return math.ldexp(1.0 + r * _exp_tail(r), int(k))


@njit(cache=True)
def _exp_tail(r: float) -> float:
    """``(e^r - 1) / r`` by Horner on the Taylor series to ``r^13``: 1 + r/2 (1 + r/3 (...))."""
    t = 1.0
    for j in range(14, 1, -1):
        t = 1.0 + t * r / j
    return t


@njit(cache=True)
def log_scalar(x: float) -> float:
    if x != x or x == math.inf:
        return x
    if x < 0.0:
        return math.nan
    if x == 0.0:
        return -math.inf
    m, e = math.frexp(x)  # x = m 2^e, m in [0.5, 1), exact (subnormals too)
    if m < _SQRT_HALF:
        m *= 2.0
        e -= 1
    f = m - 1.0  # exact (Sterbenz)
    s = f / (2.0 + f)
    s2 = s * s
    r = 0.0
    for j in range(11, 0, -1):  # R = 2 sum_j s^(2j) / (2j + 1)
        r = s2 * (2.0 / (2 * j + 1) + r)
    return e * _LN2_HI + ((f - s * (f - r)) + e * _LN2_LO)


@njit(cache=True)
def log1p_scalar(x: float) -> float:
    if x != x or x == math.inf:
        return x
    u = 1.0 + x
    if u == 1.0:
        return x
    if u <= 0.0:
        return -math.inf if u == 0.0 and x == -1.0 else (math.nan if x < -1.0 else -math.inf)
    return log_scalar(u) * (x / (u - 1.0))


@njit(cache=True)
def expm1_scalar(x: float) -> float:
    if x != x:
        return x
    if abs(x) < 1.0:
        t = 1.0
        for j in range(21, 1, -1):
            t = 1.0 + t * x / j
        return x * t
    if x < -40.0:
        return -1.0
    return exp_scalar(x) - 1.0


@njit(cache=True)
def _sin_poly(r: float) -> float:
    r2 = r * r
    t = 1.0
    for j in range(19, 2, -2):  # sin r = r (1 - r^2/(2 3) (1 - r^2/(4 5) (...)))
        t = 1.0 - t * r2 / (j * (j - 1))
    return r * t


@njit(cache=True)
def _cos_poly(r: float) -> float:
    r2 = r * r
    t = 1.0
    for j in range(20, 1, -2):  # cos r = 1 - r^2/(1 2) (1 - r^2/(3 4) (...))
        t = 1.0 - t * r2 / (j * (j - 1))
    return t


@njit(cache=True)
def _quadrant(x: float) -> tuple[int, float]:
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    return int(k) & 3, r


@njit(cache=True)
def sin_scalar(x: float) -> float:
    if x != x or abs(x) == math.inf:
        return math.nan
    q, r = _quadrant(x)
    if q == 0:
        return _sin_poly(r)
    if q == 1:
        return _cos_poly(r)
    if q == 2:
        return -_sin_poly(r)
    return -_cos_poly(r)


@njit(cache=True)
def cos_scalar(x: float) -> float:
    if x != x or abs(x) == math.inf:
        return math.nan
    q, r = _quadrant(x)
    if q == 0:
        return _cos_poly(r)
    if q == 1:
        return -_sin_poly(r)
    if q == 2:
        return -_cos_poly(r)
    return _sin_poly(r)


#: Taylor coefficients (-1)^j / (2j + 1)! of sin and (-1)^j / (2j)! of cos, rounded to doubles.
_S1, _S3, _S5, _S7, _S9, _S11, _S13, _S15 = [
    (-1.0) ** j / math.factorial(2 * j + 1) for j in range(8)
]
_C0, _C2, _C4, _C6, _C8, _C10, _C12, _C14, _C16 = [
    (-1.0) ** j / math.factorial(2 * j) for j in range(9)
]


@njit(cache=True, nogil=True, inline="always")
def cos_sin_scalar(x: float) -> tuple[float, float]:
    """``(cos x, sin x)`` for finite ``|x| < 1e5`` (no checks: see the module docstring)."""
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    r2 = r * r
    s = r * (
        _S1
        + r2 * (_S3 + r2 * (_S5 + r2 * (_S7 + r2 * (_S9 + r2 * (_S11 + r2 * (_S13 + r2 * _S15))))))
    )
    c = _C0 + r2 * (
        _C2
        + r2 * (_C4 + r2 * (_C6 + r2 * (_C8 + r2 * (_C10 + r2 * (_C12 + r2 * (_C14 + r2 * _C16))))))
    )
    q = int(k) & 3
    odd = (q & 1) == 1
    cx = s if odd else c  # cos x: c, -s, -c, s in quadrants 0..3
    sx = c if odd else s  # sin x: s, c, -s, -c
    cx = -cx if (q == 1 or q == 2) else cx
    sx = -sx if q >= 2 else sx
    return cx, sx


@njit(cache=True)
def cbrt_scalar(x: float) -> float:
    if x != x or x == 0.0 or abs(x) == math.inf:
        return x
    a = abs(x)
    y = exp_scalar(log_scalar(a) / 3.0)
    for _ in range(2):
        y = (2.0 * y + a / (y * y)) / 3.0
    return y if x > 0.0 else -y


@njit(cache=True)
def _apply(kind: int, x: np.ndarray) -> np.ndarray:
    """One of the scalar kernels over a flat float64 array (one dispatcher, loaded lazily)."""
    out = np.empty_like(x)
    for i in range(x.shape[0]):
        v = x[i]
        if kind == 0:
            out[i] = exp_scalar(v)
        elif kind == 1:
            out[i] = log_scalar(v)
        elif kind == 2:
            out[i] = log1p_scalar(v)
        elif kind == 3:
            out[i] = expm1_scalar(v)
        elif kind == 4:
            out[i] = sin_scalar(v)
        elif kind == 5:
            out[i] = cos_scalar(v)
        else:
            out[i] = cbrt_scalar(v)
    return out


def _elementwise(kind: int, x):
    """``x`` (a float or an array of any shape) through kernel ``kind``: an array of the same
    shape, or a float for a scalar."""
    a = np.asarray(x, dtype=np.float64)
    out = _apply(kind, np.ascontiguousarray(a).reshape(-1)).reshape(a.shape)
    return float(out) if out.ndim == 0 else out


def exp(x):
    """:math:`e^x`, elementwise (float or array)."""
    return _elementwise(0, x)


def log(x):
    r""":math:`\ln x`, elementwise (nan below 0, -inf at 0)."""
    return _elementwise(1, x)


def log1p(x):
    r""":math:`\ln(1 + x)`, elementwise, accurate for small ``x``."""
    return _elementwise(2, x)


def expm1(x):
    """:math:`e^x - 1`, elementwise, accurate for small ``x``."""
    return _elementwise(3, x)


def sin(x):
    r""":math:`\sin x`, elementwise."""
    return _elementwise(4, x)


def cos(x):
    r""":math:`\cos x`, elementwise."""
    return _elementwise(5, x)


def cbrt(x):
    """:math:`x^{1/3}` (real, odd), elementwise."""
    return _elementwise(6, x)


def geomspace(start: float, stop: float, num: int) -> np.ndarray:
    """``num`` points from ``start`` to ``stop`` (both > 0, both kept exactly), equally spaced in
    ``log``: :func:`numpy.geomspace` with this module's ``exp``/``log``."""
    t = exp(np.linspace(log_scalar(start), log_scalar(stop), num))
    t[0], t[-1] = start, stop
    return t


def power_int(x, k: int):
    """:math:`x^k` for an integer ``k >= 0`` by repeated products, for arrays or floats."""
    out = np.ones_like(x) if isinstance(x, np.ndarray) else 1.0
    for _ in range(int(k)):
        out = out * x
    return out


def standard_normal(rng: np.random.Generator, shape) -> np.ndarray:
    r"""Standard normal draws of ``shape`` by Box--Muller on ``rng.random`` uniforms:
    :math:`\sqrt{-2 \ln u_1}\,(\cos 2\pi u_2, \sin 2\pi u_2)` (this module's functions;
    ``Generator.standard_normal``'s rare-path ``exp``/``log1p`` come from the C library)."""
    size = int(np.prod(shape))
    m = (size + 1) // 2
    u = rng.random((2, m))
    r = np.sqrt(-2.0 * log(1.0 - u[0]))  # 1 - u in (0, 1]: no log(0)
    t = 2.0 * np.pi * u[1]
    return np.concatenate([r * cos(t), r * sin(t)])[:size].reshape(shape)
