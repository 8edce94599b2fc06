"""``crowdnav benchmark | tables | stats | plots | export --store``, as a user types them."""

from __future__ import annotations

import json

from crowdnav.cli import main
from crowdnav.sim import EpisodeRecord


def test_benchmark_tables_stats_plots_export(tmp_path, capsys):
    store = str(tmp_path / "r.sqlite")
    args = ["benchmark", "--policies", "go_straight,dwa", "--sim", "orca", "--humans", "3",
            "--episodes", "2", "--store", store, "--executor", "serial"]
    assert main(args) == 0
    out, err = capsys.readouterr()
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["ran"] == 4 and summary["errors"] == 0
    assert "[4/4 episodes]" in err and "| DWA | 3 | 2 |" in err  # progress and summary table
    assert main(["tables", "--store", store, "--format", "json"]) == 0
    out, _ = capsys.readouterr()
    table = json.loads(out)
    assert [t["policy"] for t in table] == ["dwa", "go_straight"]
    assert set(table[0]) == {"policy", "sim", "humans", "family", "split", "episodes",
                             "success_rate", "nav_time", "collision_freq", "frozen_freq"}
    assert (tmp_path / "r_tables" / "tables.tex").is_file()
    assert main(["stats", "--store", store]) == 0
    assert "Shapiro-Wilk" in capsys.readouterr().out
    assert main(["plots", "--store", store, "--out", str(tmp_path / "p")]) == 0
    assert (tmp_path / "p" / "decision_time.svg").is_file()
    capsys.readouterr()
    path = tmp_path / "ep.json"
    assert main(["export", "--store", store, "--episode", "dwa/orca/n3/doorway/test/1",
                 str(path)]) == 0
    record = EpisodeRecord.load(path)
    assert record.meta["policy"] == "dwa" and record.meta["scenario_index"] == 1


def test_mistakes_exit_2_with_one_line_naming_the_value(tmp_path, capsys):
    store = str(tmp_path / "r.sqlite")
    cases = [
        (["benchmark", "--policies", "go_straight,teleport", "--store", store], "teleport"),
        (["benchmark", "--policies", "dwa", "--humans", "3,x", "--store", store], "3,x"),
        (["benchmark", "--policies", "dwa", "--policy-options", "[1]", "--store", store],
         "JSON object"),
        (["tables", "--store", str(tmp_path / "none.sqlite")], "does not exist"),
        (["export", "--store", store, str(tmp_path / "x.json")], "--episode"),
    ]
    for argv, text in cases:
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse's own usage errors
            code = exc.code
        assert code == 2, argv
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and text in err, (argv, err)
    assert not (tmp_path / "r.sqlite").exists()  # nothing was created by the mistakes


def test_results_page_is_written_from_a_store(tmp_path):
    import runpy

    from crowdnav.experiments.benchmark import BenchmarkSpec, run_benchmark

    store = tmp_path / "r.sqlite"
    run_benchmark(BenchmarkSpec(policies=("dwa",), episodes=2), store, executor="serial")
    run_benchmark(BenchmarkSpec(policies=("dwa",), episodes=1, family="doorway-headon"), store,
                  executor="serial")
    page = runpy.run_path("benchmarks/results_page.py")
    out = tmp_path / "results.md"
    assert page["main"](["--store", str(store), "--out", str(out)]) == 0
    text = out.read_text()
    assert "| 3 | DWA | 2 |" in text and "/ 0.57 |" in text  # ours next to the paper's
    # a family the paper has no numbers for: our columns alone, said in the heading
    headon = text[text.index("### doorway-headon test"):].split("\n\n")[:2]
    assert "(not in the paper)" in headon[0] and "paper" not in headon[1], headon
    assert "| 3 | DWA | 1 |" in headon[1] and "/ -" not in headon[1], headon
    # the wall time per family and policy, each episode counted once
    assert "| doorway | DWA | 2 |" in text and "| doorway-headon | DWA | 1 |" in text
    assert "doorway: 2 episodes" in text and "doorway-headon: 1 episodes" in text
    assert "Shapiro-Wilk" in text
    assert (tmp_path / "results" / "boxplots_doorway_test_orca.png").is_file()
