"""The whole turn on which a draw reaches its measured rest heading, and the shares per turn."""

import dataclasses

import numpy as np
from hypothesis import given
from hypothesis import strategies as st
from synthetic_cases import separation_evidence, t_bone_case

from crashfit.case.model import Evidence, RunoutSpec
from crashfit.inference.pipeline import FitSettings, fit_case
from crashfit.inference.rest_turns import heading_turns, turn_shares, turn_warnings
from crashfit.inference.synthetic import synthetic_case
from crashfit.physics.frames import wrap_angle
from crashfit.report.html import report_context

MEASURED = np.radians(-86.2)


def _rest(name, vehicle, value, kind="rest_pose"):
    return Evidence(name=name, kind=kind, vehicle=vehicle, value=value,
                    sd=(0.5,) * len(value), source="test")


def test_turns_count_the_extra_spins_about_the_measured_heading():
    predicted = np.radians([-86.2, -80.0, -446.2, -500.0, 273.8, 93.0, -266.0])
    assert heading_turns(predicted, MEASURED).tolist() == [0, 0, -1, -1, 1, 0, 0]
    # half a turn off: the same boundary as wrap_angle, which takes pi to -pi
    assert heading_turns([MEASURED + np.pi], MEASURED).tolist() == [1]
    assert heading_turns([MEASURED + np.pi - 1e-9], MEASURED).tolist() == [0]


@given(st.floats(-60.0, 60.0), st.floats(-np.pi, np.pi))
def test_turns_and_the_wrapped_residual_rebuild_the_difference(predicted, measured):
    k = heading_turns([predicted], measured)[0]
    residual = wrap_angle(predicted - measured)
    assert abs(predicted - measured - residual - 2.0 * np.pi * k) < 1e-9
    assert -np.pi <= residual < np.pi + 1e-12


def test_shares_per_turn_over_the_feasible_draws_of_rest_items_with_a_heading():
    evidence = (_rest("rest_1", 1, (1.0, -13.0, MEASURED)),
                _rest("rest_2", 2, (0.4, -30.4), kind="rest_obstacle"),
                _rest("rest_3", 2, (0.0, 0.0, np.nan)))
    heading = np.radians([-90.0, -440.0, -85.0, -450.0, 10_000.0])
    start = np.radians([0.0, 0.0, 10.0, 0.0, 0.0])
    predictions = {"feasible": np.array([True, True, True, True, False]),
                   "rest_1": np.column_stack([np.zeros(5), np.zeros(5), heading]),
                   "runout_start_heading_1": start,
                   "rest_2": np.zeros((5, 2)), "rest_3": np.zeros((5, 3))}
    shares = turn_shares(evidence, predictions)
    assert list(shares) == ["rest_1"]  # the infeasible draw is left out
    by_turn = {entry["turn"]: entry for entry in shares["rest_1"]}
    assert set(by_turn) == {0, -1}
    assert by_turn[0]["share"] == by_turn[-1]["share"] == 0.5
    np.testing.assert_allclose(by_turn[0]["rotation_deg"], -92.5)  # median of -90 and -95
    np.testing.assert_allclose(by_turn[-1]["rotation_deg"], -445.0)
    (warning,) = turn_warnings(shares)
    assert "rest_1" in warning and "turning -92 deg in 50%" in warning
    assert "turning -445 deg in 50%" in warning
    assert turn_warnings({"rest_1": [{"turn": 0, "share": 0.97, "rotation_deg": -90.0},
                                     {"turn": -1, "share": 0.03, "rotation_deg": -450.0}]}) == []


def test_a_rest_fit_reports_the_turn_shares_and_the_report_shows_them():
    rest = tuple(_rest(f"rest_{i}", i, (0.0, 0.0, 0.0)) for i in (1, 2))
    base = t_bone_case(rest + separation_evidence()[2:])
    locked = RunoutSpec(wheel_states=("locked",) * 4)  # skids: the fast, stiff-free run-out
    base = dataclasses.replace(base, vehicles=tuple(
        dataclasses.replace(v, runout=locked) for v in base.vehicles))
    case = synthetic_case(base, np.array([14.0, 3.0, 0.25, 0.1, 0.0]),
                          np.random.default_rng(4))
    result = fit_case(case, FitSettings(method="lsq", seed=0, starts=3))
    shares = result.attrs["diagnostics"]["rest_turns"]
    assert set(shares) == {"rest_1", "rest_2"}
    for entries in shares.values():
        assert abs(sum(entry["share"] for entry in entries) - 1.0) < 1e-12
        assert entries[0]["share"] > 0.9  # locked skids near the truth: one turn
    rows = dict(report_context(result)["sampler_rows"])
    (row,) = [value for label, value in rows.items() if label.startswith("rest_1: rotation")]
    assert f"{shares['rest_1'][0]['rotation_deg']:.0f} deg: " in row
