#!/usr/bin/env bash
# The full reproduction, resumable: rerun this script to continue.
set -u
export PYTHONPATH=/work/repro:/work/repro/apps
PY=/work/main/.venv/bin/python
cd /work/results
nice -n 15 $PY -m crowdnav.cli benchmark --policies sicnav-p,sicnav-np,mpc-cvmm,orca,dwa \
  --sim orca,sfm --humans 3,5 --family doorway --split test --episodes 500 \
  --store results.sqlite --workers 2 >> repro_doorway.out 2>> repro_doorway.err
nice -n 15 $PY -m crowdnav.cli benchmark --policies sicnav-p,sicnav-np,mpc-cvmm \
  --sim orca,sfm --humans 3,5 --family doorway-headon --split test --episodes 500 \
  --store results.sqlite --workers 2 >> repro_headon.out 2>> repro_headon.err
