"""SD simulations of the sheared monolayer (monostress.sd.simulate; docs/sd.md section 6).

Determinism, time reversibility without contacts, mirror symmetry with contacts, contact-gap
integrity of the three contact methods, block statistics, input errors.
"""

import math
import os

import numpy as np
import pytest
from scipy.signal import lfilter

from monostress.errors import InputError
from monostress.runcontext import RunContext
from monostress.sd import simulate as sim
from monostress.sd import spec
from monostress.sd.cell import min_gap, minimum_image, random_configuration
from monostress.sd.checkpoint import configuration
from monostress.sd.integrate import State, rk4_step
from monostress.stats import autocorrelation_time, block_statistics, mean_error
from monostress.study.checkpoints import CheckpointFile


def _short(**kw):
    args = dict(c=0.3, zeta=1e-3, nu=0.0, n=9, strain=0.3, seed=3, discard=0.0, block=0.1)
    args.update(kw)
    return sim.simulate(**args)


def test_same_seed_gives_bit_identical_series():
    a, b = _short(nu=1.0), _short(nu=1.0)
    for col in ("eta", "n1", "n2", "min_gap"):
        assert np.array_equal(a.steps[col], b.steps[col])
    assert np.array_equal(a.final, b.final)
    assert a.series.equals(b.series) and a.blocks.equals(b.blocks)
    c = _short(nu=1.0, seed=4)
    assert not np.array_equal(a.steps["eta"], c.steps["eta"])


def test_forward_then_backward_returns_the_configuration():
    """Smooth spheres without contact: Stokes flow is reversible, so integrating back with -dt
    (strain decreasing) retraces the path; what remains is the RK4 truncation error, of fourth
    order (measured 4.1e-9, 1.5e-10, 7.9e-12 at dt = 0.04, 0.02, 0.01 over 0.5 + 0.5 strain)."""
    n, c = 9, 0.3
    conf = random_configuration(n, c, 5, gap=0.05)
    model = sim.Model(n, c, 1e-6, 0.0, sim.SETTINGS.validate({}))
    contacts = 0

    def velocity(pos, gamma):
        nonlocal contacts
        ev = model(pos, gamma)
        contacts += ev.contacts
        return ev.u

    errors = []
    for dt in (0.04, 0.02):
        state = State(conf.pos, 0.0)
        for sign in (1.0, -1.0):
            for _ in range(int(round(0.5 / dt))):
                model.new_step()
                state = rk4_step(velocity, state, sign * dt, model.box)
        assert abs(state.gamma) < 1e-12
        errors.append(np.max(np.abs(minimum_image(state.pos - conf.pos, model.box, 0.0))))
    assert contacts == 0
    assert errors[0] < 2e-8 and errors[1] < 1e-9
    assert errors[0] / errors[1] > 2 ** 3.5          # fourth order


def _with_a_closing_pair(n, c, zeta):
    """A random configuration with sphere 1 moved next to sphere 0 at gap 3 zeta in the
    compressional quadrant of the shear, so that the pair comes into contact at once."""
    conf = random_configuration(n, c, 2, gap=0.3)
    pos = conf.pos.copy()
    pos[1] = pos[0] + (2.0 + 3.0 * zeta) * np.array([math.cos(-0.6), math.sin(-0.6)])
    assert min_gap(pos, conf.L, 0.0) > zeta
    return pos


@pytest.mark.parametrize("method", ["exact", "paper", "lagged"])
def test_mirror_image_under_reversed_shear_gives_the_same_eta_and_n1(method):
    """x -> -x with the shear reversed is the mirror image of the whole problem (contacts and
    friction included): eta = Sigma_12/gammadot, N1 and N2 are the same at every step."""
    n, c, zeta, nu = 9, 0.3, 1e-2, 1.0
    pos = _with_a_closing_pair(n, c, zeta)
    settings = sim.SETTINGS.validate({"contact": method, "discard": 0.0, "block": 0.1})
    out = sim.run(sim.Model(n, c, zeta, nu, settings), pos, 40)
    mirrored = pos * np.array([-1.0, 1.0])
    out_m = sim.run(sim.Model(n, c, zeta, nu, settings, shear_rate=-1.0), mirrored, 40)
    assert np.max(out.steps["contacts"]) > 0          # contacts do happen
    for col in ("eta", "n1", "n2"):
        np.testing.assert_allclose(out_m.steps[col], out.steps[col], rtol=0, atol=1e-9)


def test_contact_methods_keep_the_gap():
    """Exact contacts: no gap below zeta by more than 1 % of zeta at dt = 0.01 (the remainder is
    the RK4 curvature of pairs rolling round each other, pushed back after the step). Paper
    contacts: overlaps happen, are counted and corrected, and stay bounded."""
    kw = dict(c=0.4, zeta=1e-3, n=25, strain=1.0, seed=1)
    ex = _short(contact="exact", **kw).summary
    pa = _short(contact="paper", **kw).summary
    assert ex["max_overlap_depth"] < 0.01
    assert pa["overlap_corrections"] > 0 and pa["max_overlap_depth"] < 0.1
    assert pa["max_overlap_depth"] > ex["max_overlap_depth"]
    for s in (ex, pa):
        assert s["min_gap"] >= 1e-3 * (1 - 1e-9) and s["contact_nonconverged"] == 0
        assert s["contacts_mean"] > 0


def test_lagged_contacts_agree_with_exact_at_small_dt_and_keep_the_gap_at_large_dt():
    """``lagged`` differs from ``exact`` in the speculative gap of the later RK4 stages and in
    friction, which only touching pairs carry: with a closing pair at dt = 0.01 and 0.0025 the
    stress series agree to 1.5e-3 (relative; how one closing event is discretised). At dt = 0.04
    the lagged gap keeps every stage outside the contact gap to first order, so the deepest
    overlap left for push-back is several times shallower than with ``exact``."""
    n, c, zeta, nu = 9, 0.3, 1e-2, 1.0
    pos = _with_a_closing_pair(n, c, zeta)
    diff = []
    for dt in (0.01, 0.0025):
        runs = {m: sim.run(sim.Model(n, c, zeta, nu, sim.SETTINGS.validate(
            {"contact": m, "dt": dt, "discard": 0.0, "block": 0.1})), pos, int(round(0.4 / dt)))
            for m in ("exact", "lagged")}
        ex, lg = runs["exact"].steps, runs["lagged"].steps
        assert np.max(ex["contacts"]) > 0
        diff.append(np.max(np.abs(lg["eta"] - ex["eta"]) / ex["eta"]))
    assert max(diff) < 1.5e-3, diff
    big = dict(c=0.6, zeta=1e-3, nu=10.0, n=25, seed=1, dt=0.04, strain=3.0, block=1.0)
    ex, lg = _short(contact="exact", **big).summary, _short(contact="lagged", **big).summary
    assert lg["max_overlap_depth"] < 0.5 * ex["max_overlap_depth"], (lg["max_overlap_depth"], ex["max_overlap_depth"])
    assert lg["min_gap"] > 0.99e-3 and ex["min_gap"] > 0.9e-3


def test_lagged_friction_acts_only_between_touching_surfaces():
    """A pair approaching from a gap of 1.01 zeta that would close within the step gets a normal
    force from the speculative constraint under both methods; with ``exact`` it also gets a
    tangential force (its Coulomb bound nu lambda > 0 lets it stick before it touches), with
    ``lagged`` none until it touches. A touching pair gets friction under both."""
    from monostress.sd import contact as ct
    from monostress.sd.solve import System

    zeta, nu, dt = 1e-3, 10.0, 0.04
    out = {}
    for label, gap in (("approaching", 1.01 * zeta), ("touching", zeta * (1.0 + 1e-9))):
        # two spheres on a line at -45 degrees in a large cell: the shear pushes them together
        box = 40.0
        d = (2.0 + gap) * np.array([math.cos(-0.25 * math.pi), math.sin(-0.25 * math.pi)])
        pos = np.array([[10.0, 10.0], [10.0, 10.0]]) + np.array([[0.0, 0.0], d])
        system = System(pos, box, 0.0, far_field="none")
        cands = ct.candidates(pos, box, 0.0, zeta + 4.0 * dt)
        for method in ("exact", "lagged"):
            sol = ct.solve_contacts(system, cands, zeta, nu, method, dt=dt, lagged_gap=cands.gap)
            out[label, method] = (float(sol.lam[0]), float(sol.t[0]))
    assert out["approaching", "exact"][0] > 0 and out["approaching", "lagged"][0] > 0
    assert abs(out["approaching", "exact"][1]) > 0 and out["approaching", "lagged"][1] == 0.0
    for method in ("exact", "lagged"):
        assert out["touching", method][0] > 0 and abs(out["touching", method][1]) > 0


def test_lag_matches_pairs_and_images():
    """lag() gives a stage's candidates the gap of the same pair (same i, j, nearest image) at
    the step's start; pairs new at the stage keep their own."""
    from monostress.sd.contact import Contacts, lag

    def contacts(i, j, r):
        r = np.asarray(r, float).reshape(-1, 2)
        s = np.hypot(r[:, 0], r[:, 1])
        nn = r / s[:, None]
        return Contacts(np.array(i, int), np.array(j, int), r, nn, np.column_stack([-nn[:, 1], nn[:, 0]]), s - 2.0)

    box = 3.0
    base = contacts([0, 0, 1], [1, 1, 2], [[2.01, 0.0], [2.01 - box, 0.3], [0.0, 2.05]])
    stage = contacts([0, 1, 0, 2], [1, 2, 1, 3], [[2.0, 0.05], [0.02, 2.03], [2.0 - box, 0.32], [2.1, 0.0]])
    gap = lag(stage, base)
    np.testing.assert_array_equal(gap[:3], base.gap[[0, 2, 1]])              # nearest image of each pair
    assert gap[3] == stage.gap[3]                                            # (2, 3): new at the stage
    np.testing.assert_array_equal(lag(stage, contacts([], [], [])), stage.gap)


def test_block_statistics():
    t = np.arange(100) * 0.1
    v = {"eta": np.where(t < 5.0, 1.0, 3.0)}
    b = block_statistics(t, v, discard=1.0, block=2.0, total=10.0)
    assert list(b["block"]) == [0, 1, 2, 3]
    np.testing.assert_allclose(b["strain_start"], [1.0, 3.0, 5.0, 7.0])   # [9, 10) is not a whole block
    np.testing.assert_allclose(b["eta"], [1.0, 1.0, 3.0, 3.0])
    mean, err, std, _ = mean_error(b["eta"])
    assert mean == pytest.approx(2.0) and std == pytest.approx(np.std([1, 1, 3, 3], ddof=1))
    assert err == pytest.approx(std / 2)


@pytest.mark.parametrize("kw, name", [
    (dict(c=0.0), "c"), (dict(c=0.8), "c"), (dict(n=1), "n"), (dict(zeta=0.0), "zeta"),
    (dict(nu=-1.0), "nu"), (dict(strain=0.0), "strain"), (dict(seed=-1), "seed"),
    (dict(dt=0.0), "dt"), (dict(contact="soft"), "contact"), (dict(far_field="full"), "far_field"),
])
def test_bad_input_names_the_parameter(kw, name):
    with pytest.raises(InputError, match=rf"^{name}: ") as exc:
        _short(**kw)
    assert exc.value.key == name


def test_summary_has_the_documented_keys():
    s = _short().summary
    for k in ("eta", "eta_err", "eta_std", "n1", "n1_err", "n2", "n2_err", "steps", "wall_s", "cpu_s",
              "contacts_mean", "min_gap", "overlap_corrections", "cluster_mean", "nblocks", "max_overlap_depth",
              "sticking_mean", "largest_mean", "largest_err", "spanning_mean", "spanning_err"):
        assert k in s and isinstance(s[k], (int, float)) and not (isinstance(s[k], float) and math.isnan(s[k]))
    assert s["steps"] == 30 and s["nblocks"] == 3
    # the stepping's CPU time: positive, and no more than its wall time allows on this machine
    assert 0.0 < s["cpu_s"] <= 1.05 * s["wall_s"] * (os.cpu_count() or 1) + 0.05


def test_checkpoint_resume_is_bit_identical(tmp_path):
    """A run killed mid-way resumes from its last checkpoint and finishes with exactly the
    series of the uninterrupted run (also with the far field reused between rebuilds)."""
    for extra in ({}, {"far_field_every": 3}):
        kw = dict(c=0.4, zeta=1e-2, nu=1.0, n=9, strain=1.5, seed=2, discard=0.0, block=0.5, **extra)
        ref = sim.simulate(**kw)
        path = tmp_path / f"ck{len(extra)}.npz"

        def die(done, total):
            if done >= 1.0:   # strain 1 = step 100
                raise KeyboardInterrupt

        sink = CheckpointFile(path)
        with pytest.raises(KeyboardInterrupt):
            sim.simulate(**kw, ctx=RunContext(checkpoint=sink, checkpoint_every=0.5, progress=die))
        assert path.exists()
        with np.load(path) as z:
            wall_before, cpu_before = float(z["counter_wall_s"]), float(z["counter_cpu_s"])
            run, at, settings = configuration(z)   # what the tools that step a run on read
        assert run["seed"] == 2 and run["n"] == 9 and run["model"] == sim.MODEL_VERSION
        assert settings["discard"] == 0.0 and settings.get("far_field_every", 0) == extra.get("far_field_every", 0)
        assert set(settings) <= set(spec.SETTINGS.names) and "seed" not in settings
        assert at.time == pytest.approx(0.01 * (96 if extra else 50)) and at.pos.shape == (9, 2)
        out = sim.simulate(**kw, ctx=RunContext(checkpoint=sink, checkpoint_every=0.5))
        assert out.summary["resumed_at_step"] == (96 if extra else 50)   # multiples of 3 with reuse
        assert not path.exists()                       # removed once the run is finished
        for col in ("eta", "n1", "n2", "contacts", "min_gap"):
            assert np.array_equal(out.steps[col], ref.steps[col])
        assert out.series.equals(ref.series) and out.blocks.equals(ref.blocks)
        assert out.cluster_sizes.equals(ref.cluster_sizes) and out.cluster_sizes["frames"].iloc[0] > 0
        assert np.array_equal(out.final, ref.final)
        # the clocks carry on across the resume: the resumed run counts the time before the kill
        assert out.summary["cpu_s"] > cpu_before > 0.0 and out.summary["wall_s"] > wall_before > 0.0
        # a checkpoint of another run is ignored
        other = dict(kw, seed=3)
        sim.simulate(**other, ctx=RunContext(checkpoint=sink, checkpoint_every=0.5))


def test_autocorrelation_time():
    rng = np.random.default_rng(0)
    assert autocorrelation_time(rng.normal(size=20000)) == pytest.approx(1.0, abs=0.1)
    a = 0.9
    x = lfilter([1.0], [1.0, -a], rng.normal(size=400000))      # AR(1): tau = (1 + a)/(1 - a) = 19
    assert autocorrelation_time(x) == pytest.approx((1 + a) / (1 - a), rel=0.08)


def test_steps_whose_stages_overlap_are_halved():
    """A step whose RK4 stage positions overlap is redone as two half steps (counted); a step
    that overlaps at every halving stops the run with SimulationError."""
    from monostress.errors import OverlapError

    def velocity(pos, gamma):          # relaxes towards x = 2; "overlap" beyond x = 2
        if np.any(pos[:, 0] > 2.0):
            raise OverlapError("overlapping")
        return np.column_stack([2.0 - pos[:, 0], np.zeros(len(pos))])

    class Steps:                       # records the (sub)step lengths the model is told of
        def __init__(self):
            self.h = []

        def begin_substep(self, h):
            self.h.append(h)

    s0 = State(np.array([[0.0, 0.5]]), 0.0)
    m = Steps()
    ok, n = sim._step(m, velocity, s0, 0.5, 100.0, 1.0, 0)
    assert n == 0 and np.array_equal(ok.pos, rk4_step(velocity, s0, 0.5, 100.0).pos)
    m.h.clear()
    new, n = sim._step(m, velocity, s0, 1.5, 100.0, 1.0, 0)
    half = rk4_step(velocity, rk4_step(velocity, s0, 0.75, 100.0), 0.75, 100.0)
    assert n == 1 and np.array_equal(new.pos, half.pos) and new.time == pytest.approx(1.5)
    assert m.h == [1.5, 0.75, 0.75]

    def always(pos, gamma):
        raise OverlapError("overlapping")

    with pytest.raises(sim.SimulationError, match="even at dt/32"):
        sim._step(m, always, s0, 0.01, 100.0, 1.0, 7)


@pytest.mark.parametrize("solver", ["dense", "iterative"])
def test_a_halved_step_reuses_the_system_of_its_start(monkeypatch, solver):
    """After a split the first half step starts where the split step started: its system (near
    field, factorisation, far field, shear solve) is the one already built there, only the contact
    solve is done again. Against a model that builds it again: the same trajectory (bit for bit on
    the dense path, whose system has no warm start; to the solver tolerance on the iterative path,
    where a rebuilt system starts its shear solve from the latest one), one build fewer per split."""
    from monostress import fidelity

    chosen = fidelity.resolve("sd", "fast", {"solver": solver, "solver_tol": 1e-10}, {"c": 0.6})
    s = spec.SETTINGS.validate({**chosen, "discard": 0.0, "block": 0.2, "save_every": 1})
    conf = random_configuration(25, 0.6, 2, gap=spec.required_start_gap(1e-3))
    warm = spec.SETTINGS.validate({**spec.SETTINGS.as_dict(s), "solver": "dense"})
    pos = sim.run(sim.Model(25, 0.6, 1e-3, 0.0, warm), conf.pos, 25).final  # contacts formed (dense: cheaper)

    builds = []
    cls = sim.IterativeSystem if solver == "iterative" else sim.System

    class Counted(cls):
        def __init__(self, *a, **k):
            builds.append(1)
            super().__init__(*a, **k)

    monkeypatch.setattr(sim, cls.__name__, Counted)

    class Rebuilding(sim.Model):
        def begin_substep(self, h):
            super().begin_substep(h)
            self._start_key = None

    outs = []
    for model in (sim.Model, Rebuilding):
        builds.clear()
        out = sim.run(model(25, 0.6, 1e-3, 0.0, s), pos, 40, gamma0=1.0)
        outs.append((out, len(builds)))
    (new, n_new), (old, n_old) = outs
    splits = new.summary["substeps"]
    assert splits >= 3 and old.summary["substeps"] == splits
    assert n_old - n_new == splits
    if solver == "dense":
        assert np.array_equal(new.final, old.final)
        assert np.array_equal(new.series["eta"].to_numpy(), old.series["eta"].to_numpy())
    else:
        assert np.abs(new.final - old.final).max() < 1e-7
        np.testing.assert_allclose(new.series["eta"], old.series["eta"], rtol=1e-7)
