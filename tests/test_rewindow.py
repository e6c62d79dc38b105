"""scripts/rewindow.py: the window means and the three standard errors it compares with a run's
stored four-block error, on series whose answer is known."""

from __future__ import annotations

import importlib.util
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def rw():
    spec = importlib.util.spec_from_file_location("rewindow", ROOT / "scripts" / "rewindow.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def ar1(n, phi, rng):
    """x_t = phi x_(t-1) + e_t, unit innovations: variance 1 / (1 - phi^2), integrated
    autocorrelation time (1 + phi) / (1 - phi) samples."""
    e = rng.normal(size=n)
    x = np.empty(n)
    x[0] = e[0] / math.sqrt(1.0 - phi * phi)
    for t in range(1, n):
        x[t] = phi * x[t - 1] + e[t]
    return x


def test_errors_of_a_correlated_series_match_the_analytic_error(rw):
    """AR(1) with tau = 19 samples: sem = sqrt(var tau / n); the autocorrelation and 16-batch
    estimates are within 30 %, the naive sem (tau = 1) is 4.4x too small."""
    rng = np.random.default_rng(5)
    n, phi = 40_000, 0.9
    x = ar1(n, phi, rng)
    exact = math.sqrt(1.0 / (1.0 - phi * phi) * (1.0 + phi) / (1.0 - phi) / n)
    s = pd.DataFrame({"strain": np.arange(n) * 0.1, "eta": x, "n1": x, "n2": x})
    w = rw.window_table(s, -1.0, math.inf)
    assert w["samples"] == n
    assert abs(w["eta"]["tau"] / 19.0 - 1.0) < 0.3
    assert abs(w["eta"]["sem_tau"] / exact - 1.0) < 0.3
    assert abs(w["eta"]["batch"][16] / exact - 1.0) < 0.4
    assert x.std() / math.sqrt(n) < exact / 4.0


def test_the_window_and_the_bins(rw):
    s = pd.DataFrame({"strain": np.arange(1, 101) * 0.1, "eta": np.arange(1.0, 101.0)})
    s["n1"] = s["n2"] = s["eta"]
    w = rw.window_table(s, 5.0, 10.0)                     # strain in (5, 10]: samples 51 .. 100
    assert w["samples"] == 50 and w["eta"]["mean"] == pytest.approx(75.5)
    assert math.isnan(rw.batch_sem(np.ones(7), 4))        # fewer than two samples per batch
    assert rw.batch_sem(np.r_[np.zeros(4), np.ones(4)], 2) == pytest.approx(0.5)
    b = rw.bins(s, 2.0)                                    # [0, 2): samples 1 .. 19, ...
    assert b["eta"][0] == pytest.approx(10.0) and len(b["eta"]) == 6
