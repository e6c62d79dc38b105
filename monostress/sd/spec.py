"""What one Stokesian Dynamics run takes: its parameters and numerical settings, declared once
(:class:`~monostress.params.Schema`), the checks that need several of them together, and the
advisories of the validated range. Light on purpose (no numerics imported): the study tool, the
CLI and the config loader read it without loading the solver. The run itself is
:func:`monostress.sd.simulate.run` (docs/sd.md).
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Mapping
from typing import Any

from ..params import NU, ZETA, Param, Schema, format_value

#: Bump whenever a change alters any simulated number (part of every run's identity).
MODEL_VERSION = "sd-1"

#: Square close packing of discs: the largest area fraction of a square lattice (refused at and
#: above it).
C_MAX = math.pi / 4.0
#: Contact-force methods (docs/sd.md section 4) and the two that solve the complementarity
#: problem exactly.
CONTACT_METHODS = ("paper", "iterated", "exact", "lagged")
COMPLEMENTARITY = ("exact", "lagged")
#: Far-field models: the periodic Ewald SD mobility, or none (lubrication only).
FAR_FIELDS = ("ewald", "none")
#: Linear algebra of the resistance problem (docs/sd_scale_solve.md section 6): dense (the Schur route of
#: solve.System; O(N^3)), iterative (GMRES on the matrix-free far field with the sparse near field as
#: preconditioner, or, with far_field = "none", the exact sparse factorisation; O(N log N)), or auto.
SOLVERS = ("auto", "dense", "iterative")
#: Far field in the iterative path's preconditioner (docs/sd_scale_solve.md sections 2, 2a).
PRECONDITIONERS = ("self", "pairs")
#: How the contact solve's local problems with friction are solved (``friction_solver``):
#: ``plain`` projected Gauss-Seidel, or the ``cascade`` of :func:`.contact._local_solve`.
FRICTION_SOLVERS = ("plain", "cascade")
#: The random start (cell.random_configuration): spheres on random sites of a square lattice, or
#: uniform random centres with their overlaps relaxed away (docs/sd.md section 1).
START_METHODS = ("lattice", "disordered")
#: The disordered start refuses area fractions whose spheres, inflated by half the start gap,
#: would cover more than this: the relaxation ended without overlap up to 0.82 (c = 0.78 with
#: gap 0.05 at N = 100 and 400) and random packings of equal discs jam near 0.84.
DISORDERED_START_COVER_MAX = 0.82
#: ``solver = "auto"`` takes the iterative path above these N. The measured crossover of a whole
#: RK4 step lies between 100 and 256 (docs/sd_scale_solve.md section 6); the threshold is higher
#: so that every shipped config (tradeoff.toml has N = 196 and 400) stays on the dense path that
#: produced its stored results, bit for bit. Between the crossover and here, give
#: ``solver = "iterative"`` to take the faster path.
AUTO_ITERATIVE_ABOVE = {"ewald": 400, "none": 400}
#: Default lubrication cut-off on the centre separation s (docs/sd_nearfield.md).
DEFAULT_CUTOFF = 4.0
#: The largest seed numpy's generator and the store's int64 columns both take.
SEED_MAX = 2 ** 63 - 1

PARAMS = Schema("SDParams", (
    Param("c", float, 0.0, C_MAX, True, True, help="area fraction of the monolayer"),
    ZETA,
    NU,
    Param("n", int, 2, None, default=25, help="spheres per periodic cell"),
    Param("strain", float, 0.0, None, True, default=200.0, unit="strain units", help="strain simulated"),
    Param("seed", int, 0, SEED_MAX, default=1, help="seed of the random initial configuration"),
))

SETTINGS = Schema("SDSettings", (
    Param("dt", float, 1e-5, 0.1, default=0.01, unit="strain units", help="RK4 time step"),
    Param("contact", str, default="exact", choices=CONTACT_METHODS,
          help="contact forces: paper (eqs 3.1-3.2) | iterated | exact | lagged (exact, with the speculative "
               "gaps and the frictional contacts of the step's start for every RK4 stage)"),
    Param("far_field", str, default="ewald", choices=FAR_FIELDS,
          help="far field: ewald (periodic SD mobility) | none (lubrication only)"),
    Param("far_field_every", int, 0, 100000, default=0,
          help="0: the Ewald mobility is rebuilt at every RK4 stage (exact); k >= 1: once every k steps and "
               "reused in between (lubrication and contacts stay exact)"),
    Param("lub_cutoff", float, 2.5, 20.0, default=DEFAULT_CUTOFF, unit="a",
          help="centre separation below which pairs get lubrication"),
    Param("ewald_tol", float, 1e-14, 1e-3, default=1e-8, help="relative tolerance of the Ewald sums"),
    Param("iterations", int, 1, 50, default=3, help="force corrections of the iterated contact method"),
    Param("overlap_every", int, 1, 10000, default=1, help="steps between overlap corrections (push pairs "
                                                          "back to zeta)"),
    Param("discard", float, 0.0, None, default=20.0, unit="strain units",
          help="strain discarded as transient before the blocks"),
    Param("block", float, 1e-3, None, default=45.0, unit="strain units", help="strain length of one averaging block"),
    Param("save_every", int, 1, None, default=10, help="steps between rows of the stored time series"),
    Param("solver", str, default="auto", choices=SOLVERS, in_id_at_default=False,
          help="resistance solve: dense (O(N^3)) | iterative (matrix-free far field, sparse near field, GMRES; "
               "O(N log N)) | auto (iterative above the measured crossover in N)"),
    Param("solver_tol", float, 1e-14, 1e-3, default=1e-8, in_id_at_default=False,
          help="relative tolerance of every GMRES solve of the iterative path"),
    Param("preconditioner", str, default="self", choices=PRECONDITIONERS, in_id_at_default=False,
          recorded_at_default=False,
          help="far field in the iterative path's preconditioner: self (the periodic self blocks) | pairs "
               "(also the pairwise-additive far-field resistance of pairs closer than 2.6a: fewer iterations)"),
    Param("friction_relaxation", float, 0.05, 1.0, default=1.0, in_id_at_default=False, recorded_at_default=False,
          help="under-relaxation of the contact solve's projected Gauss-Seidel with friction (exact, lagged): "
               "1 is plain Gauss-Seidel; 0.7 halved the solves that did not converge in a dense frictional cell"),
    Param("friction_solver", str, default="plain", choices=FRICTION_SOLVERS, in_id_at_default=False,
          recorded_at_default=False,
          help="local contact problems with friction (exact, lagged): plain (projected Gauss-Seidel) | cascade "
               "(wedged contacts kept closed, and a failed solve retried under-relaxed: 40-80 % fewer unconverged "
               "solves in the dense regime at nu = 10; docs/sd_scale_solve.md section 5)"),
    Param("start", str, default="lattice", choices=START_METHODS, in_id_at_default=False,
          recorded_at_default=False,
          help="random start: lattice (random sites of a square lattice; keeps square order above c = 0.7) | "
               "disordered (uniform random centres, overlaps relaxed away); then hard-disc Monte Carlo"),
))


def solver_used(n: int, settings: Mapping[str, Any]) -> str:
    """``"dense"`` or ``"iterative"``: what ``solver`` (``auto``: by N, :data:`AUTO_ITERATIVE_ABOVE`)
    means for a run of ``n`` spheres."""
    chosen = settings["solver"]
    if chosen != "auto":
        return chosen
    return "iterative" if n > AUTO_ITERATIVE_ABOVE[settings["far_field"]] else "dense"

HEADLINE = ("eta", "eta_err", "n1", "n1_err", "n2", "cluster_mean")
DESCRIPTION = "Stokesian Dynamics of the sheared periodic monolayer: eta, N1, N2 with block errors"


#: The stress parts every run reports besides the totals (eta = 1 + the three eta parts; the
#: solvent adds nothing to N1, N2): docs/sd.md, "Where the stress comes from".
PARTS = ("hydro", "contact_hydro", "contact_force")
PART_COLUMNS = tuple(f"{q}_{p}" for q in ("eta", "n1", "n2") for p in PARTS)
#: The per-step observables of a run (kept for the blocks and the autocorrelation check): those
#: of the step's first evaluation, then the stress parts.
OBSERVABLES = ("eta", "n1", "n2", "contacts", "sticking", "min_gap")
STEP_COLUMNS = (*OBSERVABLES, *PART_COLUMNS)


def _tables():
    import pyarrow as pa
    series = pa.schema([("step", pa.int64()), ("strain", pa.float64()), ("eta", pa.float64()),
                        ("n1", pa.float64()), ("n2", pa.float64()), ("contacts", pa.int64()),
                        ("min_gap", pa.float64()), ("cluster", pa.float64()), ("largest", pa.float64()),
                        ("spans", pa.float64())])
    blocks = pa.schema([("block", pa.int64()), ("strain_start", pa.float64()), ("strain_end", pa.float64()),
                        ("eta", pa.float64()), ("n1", pa.float64()), ("n2", pa.float64()),
                        ("contacts", pa.float64()), ("sticking", pa.float64()), ("cluster", pa.float64()),
                        ("largest", pa.float64()), ("spanning", pa.float64()),
                        *((name, pa.float64()) for name in PART_COLUMNS)])
    sizes = pa.schema([("m", pa.int64()), ("clusters", pa.int64()), ("frames", pa.int64()), ("spheres", pa.int64())])
    return {"series": series, "blocks": blocks, "cluster_sizes": sizes}


#: The extra tables of a run: its time series (every ``save_every`` steps), block means and the
#: cluster-size histogram of the saved steps inside the averaging window (docs/sd.md §5).
TABLES = _tables()

#: Above this area fraction rolling spheres (nu = inf) jam: the paper could not run there (it
#: used nu = 10 above c = 0.4), and neither can we without step halvings or overlap failures.
ROLLING_JAM_C = 0.4
#: The largest area fraction the paper simulated.
PAPER_C_MAX = 0.6
#: At and above this area fraction, with friction, a time step above DENSE_FRICTION_DT biases eta
#: unless contacts are ``lagged``: a speculative contact sticks before it touches (the measured
#: bias: docs/tradeoffs.md section 6).
DENSE_FRICTION_C = 0.5
DENSE_FRICTION_DT = 0.01
#: At and above this area fraction, with friction, exact contacts at dt = 0.01 overlapped beyond
#: repair in every test run where lagged ones still ran (docs/tradeoffs.md section 7).
EXACT_FRICTION_FAILS_C = 0.7
#: On the iterative path the contact solve's tolerance is CONTACT_TOL_PER_SOLVER_TOL x solver_tol
#: (contact._splitting: the forces cannot be more accurate than the solves); above this fraction
#: of zeta slowly approaching pairs are left to the overlap correction instead of carrying a
#: force (2-5 % of the contacts at 10 solver_tol = zeta, 0.4 % at zeta/10: docs/tradeoffs.md 7a).
CONTACT_TOL_PER_SOLVER_TOL = 10.0
CONTACT_TOL_ZETA_FRACTION = 0.1
#: The random start places the spheres on a square lattice first (cell.random_configuration),
#: with surface gaps of at least max(START_GAP, 2 zeta).
START_GAP = 0.05
#: Bytes a run may hold, as a fraction of this machine's memory: the dense resistance problem
#: (about DENSE_COPIES matrices of (6N)^2 doubles; the iterative path holds none: ITERATIVE_BYTES per
#: sphere, measured peak at N = 4096 in docs/sd_scale.md) and the per-step observables (STEP_COLUMNS).
MEMORY_FRACTION = 0.5
DENSE_COPIES = 4
ITERATIVE_BYTES = 2e5


def lattice_start_gap(n: int, c: float) -> float:
    """The surface gap of the square-lattice start of ``n`` spheres at area fraction ``c``
    (:func:`.cell.random_configuration`: ceil(sqrt n)^2 sites in the cell of side sqrt(n pi / c))."""
    return math.sqrt(n * math.pi / c) / math.ceil(math.sqrt(n)) - 2.0


def required_start_gap(zeta: float) -> float:
    """The smallest surface gap of a run's random start: max(START_GAP, 2 zeta)."""
    return max(START_GAP, 2.0 * zeta)


def start_gap(n: int, c: float, zeta: float) -> tuple[float, float]:
    """(surface gap of the square-lattice start, gap the random start requires)."""
    return lattice_start_gap(n, c), required_start_gap(zeta)


def memory_bytes(n: int, steps: int, solver: str = "dense") -> float:
    """The memory a run of ``n`` spheres and ``steps`` steps needs, roughly."""
    return _solver_bytes(n, solver) + len(STEP_COLUMNS) * 8.0 * steps


def _solver_bytes(n: int, solver: str) -> float:
    return DENSE_COPIES * (6.0 * n) ** 2 * 8.0 if solver == "dense" else ITERATIVE_BYTES * n


def machine_memory() -> float:
    try:
        return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 8.0 * 2 ** 30


def validate(params: Mapping[str, Any], settings: Mapping[str, Any]) -> Iterator[tuple[str, str]]:
    """``(name, message)`` for each way one run's values conflict: refused before anything runs."""
    c, n, strain, zeta = params["c"], params["n"], params["strain"], params["zeta"]
    dt, discard, block = settings["dt"], settings["discard"], settings["block"]
    have, need = start_gap(n, c, zeta)
    if settings["start"] == "lattice" and have < need:
        yield "c", (f"{format_value(c)} with n = {n} is too dense for the random start: its square lattice "
                    f"leaves lattice gaps {have:.3g} < {need:.3g}; lower c, use a square number n or "
                    f"start = 'disordered'")
    cover = c * (1.0 + 0.5 * need) ** 2
    if settings["start"] == "disordered" and cover > DISORDERED_START_COVER_MAX:
        yield "c", (f"{format_value(c)} is too dense for the disordered start: with its gaps >= {need:.3g} the "
                    f"spheres would cover {cover:.3g} > {DISORDERED_START_COVER_MAX} of the cell; lower c or zeta")
    if strain < dt:
        yield "strain", f"{format_value(strain)} is shorter than one time step dt = {format_value(dt)}"
    elif discard >= strain:
        yield "discard", (f"{format_value(discard)} leaves nothing of strain = {format_value(strain)} to average "
                          f"(need discard < strain)")
    elif block > strain - discard + 1e-9:
        yield "block", (f"{format_value(block)} is longer than the {format_value(strain - discard)} strain units "
                        f"left after discard = {format_value(discard)} (need block <= strain - discard)")
    steps = int(round(strain / dt)) if strain >= dt else 0
    solver = solver_used(n, settings)
    need_bytes, have_bytes = memory_bytes(n, steps, solver), MEMORY_FRACTION * machine_memory()
    if need_bytes > have_bytes:
        which = "n" if _solver_bytes(n, solver) > len(STEP_COLUMNS) * 8.0 * steps else "strain"
        yield which, (f"n = {n} over {steps} steps needs about {need_bytes / 2 ** 30:.3g} GiB, more than "
                      f"{MEMORY_FRACTION:g} of this machine's {have_bytes / MEMORY_FRACTION / 2 ** 30:.3g} GiB")


def adapt(params: Mapping[str, Any], settings: Mapping[str, Any], defaulted) -> dict[str, float]:
    """The averaging window of a run too short for the default one (the paper's 20 + 4 x 45
    strain units): a discard left at its default becomes a tenth of the strain, and a block left
    at its default a quarter of what remains, so that a short run (``--strain 20``) has blocks
    instead of an error. A run of the default length, or with either value given, is unchanged."""
    strain, out = params["strain"], {}
    discard = settings["discard"]
    if "discard" in defaulted and discard >= strain:
        discard = out["discard"] = 0.1 * strain
    fitted = 0.25 * (strain - discard)
    if "block" in defaulted and settings["block"] > strain - discard and fitted >= SETTINGS["block"].lo:
        out["block"] = fitted      # (else nothing is left to average: validate() says so)
    return out


def inert(params: Mapping[str, Any], settings: Mapping[str, Any]) -> list[tuple[str, str]]:
    """``(setting, why)`` for each setting that cannot affect this run. The config refuses one
    given explicitly with a value other than its default, and resets one a fidelity preset chose
    to its default, so that it never changes a run's identity."""
    out = []
    if settings["far_field"] == "none":
        out += [(k, "has no effect with far_field = 'none'") for k in ("far_field_every", "ewald_tol")]
    if solver_used(params["n"], settings) == "dense" or settings["far_field"] == "none":
        out.append(("solver_tol", "has no effect with the dense solver or far_field = 'none' (exact solves)"))
        out.append(("preconditioner", "has no effect with the dense solver or far_field = 'none' (no iteration)"))
    if params["nu"] == 0.0 or settings["contact"] not in COMPLEMENTARITY:
        for name in ("friction_relaxation", "friction_solver"):
            out.append((name, "has no effect without friction or a complementarity solve "
                              "(contact = 'exact' or 'lagged' with nu > 0)"))
    if settings["contact"] != "iterated":
        out.append(("iterations", f"has no effect with contact = {settings['contact']!r} (only 'iterated' "
                                  f"iterates)"))
    return out


def _iterative_contact_tolerance(params: Mapping[str, Any], settings: Mapping[str, Any]) -> float:
    """The contact solve's tolerance set by solver_tol (0 where solver_tol has no effect: the
    dense path, far_field = "none", contact methods without a complementarity solve)."""
    keys = ("solver", "far_field", "solver_tol")
    if "n" not in params or any(k not in settings for k in keys) or settings["contact"] not in COMPLEMENTARITY:
        return 0.0
    if settings["far_field"] != "ewald" or solver_used(params["n"], settings) != "iterative":
        return 0.0
    return CONTACT_TOL_PER_SOLVER_TOL * settings["solver_tol"]


def advise(params: Mapping[str, Any], settings: Mapping[str, Any]) -> list[tuple[str, str]]:
    """``(name, message)`` for every way a run lies outside the validated range: it still runs
    (``monostress sweep`` and ``simulate`` print these once)."""
    c, nu = params["c"], params["nu"]
    dt, contact = settings["dt"], settings["contact"]
    out = []
    if dt > DENSE_FRICTION_DT and nu > 0.0 and c >= DENSE_FRICTION_C and contact != "lagged":
        out.append(("dt", (f"dt = {dt:g} with friction (nu = {nu:g}) at c = {c:g} >= {DENSE_FRICTION_C:g} and "
                           f"contact = {contact!r}: speculative contacts stick before they touch, which biases "
                           f"eta high (docs/tradeoffs.md section 6); use dt <= {DENSE_FRICTION_DT:g} or "
                           f"contact = 'lagged' (the fast preset)")))
    if contact == "exact" and nu > 0.0 and c >= EXACT_FRICTION_FAILS_C:
        out.append(("contact", (f"contact = 'exact' with friction (nu = {nu:g}) at c = {c:g} >= "
                                f"{EXACT_FRICTION_FAILS_C:g}: such runs overlapped beyond repair in every test "
                                f"(docs/tradeoffs.md section 7); contact = 'lagged' runs there and agrees with "
                                f"'exact' where both run")))
    if _iterative_contact_tolerance(params, settings) > CONTACT_TOL_ZETA_FRACTION * params.get("zeta", math.inf):
        tol = settings["solver_tol"]
        out.append(("solver_tol", (f"solver_tol = {tol:g} on the iterative path makes the contact tolerance "
                                   f"{CONTACT_TOL_PER_SOLVER_TOL * tol:g}, more than {CONTACT_TOL_ZETA_FRACTION:g} "
                                   f"zeta = {CONTACT_TOL_ZETA_FRACTION * params['zeta']:g}: some approaching pairs "
                                   f"overlap instead of carrying a contact force (2-5 % of the contacts at "
                                   f"solver_tol = zeta/10; docs/tradeoffs.md section 7a); use solver_tol <= "
                                   f"{CONTACT_TOL_ZETA_FRACTION * params['zeta'] / CONTACT_TOL_PER_SOLVER_TOL:g}")))
    if math.isinf(nu) and c > ROLLING_JAM_C:
        out.append(("nu", (f"nu = inf at c = {c:g} > {ROLLING_JAM_C:g}: rolling spheres jam there (the paper "
                           f"could not simulate it and used nu = 10 above c = 0.4); expect step halvings, "
                           f"PGS non-convergence or an overlap failure")))
    if c > PAPER_C_MAX:
        out.append(("c", (f"c = {c:g} is above the paper's largest c = {PAPER_C_MAX:g}: the pairwise lubrication "
                          f"and random-start protocol are unvalidated there (refused at c >= pi/4)")))
    return out


#: The kind's run, ``run(params, settings, ctx)``, imported when a run needs it (reading this
#: module loads no numerics).
run = "monostress.sd.simulate:run_point"
