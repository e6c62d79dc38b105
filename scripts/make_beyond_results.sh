#!/usr/bin/env bash
# Regenerate results/beyond/ (issue "Beyond the paper's reach"): run the study's configs into
# results/beyond/store, then draw every figure of monostress.figures.beyond into results/beyond/.
#
#   bash scripts/make_beyond_results.sh                  # everything (estimated 68-73 h of CPU, 34-39 h on 2 cores)
#   bash scripts/make_beyond_results.sh --figures-only   # only redraw from the committed store
#   bash scripts/make_beyond_results.sh -j 4             # worker processes per sweep (default 2)
#   bash scripts/make_beyond_results.sh --only dense_z1e-3_nu10_s1_b,dense_z1e-3_nu10_s1_c \
#       --store /tmp/stream1 -j 1 --no-figures           # a run stream: these configs only, in order,
#                                                        # into their own store (then monostress db merge)
#
# A sweep resumes: runs already in the store are skipped, so the script can be stopped and rerun.
# A sweep with failed runs (exit 1) is reported and the script carries on; it exits 1 at the end.
# The cluster configs write GSD trajectories (`monostress sweep --trajectory-every K`) for the
# cluster statistics. configs/tradeoff_dense.toml (fast against paper above c = 0.6, the check
# that decides where the dense regime may use the fast preset) goes to its own store,
# results/tradeoff_dense.
set -euo pipefail
cd "$(dirname "$0")/.."

MS=${MONOSTRESS:-.venv/bin/monostress}
PY=${PYTHON:-.venv/bin/python}
STORE=results/beyond/store
OUT=results/beyond
JOBS=2
FIGURES_ONLY=0
NO_FIGURES=0
ONLY=""
while [ $# -gt 0 ]; do
    case "$1" in
        --figures-only) FIGURES_ONLY=1 ;;
        -j) JOBS="$2"; shift ;;
        --only) ONLY=",$2,"; shift ;;
        --store) STORE="$2"; shift ;;
        --no-figures) NO_FIGURES=1 ;;
        -h|--help) sed -n '2,17p' "$0"; exit 0 ;;
        *) echo "unknown argument: $1 (allowed: --figures-only, -j N, --only CFG[,CFG...], --store DIR, --no-figures)" >&2
           exit 2 ;;
    esac
    shift
done
status=0

# --- the runs: config, then trajectory_every in steps (0: none) -----------------------------
SWEEPS="n1_origin:0 contact_check:0 n1_knobs:0 finite_size_small:0 finite_size_400:0 finite_size_1600_a:0
finite_size_1600_b:0 finite_size_1600_c:0 finite_size_1600_d:0 clusters_1024:12 clusters_1024_dense_a:25 clusters_1024_dense_b:25"
# the dense pieces save a GSD frame every strain unit (100 steps): the order parameter psi6 of the
# ordered monolayer at c >= 0.70 (results/beyond/README.md section 5); pieces with friction are cut
# into parts of at most two runs (one round with -j 2)
for z in 1e-3 1e-2; do for s in 1 2; do SWEEPS="$SWEEPS dense_z${z}_nu0_s$s:100"; done; done
for z in 1e-3 1e-2; do for nu in 0.5 10; do for s in 1 2; do for p in a b c; do
    SWEEPS="$SWEEPS dense_z${z}_nu${nu}_s${s}_$p:100"; done; done; done; done
# c = 0.70 and 0.74 again from the disordered start (does the dense monolayer remember the lattice?)
SWEEPS="$SWEEPS dense_start:100"
# the nu = 10 runs of seed 1, zeta = 1e-3 with plain Gauss-Seidel contact solves (the dense grid's
# nu = 10 runs use the cascade), and two of them under-relaxed: what the unconverged solves do to eta, N1
SWEEPS="$SWEEPS dense_plain_a:100 dense_plain_b:100 dense_relax:100"
# c = 0.72, 0.74, 0.76, 0.78 from the disordered start over 60 strain units (the ordered state's eta)
SWEEPS="$SWEEPS dense_long_a:100 dense_long_b:100 dense_long_c:100 dense_long_d:100"

todo=$SWEEPS
if [ -n "$ONLY" ]; then          # the given configs, in the given order; each must be one of the study's
    todo=""
    for cfg in ${ONLY//,/ }; do
        item=$(printf '%s\n' $SWEEPS | grep -x "$cfg:[0-9]*") \
            || { echo "--only: $cfg is not a config of this script" >&2; exit 2; }
        todo="$todo $item"
    done
fi
if [ "$FIGURES_ONLY" = 0 ]; then
    if [ -z "$ONLY" ]; then
        "$MS" sweep configs/tradeoff_dense.toml --store results/tradeoff_dense -j "$JOBS" \
            || { echo "sweep tradeoff_dense: exit $?" >&2; status=1; }
    fi
    for item in $todo; do
        cfg=${item%%:*}; every=${item##*:}
        start=$(date +%s)
        echo "== sweep configs/$cfg.toml (trajectory_every=$every) ==" >&2
        "$MS" sweep "configs/$cfg.toml" --store "$STORE" -j "$JOBS" --trajectory-every "$every" --checkpoint-every 2 \
            || { echo "sweep $cfg: exit $?" >&2; status=1; }
        echo "   $cfg: $(( $(date +%s) - start )) s" >&2
    done
fi

if [ "$NO_FIGURES" = 1 ] || [ "$STORE" != results/beyond/store ]; then
    [ "$NO_FIGURES" = 1 ] || echo "figures are drawn from results/beyond/store only: merge $STORE into it first" >&2
    exit $status
fi

# --- the figures ------------------------------------------------------------------------------
# the finite-size series: the fast-preset runs (their strain, blocks and solver are scaled with N
# by design; the figure keeps each preset's runs apart by itself, and the selection says which
# protocol is drawn), the dense regime: its N = 400 runs (preset paper with their own overrides;
# not the fast finite-size runs; the stress parts of the same runs), the cluster statistics: the
# N = 1024 runs (the other cells' runs carry them too, but drawn together their protocols make
# dozens of series), the bond-orientational order: every run with a trajectory
for fig in parts finite-size dense cluster-distribution ordering; do
    case "$fig" in
        finite-size) select=(--where fidelity=fast) ;;
        dense|parts) select=(--where n=400 --where fidelity=paper) ;;
        cluster-distribution) select=(--where n=1024) ;;   # item 4: the experiments' scale
        *) select=() ;;
    esac
    if "$MS" figure "$fig" --store "$STORE" --out "$OUT" "${select[@]}"; then :; else
        rc=$?
        if [ "$rc" = 2 ]; then echo "figure $fig: no runs for it in the store (skipped)" >&2; else status=1; fi
    fi
done
"$PY" scripts/stress_parts_table.py "$STORE" --csv "$OUT/n1_origin.csv" > /dev/null
exit $status
