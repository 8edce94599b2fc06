"""The `bilevel` command line."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

import bilevel as bl
from bilevel.cli import main

EXAMPLE = bl.EXAMPLE_MPCC
KEYS = [
    "file",
    "strategy",
    "status",
    "objective",
    "complementarity_residual",
    "constraint_violation",
    "iterations",
    "wall_time_s",
    "w",
]


def test_solve_mpcc_json_is_last_stdout_line(capsys):
    code = main(["solve-mpcc", str(EXAMPLE), "--strategy", "scholtes", "--json"])
    out = capsys.readouterr().out.strip().splitlines()
    data = json.loads(out[-1])
    assert code == 0
    assert list(data) == KEYS
    assert data["status"] == "solved"
    assert data["objective"] == pytest.approx(17.0, abs=1e-6)
    assert data["complementarity_residual"] <= 1e-6
    assert len(data["w"]) == 6


@pytest.mark.parametrize("strategy", ["direct", "penalty", "fischer_burmeister"])
def test_every_strategy_via_cli(capsys, strategy):
    assert main(["solve-mpcc", str(EXAMPLE), "--strategy", strategy, "--json"]) == 0
    data = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert data["strategy"] == strategy and data["objective"] == pytest.approx(17.0, abs=1e-6)


def test_options_are_passed_and_validated(capsys):
    assert main(["solve-mpcc", str(EXAMPLE), "--option", "sigma_N=1e-6", "--json"]) == 0
    assert main(["solve-mpcc", str(EXAMPLE), "--option", "kappa=3"]) == 2
    assert "kappa = 3" in capsys.readouterr().err


def test_bad_inputs_exit_2_with_message(tmp_path, capsys):
    bad = tmp_path / "broken.json"
    bad.write_text("[1, 2")
    assert main(["solve-mpcc", str(bad)]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["solve-mpcc", str(EXAMPLE), "--strategy", "magic"])
    assert exc.value.code == 2
    assert "--strategy: invalid choice: 'magic'" in capsys.readouterr().err


def _mistakes(tmp_path):
    empty = tmp_path / "empty.json"
    empty.write_text("")
    digit = tmp_path / "2nd.json"
    digit.write_text(EXAMPLE.read_text())
    ex = str(EXAMPLE)
    return [
        (["solve-mpcc", str(tmp_path)], [str(tmp_path), "is a directory"]),
        (["solve-mpcc", str(tmp_path / "nope.json")], ["nope.json", "not found"]),
        (["solve-mpcc", str(empty)], ["empty.json", "not valid JSON"]),
        (["solve-mpcc", ex, "--option", "max_homotopy_iter=2.5"],
         ["max_homotopy_iter", "'2.5'", "integer"]),
        (["solve-mpcc", ex, "--option", "polish=maybe"], ["polish", "'maybe'"]),
        (["solve-mpcc", ex, "--option", "kappa=abc"], ["kappa", "'abc'", "number"]),
        (["solve-mpcc", ex, "--option", "kappa=3"], ["kappa", "3"]),
        (["solve-mpcc", ex, "--option", "nosuch=1"], ["nosuch"]),
        (["solve-mpcc", ex, "--option", "sigma_N"], ["--option", "'sigma_N'"]),
        (["solve-mpcc", ex, "--multistart", "-3"], ["--multistart", "'-3'"]),
        (["solve-mpcc", ex, "--seed", "1.5"], ["--seed", "'1.5'"]),
        (["solve-mpcc", ex, "--nlp", "knitro"], ["--nlp", "'knitro'"]),
        (["solve-mpcc", ex, "--nlp-option", "ipopt.nosuch=1"], ["ipopt.nosuch", "nosuch"]),
        (["solve-mpcc", ex, "--nlp", "sqpmethod", "--nlp-option", "qpsol=nosuch"],
         ["qpsol", "'nosuch'"]),
        (["solve-mpcc", ex, "--nlp-option", "ipopt.max_iter=abc"], ["ipopt.max_iter", "'abc'"]),
    ]


def test_every_listed_mistake_exits_2_with_one_line_naming_option_and_value(tmp_path, capfd):
    for argv, expected in _mistakes(tmp_path):
        try:
            code = main(argv)
        except SystemExit as exc:  # argparse usage errors
            code = exc.code
        err = capfd.readouterr().err.strip().splitlines()
        assert code == 2, (argv, err)
        assert len(err) == 1 and err[0].startswith("bilevel"), (argv, err)
        for text in expected:
            assert text in err[0], (argv, text, err)


def test_traceback_only_with_verbose(tmp_path, capfd):
    assert main(["solve-mpcc", str(tmp_path)]) == 2
    assert "Traceback" not in capfd.readouterr().err
    assert main(["solve-mpcc", str(tmp_path), "-v"]) == 2
    assert "Traceback" in capfd.readouterr().err


def test_file_name_starting_with_a_digit_keeps_its_name(tmp_path, capsys):
    path = tmp_path / "2nd-try.json"
    path.write_text(EXAMPLE.read_text())
    assert main(["solve-mpcc", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert data["file"] == str(path) and data["status"] == "solved"


def test_help_lists_choices_and_the_shipped_example(capsys):
    with pytest.raises(SystemExit):
        main(["solve-mpcc", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "{big_m,direct,fischer_burmeister,global,penalty,scholtes,sos1}" in text
    assert "{ipopt,sqpmethod,fatrop}" in text
    assert str(EXAMPLE) in text.replace(" ", "") or str(EXAMPLE) in text
    assert EXAMPLE.is_file()


def test_strategies_lists_all(capsys):
    assert main(["strategies", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert {r["name"] for r in rows} == {"direct", "scholtes", "penalty", "fischer_burmeister",
                                         "global", "big_m", "sos1"}
    local = {"direct", "scholtes", "penalty", "fischer_burmeister"}
    assert all("sigma_0" in r["options"] for r in rows if r["name"] in local)
    assert all("mip_gap" in r["options"] and "sigma_0" not in r["options"] for r in rows
               if r["name"] not in local)


def test_global_strategy_solves_the_example_with_a_proof(capsys):
    """Bard (1988) is QP-QP with linear constraints: SCIP proves F = 17 (SOS1: the lower
    level's multipliers have no bound on the LP relaxation)."""
    assert main(["solve-mpcc", str(EXAMPLE), "--strategy", "global", "--json"]) == 0
    data = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert data["status"] == "solved" and data["proven"] is True
    assert data["objective"] == pytest.approx(17.0, abs=1e-6) and data["gap"] <= 1e-9
    assert data["mip_solver"] == "scip"
    assert main(["solve-mpcc", str(EXAMPLE), "--strategy", "big_m"]) == 2
    assert "no big-M bound for complementarity pair 'pair[0]'" in capsys.readouterr().err
    assert main(["solve-mpcc", str(EXAMPLE), "--strategy", "sos1", "--multistart", "2"]) == 2
    assert "--multistart" in capsys.readouterr().err


def test_console_script_runs_in_subprocess():
    proc = subprocess.run(
        [sys.executable, "-m", "bilevel.cli", "solve-mpcc", str(EXAMPLE), "--json"],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout.strip().splitlines()[-1])["status"] == "solved"


def test_every_option_of_every_subcommand_has_help():
    from bilevel.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(getattr(a, "choices", None), dict))
    for name, p in sub.choices.items():
        undocumented = [a.dest for a in p._actions if not a.help]
        assert not undocumented, (name, undocumented)
