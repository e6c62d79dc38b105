"""The ``solver`` and ``solver_tol`` settings: the scalable path (matrix-free far field, sparse
near field, GMRES, the active-set contact splitting) inside whole runs, against the dense path
it replaces above the crossover (docs/sd_scale_solve.md sections 5 and 6)."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from monostress.errors import InputError
from monostress.runcontext import RunContext
from monostress.sd import cell, spec
from monostress.sd import contact as ct
from monostress.sd import simulate as sim
from monostress.sd import solve as sv
from monostress.sd.sparse import LubricationSystem
from monostress.study import expand, parse_config
from monostress.study.checkpoints import CheckpointFile

from .test_solve_iterative import rel, scene


def _settings(**kw):
    return spec.SETTINGS.as_dict(spec.SETTINGS.validate(kw))


def test_auto_takes_the_iterative_path_above_the_crossover_only():
    for far, above in spec.AUTO_ITERATIVE_ABOVE.items():
        assert spec.solver_used(above, _settings(far_field=far)) == "dense"
        assert spec.solver_used(above + 1, _settings(far_field=far)) == "iterative"
        assert spec.solver_used(above + 1, _settings(far_field=far, solver="dense")) == "dense"
        assert spec.solver_used(4, _settings(far_field=far, solver="iterative")) == "iterative"
    assert spec.AUTO_ITERATIVE_ABOVE["ewald"] >= 100 and spec.AUTO_ITERATIVE_ABOVE["none"] >= 100


def _config(text):
    return parse_config(tomllib.loads(text))


def _ids(text):
    return [r.run_id for r in expand(_config(text))]


BASE = 'kind = "sd"\n[axes]\nc = [0.3]\nzeta = 1e-2\nnu = 0.0\nn = 500\nstrain = 1.0\n'


def test_the_new_settings_at_their_defaults_keep_every_run_id():
    """A run that leaves solver/solver_tol at their defaults has the id it had before they existed
    (tests/test_pinned.py checks the shipped configs' 591 ids); any other value is another run."""
    plain = _ids(BASE + "[settings]\ndiscard = 0\nblock = 0.5\n")
    assert _ids(BASE + '[settings]\ndiscard = 0\nblock = 0.5\nsolver = "auto"\nsolver_tol = 1e-8\n') == plain
    dense = _ids(BASE + '[settings]\ndiscard = 0\nblock = 0.5\nsolver = "dense"\n')
    loose = _ids(BASE + '[settings]\ndiscard = 0\nblock = 0.5\nsolver = "iterative"\nsolver_tol = 1e-4\n')
    assert len({plain[0], dense[0], loose[0]}) == 3


def test_solver_tol_is_refused_where_it_cannot_matter():
    with pytest.raises(InputError, match="solver_tol"):
        _config(BASE.replace("n = 500", "n = 25") + "[settings]\ndiscard = 0\nblock = 0.5\nsolver_tol = 1e-4\n")
    with pytest.raises(InputError, match="solver"):
        _config(BASE + '[settings]\nsolver = "cholesky"\n')


def test_the_iterative_path_needs_no_dense_matrix_memory():
    s = _settings(solver="iterative")
    assert spec.memory_bytes(4096, 0, spec.solver_used(4096, s)) < 2 ** 30
    assert spec.memory_bytes(4096, 0, "dense") > 10 * 2 ** 30


RUN = dict(zeta=1e-3, n=25, seed=3, discard=0.0, solver_tol=1e-10)


def _run(solver, c, nu, contact, steps, **settings):
    """``steps`` steps of N = 25 from a configuration with 10 touching pairs (the same start)."""
    pos, _ = scene(25, c, 0.0)
    s = spec.SETTINGS.validate(solver=solver, solver_tol=1e-10, contact=contact, discard=0.0,
                               block=steps * 0.005, **settings)
    return sim.run(sim.Model(25, c, 1e-3, nu, s), pos, steps)


@pytest.mark.parametrize("c,nu,contact", [(0.6, 0.5, "exact"), (0.6, 10.0, "lagged"), (0.4, 0.0, "exact")])
def test_a_run_on_the_iterative_path_follows_the_dense_run(c, nu, contact):
    """The same run (N = 25, a start with touching pairs) on both paths: eta and N1 of every step
    and the final positions agree far below 1e-6 (issue acceptance: <= 1e-6 over 2 strain units:
    benchmarks/bench_scale.py --equality)."""
    dense = _run("dense", c, nu, contact, 20)
    it = _run("iterative", c, nu, contact, 20)
    assert dense.summary["iterative"] == 0.0 and it.summary["iterative"] == 1.0
    assert math.isnan(dense.summary["solver_iters_mean"]) and 5 <= it.summary["solver_iters_mean"] <= 60
    assert np.array_equal(it.steps["contacts"], dense.steps["contacts"]) and dense.steps["contacts"].min() >= 2
    for key in ("eta", "n1"):
        assert rel(it.steps[key], dense.steps[key]) <= 1e-7, key
    assert np.abs(it.final - dense.final).max() <= 1e-7
    assert it.summary["contact_nonconverged"] == dense.summary["contact_nonconverged"] == 0
    # every evaluation with a candidate contact is a counted solve: four RK4 stages per step
    assert it.summary["contact_solves"] == dense.summary["contact_solves"] == 4 * 20
    assert it.summary["contact_solves_nonconverged"] == 0


def test_every_stage_s_contact_solve_that_does_not_converge_is_counted(monkeypatch):
    """With one outer iteration allowed the splitting cannot converge: every evaluation with a
    force-carrying contact fails, and the run counts all of them (all four RK4 stages), not only
    the first evaluation of each step (contact_nonconverged)."""
    from monostress.sd import contact
    monkeypatch.setattr(contact, "MAX_OUTER", 1)
    out = _run("iterative", 0.6, 10.0, "lagged", 10)
    s = out.summary
    assert s["contact_solves"] == 40
    assert s["contact_nonconverged"] == 10
    assert s["contact_solves_nonconverged"] == 40


def test_a_checkpoint_from_before_the_solve_counts_resumes_and_reports_them_missing(tmp_path):
    kw = dict(c=0.4, zeta=1e-2, nu=1.0, n=9, strain=0.7, seed=2, discard=0.0, block=0.35, solver="iterative")
    ref = sim.simulate(**kw)
    with pytest.raises(KeyboardInterrupt):
        sim.simulate(**kw, ctx=RunContext(checkpoint=_DieAfterSave(tmp_path / "ck.npz"), checkpoint_every=0.5))
    with np.load(tmp_path / "ck.npz") as z:
        old = {k: z[k] for k in z.files if k not in ("counter_contact_solves", "counter_contact_solves_nonconverged")}
    np.savez(tmp_path / "ck.npz", **old)
    out = sim.simulate(**kw, ctx=RunContext(checkpoint=CheckpointFile(tmp_path / "ck.npz"), checkpoint_every=0.5))
    assert out.summary["resumed_at_step"] == 50
    assert np.array_equal(out.steps["eta"], ref.steps["eta"])
    assert ref.summary["contact_solves"] > 0
    assert math.isnan(out.summary["contact_solves"]) and math.isnan(out.summary["contact_solves_nonconverged"])


def test_a_run_with_the_pairs_preconditioner_follows_the_dense_run_in_fewer_iterations():
    """preconditioner = "pairs" changes how the solves converge, not what they converge to."""
    dense = _run("dense", 0.6, 0.5, "exact", 6)
    its = {}
    for kind in ("self", "pairs"):
        it = _run("iterative", 0.6, 0.5, "exact", 6, preconditioner=kind)
        assert np.array_equal(it.steps["contacts"], dense.steps["contacts"])
        for key in ("eta", "n1"):
            assert rel(it.steps[key], dense.steps[key]) <= 1e-7, key
        assert np.abs(it.final - dense.final).max() <= 1e-7
        its[kind] = it.summary["solver_iters_mean"]
    assert its["pairs"] <= 0.85 * its["self"], its


def test_the_preconditioner_is_refused_where_nothing_iterates():
    with pytest.raises(InputError, match="preconditioner"):
        _config(BASE.replace("n = 500", "n = 25") + '[settings]\ndiscard = 0\nblock = 0.5\npreconditioner = "pairs"\n')
    with pytest.raises(InputError, match="preconditioner"):
        _config(BASE + '[settings]\npreconditioner = "jacobi"\n')
    plain = _ids(BASE + "[settings]\ndiscard = 0\nblock = 0.5\n")
    assert _ids(BASE + '[settings]\ndiscard = 0\nblock = 0.5\npreconditioner = "self"\n') == plain
    assert _ids(BASE + '[settings]\ndiscard = 0\nblock = 0.5\npreconditioner = "pairs"\n') != plain
    # at its default it is not even recorded (summaries and checkpoints stay as they were written
    # before it existed); away from it, it is
    runs = {v: expand(_config(BASE + f'[settings]\ndiscard = 0\nblock = 0.5\npreconditioner = "{v}"\n'))[0]
            for v in ("self", "pairs")}
    assert "preconditioner" not in runs["self"].settings and runs["pairs"].settings["preconditioner"] == "pairs"
    assert "solver_tol" in runs["self"].settings          # recorded since it was added


def test_a_setting_left_out_of_the_record_must_be_left_out_of_the_identity():
    from monostress.params import Param
    with pytest.raises(TypeError, match="recorded_at_default"):
        Param("x", str, default="a", recorded_at_default=False)


def test_lubrication_only_on_the_sparse_path_equals_dense():
    dense = _run("dense", 0.6, 0.5, "exact", 10, far_field="none")
    sparse = _run("iterative", 0.6, 0.5, "exact", 10, far_field="none")
    for key in ("eta", "n1", "n2"):
        assert rel(sparse.steps[key], dense.steps[key]) <= 1e-10, key
    assert np.abs(sparse.final - dense.final).max() <= 1e-10


class _DieAfterSave(CheckpointFile):
    """A checkpoint file whose first save is followed by a kill."""

    def save(self, arrays):
        super().save(arrays)
        raise KeyboardInterrupt


def test_an_iterative_run_resumes_bit_identically(tmp_path):
    """The warm start and the iteration counters travel with the checkpoint: a killed run resumes
    into exactly the uninterrupted run's numbers."""
    kw = dict(c=0.4, zeta=1e-2, nu=1.0, n=9, strain=0.7, seed=2, discard=0.0, block=0.35, solver="iterative")
    ref = sim.simulate(**kw)
    with pytest.raises(KeyboardInterrupt):
        sim.simulate(**kw, ctx=RunContext(checkpoint=_DieAfterSave(tmp_path / "ck.npz"), checkpoint_every=0.5))
    out = sim.simulate(**kw, ctx=RunContext(checkpoint=CheckpointFile(tmp_path / "ck.npz"), checkpoint_every=0.5))
    assert out.summary["resumed_at_step"] == 50
    for col in spec.STEP_COLUMNS:
        assert np.array_equal(out.steps[col], ref.steps[col]), col
    assert np.array_equal(out.final, ref.final)
    for key in ("solver_iters_mean", "solver_iters_max"):
        assert out.summary[key] == ref.summary[key]


@pytest.mark.heavy
def test_a_frictional_lagged_run_resumes_with_the_contact_start_bit_identically(tmp_path):
    """With lagged contacts and friction the contact solve starts from the previous evaluation's
    forces (Model.carry); the checkpoint carries them, so a killed run resumes into exactly the
    uninterrupted run's numbers."""
    # (contacts from step 55 on: the checkpoint at step 60 holds force-carrying ones)
    kw = dict(c=0.7, zeta=1e-3, nu=10.0, n=16, strain=0.7, seed=1, discard=0.0, block=0.35, solver="iterative",
              contact="lagged", solver_tol=1e-6)
    ref = sim.simulate(**kw)
    with pytest.raises(KeyboardInterrupt):
        sim.simulate(**kw, ctx=RunContext(checkpoint=_DieAfterSave(tmp_path / "ck.npz"), checkpoint_every=0.6))
    saved = np.load(tmp_path / "ck.npz")
    assert np.count_nonzero(saved["start_lam"] > 0) >= 1 and saved["start_t"].size == saved["start_lam"].size
    out = sim.simulate(**kw, ctx=RunContext(checkpoint=CheckpointFile(tmp_path / "ck.npz"), checkpoint_every=0.6))
    assert out.summary["resumed_at_step"] == 60
    for col in spec.STEP_COLUMNS:
        assert np.array_equal(out.steps[col], ref.steps[col]), col
    assert np.array_equal(out.final, ref.final)
    # and the start matters: the same run with every contact solve from zero is another trajectory
    model = sim.Model(16, 0.7, 1e-3, 10.0, spec.SETTINGS.validate({k: kw[k] for k in ("solver", "contact",
                                                                                        "solver_tol")}))
    assert model.carry
    model.carry = False
    cold = sim.run(model, cell.random_configuration(16, 0.7, 1, gap=spec.START_GAP).pos, 70)
    assert not np.array_equal(cold.steps["eta"], ref.steps["eta"])
    assert np.abs(cold.steps["eta"] - ref.steps["eta"]).max() <= 1e-4 * np.abs(ref.steps["eta"]).max()


def test_the_run_model_uses_the_matrix_free_far_field():
    model = sim.Model(9, 0.4, 1e-2, 0.0, spec.SETTINGS.validate(solver="iterative", far_field_every=1))
    conf = cell.random_configuration(9, 0.4, 1)
    model(conf.pos, 0.0)
    assert type(model._far.op).__name__ == "MobilityOperator"     # never the dense adapter
    assert model.solver_log.solves == 1 and model.warm is not None and model.warm.shape == (54,)


@pytest.mark.parametrize("nu", [0.0, 0.5, 10.0])
def test_the_splitting_on_the_exact_lubrication_response_is_the_dense_solution(nu):
    """With far_field = "none" the splitting's D0 is the exact D: its active-set solution equals
    the dense PGS on every candidate to the PGS tolerance."""
    zeta, gamma = 1e-3, 0.3
    pos, box = scene(25, 0.6, gamma)
    dense = sv.System(pos, box, gamma, far_field="none")
    lub = LubricationSystem(pos, box, gamma)
    cands = ct.candidates_among(lub.pairs, zeta + 0.04)
    a = ct.solve_contacts(dense, cands, zeta, nu, "exact")
    b = ct.solve_contacts(lub, cands, zeta, nu, "exact")
    assert a.active >= 2 and b.active == a.active and 0 < b.sweeps < 5
    assert rel(b.lam, a.lam) <= 1e-8 and rel(b.force, a.force) <= 1e-8
    if nu > 0:
        assert rel(b.t, a.t) <= 1e-8


def test_sparse_jacobian_equals_the_dense_one():
    pos, box = scene(25, 0.6, 0.0)
    cands = ct.candidates(pos, box, 0.0, 0.2)
    for tangential in (False, True):
        dense = ct.jacobian(cands, 25, tangential)
        sparse = ct.jacobian(cands, 25, tangential, sparse=True)
        assert np.array_equal(sparse.toarray(), dense)


def test_the_compiled_monte_carlo_sweep_is_its_python_twin():
    rng = np.random.default_rng(4)
    start = cell.random_configuration(16, 0.5, 5, sweeps=0).pos
    a, b = start.copy(), start.copy()
    L = cell.box_side(16, 0.5)
    for _ in range(5):
        order, moves = rng.permutation(16), rng.uniform(-1.0, 1.0, (16, 2))
        assert cell._mc_sweep(a, order, moves, 0.4, L, 2.05) == cell.mc_sweep_python(b, order, moves, 0.4, L, 2.05)
        assert np.array_equal(a, b)


@pytest.mark.parametrize("n,c", [(256, 0.2), (300, 0.4), (400, 0.7)])
def test_the_tree_pair_search_is_the_full_search_row_for_row(n, c, monkeypatch):
    """find_pairs from TREE_FROM_N on (k-d tree candidates in the sheared lattice coordinates)
    returns exactly the O(N^2) search's arrays, in its order, at every strain and cut-off."""
    from monostress.sd import nearfield as nf
    pos = cell.random_configuration(n, c, 3, sweeps=5).pos
    box = cell.box_side(n, c)
    for gamma in (0.0, 0.3, -0.49, 0.7, 12.45):
        for cut in (2.3, 4.0, 6.0):
            monkeypatch.setattr(nf, "TREE_FROM_N", 2)
            tree = nf.find_pairs(pos, box, gamma, cut)
            monkeypatch.setattr(nf, "TREE_FROM_N", 10 ** 9)
            full = nf.find_pairs(pos, box, gamma, cut)
            assert len(full[0]) > 10 and all(np.array_equal(a, b) for a, b in zip(tree, full)), (gamma, cut)


def test_a_search_among_the_candidates_of_a_larger_cut_off_is_the_full_search_after_small_moves():
    """find_pairs among candidate_pairs(cut + margin) of the positions before every sphere moved by
    less than margin / 2 returns exactly a fresh search's arrays (what push_apart relies on)."""
    from monostress.sd import nearfield as nf
    rng = np.random.default_rng(4)
    pos = cell.random_configuration(300, 0.6, 2, gap=0.01, sweeps=5).pos
    box = cell.box_side(300, 0.6)
    for gamma in (0.0, 0.4, -0.3):
        among = nf.candidate_pairs(pos, box, gamma, 2.0 + 0.3)
        moved = pos + rng.uniform(-0.1, 0.1, pos.shape)                    # |move| < 0.15 = 0.3 / 2
        fresh = nf.find_pairs(moved, box, gamma, 2.0)
        reused = nf.find_pairs(moved, box, gamma, 2.0, among=among)
        assert len(fresh[0]) > 20 and all(np.array_equal(a, b) for a, b in zip(fresh, reused)), gamma
    assert nf.candidate_pairs(pos[:100], box, 0.0, 2.3) is None            # below TREE_FROM_N: the full search


def test_push_apart_is_the_pass_by_pass_search_bit_for_bit(monkeypatch):
    """push_apart's one k-d tree for all passes against the same passes each searching afresh
    (no candidates handed on: find_pairs builds its own tree every pass), on overlaps that need
    several passes; and the candidates are searched once, not once per pass."""
    from monostress.sd import contact
    zeta, n, c = 1e-3, 300, 0.6
    box = cell.box_side(n, c)
    pos = cell.random_configuration(n, c, 6, gap=0.01, sweeps=5).pos
    ct = contact.candidates(pos, box, 0.25, 0.1)
    assert len(ct) > 20
    # squeeze the 20 nearest pairs to 0.2-0.8 zeta inside contact: their neighbours then overlap too
    near = np.argsort(ct.gap)[:20]
    squeeze = (ct.gap[near] - zeta * np.linspace(0.2, 0.8, 20))[:, None] * ct.n[near] * 0.5
    np.add.at(pos, ct.i[near], squeeze)
    np.add.at(pos, ct.j[near], -squeeze)
    trees, passes = [], []
    shipped_tree, shipped_candidates = contact.candidate_pairs, contact.candidates
    monkeypatch.setattr(contact, "candidate_pairs", lambda *a: trees.append(1) or shipped_tree(*a))
    monkeypatch.setattr(contact, "candidates", lambda *a, **k: passes.append(1) or shipped_candidates(*a, **k))
    new, count, depth = contact.push_apart(pos, box, 0.25, zeta)
    assert count >= 20 and depth > 0.5 and len(passes) >= 3 and len(trees) == 1
    monkeypatch.setattr(contact, "candidate_pairs", lambda *a: None)       # a fresh search every pass
    fresh = contact.push_apart(pos, box, 0.25, zeta)
    assert np.array_equal(new, fresh[0]) and (count, depth) == fresh[1:]


def test_cluster_labels_from_the_tree_search_are_the_all_pairs_ones(monkeypatch):
    from monostress.sd import nearfield as nf
    for c, gamma in ((0.4, 0.3), (0.6, -0.45)):
        pos = cell.random_configuration(300, c, 5, gap=0.02, sweeps=5).pos
        box = cell.box_side(300, c)
        tree = cell.cluster_labels(pos, box, gamma)
        monkeypatch.setattr(nf, "TREE_FROM_N", 10 ** 9)
        full = cell.cluster_labels(pos, box, gamma)
        monkeypatch.undo()
        assert tree.max() < 290 and np.array_equal(tree, full)


#: The signature of a checkpoint written before the ``preconditioner`` setting existed (the dense
#: run at zeta = 1e-2, c = 0.65, N = 400 of configs/dense_z1e-2_nu0_s1.toml, checkpoint format 8).
OLD_SIGNATURE = (
    '{"block": 2.5, "c": 0.65, "checkpoint_format": 8, "contact": "lagged", "discard": 10.0, "dt": 0.01, '
    '"ewald_tol": 0.0001, "far_field": "ewald", "far_field_every": 1, "iterations": 3, "lub_cutoff": 4.0, '
    '"model": "sd-1", "n": 400, "nu": 0.0, "overlap_every": 1, "save_every": 10, "seed": 1, "solver": "iterative", '
    '"solver_tol": 1e-05, "strain": 20.0, "zeta": 0.01}')


def test_checkpoints_written_before_a_later_setting_keep_their_signature():
    import json
    old = json.loads(OLD_SIGNATURE)
    params = {k: old[k] for k in ("c", "zeta", "nu", "n", "strain", "seed")}
    settings = {k: v for k, v in old.items() if k in spec.SETTINGS.names}
    p, s = spec.PARAMS.record(params), spec.SETTINGS.validate(settings)
    model = sim.Model(p.n, p.c, p.zeta, p.nu, s)
    assert sim.checkpoint_signature(p, s, model) == OLD_SIGNATURE
    s2 = spec.SETTINGS.validate({**settings, "preconditioner": "pairs", "start": "disordered"})
    signed = json.loads(sim.checkpoint_signature(p, s2, sim.Model(p.n, p.c, p.zeta, p.nu, s2)))
    assert signed["preconditioner"] == "pairs" and signed["start"] == "disordered"


@pytest.mark.parametrize("solver", ["dense", "iterative"])
def test_under_relaxed_friction_gives_the_same_run(solver):
    """friction_relaxation changes how the contact solve converges, not its solution: the same
    frictional run (N = 25 with touching pairs, nu = 10) with relax 0.5 follows the plain one."""
    plain = _run(solver, 0.6, 10.0, "lagged", 20)
    damped = _run(solver, 0.6, 10.0, "lagged", 20, friction_relaxation=0.5)
    assert plain.summary["contact_solves"] == damped.summary["contact_solves"] == 80
    assert damped.summary["contact_solves_nonconverged"] == plain.summary["contact_solves_nonconverged"] == 0
    assert plain.steps["sticking"].max() >= 1          # friction does act
    for key in ("eta", "n1"):
        assert rel(damped.steps[key], plain.steps[key]) <= 1e-7, key
    assert np.abs(damped.final - plain.final).max() <= 1e-7


@pytest.mark.parametrize("name,value", [("friction_relaxation", "0.5"), ("friction_solver", '"cascade"')])
def test_friction_settings_are_refused_without_friction(name, value):
    settings = f'[settings]\ndiscard = 0\nblock = 0.5\ncontact = "lagged"\n{name} = {value}\n'
    with pytest.raises(InputError, match=name):
        _config(BASE + settings)                                    # nu = 0
    assert len(_ids(BASE.replace("nu = 0.0", "nu = 10.0") + settings)) == 1


@pytest.mark.parametrize("solver", ["dense", "iterative"])
def test_friction_cascade_runs_and_matches_plain_where_nothing_wedges(solver):
    """friction_solver = "cascade" in a run (N = 25 with touching pairs, nu = 10): every contact
    solve converges, and where plain Gauss-Seidel converges too and no contact wedges the two
    runs follow each other (its refusal without friction: the test above)."""
    plain = _run(solver, 0.6, 10.0, "lagged", 20)
    cascade = _run(solver, 0.6, 10.0, "lagged", 20, friction_solver="cascade")
    assert cascade.summary["contact_solves_nonconverged"] == 0
    for key in ("eta", "n1"):
        assert rel(cascade.steps[key], plain.steps[key]) <= 1e-7, key
