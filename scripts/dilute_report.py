"""Every figure quoted in docs/dilute.md.

    python scripts/dilute_report.py [--ensemble 400]

Prints markdown tables: the critical roughness by two routes and its sensitivity to 1 - A and
B near contact; k, n1, n2 and their contributions at zeta in {1e-3, 1e-2, 1e-1}, nu in {0, inf};
the same in the paper's prefactor convention; the trajectory ensemble beside them; and the cost.
"""

from __future__ import annotations

import argparse
import math
import time

from monostress.dilute import compute, critical_gap, pair_functions, smooth_coefficient
from monostress.dilute.ensemble import ensemble
from monostress.dilute.pair import PairFunctions, PairSettings, offset_squared_direct


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ensemble", type=int, default=400, help="trajectories per point (0: skip)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    pf = pair_functions()
    t_setup = time.perf_counter() - t0
    crit = critical_gap()
    u = math.log(crit)
    slope = (offset_squared_direct(pf, u + 1e-4) - offset_squared_direct(pf, u - 1e-4)) / 2e-4
    direct = math.exp(u - offset_squared_direct(pf, u) / slope)
    print("## Critical roughness s_min - 2\n")
    print(f"- invariant s^2 = phi^2 Psi: {crit:.6e}")
    print(f"- trajectory ODE from closest approach, C = 0: {direct:.6e}")
    print("- paper: 2.1e-4 (Wilson & Davis 2000: 2.11e-4)\n")
    print("| perturbation near contact (gaps << 0.01) | s_min - 2 | ratio |")
    print("|---|---|---|")
    for which, d in (("one_minus_A", 0.02), ("one_minus_A", -0.02), ("one_minus_A", -0.1),
                     ("one_minus_A", -0.25), ("B", 0.02), ("B", -0.02), ("B", -0.2)):
        def pert(xi, h, which=which, d=d):
            h[which] = h[which] * (1 + d / (1 + (xi / 0.01) ** 2))
            return h
        v = math.exp(PairFunctions(PairSettings(), perturb=pert).u_min_limiting())
        print(f"| {'1 - A' if which == 'one_minus_A' else 'B'} x (1 {d:+.0%}) | {v:.3e} | {v / crit:.3f} |")

    print(f"\n## Smooth spheres, C = 1 on closed orbits\n\nk = (10/3) int J~ q s ds = {smooth_coefficient():.4f}"
          f" (paper's prefactor 20/3: {2 * smooth_coefficient():.3f}; paper: approximately 7.4)\n")

    print("## O(c^2) coefficients (ours; paper convention = bulk doubled)\n")
    print("| zeta | nu | k | n1 | n2 | k (paper conv.) | n1 (paper conv.) | time |")
    print("|---|---|---|---|---|---|---|---|")
    rows = {}
    for zeta in (1e-3, 1e-2, 1e-1):
        for nu in (0.0, math.inf):
            t0 = time.perf_counter()
            r = compute(zeta, nu)
            dt = time.perf_counter() - t0
            rows[(zeta, nu)] = r
            print(f"| {zeta:g} | {nu:g} | {r['k']:.5f} | {r['n1']:.5f} | {r['n2']:.5f} | {r['k_paper']:.4f} | "
                  f"{r['n1_paper']:.4f} | {dt:.2f} s |")
    print("\n## Contributions (k / n1 / n2)\n")
    print("| zeta | nu | bulk | contact, hydrodynamic | contact, force | sheet |")
    print("|---|---|---|---|---|---|")
    for (zeta, nu), r in rows.items():
        cells = [" / ".join(f"{r[f'{q}_{part}']:.4f}" for q in ("k", "n1", "n2"))
                 for part in ("bulk", "contact_hydro", "contact_force", "sheet")]
        print(f"| {zeta:g} | {nu:g} | " + " | ".join(cells) + " |")
    if args.ensemble:
        n = args.ensemble // 2
        print(f"\n## Trajectory ensemble ({2 * n} trajectories per point, R = 10) against the semi-analytic values\n")
        print("| zeta | nu | k: ensemble | k: semi | n1: ensemble | n1: semi | n2: ensemble | n2: semi | "
              "(ensemble - semi)/err: k, n1, n2 | time |")
        print("|---|---|---|---|---|---|---|---|---|---|")
        for (zeta, nu), r in rows.items():
            t0 = time.perf_counter()
            e = ensemble(pf, zeta, nu, n_contact=n, n_open=n, r_in=10.0, seed=2)
            dt = time.perf_counter() - t0
            z = " / ".join(f"{(getattr(e, q) - r[q]) / getattr(e, f'{q}_err'):+.1f}" for q in ("k", "n1", "n2"))
            print(f"| {zeta:g} | {nu:g} | {e.k:.4f} ± {e.k_err:.2g} | {r['k']:.4f} | {e.n1:.6f} ± {e.n1_err:.2g} | "
                  f"{r['n1']:.6f} | {e.n2:.6f} ± {e.n2_err:.2g} | {r['n2']:.6f} | {z} | {dt:.0f} s |")
    print(f"\nPair-function set-up (once per process): {t_setup:.2f} s")


if __name__ == "__main__":
    main()
