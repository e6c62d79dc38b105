"""Two-sphere functions against published tables, analytic limits and far-field series."""

from __future__ import annotations

from fractions import Fraction as Fr

import numpy as np
import pandas as pd
import pytest

from monostress.hydro import far_series, lubrication_constants, two_sphere
from monostress.hydro.functions import evaluate
from monostress.hydro.series import NEAR_FIELD

FAMS = ("XA", "YA", "YB", "XC", "YC", "XG", "YG", "YH", "XM", "YM", "ZM")


def _townsend(data_dir, name):
    d = np.loadtxt(data_dir / "townsend" / name, skiprows=2)
    return d[d[:, 1] == 1.0]


# Lamb's method (Wilson 2013) to tolerance 1e-8, equal spheres. Tolerances per scalar are
# relative, plus the absolute 1e-8 of the Lamb solution. Below s = 2.6 the X-family
# scalars (axisymmetric modes) and Z^M differ by more than the Lamb tolerance; our own
# convergence test (test_convergence_near_contact) shows our values there are converged to
# <= 1e-7, so the difference is the Lamb solution's near-contact truncation (docs/hydro.md 5).
LAMB_RTOL_FAR = 2e-6  # s >= 2.6, every scalar
LAMB_RTOL_NEAR = {  # 2.025 <= s < 2.6, measured max relative difference x ~2
    "XA": 1.5e-5, "YA": 5e-8, "YB": 5e-7, "XC": 2e-7, "YC": 2e-6, "XG": 1.5e-5, "YG": 5e-7,
    "YH": 1e-5, "XM": 1.5e-5, "YM": 2e-6, "ZM": 1e-2,
}


@pytest.mark.parametrize("gamma,pair", [(0, "11"), (1, "12")])
def test_lamb_method_midfield_table(data_dir, gamma, pair):
    d = _townsend(data_dir, "scalars_general_resistance_midfield.txt")
    rows = d[d[:, 2] == gamma]
    s = rows[:, 0]
    v = two_sphere(s)
    for i, fam in enumerate(FAMS):
        ref, ours = rows[:, 3 + i], v[fam + pair]
        err = np.maximum(np.abs(ours - ref) - 1e-8, 0.0) / np.abs(ref)
        far = s >= 2.6
        assert err[far].max() < LAMB_RTOL_FAR, (fam + pair, err[far].max())
        assert err[~far].max() < LAMB_RTOL_NEAR[fam], (fam + pair, err[~far].max())


def test_townsend_near_field_forms(data_dir):
    """Townsend's near-field table is the lubrication form with his constants, to O(xi ln xi):
    our functions differ by (our - his constant) plus the omitted O(xi) terms (measured
    coefficient <= 0.35). His X^M constants (sums truncated near 100 terms) are 5e-4 from our
    converged ones (docs/hydro.md table 5.2); every other constant agrees to 1.5e-4."""
    d = _townsend(data_dir, "scalars_general_resistance_nearfield.txt")
    for gamma, pair in ((0, "11"), (1, "12")):
        rows = d[d[:, 2] == gamma]
        s = rows[:, 0]
        xi = s - 2.0
        v = two_sphere(s)
        for i, fam in enumerate(FAMS):
            diff = np.abs(v[fam + pair] - rows[:, 3 + i])
            dc = 6e-4 if fam == "XM" else 1.5e-4
            assert np.all(diff < dc + 0.4 * xi), (fam + pair, diff.max())


#: ptp over s <= 2.01 of (our function - the FSD table), measured (2026-12-18).
FSD_SPREAD = {"XA11": 0.0189, "XA12": 0.0193, "YA11": 0.0102, "YA12": 0.0111, "YB11": 0.00787,
              "YB12": 0.00878, "XC11": 0.00222, "XC12": 0.00116, "YC11": 0.00715, "YC12": 0.00564,
              "XG11": 0.0127, "XG12": 0.0132, "YG11": 0.00419, "YG12": 0.00477, "YH11": 0.00267,
              "YH12": 0.00557, "XM11": 0.0058, "XM12": 0.00566, "YM11": 0.00386, "YM12": 0.00363,
              "ZM11": 0.00021, "ZM12": 0.0017}


def test_jeffrey_based_fsd_table_singular_structure(data_dir):
    """The FSD/JFSD table is Jeffrey's exact resistance MINUS that code's two-body far-field
    part, which is smooth. Near contact (s <= 2.01) our functions minus the table must
    therefore be nearly constant, while the functions themselves vary by up to 2000: this checks
    the 1/xi and ln(1/xi) structure of every scalar against Jeffrey's code."""
    df = pd.read_csv(data_dir / "jfsd" / "fsd_resistance_table_minus_farfield.csv", comment="#")
    # the printed r/a is rounded to 6 decimals (5e-7: 0.5% of the gap at s = 2.0001); the table
    # was generated on the exact grid h = 1e-4 * 10^(i log10(2e4)/999), i = 0..999
    s = 2.0 + 1e-4 * 10.0 ** (np.arange(1000) * np.log10(2e4) / 999)
    assert np.max(np.abs(s - df["r_over_a"].to_numpy())) < 5.1e-7
    near = s <= 2.01
    v = two_sphere(s[near])
    to_6pi = {"XA": 1, "YA": 1, "YB": 4 / 6, "XC": 8 / 6, "YC": 8 / 6, "XG": 4 / 6, "YG": 4 / 6,
              "YH": 8 / 6, "XM": 10 / 9, "YM": 10 / 9, "ZM": 10 / 9}
    for col in df.columns[1:]:
        diff = v[col] * to_6pi[col[:2]] - df[col].to_numpy()[near]
        # each column against 1.5 times its own measured spread (0.0002 ... 0.019, where the
        # functions span up to 2480). For XC and ZM, which are regular at contact and vary by
        # only 0.003-0.008 here, this is a regression bound on the table's far-field part rather
        # than a check of singular structure.
        assert np.ptp(diff) < 1.5 * FSD_SPREAD[col], (col, np.ptp(diff))


def _bispherical_xa(s):
    """Exact X^A_11 -/+ X^A_12 of equal spheres from the bispherical-coordinate solutions:
    approach with equal and opposite velocities (Maude 1961; Brenner 1961) and translation
    together along the line of centres (Stimson & Jeffery 1926), cosh(alpha) = s/2."""
    a = np.arccosh(s / 2.0)
    n = np.arange(1, int(340 / a) + 1, dtype=float)  # terms decay like exp(-(2n+1) alpha)
    pre = n * (n + 1) / ((2 * n - 1) * (2 * n + 3))
    sh, ch = np.sinh, np.cosh
    apart = (4 * ch((n + 0.5) * a) ** 2 + (2 * n + 1) ** 2 * sh(a) ** 2) \
        / (2 * sh((2 * n + 1) * a) - (2 * n + 1) * sh(2 * a)) - 1
    together = 1 - (4 * sh((n + 0.5) * a) ** 2 - (2 * n + 1) ** 2 * sh(a) ** 2) \
        / (2 * sh((2 * n + 1) * a) + (2 * n + 1) * sh(2 * a))
    return (4 / 3) * sh(a) * np.sum(pre * apart), (4 / 3) * sh(a) * np.sum(pre * together)


@pytest.mark.parametrize("s,rtol", [(2.00001, 1e-7), (2.001, 1e-7), (2.01, 1e-8), (2.025, 1e-10),
                                    (2.05, 1e-13), (2.1, 1e-13), (2.5, 1e-13), (4.0, 1e-13)])
def test_exact_bispherical_solutions(s, rtol):
    """An independent exact method: the series beat the Lamb table near contact (its X^A is
    off by 1.6e-4 at s = 2.025, ours by < 1e-10); measured errors are 3-10x below rtol."""
    minus, plus = _bispherical_xa(s)
    v = evaluate(np.array([s - 2.0]), ["XA11", "XA12"])
    assert v["XA11"][0] - v["XA12"][0] == pytest.approx(minus, rel=rtol)
    assert v["XA11"][0] + v["XA12"][0] == pytest.approx(plus, rel=rtol)


def test_lubrication_constants_published():
    """Jeffrey & Onishi (1984) equal-sphere constants (0.9954, -0.3502, 0.9983, -0.2737),
    X^C at contact = 7 zeta(3)/8 and -zeta(3)/8 (Townsend 2023 eqs 26-27), and the X^A_11
    near-contact form 1/(4 xi) + (9/40) ln(1/xi) + 0.9954."""
    c = lubrication_constants()
    assert c["XA11"] == pytest.approx(0.9954, abs=1e-4)
    assert c["XA12"] == pytest.approx(-0.3502, abs=1e-4)
    assert c["YA11"] == pytest.approx(0.9983, abs=1e-4)
    assert c["YA12"] == pytest.approx(-0.2737, abs=1e-4)
    zeta3 = 1.2020569031595942
    assert c["XC11"] == pytest.approx(7 * zeta3 / 8, abs=1e-5)
    assert c["XC12"] == pytest.approx(-zeta3 / 8, abs=1e-5)
    xi = np.array([1e-6, 1e-8])
    xa11 = evaluate(xi, ["XA11"])["XA11"]
    lead = 1 / (4 * xi) + 0.225 * np.log(1 / xi)
    np.testing.assert_allclose(xa11 - lead, c["XA11"], atol=1e-4)


@pytest.mark.parametrize("fam", FAMS)
def test_near_contact_form_convergence_order(fam):
    """X - [g1/xi + g2 ln(1/xi) + C + g3 xi ln(1/xi)] = O(xi): the residual over xi stays bounded
    as xi -> 0 (the omitted term is linear), which checks g1, g2, C and g3 together."""
    c = lubrication_constants()
    xi = np.geomspace(1e-6, 1e-3, 7)  # below 1e-6 rounding of g1/xi (~1e-16/xi^2) swamps O(xi)
    L = np.log(1 / xi)
    v = evaluate(xi)
    for pair, g in zip(("11", "12"), NEAR_FIELD[fam]):
        g1, g2, g3 = (float(x) for x in g)
        res = v[fam + pair] - (g1 / xi + g2 * L + c[fam + pair] + g3 * xi * L)
        assert np.all(np.abs(res / xi) < 5.0), (fam + pair, res / xi)


def test_batchelor_green_contact_limits():
    g = np.array([1e-12, 1e-9])
    v = two_sphere(gap=g)
    # 1 - A = 4.077 xi (Batchelor & Green 1972); K(2) = Z^M_+(2) - 1
    np.testing.assert_allclose(v["one_minus_A"] / g, 4.0774, atol=2e-4)
    np.testing.assert_allclose(v["A"], 1.0, atol=1e-8)
    c = lubrication_constants()
    np.testing.assert_allclose(v["K"], c["ZM11"] + c["ZM12"] - 1.0, atol=1e-7)
    # B, L, M approach their contact values like 1/ln(1/xi): bounded, monotone in the gap
    gg = np.geomspace(1e-16, 1e-2, 15)
    w = two_sphere(gap=gg)
    assert np.all(np.diff(w["B"]) < 0) and np.all(w["B"] < 0.4059)
    assert np.all(np.diff(w["L"]) < 0) and np.all(np.diff(w["M"]) > 0)
    assert 1.09 < w["M"][0] < 1.11 and 0.17 < w["L"][0] < 0.18
    # and B at xi = 1e-9 is what the two-term contact form B = (4 n1 L + 4 n0)/(d1 L + d0) gives
    # from the lubrication constants (derived in docs/physics.md section 7.2)
    assert v["B"][1] == pytest.approx(0.36280, abs=1e-5)


def test_far_field_series_term_by_term():
    """Batchelor & Green (1972) far-field series of A and B (as quoted by later authors and
    checked against the Lamb mobility table, tests/data/README.md) and our exact-rational
    K, L, M series, coefficient of s^-k. The K, L, M coefficients are computed here from the
    twin-multipole series (docs/hydro.md section 5.6; no verified literature source): for them
    this is a regression pin, checked in part by the analytic J3 cancellations."""
    fs = far_series(30)
    bg = {
        "A": {3: 5, 5: -8, 6: 25, 8: -35, 9: 125, 10: -102, 11: Fr(25, 2)},
        "B": {5: Fr(16, 3), 8: Fr(10, 3), 10: -12, 11: Fr(-25, 3), 12: -12},
        "K": {5: -2, 8: Fr(25, 8), 10: 3, 12: Fr(-21, 4), 13: Fr(175, 32), 14: Fr(-27, 5)},
        "L": {3: Fr(-5, 2), 5: 10, 6: Fr(25, 4), 8: Fr(15, 8), 9: Fr(-125, 8), 10: -45, 11: -75,
              12: Fr(-1531, 16)},
        "M": {3: Fr(25, 2), 5: -35, 6: 25, 8: Fr(-675, 16), 9: Fr(875, 4), 10: Fr(-225, 2),
              11: Fr(525, 2), 12: Fr(5209, 8)},
    }
    for name, terms in bg.items():
        c = fs[name].in_inverse_s()
        top = max(terms)
        for k in range(top + 1):
            expect = float(terms.get(k, 0))
            assert c[k] == pytest.approx(expect, rel=1e-12, abs=1e-10), (name, k, c[k], expect)
    # J = K + L + M/4 (monolayer) and the 3D J = K + 2L/3 + 2M/15 lose their s^-3 term
    j3 = (fs["K"] + fs["L"] * (2 / 3) + fs["M"] * (2 / 15)).in_inverse_s()
    assert abs(j3[3]) < 1e-12 and abs(j3[5]) < 1e-12 and j3[6] == pytest.approx(7.5)


def test_vanish_far_apart_and_single_sphere_limits():
    v = two_sphere([1e3, 1e7])
    for name in ("A", "B", "K", "L", "M"):
        assert np.all(np.abs(v[name]) < 2e-8)
    for name, lim in (("XA11", 1), ("YA11", 1), ("XC11", 1), ("YC11", 1), ("XM11", 1), ("YM11", 1),
                      ("ZM11", 1), ("xa11", 1), ("ya11", 1), ("xc11", 1), ("yc11", 1)):
        assert v[name][-1] == pytest.approx(lim, abs=1e-12)
    assert abs(v["XA12"][-1]) < 2e-6 and abs(v["xa12"][-1]) < 2e-6


def test_table_agrees_with_direct_evaluation():
    rng = np.random.default_rng(7)
    gap = 10 ** rng.uniform(-19, 1.6, 4000)  # s up to ~42: direct evaluation is accurate there
    fast = two_sphere(gap=gap)
    slow = two_sphere(gap=gap, exact=True)
    for name, ref in slow.items():
        scale = np.maximum(np.abs(ref), 1e-3 * np.abs(ref).max())
        assert np.max(np.abs(fast[name] - ref) / scale) < 1e-11, name


def test_far_series_agree_with_direct_where_both_hold():
    s = np.array([8.0, 20.0, 45.0])
    direct = evaluate(s - 2)
    for name, ps in far_series(60).items():
        ref = direct[name]
        assert np.allclose(ps(2.0 / s), ref, rtol=1e-9, atol=1e-15), name


def test_convergence_near_contact():
    """Truncating the twin-multipole series at 400 terms instead of all 600 shipped changes
    every function by less than the stated bounds (docs/hydro.md table 5.1), with errors taken
    relative to max(|f|, 1) (absolute for the O(1) functions, some of which cross zero):
    1e-7 for gaps >= 0.05 (measured 3e-9) and 2e-5 from 1e-6 to 0.05 (measured 1.3e-5; the
    shipped 600 terms are closer still, the tail falling like M^-2)."""
    from monostress.hydro.series import series_order

    assert series_order() >= 600
    far = np.geomspace(0.05, 10, 12)
    near = np.geomspace(1e-6, 0.05, 12)
    for xi, bound in ((far, 1e-7), (near, 2e-5)):
        full, low = evaluate(xi), evaluate(xi, order=400)
        for name in full:
            scale = np.maximum(np.abs(full[name]), 1.0)
            assert np.max(np.abs(full[name] - low[name]) / scale) < bound, name


def test_no_nan_down_to_1e_minus_16_and_below():
    g = np.geomspace(1e-300, 1e-8, 40)
    v = two_sphere(gap=g)
    for name, val in v.items():
        assert np.all(np.isfinite(val)), name
    # M's 1/xi parts cancel exactly (docs/hydro.md 3.4): still finite and smooth at 1e-300
    assert np.all(np.abs(np.diff(v["M"])) < 0.05)
