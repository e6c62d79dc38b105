"""An SD run's resumable state as named arrays (no file I/O: the arrays go to the run context's
checkpoint sink, :class:`~monostress.runcontext.CheckpointSink`).

A checkpoint is taken at a step boundary. It holds the configuration (centres, strain, time),
the model's step counter (which decides when a reused far field is rebuilt), the iterative
solver's warm start and, with lagged contacts and friction, the last contact solution its
contact solve starts from (so that a resumed run takes the same iterations, bit for bit; arrays
``start_*``, empty otherwise; the runs that use them have their own signature, so checkpoints
from before they existed are not resumed into them), the per-step observables so far, the
saved series rows and the run's :class:`Counters`, each counter under its own name. Its
``signature`` names the model version, this format and everything that determines the run; a
checkpoint with another signature belongs to another run (or an older format) and is ignored.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, fields

import numpy as np

from .contact import ContactSolution, candidates_among
from .integrate import State
from .spec import SETTINGS, STEP_COLUMNS

#: Part of every signature: bump when the arrays change meaning.
FORMAT = 8
#: The columns of a saved series row.
SERIES_COLUMNS = ("step", "strain", "eta", "n1", "n2", "contacts", "min_gap", "cluster", "largest", "spans")


@dataclass
class Counters:
    """What a run counts and times as it goes (kept across a resume)."""

    contact_nonconverged: int = 0    # steps whose first evaluation's contact solve did not converge
    overlap_corrections: int = 0     # pairs pushed back to zeta
    max_overlap_depth: float = 0.0   # deepest of those, as a fraction of zeta
    substeps: int = 0                # extra steps taken by halving steps whose stages overlapped
    wall_s: float = 0.0              # stepping wall time
    cpu_s: float = 0.0               # stepping CPU time
    solver_iterations: int = 0       # GMRES iterations of the iterative path, summed
    solver_solves: int = 0           # its solves
    solver_iters_max: int = 0        # the most iterations one solve took
    # every evaluation (all RK4 stages, halved steps too) with at least one candidate contact, and
    # those whose contact solve did not converge; -1: unknown (resumed from a checkpoint written
    # before they were counted: UNCOUNTED)
    contact_solves: int = 0
    contact_solves_nonconverged: int = 0


#: Counters a checkpoint may lack because they were added after it was written: read as -1
#: (unknown), so that such a run resumes and reports them as missing instead of starting over.
UNCOUNTED = ("contact_solves", "contact_solves_nonconverged")


@dataclass
class Resume:
    """The state a run resumes from: step ``k`` (steps done), the configuration, the model's step
    counter, the first ``k`` per-step observables, the saved series rows and the counters."""

    k: int
    state: State
    model_step: int
    columns: dict
    saved: list
    counters: Counters
    warm: np.ndarray | None = None   # the iterative solver's warm start (its next shear solve's x0)
    sizes: np.ndarray | None = None  # (N + 1,) clusters of each size m over the window's saved steps
    contact_start: ContactSolution | None = None   # where the next contact solve starts (Model.carry)


_START = ("i", "j", "r", "lam", "t")


def _start_arrays(sol: ContactSolution | None) -> dict[str, np.ndarray]:
    if sol is None:
        return {f"start_{k}": np.zeros((0, 2) if k == "r" else 0) for k in _START}
    ct = sol.contacts
    t = np.zeros(0) if sol.t is None else np.asarray(sol.t, dtype=float)
    return {"start_i": np.asarray(ct.i, dtype=np.int64), "start_j": np.asarray(ct.j, dtype=np.int64),
            "start_r": np.asarray(ct.r, dtype=float), "start_lam": np.asarray(sol.lam, dtype=float), "start_t": t}


def _start_from(arrays) -> ContactSolution | None:
    if "start_i" not in arrays or np.size(arrays["start_i"]) == 0:
        return None
    i, j = np.array(arrays["start_i"], dtype=np.int64), np.array(arrays["start_j"], dtype=np.int64)
    r = np.array(arrays["start_r"], dtype=float).reshape(-1, 2)
    ct = candidates_among((i, j, r), np.inf)   # the same i, j, r, with n, tau and gap from r
    t = np.array(arrays["start_t"], dtype=float)
    return ContactSolution(ct, np.array(arrays["start_lam"], dtype=float), t if t.size else None,
                           np.zeros(0), np.zeros((2, 2)))


def pack(signature: str, r: Resume) -> dict[str, np.ndarray]:
    """``r`` as named arrays."""
    return {
        "signature": np.array(signature), "k": np.array(r.k), "pos": r.state.pos,
        "gamma": np.array(r.state.gamma), "time": np.array(r.state.time), "model_step": np.array(r.model_step),
        "saved": np.array(r.saved, dtype=float).reshape(-1, len(SERIES_COLUMNS)),
        **{f"col_{c}": r.columns[c][:r.k] for c in STEP_COLUMNS},
        **{f"counter_{f.name}": np.array(getattr(r.counters, f.name)) for f in fields(Counters)},
        "warm": np.zeros(0) if r.warm is None else np.asarray(r.warm, dtype=float),
        "sizes": np.asarray(r.sizes, dtype=np.int64),
        **_start_arrays(r.contact_start),
    }


def configuration(arrays) -> tuple[dict, State, dict]:
    """The run a checkpoint belongs to (its signature, parsed), the configuration it holds
    (centres, strain, time) and the run's settings (the signature's entries that are settings,
    for ``SETTINGS.validate``), for tools that step a run on from its checkpoint
    (``scripts/contact_convergence.py``, ``scripts/friction_nonunique.py``, benchmarks)."""
    sig = json.loads(str(arrays["signature"]))
    state = State(np.array(arrays["pos"], dtype=float), float(arrays["gamma"]), float(arrays["time"]))
    return sig, state, {k: v for k, v in sig.items() if k in SETTINGS.names}


def unpack(arrays, signature: str) -> Resume | None:
    """The :class:`Resume` in ``arrays`` (from :func:`pack`), or ``None`` if they belong to
    another run or format (other ``signature``, or arrays missing)."""
    if arrays is None:
        return None
    try:
        if str(arrays["signature"]) != signature:
            return None
        # field types are the strings "int" / "float" (postponed annotations)
        counters = Counters(**{f.name: (int if f.type == "int" else float)(
            arrays[f"counter_{f.name}"] if f.name not in UNCOUNTED or f"counter_{f.name}" in arrays else -1)
            for f in fields(Counters)})
        return Resume(k=int(arrays["k"]),
                      state=State(np.array(arrays["pos"], dtype=float), float(arrays["gamma"]),
                                  float(arrays["time"])),
                      model_step=int(arrays["model_step"]),
                      columns={c: np.asarray(arrays[f"col_{c}"]) for c in STEP_COLUMNS},
                      saved=[tuple(row) for row in np.asarray(arrays["saved"])],
                      counters=counters,
                      warm=np.array(arrays["warm"], dtype=float) if np.size(arrays["warm"]) else None,
                      sizes=np.array(arrays["sizes"], dtype=np.int64),
                      contact_start=_start_from(arrays))
    except (KeyError, ValueError, TypeError):
        return None
