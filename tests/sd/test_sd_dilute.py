"""SD at low concentration against the dilute theory: eta = 1 + 5c/3 + k c^2 (docs/sd.md section 7).

The reduced test runs in CI (20 strain units); the full one (two initial conditions, 200 strain
units each, the paper's blocks) is behind the ``slow`` marker:

    python -m pytest -m slow tests/sd/test_sd_dilute.py

The O(c^2) term is 1.6 % of eta at c = 0.1, so these tests also arbitrate the paper's bulk
prefactor: its convention (k = 4.74 at zeta = 1e-2) would put eta 0.021 higher, many block errors
away.
"""

import math

import numpy as np
import pytest

from monostress import dilute
from monostress.sd.simulate import simulate

C, ZETA = 0.1, 1e-2


def _check(etas, errs, k_theory, k_paper, nsigma, exclude_paper):
    eta = float(np.mean(etas))
    err = float(math.sqrt(np.sum(np.square(errs)))) / len(errs)
    ours = 1.0 + 5.0 * C / 3.0 + k_theory * C ** 2
    paper = 1.0 + 5.0 * C / 3.0 + k_paper * C ** 2
    assert abs(eta - ours) < nsigma * err, (eta, err, ours)
    assert abs(eta - ours) < abs(eta - paper), (eta, ours, paper)
    if exclude_paper:
        assert abs(eta - paper) > nsigma * err, (eta, err, paper)


def test_low_concentration_matches_dilute_theory_reduced():
    theory = dilute.compute(ZETA, 0.0)
    out = simulate(C, ZETA, 0.0, 25, strain=20.0, seed=1, discard=2.0, block=4.5)
    s = out.summary
    assert s["nblocks"] == 4 and s["overlap_corrections"] >= 0
    # measured here: 1.1975 +- 0.0045 against 1.1929 (ours) and 1.2140 (the paper's convention).
    # With four blocks, 3 sigma spans k from about 1.3 to 3.6: this is the CI-sized smoke check;
    # the arbitration of the two conventions (exclude_paper) is the slow test's.
    _check([s["eta"]], [s["eta_err"]], theory["k"], theory["k_paper"], nsigma=3.0, exclude_paper=False)


@pytest.mark.slow
def test_low_concentration_matches_dilute_theory_full():
    theory = dilute.compute(ZETA, 0.0)
    runs = [simulate(C, ZETA, 0.0, 25, strain=200.0, seed=seed).summary for seed in (1, 2)]
    _check([r["eta"] for r in runs], [r["eta_err"] for r in runs], theory["k"], theory["k_paper"], nsigma=2.5,
           exclude_paper=True)
