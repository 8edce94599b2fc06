# the study with the real-time mode (code a4e2406; SARL and RGL from the commit that shipped their weights)
# the doorway family (the exact commands run, on 2 workers, resumable: rerun to continue)
crowdnav benchmark --policies sicnav-p,sicnav-np,mpc-cvmm,orca,dwa --sim orca,sfm --humans 3,5 \
    --family doorway --split test --episodes 500 --store results.sqlite --workers 2
crowdnav benchmark --policies sarl,rgl --sim orca,sfm --humans 3,5 \
    --family doorway --split test --episodes 500 --store results.sqlite --workers 2
# the paper's DWA on package version >= 0.2.0 (whose default DWA is the free-distance rule):
#   add --policy-options '{"dwa": {"dist_measure": "centre"}}' (a new store: another configuration)
# the head-on family (ours; not in the paper)
crowdnav benchmark --policies sicnav-p,sicnav-np,mpc-cvmm --sim orca,sfm --humans 3,5 \
    --family doorway-headon --split test --episodes 500 --store results.sqlite --workers 2
# this page
python benchmarks/results_page.py --store results.sqlite --out docs/results-realtime.md \
    --plots docs/results-realtime --rows-csv docs/results-realtime/rows.csv.gz \
    --commands docs/results-realtime/commands.sh --intro docs/results-realtime/intro.txt \
    --title "Results with the real-time mode (the earlier study, code a4e2406)"
