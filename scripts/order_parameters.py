"""Bond-orientational order psi4 and psi6 (monostress.sd.structure) of the random start of each
run whose checkpoint is given, and of its checkpointed configuration (results/beyond/README.md
section 5: is the dense monolayer ordered?).

    python scripts/order_parameters.py results/beyond/store/checkpoints/sd/*.npz
    python scripts/order_parameters.py --start 400:0.74:1:1e-3      # a random start only (n:c:seed:zeta)
    python scripts/order_parameters.py --start 400:0.74:1:1e-3:disordered   # ... with start = "disordered"
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from monostress.sd import spec
from monostress.sd.cell import box_side, random_configuration
from monostress.sd.structure import bond_order


def _row(pos, box, gamma) -> str:
    o4, o6 = bond_order(pos, box, gamma, 4), bond_order(pos, box, gamma, 6)
    return (f"psi4 local {o4['local']:.3f} global {o4['global']:.3f}, psi6 local {o6['local']:.3f} "
            f"global {o6['global']:.3f}, neighbours {o4['neighbours']:.2f}")


def _start(n, c, seed, zeta, start="lattice"):
    return random_configuration(n, c, seed, gap=spec.required_start_gap(zeta), start=start)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoints", nargs="*")
    ap.add_argument("--start", action="append", default=[], metavar="N:C:SEED:ZETA[:START]")
    a = ap.parse_args()
    for text in a.start:
        n, c, seed, zeta, *start = text.split(":")
        cfg = _start(int(n), float(c), int(seed), float(zeta), *start)
        print(f"start N = {n}, c = {c}, seed {seed} ({(start or ['lattice'])[0]}): {_row(cfg.pos, cfg.L, 0.0)}")
    for path in a.checkpoints:
        with np.load(path) as z:
            s = json.loads(str(z["signature"]))
            pos, gamma, strain = z["pos"], float(z["gamma"]), float(z["time"])
        cfg = _start(s["n"], s["c"], s["seed"], s["zeta"], s.get("start", "lattice"))
        box = box_side(s["n"], s["c"])
        print(f"N = {s['n']}, c = {s['c']}, zeta = {s['zeta']}, nu = {s['nu']}, seed {s['seed']}, "
              f"start {s.get('start', 'lattice')}:")
        print(f"  start:          {_row(cfg.pos, cfg.L, 0.0)}")
        print(f"  at strain {strain:5.1f}: {_row(pos, box, gamma)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
