#!/usr/bin/env bash
# SARL and RGL into the same store, after run_repro.sh (resumable: rerun to continue).
set -u
export PYTHONPATH=/work/repro2:/work/repro2/apps OMP_NUM_THREADS=1
PY=/work/main/.venv/bin/python
cd /work/results
nice -n 15 $PY -m crowdnav.cli benchmark --policies sarl,rgl \
  --sim orca,sfm --humans 3,5 --family doorway --split test --episodes 500 \
  --store results.sqlite --workers 2 >> repro_rl.out 2>> repro_rl.err
