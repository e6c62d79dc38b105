"""SD at low concentration against the dilute theory: eta = 1 + 5c/3 + k c^2 (docs/sd.md section 7),
and one pair's trajectory in a large cell against the dilute pair theory's trajectory invariant.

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
from monostress.dilute import pair_functions
from monostress.dilute.contact import ContactScalars, contact_state
from monostress.runcontext import RunContext
from monostress.sd import simulate as sim
from monostress.sd import spec
from monostress.sd.lattice import minimum_image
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


BOX = 40.0      # the pair's cell: c = 2 pi / 40^2 = 0.004


def _pair_run(zeta, nu, *, start, dt, steps, every, offset=1.0, **settings):
    """Two spheres in a cell of side BOX, the upper one ``start`` upstream at the vertical
    ``offset``, run by SD (exact contacts) past each other: [(frame, r)] every ``every`` steps, r
    the separation of the upper sphere from the lower one (nearest image)."""
    model = sim.Model(2, 2.0 * math.pi / BOX ** 2, zeta, nu, spec.SETTINGS.validate(
        {"dt": dt, "discard": 0.0, "block": dt * steps, "contact": "exact", **settings}))
    pos = np.array([[BOX / 2 + start / 2, BOX / 2 - offset / 2], [BOX / 2 - start / 2, BOX / 2 + offset / 2]])
    frames = []
    sim.run(model, pos, steps, ctx=RunContext(trajectory=frames.append, trajectory_every=every))
    return [(f, minimum_image(f.pos[1:2] - f.pos[0:1], f.box, f.tilt)[0]) for f in frames]


def _pair_invariant_along(zeta, lub_cutoff):
    """The dilute pair theory's trajectory invariant C(s, theta) (monostress.dilute.pair) at every
    10th step of a pair started 8 radii upstream (nu = 0, dt 0.02), and the closest surface gap."""
    pf = pair_functions()
    run = _pair_run(zeta, 0.0, start=8.0, dt=0.02, steps=800, every=10, lub_cutoff=lub_cutoff)
    cs, gaps = [], []
    for _, r in run:
        s = math.hypot(*r)
        cs.append(float(pf.invariant(math.log(s - 2.0), (r[1] / s) ** 2)))
        gaps.append(s - 2.0)
    assert run[-1][1][0] > 7.0                                         # it has passed
    return np.array(cs), min(gaps), pf


def test_a_pair_keeps_the_dilute_invariant_and_leaves_contact_on_the_dilute_sheet():
    """An open trajectory conserves C (the dilute theory's relative motion is SD's two-body
    motion), to the SD far field's truncation beyond the lubrication cut-off (the error falls
    sixfold when the cut-off goes from 4 to 8; not the time step or the Ewald sum: measured, dt
    0.01 and ewald_tol 1e-12 change it by under 1e-5); and passing it returns C (reversibility). A pair
    that meets at gap zeta leaves without friction on the trajectory that grazes the contact
    circle at theta = pi/2, C = pf.c_contact(ln zeta) (docs/dilute.md): the SD contact solve and
    the dilute contact model agree, and the pair is displaced across streamlines."""
    open_c, gap, _ = _pair_invariant_along(1e-4, 4.0)
    assert gap > 5e-3                                                  # never in contact
    drift = np.max(np.abs(open_c - open_c[0])) / open_c[0]
    assert drift < 2e-3                                                # measured 0.94e-3
    assert abs(open_c[-1] - open_c[0]) < 1e-4 * open_c[0]              # measured 2.7e-5
    far_c, _, _ = _pair_invariant_along(1e-4, 8.0)
    assert np.max(np.abs(far_c - far_c[0])) / far_c[0] < 0.5 * drift   # measured 0.15e-3
    zeta = 0.05
    touch_c, gap, pf = _pair_invariant_along(zeta, 4.0)
    assert gap == pytest.approx(zeta, rel=1e-6)                        # slid at the contact gap
    sheet = float(pf.c_contact(math.log(zeta)))
    assert touch_c[-1] == pytest.approx(sheet, rel=2e-3)               # measured 0.86e-3 (1.7997 against 1.7981)
    assert touch_c[-1] - touch_c[0] > 0.5                              # displaced: C 0.99 -> 1.80


def _contact_path(zeta, nu):
    """(strain, angle, eta, N1, N2) at every step a pair started 5 radii upstream (dt 0.01)
    spends at the contact gap zeta, with friction nu."""
    run = _pair_run(zeta, nu, start=5.0, dt=0.01, steps=600, every=1)
    return np.array([(f.strain, math.atan2(r[1], r[0]), f.eta, f.n1, f.n2) for f, r in run
                     if abs(math.hypot(*r) - (2.0 + zeta)) < 1e-6])


@pytest.mark.parametrize("nu", [0.0, 1.0, math.inf])
def test_a_pair_in_contact_moves_and_stresses_as_the_dilute_contact_law_says(nu):
    """While two spheres touch (gap zeta = 0.05), the angle of their line of centres follows the
    dilute contact law (docs/dilute.md section 3: normal force while compressive, rolling where
    Coulomb allows, sliding elsewhere), integrated from the SD entry angle: to 1e-4 of the arc
    without friction, and with friction to 3e-4 when the law takes SD's lever arm a (the contact
    point on the sphere's surface, docs/sd.md section 4), against about 1.5 % with its own s_c/2
    (the contact point midway, the paper's eq. 2.13): the paper's two models differ by that
    O(zeta) arm, which this measures. The pair leaves at theta = pi/2. The SD stress of the cell
    (its eta, N1, N2 over those of the two spheres far apart, times V / 2) equals the dilute
    stresslet of one sphere of the pair, hydrodynamic plus contact, to 3e-3 at every step in
    contact: SD's contact stress bookkeeping, N1 included, against a closed form."""
    from scipy.integrate import solve_ivp

    from monostress.sd.solve import solve

    zeta = 0.05
    path = _contact_path(zeta, nu)
    t, th = path[:, 0], path[:, 1]
    assert len(path) > 50 and math.radians(120.0) < th[0] < math.radians(130.0)
    assert abs(th[-1] - math.pi / 2) < math.radians(1.0)                   # leaves at pi/2
    cs = ContactScalars.at(zeta)
    arc = th[0] - th[-1]

    def follow(arm):
        law = lambda _, y: [float(contact_state(cs, np.array([y[0]]), nu, arm).thetadot[0])]  # noqa: E731
        return solve_ivp(law, (t[0], t[-1]), [th[0]], t_eval=t, rtol=1e-10, atol=1e-12).y[0]

    sd_arm = np.max(np.abs(follow(1.0) - th)) / arc
    own_arm = np.max(np.abs(follow(None) - th)) / arc
    if nu == 0.0:
        assert own_arm == sd_arm and own_arm < 1e-4                        # measured 2e-5: no torque
    else:
        assert sd_arm < 3e-4                                               # measured 0.7e-4 (nu = 1), 2.8e-4 (inf)
        assert 0.005 < own_arm < 0.03                                      # measured 1.4 % (nu = 1), 1.6 % (inf)
    apart = solve(np.array([[10.0, 10.0], [30.0, 30.0]]), BOX, 0.0)       # the two spheres alone
    excess = 0.5 * 2.0 * BOX * BOX * (path[:, 2:] - [apart.eta, apart.n1, apart.n2])
    law = contact_state(cs, th, nu, 1.0)
    dilute = np.stack([law.s12, law.s11_22, law.s22_33], axis=1)
    err = np.max(np.abs(excess - dilute), axis=0) / np.max(np.abs(dilute), axis=0)
    assert np.all(err < 3e-3), err                                         # measured 0.6e-3 ... 1.3e-3
