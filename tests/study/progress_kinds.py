"""A test kind that reports its progress (registered on import; workers and subprocesses see it
through ``MONOSTRESS_PLUGINS=tests.study.progress_kinds``).

- ``toy_progress``: ``steps`` steps of ``sleep`` seconds, reporting ``ctx.progress(done, total)``
  after each, in strain units of 0.5 a step; then the toy values. Exits its process abruptly
  after the first step for zeta in ``TOY_DIE_ZETA`` (a worker crash mid-run).
"""

from __future__ import annotations

import os
import time

from monostress.study import Kind, Param, register_kind
from tests.study.plugin_kinds import PARAMS, _listed, toy_values


def progress_run(params, settings, ctx=None):
    steps, total = settings["steps"], 0.5 * settings["steps"]
    for i in range(steps):
        time.sleep(settings["sleep"])
        if ctx is not None and ctx.progress is not None:
            ctx.progress(0.5 * (i + 1), total)
        if i == 0 and _listed("TOY_DIE_ZETA", params["zeta"]):
            os._exit(3)
    return toy_values(params["zeta"], params["nu"])


TOY_PROGRESS = register_kind(Kind("toy_progress", PARAMS, progress_run, "toy-1",
                                  (Param("steps", int, 1, 1000, default=6, help="steps"),
                                   Param("sleep", float, 0.0, 10.0, default=0.4, help="seconds a step"))),
                             replace=True)
