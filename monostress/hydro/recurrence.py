"""Twin-multipole recurrences for the far-field series of two equal spheres.

For equal spheres (size ratio lambda = 1) every resistance scalar is a power series in
``t = 2/s`` (``s = r/a``)::

    F(t) = sum_k a_k t^k,     a_k = f_k(1) / 4^k,

whose even and odd parts give the "11" and "12" scalars (``docs/hydro.md``, table H1). The
``f_k`` follow from the recurrences of Jeffrey & Onishi (1984, J. Fluid Mech. 139, 261;
X^A eqs 3.9-3.11, Y^A eqs 4.6-4.9, X^C/Y^C section 6-7) and Jeffrey (1992, Phys. Fluids A 4, 16;
X^M, Y^M, Z^M eqs 58, 73-76), in the form transcribed by Townsend (2023, Phys. Fluids 35,
127126, eqs 9, 21, 29) and stated in full in ``docs/physics.md`` section 5:

    f_k(lambda) = 2^k sum_q P_{n0, k-q, q} lambda^q          (times a family factor).

The coefficients ``P_npq`` grow like ``2^(p+q)``; the kernels below carry the scaled values
``P^_npq = P_npq / 2^(p+q)`` so that orders of several hundred neither overflow nor lose
precision, and at lambda = 1 the series coefficient is simply ``a_k = factor * sum_q
P^_{n0,k-q,q}``.

``exact_coefficients`` is a slow, obviously-correct twin in rational arithmetic (from the
unscaled recurrences as printed) used by the tests; ``coefficients`` is the numba kernel used by
``scripts/generate_hydro_coefficients.py`` to produce the shipped data file.
"""

from __future__ import annotations

from fractions import Fraction
from math import comb

import numba
import numpy as np

from .. import _kernel_cache

_kernel_cache.install()   # compiled kernels are reused only while every kernel module is unchanged

#: The eleven families, in the order of the shipped data file.
FAMILIES = ("XA", "YA", "YB", "XC", "YC", "XG", "YG", "YH", "XM", "YM", "ZM")

# (recurrence kind, starting index n0 of the delta, which array is read off, read index n,
#  family factor). Townsend (2023) eqs 9, 21, 29 / docs/physics.md section 5.2 (read-out table).
_READOUT = {
    "XA": ("X", 1, "P", 1, Fraction(1)),
    "XG": ("X", 1, "P", 2, Fraction(3, 4)),
    "XM": ("X", 2, "P", 2, Fraction(1)),
    "YA": ("Y", 1, "P", 1, Fraction(1)),
    "YB": ("Y", 1, "Q", 1, Fraction(2)),
    "YG": ("Y", 1, "P", 2, Fraction(3, 4)),
    "YC": ("YQ", 1, "Q", 1, Fraction(1)),
    "YH": ("YQ", 1, "P", 2, Fraction(-3, 8)),
    "YM": ("Y", 2, "P", 2, Fraction(1)),
    "ZM": ("Z", 2, "P", 2, Fraction(1)),
    "XC": ("C", 1, "Q", 1, Fraction(1)),
}
_KIND_CODE = {"X": 0, "Y": 1, "YQ": 1, "Z": 2, "C": 3}


# --------------------------------------------------------------------------------------------
# Fast scaled kernel (float64)
# --------------------------------------------------------------------------------------------
@numba.njit(cache=True)
def _binom_scaled(kmax):
    """B[m, j] = C(m, j) / 2^m for 0 <= j <= m <= kmax + 3 (Pascal's rule, no overflow)."""
    m_max = kmax + 4
    b = np.zeros((m_max + 1, m_max + 1))
    b[0, 0] = 1.0
    for m in range(1, m_max + 1):
        b[m, 0] = 0.5 * b[m - 1, 0]
        for j in range(1, m + 1):
            b[m, j] = 0.5 * (b[m - 1, j - 1] + b[m - 1, j])
    return b


@numba.njit(cache=True)
def _run_scaled(kind, start_p, start_q, n0, kmax):
    """Scaled twin-multipole recurrence up to level p + q = kmax.

    kind: 0 = X family (J&O 3.9-3.11), 1 = Y family (J&O 4.6-4.9), 2 = Z^M (Jeffrey 1992
    73-76), 3 = X^C (J&O section 6). start_p/start_q: whether P (and V) or Q start at
    delta_{n n0}. Returns scaled arrays P, Q, V indexed [n, p, q].
    """
    dim = kmax + 3
    P = np.zeros((dim, dim, dim))
    Q = np.zeros((dim, dim, dim))
    V = np.zeros((dim, dim, dim))
    if start_p:
        P[n0, 0, 0] = 1.0
        V[n0, 0, 0] = 1.0
    if start_q:
        Q[n0, 0, 0] = 1.0
    bs = _binom_scaled(kmax)
    # binomial offset: C(n+s, n), C(n+s, n+1), C(n+s, n+2), C(n+s, n)
    if kind == 0 or kind == 3:
        off = 0
        s_lo = 1
    elif kind == 1:
        off = 1
        s_lo = 1
    else:
        off = 2
        s_lo = 2
    for level in range(1, kmax + 1):
        # entries at this level are only ever read with n <= kmax - level + 2
        for q in range(0, level + 1):
            p = level - q
            n_hi = min(p + 1, kmax - level + 2)
            for n in range(1, n_hi + 1):
                fn = float(n)
                sp = 0.0
                sq = 0.0
                sv = 0.0
                for s in range(s_lo, q + 1):
                    fs = float(s)
                    c = bs[n + s, n + off]  # C(n+s, n+off) / 2^(n+s)
                    if c == 0.0:
                        continue
                    i1 = p - n + 1  # index p-n+1
                    i0 = p - n  # index p-n
                    im = p - n - 1  # index p-n-1
                    # the three families share one shape with their own coefficients (Townsend
                    # 2023 eqs 9, 21, 29; docs/physics.md section 5): written out per family on
                    # purpose, so that numba folds each family's constants
                    if kind == 0:
                        t = 0.0
                        if i1 >= 0:
                            t += 2.0 * (fn * (2 * fn + 1) * (2 * fn * fs - fn - fs + 2)
                                        / (2 * (fn + 1) * (2 * fs - 1) * (fn + fs))) * P[s, q - s, i1]
                            if q - s - 2 >= 0:
                                t -= 0.5 * (fn * (4 * fn * fn - 1) / (2 * (fn + 1) * (2 * fs + 1))) \
                                    * V[s, q - s - 2, i1]
                        if im >= 0:
                            pm = P[s, q - s, im]
                            t -= 0.5 * (fn * (2 * fn - 1) / (2 * (fn + 1))) * pm
                            sv += 0.5 * c * pm
                        sp += c * t
                    elif kind == 1:
                        t = 0.0
                        if i1 >= 0:
                            t += 2.0 * ((2 * fn + 1) / (2 * (fn + 1))
                                        * (3 * (fn + fs) - (fn * fs + 1) * (2 * fn * fs - fs - fn + 2))
                                        / (fs * (fn + fs) * (2 * fs - 1))) * P[s, q - s, i1]
                            if q - s - 2 >= 0:
                                t += 0.5 * (fn * (4 * fn * fn - 1) / (2 * (fn + 1) * (2 * fs + 1))) \
                                    * V[s, q - s - 2, i1]
                            if q - s - 1 >= 0:
                                t -= (2 * (4 * fn * fn - 1) / (3 * (fn + 1))) * Q[s, q - s - 1, i1]
                        if im >= 0:
                            pm = P[s, q - s, im]
                            t += 0.5 * (fn * (2 * fn - 1) / (2 * (fn + 1))) * pm
                            sv += 0.5 * c * pm
                        sp += c * t
                        if i0 >= 0:
                            u = -(3.0 / (2 * fn * fs * (fn + 1))) * P[s, q - s, i0]
                            if q - s - 1 >= 0:
                                u += 0.5 * (fs / (fn + 1)) * Q[s, q - s - 1, i0]
                            sq += c * u
                    elif kind == 2:
                        t = 0.0
                        if i1 >= 0:
                            t += 2.0 * ((2 * fn + 1) / (fn + 1)
                                        * (fn * fs * (fn + fs - 2 * fn * fs - 2)
                                           - 4 * (2 * fn * fs - 4 * fs - 4 * fn + 2))
                                        / (2 * fs * (fn + fs) * (2 * fs - 1))) * P[s, q - s, i1]
                            if q - s - 2 >= 0:
                                t += 0.5 * (fn * (2 * fn + 1) * (2 * fn - 1)
                                            / (2 * (fn + 1) * (2 * fs + 1))) * V[s, q - s - 2, i1]
                            if q - s - 1 >= 0:
                                t -= (2 * (2 * fn + 1) * (2 * fn - 1) / (fn + 1)) * Q[s, q - s - 1, i1]
                        if im >= 0:
                            pm = P[s, q - s, im]
                            t += 0.5 * (fn * (2 * fn - 1) / (2 * (fn + 1))) * pm
                            sv += 0.5 * c * pm
                        sp += c * t
                        if i0 >= 0:
                            u = -(2.0 / (fn * fs * (fn + 1))) * P[s, q - s, i0]
                            if q - s - 1 >= 0:
                                u += 0.5 * (fs / (fn + 1)) * Q[s, q - s - 1, i0]
                            sq += c * u
                    else:  # X^C: Q only
                        if i0 >= 0 and q - s - 1 >= 0:
                            sq += c * 0.5 * (fs / (fn + 1)) * Q[s, q - s - 1, i0]
                if kind != 3:
                    P[n, p, q] = sp
                    if kind == 0:
                        V[n, p, q] = sp - 2 * fn / ((fn + 1) * (2 * fn + 3)) * sv
                    else:
                        V[n, p, q] = sp + 2 * fn / ((fn + 1) * (2 * fn + 3)) * sv
                if kind != 0:
                    Q[n, p, q] = sq
    return P, Q, V


@numba.njit(cache=True)
def _readout(arr, n, kmax):
    a = np.zeros(kmax + 1)
    for k in range(kmax + 1):
        acc = 0.0
        for q in range(k + 1):
            acc += arr[n, k - q, q]
        a[k] = acc
    return a


def coefficients(kmax: int, families=FAMILIES) -> dict[str, np.ndarray]:
    """Series coefficients ``a_k = f_k(1)/4^k``, k = 0..kmax, for each family (float64).

    Cost grows like kmax^4 (the measured time of the shipped order: docs/hydro.md sections 2 and 6) and
    memory like 3 (kmax+3)^3 doubles per recurrence run.
    """
    kmax = int(kmax)
    if kmax < 1:
        raise ValueError(f"kmax must be >= 1, got {kmax}")
    groups: dict[tuple, list[str]] = {}
    for fam in families:
        kind, n0 = _READOUT[fam][:2]
        groups.setdefault((kind, n0), []).append(fam)
    out = {}
    for (kind, n0), fams in groups.items():  # one recurrence run at a time: memory ~ kmax^3
        start_p = kind in ("X", "Y", "Z")
        start_q = kind in ("YQ", "C")
        P, Q, _ = _run_scaled(_KIND_CODE[kind], start_p, start_q, n0, kmax)
        for fam in fams:
            _, _, which, n_read, factor = _READOUT[fam]
            out[fam] = float(factor) * _readout(P if which == "P" else Q, n_read, kmax)
        del P, Q
    return {fam: out[fam] for fam in families}


# --------------------------------------------------------------------------------------------
# Slow exact twin (unscaled, rational), straight from the printed recurrences
# --------------------------------------------------------------------------------------------
def exact_coefficients(kmax: int, families=FAMILIES) -> dict[str, list[Fraction]]:
    """Exact ``f_k(1)`` (not divided by 4^k), k = 0..kmax, by rational arithmetic.

    Slow (fine for kmax <= 16); written independently of the scaled kernel, directly from the
    recurrences as stated in docs/physics.md section 5.1, for the tests.
    """
    out = {}
    for fam in families:
        kind, n0, which, n_read, factor = _READOUT[fam]
        P: dict = {}
        Q: dict = {}
        V: dict = {}

        def g(d, n, p, q):
            if n < 0 or p < 0 or q < 0:
                return Fraction(0)
            return d.get((n, p, q), Fraction(0))

        if kind in ("X", "Y", "Z"):
            P[(n0, 0, 0)] = V[(n0, 0, 0)] = Fraction(1)
        else:
            Q[(n0, 0, 0)] = Fraction(1)
        for level in range(1, kmax + 1):
            for q in range(level + 1):
                p = level - q
                for n in range(1, kmax + 2):
                    F = Fraction
                    sp = sq = sv = F(0)
                    if kind == "X":
                        for s in range(1, q + 1):
                            c = comb(n + s, n)
                            sp += c * (F(n * (2 * n + 1) * (2 * n * s - n - s + 2),
                                         2 * (n + 1) * (2 * s - 1) * (n + s)) * g(P, s, q - s, p - n + 1)
                                       - F(n * (2 * n - 1), 2 * (n + 1)) * g(P, s, q - s, p - n - 1)
                                       - F(n * (4 * n * n - 1), 2 * (n + 1) * (2 * s + 1))
                                       * g(V, s, q - s - 2, p - n + 1))
                            sv += c * g(P, s, q - s, p - n - 1)
                        P[(n, p, q)] = sp
                        V[(n, p, q)] = sp - F(2 * n, (n + 1) * (2 * n + 3)) * sv
                    elif kind in ("Y", "YQ"):
                        for s in range(1, q + 1):
                            c = comb(n + s, n + 1)
                            sp += c * (F(2 * n + 1, 2 * (n + 1))
                                       * F(3 * (n + s) - (n * s + 1) * (2 * n * s - s - n + 2),
                                           s * (n + s) * (2 * s - 1)) * g(P, s, q - s, p - n + 1)
                                       + F(n * (2 * n - 1), 2 * (n + 1)) * g(P, s, q - s, p - n - 1)
                                       + F(n * (4 * n * n - 1), 2 * (n + 1) * (2 * s + 1))
                                       * g(V, s, q - s - 2, p - n + 1)
                                       - F(2 * (4 * n * n - 1), 3 * (n + 1)) * g(Q, s, q - s - 1, p - n + 1))
                            sq += c * (F(s, n + 1) * g(Q, s, q - s - 1, p - n)
                                       - F(3, 2 * n * s * (n + 1)) * g(P, s, q - s, p - n))
                            sv += c * g(P, s, q - s, p - n - 1)
                        P[(n, p, q)] = sp
                        Q[(n, p, q)] = sq
                        V[(n, p, q)] = sp + F(2 * n, (n + 1) * (2 * n + 3)) * sv
                    elif kind == "Z":
                        for s in range(2, q + 1):
                            c = comb(n + s, n + 2)
                            sp += c * (-F(2 * (2 * n + 1) * (2 * n - 1), n + 1) * g(Q, s, q - s - 1, p - n + 1)
                                       + F(n * (2 * n + 1) * (2 * n - 1), 2 * (n + 1) * (2 * s + 1))
                                       * g(V, s, q - s - 2, p - n + 1)
                                       + F(2 * n + 1, n + 1)
                                       * F(n * s * (n + s - 2 * n * s - 2) - 4 * (2 * n * s - 4 * s - 4 * n + 2),
                                           2 * s * (n + s) * (2 * s - 1)) * g(P, s, q - s, p - n + 1)
                                       + F(n * (2 * n - 1), 2 * (n + 1)) * g(P, s, q - s, p - n - 1))
                            sq += c * (F(s, n + 1) * g(Q, s, q - s - 1, p - n)
                                       - F(2, n * s * (n + 1)) * g(P, s, q - s, p - n))
                            sv += c * g(P, s, q - s, p - n - 1)
                        P[(n, p, q)] = sp
                        Q[(n, p, q)] = sq
                        V[(n, p, q)] = sp + F(2 * n, (n + 1) * (2 * n + 3)) * sv
                    else:  # XC
                        for s in range(1, q + 1):
                            sq += comb(n + s, n) * F(s, n + 1) * g(Q, s, q - s - 1, p - n)
                        Q[(n, p, q)] = sq
        arr = P if which == "P" else Q
        out[fam] = [factor * 2 ** k * sum((g(arr, n_read, k - q, q) for q in range(k + 1)), Fraction(0))
                    for k in range(kmax + 1)]
    return out
