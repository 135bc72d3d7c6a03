"""Loading case files: values in SI, defaults, evidence, and one-line errors for bad input."""

import math
from pathlib import Path

import pytest

from crashfit.case import Prior, load_case, loads_case
from crashfit.errors import InputError

DOCS = Path(__file__).resolve().parents[2] / "docs"
EXPLICIT = (DOCS / "examples" / "explicit.toml").read_text()
DAMAGE = (DOCS / "examples" / "damage.toml").read_text()


def _load(text, old=None, new=None):
    if old is not None:
        assert old in text, old
        text = text.replace(old, new, 1)
    return loads_case(text, path="case.toml")


def _error(text, old=None, new=None) -> str:
    with pytest.raises(InputError) as info:
        _load(text, old, new)
    message = str(info.value)
    assert "\n" not in message and message.startswith("case.toml: ")
    return message


def test_explicit_example_in_si():
    case = _load(EXPLICIT)
    inputs = case.inputs
    assert inputs["mass_1"] == pytest.approx(3300 * 0.45359237)
    assert inputs["speed_1"] == Prior("uniform", (0.0, 60 * 0.44704))
    assert inputs["heading_2"] == pytest.approx(math.pi / 2)
    assert inputs["normal_angle"] == Prior("normal", (0.0, math.radians(5)))
    assert inputs["yaw_inertia_2"] == pytest.approx(1250 * 1.25 ** 2)
    assert inputs["sideslip_1"] == 0.0 and inputs["yaw_rate_2"] == 0.0
    assert (inputs["x_2"], inputs["y_2"], inputs["impact_x"]) == (2.95, -0.40, 2.10)
    assert list(case.unknowns()) == ["speed_1", "friction_1", "speed_2", "friction_2",
                                     "restitution_normal", "restitution_tangential",
                                     "normal_angle"]
    assert case.vehicles[0].runout.wheel_states == ("locked", "locked", "rolling", "rolling")
    assert case.vehicles[1].yaw_inertia_source.startswith("radius of gyration")
    assert case.geometry.mode == "explicit"
    assert len(case.sha256) == 64


def test_explicit_example_evidence():
    case = _load(EXPLICIT)
    by_name = {e.name: e for e in case.evidence}
    assert list(by_name) == ["rest_1", "rest_2", "edr_delta_v_2"]
    rest = by_name["rest_1"]
    assert rest.kind == "rest_pose" and rest.vehicle == 1
    assert rest.value == pytest.approx((14.2, 4.1, math.radians(35)))
    assert rest.sd == pytest.approx((0.3, 0.3, math.radians(5)))
    assert by_name["rest_2"].sd[:2] == (0.3, 0.5)
    dv = by_name["edr_delta_v_2"]
    assert dv.value == pytest.approx((-2 / 3.6, 24 / 3.6))
    assert dv.sd == pytest.approx((2 / 3.6, 2 / 3.6))
    assert case.scenarios["with_edr"] == ("rest_1", "rest_2", "edr_delta_v_2")


def test_damage_example():
    case = _load(DAMAGE)
    crush = case.vehicles[0].crush
    assert crush.side == "front" and crush.width == pytest.approx(1.40)
    assert crush.offset == pytest.approx(0.10)
    assert crush.depths == pytest.approx((0.20, 0.26, 0.31, 0.33, 0.30, 0.24))
    assert case.inputs["stiffness_a_1"] == pytest.approx(35000.0)
    assert case.inputs["stiffness_b_1"] == Prior("lognormal", (450000.0, 0.25))
    assert case.inputs["yaw_inertia_1"] == pytest.approx(2100 * 4.4482216152605 * 0.3048)
    estimate = case.inputs["yaw_inertia_2"]
    assert estimate.kind == "lognormal"
    assert estimate.median == pytest.approx(3.176 * 1350 - 1754.164)  # the car regression
    assert any("vehicles.2.yaw_inertia" in a for a in case.assumptions)
    assert case.geometry.side_1 == "front" and case.geometry.side_2 == "left"
    assert case.geometry.struck == 2 and not case.geometry.normal_given
    assert case.inputs["damage_offset_2"] == pytest.approx(0.15)
    assert "normal_angle" not in case.inputs and "x_2" not in case.inputs
    assert case.truth == {"speed_1": pytest.approx(13.4112), "speed_2": pytest.approx(4.4704)}
    assert dict(case.published) == {"example_method.delta_v_1": pytest.approx(14 * 0.44704)}
    crush_evidence = [e for e in case.evidence if e.kind == "crush_energy"][0]
    assert crush_evidence.value == () and crush_evidence.sd == (0.25,)


def test_with_scenario_on_a_loaded_case():
    case = _load(DAMAGE).with_scenario("crush_only")
    assert [e.name for e in case.evidence] == ["crush_energy"]


def test_load_case_from_file_and_missing_file(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text(EXPLICIT)
    assert load_case(path).text == EXPLICIT
    with pytest.raises(InputError, match="cannot read the case file"):
        load_case(tmp_path / "nope.toml")
    path.write_bytes(b"\xff\xfe schema = 1")
    with pytest.raises(InputError, match="not UTF-8"):
        load_case(path)


@pytest.mark.parametrize(("old", "new", "expected"), [
    ("mass = 1250", "mass = -1450", "vehicles.2.mass: must be > 0 kg, got -1450"),
    ("mass = 1250", "mas = 1250", "vehicles.2.mas: unknown key (did you mean 'mass'?)"),
    ("mass = 1250", 'mass = "1250 mph"', "vehicles.2.mass: unit 'mph' is not a mass unit"),
    ("mass = 1250", "mass = { normal = [1250, 100] }", "vehicles.2.mass: prior normal"),
    ("mass = 1250", "mass = { uniform = [1300, 1200] }", "uniform needs lo < hi"),
    ("mass = 1250", "mass = nan", "vehicles.2.mass: must be finite"),
    ("mass = 1250", "mass = 1e400", "vehicles.2.mass: must be finite"),
    ("mass = 1250", "mass = true", "vehicles.2.mass: must be a number or a unit string"),
    ("mass = 1250", "", "vehicles.2.mass: missing, expected mass (kg)"),
    ("schema = 1", "schema = 2", "schema: unknown schema version 2"),
    ("schema = 1", 'schema = "1"', "schema: unknown schema version '1'"),
    ("schema = 1", "", "schema: missing"),
    ('geometry = "explicit"', 'geometry = "damaged"',
     "impact.geometry: input should be 'explicit' or 'damage', got 'damaged'"),
    ('rest_only = ["rest_1", "rest_2"]', 'rest_only = ["rest_1", "rest_3"]',
     "scenarios.rest_only.1: unknown evidence 'rest_3', expected one of: rest_1, rest_2"),
    ("centre_x = 2.10", "", "impact.centre_x: missing"),
    ("sd_xy = 0.3", "sd_xy = -0.3", "vehicles.1.evidence.rest.sd_xy: must be > 0 m"),
    ("sd_xy = 0.3", "", "vehicles.1.evidence.rest.x: missing its sd, expected sd_x or sd_xy"),
    ("sd_x = 0.3", "sd_xy = 0.2\nsd_x = 0.3", "vehicles.2.evidence.rest.sd_xy: give either"),
    ("heading = 90", 'heading = "90 m"', "vehicles.2.approach.heading: unit 'm' is not an angle"),
    ('locked = ["LF", "RF"]', 'locked = ["LX"]', "vehicles.1.runout.locked.0: input should be"),
    ("[vehicles.2]", "[vehicles.3]", "vehicles.3: unknown key"),
    ("x = 14.2", "x = = 14.2", "TOML syntax error"),
    ("restitution_normal = { uniform = [-0.3, 0.7] }",
     "restitution_normal = { uniform = [-0.3, 1.7] }",
     "impact.restitution_normal: prior uniform(-0.3, 1.7) has support"),
    ('label = "struck car (example)"', "label = 5", "vehicles.2.label: input should be a valid"),
    ("cg_to_front = 1.85", "cg_to_front = 5.85", "vehicles.2.cg_to_front: must be < length"),
    ("radius_of_gyration = 1.25", "radius_of_gyration = 1.25\nyaw_inertia = 2000",
     "vehicles.2.radius_of_gyration: give either yaw_inertia or radius_of_gyration"),
    ("friction = { truncnormal = [0.75, 0.08, 0.3, 1.1] }\nlocked", "locked",
     "vehicles.1.runout.friction: missing, expected the tyre-road friction"),
    ("friction = { truncnormal = [0.75, 0.08, 0.3, 1.1] }\nlocked", "friction = 0\nlocked",
     "vehicles.1.runout.friction: must be > 0"),
    ("speed = { uniform = [0, 20] }", "speed = { uniform = [-5, 20] }",
     "vehicles.2.approach.speed: prior uniform(-5, 20) has support [-5, 20], expected a "
     "support >= 0 m/s"),
    ("speed = { uniform = [0, 20] }", "speed = { uniform = [0, 20], normal = [1, 2] }",
     "a prior table has exactly one key"),
    ("speed = { uniform = [0, 20] }", "speed = { uniform = [0] }",
     "uniform takes a list of 2 parameters"),
    ("speed = { uniform = [0, 20] }", "speed = { uniform = [0, \"20 m\"] }",
     "uniform hi: unit 'm' is not a speed unit"),
    ("[vehicles.2.evidence.delta_v]", "[vehicles.2.evidence.delta_v]\nmagnitude = 7",
     "vehicles.2.evidence.delta_v.magnitude: give either magnitude or longitudinal"),
    ('lateral = "24 km/h"', "", "vehicles.2.evidence.delta_v.lateral: missing"),
    ("x = 2.95 ", "", "vehicles.2.approach.x: missing, expected the CG position"),
    ("[impact]", "[vehicles.2.damage]\nside = \"left\"\n[impact]",
     "vehicles.2.damage: only used with impact.geometry = 'damage'"),
    ('geometry = "explicit"', 'geometry = "explicit"\nstruck = 2',
     "impact.struck: only used with impact.geometry = 'damage'"),
])
def test_explicit_errors(old, new, expected):
    assert expected in _error(EXPLICIT, old, new)


@pytest.mark.parametrize(("old", "new", "expected"), [
    ("depths = [20, 26, 31, 33, 30, 24]", "depths = [20]",
     "vehicles.1.crush.depths: list should have at least 2 items"),
    ("depths = [20, 26, 31, 33, 30, 24]", "depths = [20, -26, 31]",
     "vehicles.1.crush.depths.1: must be >= 0 m"),
    ("width = 140", "width = 0", "vehicles.1.crush.width: must be > 0 m"),
    ('length_unit = "cm"', 'length_unit = "kg"',
     "vehicles.1.crush: length_unit: unit 'kg' is not a length unit"),
    ('side = "front"', 'side = "back"', "vehicles.1.crush.side: input should be"),
    ("offset = 10 ", "offset = 500 ", "vehicles.1.crush: the damaged region"),
    ('stiffness_a = "350 N/cm"', 'stiffness_a = "350 N"',
     "vehicles.1.crush.stiffness_a: unit 'N' is not a stiffness A"),
    ('stiffness_a = "350 N/cm"', "stiffness_a = -3", "vehicles.1.crush.stiffness_a: must be > 0"),
    ("depths = [20, 26, 31, 33, 30, 24]",
     "depths = [20, 26, 31, 33, 30, 24]\nstations = [0, 30, 60, 90, 120]",
     "vehicles.1.crush.stations: has 5 entries, expected one per depth (6)"),
    ("depths = [20, 26, 31, 33, 30, 24]",
     "depths = [20, 26, 31, 33, 30, 24]\nstations = [0, 30, 20, 90, 120, 140]",
     "vehicles.1.crush.stations: must increase strictly"),
    ("depths = [20, 26, 31, 33, 30, 24]",
     "depths = [20, 26, 31, 33, 30, 24]\nstations = [0, 30, 60, 90, 120, 130]",
     "vehicles.1.crush.stations: span 1.3 m from first to last, expected the crush width 1.4 m"),
    ('offset = 15 ', 'offset = 15\noffset_reference = "centreline"',
     "vehicles.2.crush.offset_reference: 'centreline' is for front/rear damage"),
    ("[impact]", "[vehicles.2.damage]\nside = \"right\"\n[impact]",
     "vehicles.2.damage.side: 'right' differs from the crush profile's side 'left'"),
    ("[impact]", "[vehicles.2.damage]\ndepth = 0.1\n[impact]",
     "vehicles.2.damage.depth: not used with a crush profile"),
    ("heading = 90 ", "heading = 90\nx = 3", "vehicles.2.approach.x: only used with"),
    ('geometry = "damage"', 'geometry = "damage"\ncentre_x = 1',
     "impact.centre_x: only used with impact.geometry = 'explicit'"),
    ("sd_fraction = 0.25", "sd_fraction = 0", "evidence.crush_energy.sd_fraction: must be > 0"),
    ('speed_2 = "10 mph"', 'speed_2 = "10 mph"\nbanana = 3',
     "truth: banana: cannot tell the unit of this result"),
    ('speed_2 = "10 mph"', 'speed_2 = "10 kg"', "truth: speed_2: unit 'kg' is not a speed"),
    ('delta_v_1 = "14 mph"', 'delta_v_1 = "14 mph"\nsource2 = "x"',
     "published: example_method: source2: cannot tell the unit"),
    ("mass = 1350", "mass = 600",
     "vehicles.2.yaw_inertia: required for a mass of 600 kg; the regression estimate covers"),
    ("mass = 1350", 'mass = 1350\nbody_type = "bus"', "vehicles.2.body_type:"),
])
def test_damage_errors(old, new, expected):
    assert expected in _error(DAMAGE, old, new)


def test_light_truck_regression_for_an_estimated_inertia():
    case = _load(DAMAGE, "mass = 1350", 'mass = 1350\nbody_type = "light_truck"')
    assert case.inputs["yaw_inertia_2"].median == pytest.approx(3.168 * 1350 - 2021.319)
    assert "light truck" in case.vehicles[1].yaw_inertia_source
    assert any("light truck regression" in a for a in case.assumptions)


def test_damage_vehicle_without_profile_needs_a_side():
    text = DAMAGE.replace("[vehicles.2.crush]", "[vehicles.2.crushx]", 1)
    start = text.index("[vehicles.2.crushx]")
    end = text.index("[vehicles.2.approach]")
    text = text[:start] + text[end:]
    assert "vehicles.2.damage.side: missing" in _error(text)
    fixed = text.replace("[vehicles.2.approach]",
                         "[vehicles.2.damage]\nside = \"left\"\noffset = { normal = [0.1, 0.1] }"
                         "\ndepth = 0.3\n[vehicles.2.approach]", 1)
    case = _load(fixed)
    assert case.vehicles[1].crush is None
    assert case.inputs["damage_offset_2"] == Prior("normal", (0.1, 0.1))
    assert case.geometry.centroid_depth_2 == pytest.approx(0.15)
    assert "stiffness_a_2" not in case.inputs
    assert any("vehicle 1 alone" in a for a in case.assumptions)


def test_side_offset_from_the_cg_is_converted():
    case = _load(DAMAGE, "offset = 15 ", 'offset = 15\noffset_reference = "cg"')
    # vehicle 2: wheelbase centre at cg_to_front_axle - wheelbase/2 = 1.05 - 1.30 = -0.25 m
    assert case.vehicles[1].crush.offset == pytest.approx(0.15 + 0.25)


def test_units_and_priors_in_prior_parameters():
    case = _load(EXPLICIT, "heading = 90",
                 'heading = { truncnormal = ["90 deg", 5, 80, "1.75 rad"] }')
    prior = case.inputs["heading_2"]
    assert prior.kind == "truncnormal"
    assert prior.params == pytest.approx((math.pi / 2, math.radians(5), math.radians(80), 1.75))
    case = _load(EXPLICIT, "mass = 1250", "mass = { truncnormal = [1250, 50, 1000, inf] }")
    assert case.inputs["mass_2"].support == (1000.0, math.inf)


@pytest.mark.parametrize(("old", "new", "expected"), [
    ("mass = 1250", "mass = 1250000", "vehicles.2.mass: must be at most 100000 kg in size"),
    ("length = 4.20", "length = 420", "vehicles.2.length: must be at most 30 m in size"),
    ("speed = { uniform = [0, 20] }", "speed = { uniform = [0, 500] }",
     "reaches beyond the plausible limit 150 m/s"),
    ("x = 14.2", "x = 1e9", "vehicles.1.evidence.rest.x: must be at most 100000 m"),
    ('lateral = "24 km/h"', 'lateral = "2400 km/h"', "must be at most 150 m/s in size"),
])
def test_plausible_limits(old, new, expected):
    assert expected in _error(EXPLICIT, old, new)


def test_crush_through_the_vehicle_is_refused():
    message = _error(DAMAGE, "depths = [2, 15, 28, 30, 18, 4]", "depths = [2, 15, 280, 30, 18, 4]")
    assert "vehicles.2.crush.depths: crush 2.8 m reaches through the vehicle" in message


def test_every_evidence_kind():
    extra = """
[vehicles.1.evidence.departure]
direction = 20
sd = 4
[vehicles.1.evidence.separation]
vx = "20 mph"
vy = 1.5
yaw_rate = "0.5 rad/s"
sd_vx = 0.5
sd_vy = 0.7
sd_yaw_rate = 10
[vehicles.1.evidence.speed]
value = "31 mph"
sd = "1 mph"
source = "EDR"
[vehicles.1.evidence.delta_v]
magnitude = "15 km/h"
sd = "2 km/h"
[evidence.energy_loss]
value = "80 kJ"
sd = "10 kJ"
"""
    text = EXPLICIT.replace("[vehicles.2]\n", extra + "\n[vehicles.2]\n", 1)
    case = _load(text)
    by_name = {e.name: e for e in case.evidence}
    assert set(by_name) == {"rest_1", "departure_1", "separation_1", "edr_delta_v_1", "speed_1",
                            "rest_2", "edr_delta_v_2", "energy_loss"}
    assert by_name["departure_1"].value == pytest.approx((math.radians(20),))
    assert by_name["departure_1"].sd == pytest.approx((math.radians(4),))
    sep = by_name["separation_1"]
    assert sep.value == pytest.approx((20 * 0.44704, 1.5, 0.5))
    assert sep.sd == pytest.approx((0.5, 0.7, math.radians(10)))
    assert by_name["speed_1"].value == pytest.approx((31 * 0.44704,))
    assert by_name["speed_1"].source == "EDR"
    assert by_name["edr_delta_v_1"].value == pytest.approx((15 / 3.6,))
    energy = by_name["energy_loss"]
    assert energy.vehicle is None and energy.value == (80000.0,) and energy.sd == (10000.0,)


def test_runout_wheel_states():
    case = _load(EXPLICIT, 'locked = ["LF", "RF"]',
                 'locked = ["LF"]\nbraked = { RF = 0.4, LR = 0 }\nsteer = { LF = 10 }\n'
                 'friction_factor = { RR = 0.3 }')
    runout = case.vehicles[0].runout
    assert runout.wheel_states == ("locked", "braked", "braked", "rolling")
    assert runout.brake_fraction == (0.0, 0.4, 0.0, 0.0)  # a locked wheel has no fraction
    assert runout.steer_angle == pytest.approx((math.radians(10), 0, 0, 0))
    assert runout.friction_factor == (1.0, 1.0, 1.0, 0.3)
    assert "friction_factor.RR: must be > 0" in _error(
        EXPLICIT, 'locked = ["LF", "RF"]', 'friction_factor = { RR = 0 }')
    assert "steer.LF: must be at most" in _error(
        EXPLICIT, 'locked = ["LF", "RF"]', 'steer = { LF = 95 }')
    assert "vehicles.1.runout.braked.LF: wheel is also in 'locked'" in _error(
        EXPLICIT, 'locked = ["LF", "RF"]', 'locked = ["LF"]\nbraked = { LF = 0.5 }')


def test_runout_front_steer_is_an_input_within_the_steer_limit():
    case = _load(EXPLICIT, 'locked = ["LF", "RF"]',
                 'steer = { LF = 10 }\nfront_steer = { truncnormal = [0, 5, -20, 20] }')
    prior = case.inputs["front_steer_1"]
    assert prior.support == pytest.approx((math.radians(-20), math.radians(20)))
    assert prior.sd == pytest.approx(math.radians(5), rel=0.05)
    assert _load(EXPLICIT, 'locked = ["LF", "RF"]',
                 'front_steer = "2 deg"').inputs["front_steer_1"] == pytest.approx(
        math.radians(2))
    assert "front_steer_1" not in _load(EXPLICIT).inputs
    # the fixed steer plus the whole prior support must stay within 89 deg
    message = _error(EXPLICIT, 'locked = ["LF", "RF"]',
                     'steer = { RF = -70 }\nfront_steer = { truncnormal = [0, 5, -30, 30] }')
    assert message.count("\n") == 0
    assert "vehicles.1.runout.front_steer: with the fixed steer of the front wheels the " \
           "total steer reaches 100 deg, expected within 89 deg" in message
    assert "prior normal(0, 0.0872665) has support [-inf, inf]" in _error(
        EXPLICIT, 'locked = ["LF", "RF"]', 'front_steer = { normal = [0, 5] }')


def test_loguniform_prior_with_units():
    case = _load(EXPLICIT, 'speed = { uniform = ["0 mph", "60 mph"] }',
                 'speed = { loguniform = ["1.8 km/h", "144 km/h"] }')
    assert case.inputs["speed_1"] == Prior("loguniform", (0.5, 40.0))
    assert case.inputs["speed_1"].support == pytest.approx((0.5, 40.0))


@pytest.mark.parametrize(("prior", "fragment"), [
    ("{ loguniform = [0, 40] }", "loguniform needs lo > 0"),
    ("{ loguniform = [40, 1] }", "loguniform needs lo < hi"),
    ('{ loguniform = ["1 mph", "2 kg"] }', "loguniform hi"),
    ("{ loguniform = [1] }", "loguniform takes a list of 2 parameters [lo, hi]"),
])
def test_bad_loguniform_is_one_line_naming_the_field(prior, fragment):
    message = _error(EXPLICIT, 'speed = { uniform = ["0 mph", "60 mph"] }', f"speed = {prior}")
    assert "vehicles.1.approach.speed" in message and fragment in message, message
