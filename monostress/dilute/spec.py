"""What one dilute-theory evaluation takes: its parameters and numerical settings, declared once
(:class:`~monostress.params.Schema`), and where its run and its check (zeta above the critical
roughness) live. Light on purpose: it imports nothing numerical. The evaluation itself is
:func:`monostress.dilute.compute` (docs/dilute.md).
"""

from __future__ import annotations

from ..params import NU, ZETA, Param, Schema

#: Bumped whenever a result would change (part of every run's identity).
MODEL_VERSION = "dilute-1"

PARAMS = Schema("DiluteParams", (ZETA, NU))
#: Where the contact point sits for the torque of a tangential contact force (docs/dilute.md
#: section 3): midway between the centres, or on the sphere's surface.
CONTACT_ARMS = ("midway", "surface")

SETTINGS = Schema("DiluteSettings", (
    Param("ode_rtol", float, 1e-14, 1e-3, default=1e-11, help="relative tolerance of the phi, Psi integration "
                                                              "(DOP853)"),
    Param("quad_rtol", float, 1e-14, 1e-2, default=1e-9, help="relative tolerance of every stress quadrature "
                                                              "(QUADPACK)"),
    Param("gap_min", float, 1e-300, 1e-6, default=1e-150, unit="a", help="smallest gap s - 2 of the pair-function "
                                                                         "grid"),
    Param("s_max", float, 10.0, 1e8, default=1e4, unit="a", help="outer end of the grid; analytic far-field tails "
                                                                 "beyond"),
    Param("grid_per_unit", int, 10, 1000, default=100, help="interpolation nodes per unit of ln(s - 2)"),
    Param("contact_arm", str, default="midway", choices=CONTACT_ARMS, in_id_at_default=False,
          recorded_at_default=False,
          help="lever arm of the tangential contact force: midway (s_c/2, the paper's eq. 2.13) | surface (a, "
               "as the paper's SD and ours, docs/sd.md section 7); differs at O(zeta) with friction only"),
))

HEADLINE = ("k", "n1", "n2")
DESCRIPTION = "dilute pair theory: O(c^2) viscosity k and normal stresses n1, n2"

#: zeta must lie above the critical roughness, which needs the pair functions: the check is
#: :func:`monostress.dilute.check_point`, imported when a config is checked.
validate = "monostress.dilute:check_point"

#: The kind's run, ``run(params, settings, ctx)``, imported when a run needs it.
run = "monostress.dilute:run_point"
