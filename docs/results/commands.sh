# the doorway family, every policy we have (SARL and RGL are added to --policies when merged)
crowdnav benchmark --policies sicnav-p,sicnav-np,mpc-cvmm,orca,dwa --sim orca,sfm --humans 3,5 \
    --family doorway --split test --episodes 500 --store results.sqlite --workers 2
# the head-on family (ours; not in the paper)
crowdnav benchmark --policies sicnav-p,sicnav-np,mpc-cvmm --sim orca,sfm --humans 3,5 \
    --family doorway-headon --split test --episodes 500 --store results.sqlite --workers 2
# this page
python benchmarks/results_page.py --store results.sqlite --out docs/results.md \
    --rows-csv docs/results/rows.csv.gz --commands commands.sh --intro intro.md
