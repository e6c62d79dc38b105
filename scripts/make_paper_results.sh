#!/usr/bin/env bash
# Regenerate results/paper/ (figures 2-5 and the cluster figure, PNG + PDF + CSV) and
# results/tradeoffs/ (the speed/accuracy study) from scratch into the run stores named by the
# configs. About 2 h 45 min of sweeps on this 2-core machine (JOBS=2); a rerun resumes (finished
# runs are skipped), so it can be stopped and restarted at any point.
#
#   bash scripts/make_paper_results.sh            # MONOSTRESS=... to use another executable
set -euo pipefail
cd "$(dirname "$0")/.."
ms=${MONOSTRESS:-.venv/bin/monostress}
py=${PYTHON:-.venv/bin/python}
jobs=${JOBS:-2}
for cfg in fig2_3 fig4_5 fig4_5_smooth fig4_5_n100 clusters fig4_5_fast fast_dense contact_check tradeoff tradeoff_dilute; do
    $ms sweep "configs/$cfg.toml" -j "$jobs" --no-progress
done
for f in 2 3 4 5 clusters; do $ms figure "$f" --out results/paper; done
$ms figure tradeoff --out results/tradeoffs
$py scripts/compare_stores.py results/store results/fast --csv results/paper/fast_vs_paper.csv
$py scripts/compare_stores.py results/store results/contact_check --csv results/paper/contact_check.csv
$py scripts/pool_runs.py results/fast_dense --by dt,contact,far_field_every,ewald_tol --csv results/tradeoffs/fast_dense.csv
