"""The TOML case-file schema (version 1), as strict pydantic v2 models.

Every table forbids unknown keys (a typo must not silently become a default). Scalars that may
be uncertain are read by :func:`quantity` fields: a number (SI, or degrees for angles), a unit
string (``"30 mph"``) or a prior table (``{ uniform = [lo, hi] }``, ``{ normal = [mean, sd] }``,
``{ truncnormal = [mean, sd, lo, hi] }``, ``{ lognormal = [median, sd_log] }``,
``{ loguniform = [lo, hi] }``), converted to SI
floats or :class:`~crashfit.case.priors.Prior` objects during validation. Cross-field rules
(geometry mode, scenario names, ...) are checked by the loader. The reference is
``docs/case-format.md``; keep the two in step.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PlainValidator, model_validator
from pydantic_core import PydanticCustomError

from crashfit.case.model import check_input_value
from crashfit.case.priors import PRIOR_KINDS, Prior
from crashfit.case.units import SI_UNIT, UnitError, convert, display_unit
from crashfit.quantities import DIMENSIONS

SCHEMA_VERSION = 1
SIDES = ("front", "rear", "left", "right")
WHEELS = ("LF", "RF", "LR", "RR")

Side = Literal["front", "rear", "left", "right"]
Wheel = Literal["LF", "RF", "LR", "RR"]


def _fail(message: str):
    raise PydanticCustomError("case_value", message.replace("\n", " "))


def _short(value, limit: int = 40) -> str:
    text = repr(value).replace("\n", " ")
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _prior(table: dict, dimension: str) -> Prior:
    """A prior table ``{ kind = [params] }`` with params converted to SI."""
    if len(table) != 1 or next(iter(table)) not in PRIOR_KINDS:
        _fail(f"a prior table has exactly one key, one of {', '.join(PRIOR_KINDS)}; got keys "
              f"{_short(sorted(map(str, table)))}")
    kind, params = next(iter(table.items()))
    names = PRIOR_KINDS[kind]
    if not isinstance(params, list) or len(params) != len(names):
        _fail(f"{kind} takes a list of {len(names)} parameters [{', '.join(names)}], "
              f"got {_short(params)}")
    converted = []
    for name, value in zip(names, params, strict=True):
        if kind == "truncnormal" and name in ("lo", "hi") and isinstance(value, float) \
                and math.isinf(value):
            converted.append(value)  # an open side of the truncation
            continue
        try:
            converted.append(convert(value, "dimensionless" if name == "sd_log" else dimension))
        except UnitError as exc:
            _fail(f"{kind} {name}: {exc}")
    try:
        return Prior(kind, tuple(converted))
    except ValueError as exc:
        in_si = "" if not any(isinstance(p, str) for p in params) else \
            f" (in SI: {', '.join(f'{c:.6g}' for c in converted)})"
        _fail(f"{exc}{in_si}")


def _read_quantity(value, dimension: str, domain: str | None, allow_prior: bool):
    if isinstance(value, dict):
        if not allow_prior:
            _fail(f"must be a fixed number here, not a prior table; expected a number (in "
                  f"{display_unit(dimension) or 'no unit'}) or a unit string")
        result = _prior(value, dimension)
    else:
        try:
            result = convert(value, dimension)
        except UnitError as exc:
            _fail(str(exc))
    if domain is not None:
        problem = check_input_value(domain, result, SI_UNIT[dimension])
        if problem:
            _fail(problem)
    return result


def quantity(dimension: str, domain: str | None = None):
    """A scalar that may be uncertain: number, unit string or prior table -> float | Prior.

    ``domain`` names the quantity (``mass_{i}``, ``restitution_normal``) whose allowed range
    and plausible limit apply, from the quantity registry (``crashfit.quantities``).
    """
    return Annotated[Any, PlainValidator(
        lambda value: _read_quantity(value, dimension, domain, allow_prior=True),
        json_schema_input_type=Any)]


def number(dimension: str, *, minimum: float | None = None, exclusive: bool = True,
           maximum: float | None = None):
    """A fixed scalar (no prior): number or unit string -> SI float, range-checked.

    ``maximum`` bounds the size |value| (default: the dimension's plausible limit in the
    quantity registry, to catch unit slips).
    """
    limit = DIMENSIONS[dimension].maximum if maximum is None else maximum

    def read(value):
        result = _read_quantity(value, dimension, None, allow_prior=False)
        unit = f" {SI_UNIT[dimension]}" if SI_UNIT[dimension] else ""
        if minimum is not None and (result < minimum or (exclusive and result == minimum)):
            _fail(f"must be {'>' if exclusive else '>='} {minimum:g}{unit}, got {result:g}")
        if limit is not None and abs(result) > limit:
            _fail(f"must be at most {limit:g}{unit} in size, got {result:g}; check the unit")
        return result

    return Annotated[Any, PlainValidator(read, json_schema_input_type=Any)]


#: largest dimension of a vehicle or its damage (m): catches centimetres given as metres
VEHICLE_LENGTH_MAXIMUM = 30.0

Length = number("length")
PositiveLength = number("length", minimum=0.0)
NonNegativeLength = number("length", minimum=0.0, exclusive=False)
VehicleLength = number("length", minimum=0.0, maximum=VEHICLE_LENGTH_MAXIMUM)
DamageLength = number("length", maximum=VEHICLE_LENGTH_MAXIMUM)
CrushDepth = number("length", minimum=0.0, exclusive=False, maximum=VEHICLE_LENGTH_MAXIMUM)
PositiveSpeed = number("speed", minimum=0.0)
PositiveAngle = number("angle", minimum=0.0)
PositiveYawRate = number("yaw_rate", minimum=0.0)
PositiveEnergy = number("energy", minimum=0.0)


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


# ---- vehicles -----------------------------------------------------------------------------
def _mean_and_sd(dimension: str | None):
    """``[mean, sd]`` of one Campbell coefficient: sd > 0, mean > 0, both finite (SI)."""

    def read(value):
        if not isinstance(value, list) or len(value) != 2:
            _fail(f"expected a list [mean, sd], got {_short(value)}")
        out = []
        for name, item in zip(("mean", "sd"), value, strict=True):
            if dimension is None:
                if isinstance(item, bool) or not isinstance(item, int | float):
                    _fail(f"{name}: expected a number (1/s), got {_short(item)}")
                try:
                    number_value = float(item)
                except OverflowError:  # an integer beyond the float range
                    number_value = math.inf
            else:
                try:
                    number_value = convert(item, dimension)
                except UnitError as exc:
                    _fail(f"{name}: {exc}")
            if not (math.isfinite(number_value) and 0 < number_value <= CAMPBELL_MAXIMUM):
                unit = "1/s" if dimension is None else SI_UNIT[dimension]
                _fail(f"{name}: expected a finite number in (0, {CAMPBELL_MAXIMUM:g}] {unit}, "
                      f"got {_short(item)}")
            out.append(number_value)
        return tuple(out)

    return Annotated[Any, PlainValidator(read, json_schema_input_type=Any)]


#: largest Campbell b0 (m/s) or b1 (1/s) read: published lines have b0 of 1-5 m/s and b1 of
#: 10-60 1/s; three orders of magnitude above catches a unit slip without refusing a real car
CAMPBELL_MAXIMUM = 1.0e4


class CampbellTable(_Table):
    """``[vehicles.N.crush.campbell]``: CRASH3 stiffness through an uncertain Campbell line."""

    b0: _mean_and_sd("speed") = Field(
        description="[mean, sd] of b0, the barrier speed of no residual crush (m/s)")
    b1: _mean_and_sd(None) = Field(
        description="[mean, sd] of b1, the slope of barrier speed against crush (1/s)")
    correlation: float = Field(gt=-1.0, lt=1.0, allow_inf_nan=False,
                               description="correlation of b0 and b1, in (-1, 1)")
    mass: number("mass", minimum=0.0) | None = Field(
        None, description="test mass m of the line (kg); default the vehicle's mass")
    width: VehicleLength | None = Field(
        None, description="test crush width L of the line (m); default the vehicle's width")
    source: str = ""


class CrushTable(_Table):
    """``[vehicles.N.crush]``: residual crush profile (NASS/CRASH3 convention) and stiffness."""

    side: Side = Field(description="damaged side: front, rear, left or right")
    length_unit: str | None = Field(None, description="unit of bare numbers in width, offset, "
                                                      "depths and stations, e.g. 'cm'")
    width: VehicleLength = Field(description="crush width L (m)")
    offset: DamageLength = Field(description="damage-centre offset D (m)")
    offset_reference: Literal["centreline", "wheelbase_centre", "cg"] | None = Field(
        None, description="zero point of D: 'centreline' (front/rear), 'wheelbase_centre' "
                          "(default for sides) or 'cg' (sides)")
    depths: list[CrushDepth] = Field(min_length=2, description="crush depths C1..Cn (m)")
    stations: list[DamageLength] | None = Field(None, description="positions of C1..Cn from the C1 "
                                                            "end (m)")
    depth_sd: CrushDepth = Field(
        0.0, description="sd of each measured crush depth (m), independent errors")
    stiffness_a: quantity("stiffness_a", "stiffness_a_{i}") | None = Field(
        None, description="CRASH3 stiffness A (N/m)")
    stiffness_b: quantity("stiffness_b", "stiffness_b_{i}") | None = Field(
        None, description="CRASH3 stiffness B (N/m^2)")
    campbell: CampbellTable | None = Field(
        None, description="[vehicles.N.crush.campbell] table: A and B from an uncertain "
                          "Campbell line (instead of stiffness_a and stiffness_b)")
    source: str = ""

    @model_validator(mode="before")
    @classmethod
    def _apply_length_unit(cls, data):
        if not isinstance(data, dict) or data.get("length_unit") is None:
            return data
        unit = data["length_unit"]
        if not isinstance(unit, str):
            return data  # the field validator reports the type
        try:
            convert(f"1 {unit}", "length")
        except UnitError as exc:
            raise PydanticCustomError("case_value", f"length_unit: {exc}") from None

        def attach(value):
            if isinstance(value, int | float) and not isinstance(value, bool):
                return f"{value!r} {unit}"
            return value

        data = dict(data)
        for key in ("width", "offset", "depth_sd"):
            if key in data:
                data[key] = attach(data[key])
        for key in ("depths", "stations"):
            if isinstance(data.get(key), list):
                data[key] = [attach(v) for v in data[key]]
        return data


class DamageTable(_Table):
    """``[vehicles.N.damage]``: damaged side for damage-built geometry (no crush profile), or
    a (possibly uncertain) override of the crush profile's offset D."""

    side: Side | None = Field(None, description="damaged side: front, rear, left or right")
    offset: quantity("length", "damage_offset_{i}") | None = Field(
        None, description="damage-centre offset D (m)")
    depth: CrushDepth | None = Field(None, description="crush depth (m), uniform over "
                                                              "the damage width")


class ApproachTable(_Table):
    """``[vehicles.N.approach]``: the state at the start of contact."""

    speed: quantity("speed", "speed_{i}") = Field(description="pre-impact CG speed (m/s)")
    heading: quantity("angle", "heading_{i}") = Field(
        description="heading at impact (deg, global, CCW)")
    sideslip: quantity("angle", "sideslip_{i}") = 0.0
    yaw_rate: quantity("yaw_rate", "yaw_rate_{i}") = 0.0
    x: quantity("length", "x_{i}") | None = None
    y: quantity("length", "y_{i}") | None = None


class RunoutTable(_Table):
    """``[vehicles.N.runout]``: tyre-road friction and wheel states after separation."""

    friction: quantity("dimensionless", "friction_{i}") | None = Field(
        None, description="tyre-road friction coefficient mu")
    rolling_resistance: quantity("dimensionless", "rolling_resistance_{i}") | None = Field(
        None, description="equivalent rolling-resistance coefficient of the rolling wheels: "
                          "tyres, engine drag in gear, scrub of damaged wheels")
    front_steer: quantity("angle", "front_steer_{i}") | None = Field(
        None, description="steer angle of both front wheels during the run-out (deg, CCW "
                          "positive), added to ``steer``: a damaged or free steering system")
    locked: list[Wheel] = []
    braked: dict[Wheel, number("dimensionless", minimum=0.0, exclusive=False,
                               maximum=1.0)] = {}
    steer: dict[Wheel, number("angle", maximum=1.5533)] = {}  # |steer| <= 89 deg
    friction_factor: dict[Wheel, number("dimensionless", minimum=0.0, maximum=1.0)] = {}


class RestEvidence(_Table):
    """Rest pose, or what a scene gives of it: any of x, y, heading, each with its sd.

    ``obstacle = true``: the vehicle was stopped by an obstacle at (x, y) (or at the line of
    its one given coordinate) before it came to a free rest; no heading.
    """

    x: Length | None = Field(None, description="CG x at rest (m)")
    y: Length | None = Field(None, description="CG y at rest (m)")
    heading: number("angle") | None = Field(None, description="heading at rest (deg)")
    obstacle: bool = False
    sd_xy: PositiveLength | None = None
    sd_x: PositiveLength | None = None
    sd_y: PositiveLength | None = None
    sd_heading: PositiveAngle | None = Field(None, description="sd of the rest heading (deg)")
    source: str = ""


class DepartureEvidence(_Table):
    direction: number("angle") = Field(description="direction of CG travel after separation "
                                                   "(deg, global)")
    sd: PositiveAngle = Field(description="sd of the direction (deg)")
    source: str = ""


class SeparationEvidence(_Table):
    vx: number("speed") = Field(description="CG velocity x after separation (m/s)")
    vy: number("speed") = Field(description="CG velocity y after separation (m/s)")
    yaw_rate: number("yaw_rate") = Field(description="yaw rate after separation (deg/s)")
    sd_v: PositiveSpeed | None = None
    sd_vx: PositiveSpeed | None = None
    sd_vy: PositiveSpeed | None = None
    sd_yaw_rate: PositiveYawRate = Field(description="sd of the yaw rate (deg/s)")
    source: str = ""


class DeltaVEvidence(_Table):
    magnitude: number("speed", minimum=0.0, exclusive=False) | None = None
    longitudinal: number("speed") | None = None
    lateral: number("speed") | None = None
    sd: PositiveSpeed | None = None
    sd_longitudinal: PositiveSpeed | None = None
    sd_lateral: PositiveSpeed | None = None
    source: str = ""


class SpeedEvidence(_Table):
    value: number("speed", minimum=0.0, exclusive=False) = Field(
        description="pre-impact CG speed (m/s)")
    sd: PositiveSpeed = Field(description="sd of the speed (m/s)")
    source: str = ""


class VehicleEvidenceTable(_Table):
    """``[vehicles.N.evidence.*]``: what was measured about this vehicle."""

    rest: RestEvidence | None = None
    departure: DepartureEvidence | None = None
    separation: SeparationEvidence | None = None
    delta_v: DeltaVEvidence | None = None
    speed: SpeedEvidence | None = None


class VehicleTable(_Table):
    """``[vehicles.N]``."""

    label: str = Field(description="make, model, year")
    source: str = ""
    mass: quantity("mass", "mass_{i}") = Field(description="mass (kg)")
    yaw_inertia: quantity("inertia", "yaw_inertia_{i}") | None = None
    radius_of_gyration: VehicleLength | None = None
    body_type: Literal["car", "light_truck"] = Field(
        "car", description="'car' or 'light_truck' (pickup, minivan, SUV); selects the "
                           "yaw-inertia regression when the inertia is not given")
    length: VehicleLength = Field(description="overall length (m)")
    width: VehicleLength = Field(description="overall width (m)")
    cg_to_front: VehicleLength = Field(description="CG to front bumper (m)")
    wheelbase: VehicleLength = Field(description="wheelbase (m)")
    cg_to_front_axle: VehicleLength = Field(description="CG to front axle (m)")
    track: VehicleLength = Field(description="mean track width (m)")
    cg_height: VehicleLength | None = None
    approach: ApproachTable = Field(description="[vehicles.N.approach] table with speed and "
                                                "heading")
    crush: CrushTable | None = None
    damage: DamageTable | None = None
    runout: RunoutTable = RunoutTable()
    evidence: VehicleEvidenceTable = VehicleEvidenceTable()


class VehiclesTable(_Table):
    """``[vehicles.1]`` and ``[vehicles.2]``."""

    vehicle_1: VehicleTable = Field(alias="1", description="[vehicles.1] table")
    vehicle_2: VehicleTable = Field(alias="2", description="[vehicles.2] table")


# ---- impact, evidence, scenarios ------------------------------------------------------------
class ImpactTable(_Table):
    """``[impact]``: geometry mode, restitution and (explicit mode) the impact centre/normal."""

    geometry: Literal["explicit", "damage"] = Field(description="'explicit' or 'damage'")
    restitution_normal: quantity("dimensionless", "restitution_normal") = Field(
        description="normal restitution e_n in [-1, 1]")
    restitution_tangential: quantity("dimensionless", "restitution_tangential") = Field(
        description="tangential restitution e_t in [-1, 1]")
    normal_angle: quantity("angle", "normal_angle") | None = None
    centre_x: quantity("length", "impact_x") | None = None
    centre_y: quantity("length", "impact_y") | None = None
    struck: Literal[1, 2] | None = None


class EnergyLossEvidence(_Table):
    value: number("energy", minimum=0.0, exclusive=False) = Field(
        description="energy absorbed E_L (J)")
    sd: PositiveEnergy = Field(description="sd of E_L (J)")
    source: str = ""


class CrushEnergyEvidence(_Table):
    sd_fraction: number("dimensionless", minimum=0.0) = Field(
        description="relative sd of E_L against the crush energy, e.g. 0.2")
    source: str = ""


class EvidenceTable(_Table):
    """``[evidence.*]``: evidence about the whole collision (energy)."""

    energy_loss: EnergyLossEvidence | None = None
    crush_energy: CrushEnergyEvidence | None = None


def _read_results(table, *, nested: bool):
    """Validate a ``[truth]`` (flat) or ``[published.METHOD]`` table: names -> SI floats."""
    if not isinstance(table, dict):
        _fail(f"must be a table, got {type(table).__name__}")
    out: dict[str, Any] = {}
    for key, value in table.items():
        if key in ("source", "note"):
            if not isinstance(value, str):
                _fail(f"{key}: must be a string, got {type(value).__name__}")
            out[key] = value
            continue
        if nested:
            if not isinstance(value, dict):
                _fail(f"{key}: expected a [published.{key}] table of one method's results, got "
                      f"{type(value).__name__} {_short(value)}")
            try:
                inner = _read_results(value, nested=False)
            except PydanticCustomError as exc:
                _fail(f"{key}: {exc.message()}")
            for inner_key, inner_value in inner.items():
                out[f"{key}.{inner_key}"] = inner_value
            continue
        dimension = result_dimension(key)
        if dimension is None:
            _fail(f"{key}: cannot tell the unit of this result from its name; expected a name "
                  f"containing one of: {', '.join(_RESULT_WORDS)}")
        try:
            out[key] = convert(value, dimension)
        except UnitError as exc:
            _fail(f"{key}: {exc}")
    return out


_RESULT_WORDS = {
    "yaw_rate": "yaw_rate", "pdof": "angle", "heading": "angle", "angle": "angle",
    "direction": "angle", "sideslip": "angle", "delta_v": "speed", "speed": "speed",
    "velocity": "speed", "energy": "energy", "mass": "mass", "inertia": "inertia",
    "restitution": "dimensionless", "gir": "dimensionless", "friction": "dimensionless",
    "ratio": "dimensionless", "impulse": "impulse", "stiffness_a": "stiffness_a",
    "stiffness_b": "stiffness_b", "offset": "length", "position": "length", "x": "length",
    "y": "length", "depth": "length", "distance": "length",
}


def result_dimension(key: str) -> str | None:
    """The dimension of a truth/published result, told from words in its name."""
    name = key.rsplit(".", 1)[-1].lower()
    tokens = name.split("_")
    for word, dimension in _RESULT_WORDS.items():
        if "_" in word:
            if word in name:
                return dimension
        elif word in tokens:
            return dimension
    return None


Results = Annotated[Any, PlainValidator(lambda v: _read_results(v, nested=False),
                                        json_schema_input_type=Any)]
PublishedResults = Annotated[Any, PlainValidator(lambda v: _read_results(v, nested=True),
                                                 json_schema_input_type=Any)]


class DiscrepancyTable(_Table):
    """[discrepancy]: this case's own size of the delta-V model discrepancy (docs/inference.md)."""

    delta_v: float = Field(ge=0.0, le=2.0, allow_inf_nan=False,
                           description="relative sd of the delta-V model discrepancy, in [0, 2]")
    source: str = Field(min_length=1, description="why this value differs from the learned one")


class RunoutDiscrepancyTable(_Table):
    """[runout_discrepancy]: this case's own size of the run-out's error on rest evidence
    (docs/inference.md, "Run-out discrepancy"); a key left out is 0."""

    path_fraction: float = Field(0.0, ge=0.0, le=3.0, allow_inf_nan=False,
                                 description="sd of each rest coordinate per metre of predicted "
                                             "path, in [0, 3]")
    heading: number("angle", minimum=0.0, exclusive=False, maximum=3.14159266) = Field(
        0.0, description="additive sd of the rest heading (deg), in [0, 180]")
    heading_fraction: float = Field(0.0, ge=0.0, le=2.0, allow_inf_nan=False,
                                    description="sd of the rest heading per unit of predicted "
                                                "rotation, in [0, 2]")
    source: str = Field(min_length=1, description="where these sizes come from")


class CaseFile(_Table):
    """The whole case file (schema version 1)."""

    schema_version: Literal[1] = Field(alias="schema", description="schema = 1")
    name: str = Field(description="a short case name")
    source: str = Field(description="a string naming where the numbers come from")
    description: str = ""
    assumptions: list[str] = []
    vehicles: VehiclesTable = Field(description="[vehicles.1] and [vehicles.2] tables")
    impact: ImpactTable = Field(description="[impact] table")
    evidence: EvidenceTable = EvidenceTable()
    scenarios: dict[str, list[str]] = {}
    truth: Results = {}
    published: PublishedResults = {}
    discrepancy: DiscrepancyTable | None = None
    runout_discrepancy: RunoutDiscrepancyTable | None = None
