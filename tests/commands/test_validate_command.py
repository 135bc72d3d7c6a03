"""``crashfit validate``: skipped cases, JSON on stdout, markdown blocks, errors, and the
regression floor of the accuracy on the bundled RICSAC cases (written from measured runs)."""

import json

import pytest

from crashfit.case.bundled import bundled_cases_dir
from crashfit.cli import main
from crashfit.commands.validate import default_cases
from crashfit.inference.discrepancy import DELTA_V_DISCREPANCY
from crashfit.report.validation import BEGIN_MARK

CASES = bundled_cases_dir()


def run_json(capsys, args):
    assert main(["validate", *args, "--json"]) == 0
    captured = capsys.readouterr()
    return json.loads(captured.out), captured.err


def test_default_cases_are_the_bundled_ones_with_truth():
    names = [p.name for p in default_cases()]
    assert "ricsac-01.toml" in names and "ricsac-12.toml" in names
    assert "nass-2010-05-153.toml" not in names  # WinSMASH is a reconstruction, not truth
    assert len(names) == 7


def test_a_case_lacking_the_scenario_is_skipped_with_its_reason(capsys):
    report, err = run_json(capsys, [str(CASES / "ricsac-02.toml"), "--scenario", "separation",
                                    "--method", "lsq"])
    (run,) = report["runs"]
    assert run["status"] == "skipped" and "'separation'" in run["reason"]
    assert report["summary"]["separation"]["cases"] == 0
    assert report["summary"]["separation"]["skipped"][0]["reason"] == run["reason"]
    assert "skipped" in err and "[1/1]" in err  # progress and the table go to stderr


def test_a_case_without_truth_is_skipped(capsys):
    report, _ = run_json(capsys, [str(CASES / "nass-2010-05-153.toml"), "--scenario", "crush"])
    assert report["runs"][0]["status"] == "skipped"
    assert "truth" in report["runs"][0]["reason"]


def test_the_readable_table_goes_to_stdout_without_json(capsys):
    assert main(["validate", str(CASES / "ricsac-02.toml"), "--scenario", "separation"]) == 0
    out = capsys.readouterr().out
    assert "== scenario separation (0 cases) ==" in out and "skipped RICSAC 2" in out


def test_bad_input_exits_2(capsys):
    assert main(["validate", "no-such-case.toml"]) == 2
    assert "no-such-case.toml" in capsys.readouterr().err
    assert main(["validate", str(CASES / "ricsac-02.toml"), "--steps", "0"]) == 2
    capsys.readouterr()
    assert main(["validate", str(CASES / "ricsac-02.toml"), "--scenario", "sepration"]) == 2
    err = capsys.readouterr().err
    assert "--scenario sepration" in err and "separation" in err and err.count("\n") == 1


def test_a_bad_loguniform_speed_prior_exits_2_with_one_line(capsys, tmp_path):
    text = (CASES / "ricsac-06.toml").read_text()
    old = "speed = { uniform = [0, 40] }"
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, 'speed = { loguniform = ["0 m/s", "40 m/s"] }', 1))
    assert main(["validate", str(path), "--scenario", "crush", "--method", "lsq"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "bad.toml" in err and "vehicles.1.approach.speed" in err
    assert "loguniform needs lo > 0" in err


def test_a_saved_report_renders_again_without_fitting(capsys, tmp_path):
    saved, _ = run_json(capsys, [str(CASES / "ricsac-12.toml"), "--scenario", "rest"])
    path = tmp_path / "report.json"
    path.write_text(json.dumps(saved))
    markdown = tmp_path / "validation.md"
    assert main(["validate", "--from-json", str(path), "--markdown", str(markdown)]) == 0
    out = capsys.readouterr().out
    assert "skipped RICSAC 12" in out and "[1/1]" not in out  # nothing fitted
    assert "- RICSAC 12" in markdown.read_text() and BEGIN_MARK in markdown.read_text()
    path.write_text("[1, 2]")
    assert main(["validate", "--from-json", str(path)]) == 2
    assert "not a validation report" in capsys.readouterr().err


# --- regression floors, from measured runs (never tuned to pass) ----------------------------
#
# Scenario (a), least squares (linearised posterior), seed 0, the seven bundled RICSAC cases
# (six have the scenario). Measured on 2026-12-13 with the impact centres uncertain (sd 0.25 m)
# and the crush energy on the log scale (docs/validation.md): median |dV error| 8.9 %, max
# 4.60 m/s, 90 % coverage 8/12, crashfit better than CRASH3 on 12/12, Eq. 9 on 11/12 and
# 360-degree momentum on 4/8 vehicles. The floors allow, decided before any later run, one
# point of median error, 0.25 m/s of max error and one near-tie vehicle per count, for
# platform differences in the least-squares optimum; docs/validation.md explains the misses.
LSQ_FLOOR = {"median_abs_error_pct": 9.9, "max_abs_error": 4.85, "covered": 7,
             "crash3": 11, "eq9": 10, "momentum_360": 3}


def check_floor(summary, floor):
    dv = summary["delta_v"]
    ours = dv["methods"]["crashfit"]
    assert ours["median_abs_error_pct"] <= floor["median_abs_error_pct"]
    assert ours["max_abs_error"] <= floor["max_abs_error"]
    assert dv["covered"] >= floor["covered"]
    for method in ("crash3", "eq9", "momentum_360"):
        if method in floor:
            assert dv["methods"][method]["crashfit_better"] >= floor[method], method


def test_scenario_a_least_squares_regression_floor(capsys):
    report, _ = run_json(capsys, ["--scenario", "separation", "--method", "lsq"])
    summary = report["summary"]["separation"]
    assert summary["cases"] == 6 and summary["vehicles"] == 12
    assert [s["case"].split(":")[0] for s in summary["skipped"]] == ["RICSAC 2"]
    check_floor(summary, LSQ_FLOOR)


# MCMC (emcee, seed 0, step budget 20000; every chain ran past 50 autocorrelation times),
# `crashfit validate --loo --json` on the seven bundled RICSAC cases, measured on 2026-12-18
# (the case files with their input priors: Campbell stiffness, crush-depth sds; docs/cases.md):
#
# scenario    cases  median |dV error|   max       covered  better than: CRASH3  Eq. 9  momentum
# separation  6      8.8 % (0.65 m/s)   4.46 m/s  10/12                  11/12   11/12  4/8
# departure   6      40.6 % (2.38 m/s)  6.92 m/s  11/12                  5/12    5/12   -
# crush       7      29.6 % (2.65 m/s)  6.41 m/s  13/14                  7/14    8/14   -
#
# With the crush-energy Jacobian (2026-12-22) the same run gives 8.8 %, 4.52 m/s, 10/12;
# 40.6 %, 7.08 m/s, 11/12; 29.5 %, 6.43 m/s, 14/14, the comparisons as above.
# The run took 9.5 min on 2 shared cores. Same slack as above; coverage also allows one vehicle,
# as the interval ends are Monte Carlo estimates.
MCMC_FLOORS = {
    "separation": {"median_abs_error_pct": 9.8, "max_abs_error": 4.71, "covered": 9,
                   "crash3": 10, "eq9": 10, "momentum_360": 3},
    "departure": {"median_abs_error_pct": 41.6, "max_abs_error": 7.17, "covered": 10,
                  "crash3": 4, "eq9": 4},
    "crush": {"median_abs_error_pct": 30.6, "max_abs_error": 6.66, "covered": 12,
              "crash3": 6, "eq9": 7},
}


@pytest.mark.slow
def test_mcmc_regression_floor_on_every_scenario(capsys):
    # the rest scenario is left out: its MCMC fits take minutes each and do not yet converge
    # within the step budget (docs/validation.md, "Rest positions")
    arguments = [word for scenario in MCMC_FLOORS for word in ("--scenario", scenario)]
    report, _ = run_json(capsys, arguments)
    summary = report["summary"]
    assert list(summary) == list(MCMC_FLOORS)
    assert [summary[s]["cases"] for s in MCMC_FLOORS] == [6, 6, 7]
    for scenario, floor in MCMC_FLOORS.items():
        check_floor(summary[scenario], floor)
    for run in report["runs"]:
        if run["status"] == "ok":
            assert run["sampler"]["converged_50_tau"], run["case"]
            assert not any(f["flag"] == "not converged" for f in run["flags"]), run["case"]
    # the stored delta-V discrepancy is what this run learns, and its left-out coverage holds
    # the 80-95 % target within the floors' slack of one vehicle (of 12 or 14): the interval
    # ends are Monte Carlo estimates, and a vehicle near an end flips with the chain (with the
    # packages installed on 2026-12-22 separation covers 9/12 left out, where docs/validation.md's
    # run covers 10/12)
    slack = 1 / 12
    for scenario in MCMC_FLOORS:
        loo = report["leave_one_out"][scenario]
        assert loo["tau_all"] == pytest.approx(DELTA_V_DISCREPANCY[scenario], abs=0.02), scenario
        assert 0.8 - slack <= loo["coverage_90"] <= 0.95 + slack, scenario


def test_us_units_convert_the_speeds_of_the_tables(capsys, tmp_path):
    saved, _ = run_json(capsys, [str(CASES / "ricsac-06.toml"), "--scenario", "separation",
                                 "--method", "lsq"])
    path = tmp_path / "report.json"
    path.write_text(json.dumps(saved))
    assert main(["validate", "--from-json", str(path)]) == 0
    si = capsys.readouterr().out
    assert main(["validate", "--from-json", str(path), "--units", "us"]) == 0
    us = capsys.readouterr().out
    row = saved["runs"][0]["vehicles"][0]
    measured = row["measured"]["delta_v"]
    assert "measured ΔV " in si and "impact speeds (m/s)" in si and "mph" not in si
    assert "measured ΔV (mph)" in us and "impact speeds (mph)" in us
    assert f" {measured:.2f} " in si and f" {measured / 0.44704:.2f} " in us
    assert "(" + f"{row['delta_v']['crashfit']['error_pct']:+.0f}%)" in us  # percentages stay
