"""One Stokesian Dynamics simulation of the sheared monolayer of rough spheres (paper section 3).

``simulate(c, zeta, nu, n, strain, seed, **settings)`` (the Python entry point; the ``sd`` study
kind calls :func:`run_point` with values its config already checked) places n spheres at random in the square
periodic cell at area fraction c (:func:`.cell.random_configuration`), shears it (gammadot = 1,
Lees-Edwards) for ``strain`` strain units with fixed-step RK4 (:func:`.integrate.rk4_step`), and
returns the time series and block statistics of the bulk stress (docs/sd.md).

Every velocity evaluation is one SD solve with the contact forces of the chosen method
(:mod:`.contact`): dense (:class:`.solve.System`) or, with ``solver`` resolving to
``"iterative"`` (:func:`.spec.solver_used`), :class:`.solve_iterative.IterativeSystem` with the
matrix-free far field (docs/sd_scale_solve.md section 6); the observables of a step are those of its first RK4 stage,
i.e. of the configuration at the start of the step: eta = Sigma_12, N1 = Sigma_11 - Sigma_22,
N2 = Sigma_22 - Sigma_33 (hydrodynamic stresslets plus contact-force dipoles), the number of
contacts carrying force, the smallest surface gap and (at saved steps) the mean cluster size
<m> = N/N_c with gap < 0.1 (eq. 3.3).

Integrity: after each step, pairs closer than zeta are moved back to zeta (``push_apart``,
every ``overlap_every`` steps; counted, with their largest relative depth); a step whose RK4
stages make spheres overlap is redone in halves (``substeps`` counts the extra steps, at most
five halvings); a gap <= 0 after a step or a non-finite value stops the run with
:class:`SimulationError`.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from dataclasses import asdict, dataclass, field

import numpy as np
import pandas as pd

from ..errors import InputError, OverlapError
from ..runcontext import NO_CONTEXT, RunContext
from ..stats import autocorrelation_time, block_statistics, mean_error, n_blocks
from . import spec
from .cell import box_side, mean_cluster_size, random_configuration, reset_strain
from .checkpoint import FORMAT as CHECKPOINT_FORMAT
from .checkpoint import SERIES_COLUMNS, STEP_COLUMNS, Counters, Resume, pack, unpack
from .clusters import cluster_sizes, frame_statistics
from .contact import TOUCH, ContactSolution, candidates, candidates_among, lag, push_apart, solve_contacts
from .farfield import ewald_setup
from .frames import Frame, contact_frame_arrays
from .integrate import State, rk4_step
from .solve import System, result
from .solve_iterative import IterativeSystem
from .spec import COMPLEMENTARITY, MODEL_VERSION, PARAMS, SETTINGS

__all__ = ["MODEL_VERSION", "PARAMS", "SETTINGS", "Evaluation", "Model", "ModelWarning", "SimOutput",
           "SimulationError", "run", "run_point", "simulate"]


class ModelWarning(UserWarning):
    """The run is allowed but outside the range where the model has been shown to be meaningful."""


class SimulationError(RuntimeError):
    """The run cannot go on (spheres overlap, a non-finite value): the message says when and why."""


@dataclass
class Evaluation:
    """One velocity evaluation: absolute velocities and the stress of the configuration."""

    u: np.ndarray
    eta: float
    n1: float
    n2: float
    contacts: int
    sticking: int            # of those contacts, how many stick (|t| < nu lam)
    min_gap: float
    sweeps: int
    omega: np.ndarray = field(repr=False, default=None)       # rotation rates (N,)
    contact: ContactSolution = field(repr=False, default=None)
    parts: dict = field(repr=False, default=None)             # {part: (eta, n1, n2)} if asked for


class Model:
    """The velocity field of the cell: positions and strain -> sphere velocities (one SD solve
    with contact forces). Everything a run needs beyond the state."""

    def __init__(self, n: int, c: float, zeta: float, nu: float, settings, shear_rate: float = 1.0):
        """``settings``: a :data:`SETTINGS` record (``SETTINGS.validate({...})``)."""
        self.n, self.c, self.zeta, self.nu = n, c, zeta, float(nu)
        self.s = settings
        self.shear_rate = float(shear_rate)
        self.far_every = settings.far_field_every if settings.far_field == "ewald" else 0
        self._step = 0
        self.box = box_side(n, c)
        # exact contacts look ahead one step (speculative contact; |w| < 4 for any pair that
        # matters: twice the affine approach speed of touching spheres, docs/sd.md section 4)
        self.reach = zeta + 4.0 * settings.dt if settings.contact in COMPLEMENTARITY \
            else zeta * (1.0 + 2.0 * TOUCH)
        self._far = None
        self.solver = spec.solver_used(n, SETTINGS.as_dict(settings))
        self.warm = None            # iterative solver: the last shear solve's far-field forces (x0)
        # iterative solver, lagged contacts with friction: the contact solve starts from the last
        # evaluation's forces (21-28 % fewer far-field products; with exact contacts 9-13 % more,
        # so not there: docs/sd_scale_solve.md section 5)
        self.carry = self.solver == "iterative" and settings.far_field == "ewald" and self.nu > 0.0 \
            and settings.contact == "lagged"
        self.contact_start = None   # that ContactSolution (with carry only)
        self.solver_log = SolverCounts()
        self.contact_log = ContactCounts()
        self.lagged = settings.contact == "lagged"
        self._h = settings.dt       # length of the (sub)step being taken (lagged contacts)
        self._base = None           # lagged: the candidate contacts at the start of that (sub)step
        # the system (near field, factorisation, shear solve) of the latest (sub)step's start
        # configuration: a step split after an overlapping stage starts its first half there again
        self._start_key = None
        self._start_system = None
        self._at_start = False

    def begin_substep(self, h: float) -> None:
        """Called before every RK4 (sub)step of length ``h`` (halved steps included): the lagged
        contact method takes the gaps of the configuration it starts from."""
        self._h = h
        self._base = None
        self._at_start = True

    def new_step(self) -> None:
        """Called before each time step: with ``far_field_every = k``, the first evaluation of
        steps 0, k, 2k, ... rebuilds the far field; the others reuse it."""
        if self.far_every == 0 or self._step % self.far_every == 0:
            self._far = None
        self._step += 1
        self._start_key = self._start_system = None

    def __call__(self, pos: np.ndarray, gamma: float, parts: bool = False) -> Evaluation:
        s = self.s
        g = reset_strain(gamma)
        key = None
        if self._at_start:
            self._at_start = False
            key = (np.asarray(pos, dtype=float).tobytes(), g)
        reuse = key is not None and key == self._start_key
        if reuse:
            # the first stage of a halved step is the configuration of the step it halves, whose
            # system (near field, factorisation, far field, shear solve) depends on neither the
            # step length nor the contact forces: only the contact solve is done again
            system = self._start_system
            if self.solver == "iterative":
                self.warm = system.warm_start
        elif self.solver == "iterative":
            system = IterativeSystem(pos, self.box, g, far_field=s.far_field, lub_cutoff=s.lub_cutoff,
                                     tol=s.ewald_tol, shear_rate=self.shear_rate, far=self._far, operator="fast",
                                     solver_tol=s.solver_tol, x0=self.warm,
                                     preconditioner=s.preconditioner)
            self.warm = system.warm_start
        else:
            setup = ewald_setup(self.box, g, s.ewald_tol) if s.far_field == "ewald" and self._far is None else None
            system = System(pos, self.box, g, far_field=s.far_field, lub_cutoff=s.lub_cutoff,
                            tol=s.ewald_tol, setup=setup, shear_rate=self.shear_rate, far=self._far)
        if key is not None and not reuse:
            self._start_key, self._start_system = key, system
        log = getattr(system, "log", None)
        done = log.solves if reuse and log is not None else 0      # solves counted already
        if self.far_every:
            self._far = system.far
        # the contact candidates are among the lubricated pairs unless the reach exceeds the cut-off
        ct = candidates_among(system.pairs, self.reach) if 2.0 + self.reach <= s.lub_cutoff \
            else candidates(pos, self.box, g, self.reach)
        lagged_gap = None
        if self.lagged:
            if self._base is None:
                self._base = ct
            lagged_gap = lag(ct, self._base)
        sol = solve_contacts(system, ct, self.zeta, self.nu, s.contact, dt=self._h if self.lagged else s.dt,
                             iterations=s.iterations, lagged_gap=lagged_gap, start=self.contact_start,
                             relax=s.friction_relaxation, friction_solver=s.friction_solver)
        if self.carry:
            self.contact_start = sol
        self.contact_log.add(sol)
        res = result(system, pos, self.box, sol.force, sol.dipole, parts=parts)
        if self.solver == "iterative" and s.far_field == "ewald":
            self.solver_log.add(system.log.iterations[done:])
        r = system.pairs[2]
        gaps = np.hypot(r[:, 0], r[:, 1]) - 2.0
        return Evaluation(res.u, res.eta, res.n1, res.n2, sol.active, int(np.count_nonzero(sol.sticking(self.nu))),
                          float(gaps.min()) if len(gaps) else math.inf, sol.sweeps, res.omega, sol, res.parts)


@dataclass
class SolverCounts:
    """GMRES iterations of the iterative path: their sum, the number of solves, the largest."""

    iterations: int = 0
    solves: int = 0
    largest: int = 0

    def add(self, iterations) -> None:
        self.iterations += int(sum(iterations))
        self.solves += len(iterations)
        self.largest = max([self.largest, *iterations])


@dataclass
class ContactCounts:
    """Contact solves of every evaluation that had a candidate contact, and those that did not
    converge (``ContactSolution.sweeps < 0``); -1 for unknown (a resume from an older checkpoint)."""

    solves: int = 0
    nonconverged: int = 0

    def add(self, sol) -> None:
        if self.solves >= 0 and len(sol.contacts):
            self.solves += 1
            self.nonconverged += sol.sweeps < 0


@dataclass
class SimOutput:
    """``summary``: one mapping of numbers; ``series``: saved steps; ``blocks``: block means;
    ``final``: the last centres; ``steps``: per-step eta, n1, n2, contacts, sticking, min_gap and
    the stress parts; ``cluster_sizes``: the cluster-size histogram of the averaging window. As a
    study run's output: ``results`` (the summary) and ``tables`` (series, blocks, cluster_sizes)."""

    summary: dict
    series: pd.DataFrame
    blocks: pd.DataFrame
    final: np.ndarray = field(repr=False, default=None)
    steps: dict = field(repr=False, default=None)
    cluster_sizes: pd.DataFrame = field(repr=False, default=None)

    @property
    def results(self) -> dict:
        return self.summary

    @property
    def tables(self) -> dict:
        return {"series": self.series, "blocks": self.blocks, "cluster_sizes": self.cluster_sizes}


def simulate(c: float, zeta: float, nu: float, n: int = 25, strain: float = 200.0, seed: int = 1, *,
             ctx: RunContext = NO_CONTEXT, **settings) -> SimOutput:
    """Run one simulation (module docstring) from Python: every value is checked first
    (:data:`PARAMS`, :data:`SETTINGS`, :func:`.spec.validate`; :class:`InputError` naming the
    key), the advisories of :func:`.spec.advise` are issued as :class:`ModelWarning`, then
    :func:`run_point`. ``ctx``: checkpoints and progress (:class:`~monostress.runcontext.RunContext`).
    Raises :class:`SimulationError` if the run breaks down."""
    p = PARAMS.as_dict(PARAMS.validate(c=c, zeta=zeta, nu=nu, n=n, strain=strain, seed=seed))
    s = SETTINGS.as_dict(SETTINGS.validate(settings))
    s.update(spec.adapt(p, s, set(SETTINGS.names) - set(settings)))   # as a sweep config does
    for _, message in spec.advise(p, s):
        warnings.warn(message, ModelWarning, stacklevel=2)
    for key, message in spec.validate(p, s):
        raise InputError(f"{key}: {message}", key=key, value=p.get(key, s.get(key)))
    return run_point(p, s, ctx)


def run_point(params, settings, ctx: RunContext = NO_CONTEXT) -> SimOutput:
    """The run of the ``sd`` study kind: ``params`` and ``settings`` are mappings whose values
    have been checked (a sweep config's grid point); builds the cell and the model and steps it
    (:func:`run`)."""
    p, s = PARAMS.record(params), SETTINGS.record(settings)
    model = Model(p.n, p.c, p.zeta, p.nu, s)
    conf = random_configuration(p.n, p.c, p.seed, gap=spec.required_start_gap(p.zeta), start=s.start)
    return run(model, conf.pos, int(round(p.strain / s.dt)), ctx=ctx, signature=checkpoint_signature(p, s, model))


def checkpoint_signature(p, s, model: Model) -> str:
    """The signature of a run's checkpoints: model version, format, parameters and the recorded
    settings (a setting declared ``recorded_at_default = False`` only away from its default, so
    that the checkpoints of runs under way when it was added stay valid)."""
    settings = {k: v for k, v in SETTINGS.as_dict(s).items()
                if SETTINGS[k].recorded_at_default or v != SETTINGS[k].default}
    # a run whose contact solve starts from the previous forces resumes only from checkpoints
    # that hold them (written since Model.carry; the signature of every other run is unchanged)
    carry = {"contact_start": True} if model.carry else {}
    return json.dumps({"model": MODEL_VERSION, "checkpoint_format": CHECKPOINT_FORMAT,
                       **PARAMS.as_dict(p), **settings, **carry}, sort_keys=True)


#: A step whose RK4 stages make spheres overlap is redone as two half steps, recursively, down
#: to dt / 2**MAX_HALVINGS; then the run stops with SimulationError.
MAX_HALVINGS = 5


def _step(model, velocity, state, dt, box, rate, k, depth=0):
    """One RK4 step, split in halves where a stage position overlaps (counted: the number of
    extra steps taken). Steps without overlap are exactly :func:`rk4_step`."""
    try:
        model.begin_substep(dt)
        return rk4_step(velocity, state, dt, box, rate), 0
    except OverlapError as exc:
        if depth >= MAX_HALVINGS:
            raise SimulationError(f"spheres overlap in the RK4 stages of step {k + 1} (strain "
                                  f"{state.time:.6g}) even at dt/{2 ** depth:g}: {exc}") from None
    mid, n1 = _step(model, velocity, state, 0.5 * dt, box, rate, k, depth + 1)
    end, n2 = _step(model, velocity, mid, 0.5 * dt, box, rate, k, depth + 1)
    return end, n1 + n2 + 1


class _FirstStage:
    """The model as RK4 calls it (positions, strain -> velocities), keeping the evaluation of the
    first stage of the current step: the configuration at the step's start, whose observables
    (with the stress parts) are the step's (with halved steps, the first stage of the first half)."""

    def __init__(self, model: Model):
        self.model = model
        self.first: Evaluation | None = None

    def start_step(self) -> None:
        self.first = None
        self.model.new_step()

    def __call__(self, pos: np.ndarray, gamma: float) -> np.ndarray:
        ev = self.model(pos, gamma, parts=self.first is None)
        if self.first is None:
            self.first = ev
        return ev.u


def run(model: Model, pos0: np.ndarray, steps: int, gamma0: float = 0.0, ctx: RunContext = NO_CONTEXT,
        signature: str = "") -> SimOutput:
    """``steps`` RK4 steps of ``model`` from centres ``pos0`` at strain ``gamma0`` (the strain
    advances at the model's shear rate); observables, blocks and summary as :func:`simulate`.
    With ``ctx.checkpoint`` the state is handed to it every ``ctx.checkpoint_every`` strain units
    (at step boundaries where a reused far field is rebuilt anyway, so that a resume is
    bit-identical), and a run finding a state of the same ``signature`` there resumes from it;
    ``ctx.progress(strain_done, strain_total)`` is called every 100 steps; with
    ``ctx.trajectory``, a :class:`~.frames.Frame` is handed to it every ``ctx.trajectory_every``
    steps (and at the last step)."""
    s = model.s
    dt = s.dt
    box = model.box
    velocity = _FirstStage(model)
    r = Resume(0, State(np.array(pos0, dtype=float), float(gamma0), 0.0), 0,
               {k: np.empty(steps) for k in STEP_COLUMNS}, [], Counters(), sizes=np.zeros(len(pos0) + 1, np.int64))
    sink = ctx.checkpoint
    found = unpack(sink.load(), signature) if sink is not None else None
    if found is not None:
        for name in STEP_COLUMNS:
            r.columns[name][:found.k] = found.columns[name]
        r = Resume(found.k, found.state, found.model_step, r.columns, found.saved, found.counters, found.warm,
                   found.sizes, found.contact_start)
        model._step = r.model_step
    k0, cnt, cols, saved, sizes = r.k, r.counters, r.columns, r.saved, r.sizes
    # the averaging window of the cluster-size histogram: discard <= strain < the last whole block's end
    window = (s.discard - 1e-9, s.discard + n_blocks(steps * dt, s.discard, s.block) * s.block - 1e-9)
    state = r.state
    every = max(1, int(round(ctx.checkpoint_every / dt)))
    if model.far_every > 1:
        every = max(model.far_every, every - every % model.far_every)
    model(state.pos, state.gamma)   # compile / load the numba kernels outside the timed loop
    model.warm = r.warm             # (and undo what that evaluation left for the next one)
    model.contact_start = r.contact_start
    model.solver_log = SolverCounts(cnt.solver_iterations, cnt.solver_solves, cnt.solver_iters_max)
    model.contact_log = ContactCounts(cnt.contact_solves, cnt.contact_solves_nonconverged)
    wall0, cpu0 = cnt.wall_s, cnt.cpu_s
    angle = np.zeros(len(state.pos)) if ctx.trajectory is not None else None
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(k0, steps):
        velocity.start_step()
        new, n_sub = _step(model, velocity, state, dt, box, model.shear_rate, k)
        cnt.substeps += n_sub
        ev = velocity.first
        if angle is not None:
            if k % ctx.trajectory_every == 0 or k == steps - 1:
                ctx.trajectory(Frame(k, state.time, box, reset_strain(state.gamma), state.pos.copy(), angle.copy(),
                                     ev.eta, ev.n1, ev.n2, *contact_frame_arrays(ev.contact, model.nu)))
            angle += dt * ev.omega
        for name in spec.OBSERVABLES:
            cols[name][k] = getattr(ev, name)
        for i, q in enumerate(("eta", "n1", "n2")):
            for part in spec.PARTS:
                cols[f"{q}_{part}"][k] = ev.parts[part][i]
        cnt.contact_nonconverged += ev.sweeps < 0
        if k % s.save_every == 0:
            tilt = reset_strain(state.gamma)
            # cell.mean_cluster_size (nearest images) stays beside clusters.frame_statistics (every
            # image): they differ only in cells smaller than 2 (2 + gap) / (1 - |tilt|), and the
            # stored "cluster" of those runs must not change
            cl = frame_statistics(state.pos, box, tilt)
            saved.append((k, state.time, ev.eta, ev.n1, ev.n2, ev.contacts, ev.min_gap,
                          mean_cluster_size(state.pos, box, tilt), cl["largest_fraction"], cl["spans"]))
            if window[0] <= state.time < window[1]:
                sizes += np.bincount(cluster_sizes(cl["labels"]), minlength=len(sizes))
        pos = new.pos
        if not (np.all(np.isfinite(pos)) and math.isfinite(ev.eta)):
            raise SimulationError(f"non-finite positions or stress at step {k + 1} (strain {new.time:.6g})")
        if (k + 1) % s.overlap_every == 0:
            pos, n_pushed, dep = push_apart(pos, box, new.gamma, model.zeta)
            cnt.overlap_corrections += n_pushed
            cnt.max_overlap_depth = max(cnt.max_overlap_depth, dep)
            if dep >= 1.0:
                raise SimulationError(f"spheres overlap (surface gap <= 0) at step {k + 1} (strain "
                                      f"{new.time:.6g}): reduce dt = {dt}")
        state = State(pos, new.gamma, new.time)
        if ctx.progress is not None and (k + 1) % 100 == 0:
            ctx.progress((k + 1) * dt, steps * dt)
        if sink is not None and (k + 1) % every == 0 and k + 1 < steps:
            _count(cnt, model, wall0 + time.perf_counter() - t0, cpu0 + time.process_time() - c0)
            sink.save(pack(signature, Resume(k + 1, state, model._step, cols, saved, cnt, model.warm, sizes,
                                             model.contact_start)))
    _count(cnt, model, wall0 + time.perf_counter() - t0, cpu0 + time.process_time() - c0)
    out = _summarise(cols, saved, cnt, s, steps, dt, box, k0, model.solver)
    if sink is not None:
        sink.clear()
    return SimOutput(*out, state.pos, cols, _size_table(sizes, saved, window))


def _size_table(sizes: np.ndarray, saved: list, window: tuple[float, float]) -> pd.DataFrame:
    """The cluster-size histogram of the saved steps inside the averaging window: one row per size
    m that occurred, with the number of clusters of that size summed over those steps, the number
    of steps (frames) and of spheres counted (N x frames). n_m = clusters / spheres."""
    frames = sum(1 for row in saved if window[0] <= row[1] < window[1])
    m = np.flatnonzero(sizes)
    n = len(sizes) - 1
    return pd.DataFrame({"m": m.astype(np.int64), "clusters": sizes[m].astype(np.int64),
                         "frames": np.full(len(m), frames, np.int64), "spheres": np.full(len(m), n * frames, np.int64)})


def _count(cnt: Counters, model: Model, wall: float, cpu: float) -> None:
    cnt.wall_s, cnt.cpu_s = wall, cpu
    log = model.solver_log
    cnt.solver_iterations, cnt.solver_solves, cnt.solver_iters_max = log.iterations, log.solves, log.largest
    cnt.contact_solves, cnt.contact_solves_nonconverged = model.contact_log.solves, model.contact_log.nonconverged


def _summarise(cols, saved, cnt: Counters, s, steps: int, dt: float, box: float, k0: int, solver: str):
    """The series table, the block table and the summary of a finished run."""
    strain_at = np.arange(steps) * dt
    series = pd.DataFrame(saved, columns=list(SERIES_COLUMNS))
    series["contacts"] = series["contacts"].astype(np.int64)
    series["step"] = series["step"].astype(np.int64)
    values = {k: cols[k] for k in ("eta", "n1", "n2", "contacts", "sticking")}
    blocks = block_statistics(strain_at, values, s.discard, s.block, steps * dt)
    # cluster statistics exist at saved steps only: their block means come from there
    cb = block_statistics(series["strain"].to_numpy(), {"cluster": series["cluster"].to_numpy(),
                                                        "largest": series["largest"].to_numpy(),
                                                        "spanning": series["spans"].to_numpy()},
                          s.discard, s.block, steps * dt)
    for name in ("cluster", "largest", "spanning"):
        blocks[name] = cb[name].to_numpy()[:len(blocks)] if len(cb) >= len(blocks) else math.nan
    parts = block_statistics(strain_at, {k: cols[k] for k in spec.PART_COLUMNS}, s.discard, s.block, steps * dt)
    for name in spec.PART_COLUMNS:
        blocks[name] = parts[name].to_numpy()
    summary = {}
    for name in ("eta", "n1", "n2", "contacts", "sticking", "cluster", "largest", "spanning", *spec.PART_COLUMNS):
        mean, err, std, _ = mean_error(blocks[name] if len(blocks) else (), skip_nan=False)
        key = {"contacts": "contacts_mean", "sticking": "sticking_mean", "cluster": "cluster_mean",
               "largest": "largest_mean", "spanning": "spanning_mean"}.get(name, name)
        summary[key] = mean
        if name not in ("contacts", "sticking"):
            summary[f"{name}_err"] = err
            summary[f"{name}_std"] = std
    # the fraction of force-carrying contacts that stick: docs/sd.md, "What a run reports"
    summary["sticking_fraction"] = summary["sticking_mean"] / summary["contacts_mean"] \
        if summary["contacts_mean"] > 0.0 else math.nan
    # independence of the blocks: integrated autocorrelation times (strain units) after the discard
    keep = strain_at >= s.discard - 1e-9
    tau = {name: autocorrelation_time(cols[name][keep]) * dt for name in ("eta", "n1")}
    c = asdict(cnt)
    summary.update(
        nblocks=len(blocks), steps=steps, wall_s=c["wall_s"], cpu_s=c["cpu_s"],
        ms_per_step=1e3 * c["wall_s"] / max(steps - k0, 1),
        min_gap=float(np.min(cols["min_gap"])), overlap_corrections=c["overlap_corrections"],
        max_overlap_depth=c["max_overlap_depth"], contact_nonconverged=c["contact_nonconverged"],
        substeps=c["substeps"], box=box, eta_tau=tau["eta"], n1_tau=tau["n1"],
        blocks_short=float(any(s.block < 2.0 * t for t in tau.values() if math.isfinite(t))),
        resumed_at_step=k0, iterative=float(solver == "iterative"),
        solver_iters_mean=c["solver_iterations"] / c["solver_solves"] if c["solver_solves"] else math.nan,
        solver_iters_max=float(c["solver_iters_max"]) if c["solver_solves"] else math.nan,
        contact_solves=float(c["contact_solves"]) if c["contact_solves"] >= 0 else math.nan,
        contact_solves_nonconverged=float(c["contact_solves_nonconverged"]) if c["contact_solves"] >= 0
        else math.nan,
    )
    return summary, series, blocks
