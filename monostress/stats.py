"""Block statistics of a time series: the one place means, error bars and autocorrelation times
are computed (the SD runs, the pooled figures, the trade-off study and the scripts all use these).

A run's series is cut into consecutive blocks after a discarded transient; the error bar of the
mean is the standard error of the block means, valid when the blocks are longer than about two
integrated autocorrelation times (:func:`autocorrelation_time`; every SD run records the check
as ``result.blocks_short``). docs/sd.md section 3, "Blocks"; the autocorrelation time and its
automatic window after Sokal (1997), "Monte Carlo methods in statistical mechanics: foundations
and new algorithms" (Cargese lectures).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import pandas as pd

#: Tolerance on strain comparisons when assigning steps to blocks (strains are multiples of dt).
STRAIN_EPS = 1e-9


class MeanError(NamedTuple):
    """Mean of the finite values, its standard error, their standard deviation (ddof 1) and
    their number; sem and std are nan for fewer than two values, the mean for none."""

    mean: float
    sem: float
    std: float
    count: int


def mean_error(values, *, skip_nan: bool = True) -> MeanError:
    """:class:`MeanError` of ``values`` (block means of one run, or of many runs pooled): of their
    finite entries, or with ``skip_nan=False`` of all of them, so that one undefined block makes
    the result undefined (a run's own summary: a block without samples is not averaged away)."""
    x = np.asarray(values, dtype=float)
    if skip_nan:
        x = x[np.isfinite(x)]
    count = len(x)
    mean = float(x.mean()) if count else math.nan
    if count < 2:
        return MeanError(mean, math.nan, math.nan, count)
    std = float(x.std(ddof=1))
    return MeanError(mean, std / math.sqrt(count), std, count)


def n_blocks(total: float, discard: float, block: float) -> int:
    """How many whole blocks of length ``block`` fit in a run of length ``total`` after
    ``discard``."""
    return int(math.floor((total - discard) / block + STRAIN_EPS)) if total > discard else 0


def block_statistics(strain_at: np.ndarray, values: dict, discard: float, block: float,
                     total: float) -> pd.DataFrame:
    """Means of ``values`` (name -> array at strains ``strain_at``) over consecutive blocks of
    length ``block`` after ``discard`` within a run of length ``total``: columns block,
    strain_start, strain_end and one per value (nan for a block without finite samples)."""
    rows = []
    for b in range(n_blocks(total, discard, block)):
        t0, t1 = discard + b * block, discard + (b + 1) * block
        sel = (strain_at >= t0 - STRAIN_EPS) & (strain_at < t1 - STRAIN_EPS)
        row = {"block": b, "strain_start": t0, "strain_end": t1}
        for k, v in values.items():
            vv = v[sel]
            vv = vv[np.isfinite(vv)]
            row[k] = float(vv.mean()) if len(vv) else math.nan
        rows.append(row)
    return pd.DataFrame(rows, columns=["block", "strain_start", "strain_end", *values])


def autocorrelation_time(x: np.ndarray) -> float:
    """Integrated autocorrelation time tau = 1 + 2 sum_t rho(t), in samples (twice Sokal's
    tau_int: the variance of a mean of T samples is about tau sigma^2 / T), with Sokal's (1997)
    automatic window (the smallest W >= 5 tau(W)); nan for fewer than 20 samples."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    m = len(x)
    if m < 20:
        return math.nan
    y = x - x.mean()
    f = np.fft.rfft(y, 2 * m)
    acf = np.fft.irfft(f * np.conj(f))[:m]
    if acf[0] <= 0:
        return math.nan
    rho = acf / acf[0]
    tau = 1.0
    for w in range(1, m):
        tau = 1.0 + 2.0 * float(np.sum(rho[1:w + 1]))
        if w >= 5.0 * tau:
            break
    return max(tau, 1.0)
