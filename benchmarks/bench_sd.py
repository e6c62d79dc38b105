"""Cost of Stokesian Dynamics in monostress (docs/sd.md section 8; README "Speed").

    python benchmarks/bench_sd.py            # cost split at N = 25, scaling with N, compile cost
    python benchmarks/bench_sd.py --full     # plus a whole 200-strain run (N = 25, c = 0.4, zeta = 1e-3)

One core (OPENBLAS_NUM_THREADS etc. are set to 1 before numpy is imported). Every time is the
best of several repeats; ratios are against baselines run in the same process: the literal
dense route (6N x 6N inverse of the far-field mobility, `method="dense"`) for the solve, and
the exact settings (far field rebuilt at every RK4 stage) for the cheaper knobs.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from monostress.sd import simulate as sim  # noqa: E402
from monostress.sd import spec  # noqa: E402
from monostress.sd.cell import random_configuration  # noqa: E402
from monostress.sd.contact import candidates, solve_contacts  # noqa: E402
from monostress.sd.farfield import ewald_setup  # noqa: E402
from monostress.sd.nearfield import _layout_blocks  # noqa: E402
from monostress.sd.solve import FarField, System, lubrication_matrix, result  # noqa: E402


def best(f, repeat=5, number=20):
    f()
    out = []
    for _ in range(repeat):
        t = time.perf_counter()
        for _ in range(number):
            f()
        out.append((time.perf_counter() - t) / number)
    return min(out)


def sheared(n, c, zeta=1e-3, strain=1.0, seed=1):
    """A configuration after some shear (so that it has contacts), and the strain there."""
    s = spec.SETTINGS.validate({"discard": 0.0, "block": strain, "save_every": 10 ** 6})
    model = sim.Model(n, c, zeta, 0.0, s)
    conf = random_configuration(n, c, seed, gap=0.05)
    out = sim.run(model, conf.pos, int(round(strain / s.dt)))
    return out.final, sim.reset_strain(strain), model.box


def split(n=25, c=0.4, zeta=1e-3):
    pos, g, box = sheared(n, c, zeta)
    idx = _layout_blocks(n)
    gs = iter(np.linspace(-0.49, 0.49, 10 ** 6))
    t_setup = best(lambda: ewald_setup(box, next(gs), 1e-8))
    setup = ewald_setup(box, g, 1e-8)
    t_far = best(lambda: FarField(pos, box, g, setup=setup))
    far = FarField(pos, box, g, setup=setup)
    t_lub = best(lambda: lubrication_matrix(pos, box, g, 4.0, idx))
    t_sys = best(lambda: System(pos, box, g, far=far)) - t_lub
    system = System(pos, box, g, far=far)
    ct = candidates(pos, box, g, zeta + 0.04)
    t_contact = {nu: best(lambda nu=nu: solve_contacts(system, candidates(pos, box, g, zeta + 0.04), zeta, nu,
                                                       "exact")) for nu in (0.0, np.inf)}
    sol = solve_contacts(system, ct, zeta, 0.0, "exact")
    t_res = best(lambda: result(system, pos, box, sol.force, sol.dipole))
    t_dense = best(lambda: System(pos, box, g, setup=setup, method="dense"), number=5)
    t_schur = best(lambda: System(pos, box, g, setup=setup))
    rows = [("Ewald set-up (new strain)", t_setup), ("far field M_inf + Schur factors", t_far),
            ("lubrication pairs + R_lub", t_lub), ("linear algebra (Schur route)", t_sys),
            ("exact contacts, nu = 0", t_contact[0.0]), ("exact contacts, nu = inf", t_contact[np.inf]),
            ("stress and velocities", t_res)]
    print(f"\nCost split of one velocity evaluation, N = {n}, c = {c}, zeta = {zeta} "
          f"({sol.active} contacts carrying force, {len(ct)} candidates):")
    for name, t in rows:
        print(f"  {name:<34} {1e3 * t:7.3f} ms")
    print(f"  solve, Schur route vs literal dense route: {1e3 * t_schur:.3f} ms vs {1e3 * t_dense:.3f} ms "
          f"({t_dense / t_schur:.1f}x)")


def per_step(n, c, zeta=1e-3, steps=20, **settings):
    pos, g, box = sheared(n, c, zeta, strain=0.2)
    s = spec.SETTINGS.validate({"discard": 0.0, "block": 1.0, "save_every": 10 ** 6, **settings})
    model = sim.Model(n, c, zeta, 0.0, s)
    out = []
    for _ in range(3):
        r = sim.run(model, pos, steps, gamma0=g)
        out.append(r.summary["wall_s"] / steps)
    return min(out)


def scaling():
    print("\nms per RK4 step (4 SD solves with exact contacts), c = 0.4, zeta = 1e-3, nu = 0:")
    print(f"  {'N':>5} {'exact (every stage)':>20} {'far field every step':>21} {'every 5 steps':>14} "
          f"{'far field none':>15}")
    for n in (25, 49, 100, 196, 400):
        steps = 20 if n <= 100 else 5
        t0 = per_step(n, 0.4, steps=steps)
        t1 = per_step(n, 0.4, steps=steps, far_field_every=1)
        t5 = per_step(n, 0.4, steps=steps, far_field_every=5)
        tn = per_step(n, 0.4, steps=steps, far_field="none")
        print(f"  {n:>5} {1e3 * t0:>17.2f} ms {1e3 * t1:>15.2f} ms ({t0 / t1:.1f}x) {1e3 * t5:>7.2f} ms "
              f"({t0 / t5:.1f}x) {1e3 * tn:>8.2f} ms ({t0 / tn:.1f}x)")


def compile_cost():
    code = ("import time; t = time.perf_counter(); from monostress.sd.simulate import simulate; "
            "simulate(0.3, 1e-3, 1.0, 4, 0.01, 1, discard=0.0, block=0.01); "
            "print(time.perf_counter() - t)")
    warm = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                check=True).stdout.split()[-1])
    with tempfile.TemporaryDirectory() as d:
        env = {**os.environ, "NUMBA_CACHE_DIR": d, "MONOSTRESS_CACHE_DIR": d}
        cold = float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                                    check=True).stdout.split()[-1])
    print(f"\nFirst simulation step in a fresh process (imports + numba): {warm:.2f} s with the numba "
          f"cache warm, {cold:.2f} s cold (compiling every kernel and building the hydro table)")


def full_run():
    t = time.perf_counter()
    out = sim.simulate(0.4, 1e-3, 0.0, 25, 200.0, 1)
    s = out.summary
    print(f"\nFull run N = 25, c = 0.4, zeta = 1e-3, nu = 0, 200 strain units (20000 RK4 steps): "
          f"{s['wall_s']:.1f} s stepping ({s['ms_per_step']:.2f} ms/step), {time.perf_counter() - t:.1f} s total; "
          f"eta = {s['eta']:.4f} +- {s['eta_err']:.4f}, N1 = {s['n1']:.4f} +- {s['n1_err']:.4f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="also time a whole 200-strain run")
    args = ap.parse_args()
    compile_cost()
    split()
    scaling()
    if args.full:
        full_run()


if __name__ == "__main__":
    main()
