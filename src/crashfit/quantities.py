"""The one quantity registry: what every named quantity of crashfit is and how it is shown.

Each entry of :data:`QUANTITIES` gives a quantity's name (``{i}`` stands for the vehicle
number, 1 or 2), its dimension, its label, its allowed domain, its plausible maximum, and
whether it is on a ratio scale; the dimension (:data:`DIMENSIONS`) gives the SI unit the package
computes in, the units it is shown in (SI and US customary) and whether it is an angle.
Everything that labels, range-checks or converts a quantity reads it: the case schema and
loader, the parameter registry, the likelihood, the report, the sensitivity study and the
command line.

Three units per dimension, each a symbol and a factor (shown value = SI value x factor):

- ``si``: coherent SI as the command line prints it (m/s, J, N/m), angles in degrees;
- ``report``: the SI-accepted reading unit of the report and parameter tables (km/h, kJ, N/cm);
- ``us``: US customary (mph, ft, lb, ft lbf, lbf/in, lbf/in2); angles stay in degrees.

``--units si`` shows ``si`` on the command line and ``report`` in the report; ``--units us``
shows ``us`` in both.

To add a quantity, append one :class:`Quantity` line to :data:`QUANTITIES` (a new dimension
also needs a :class:`Dimension` line, and its units a line in the pint check of
``tests/test_quantities.py``). This module imports nothing of crashfit, and no numpy.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType

__all__ = ["Unit", "Dimension", "Domain", "Quantity", "DIMENSIONS", "QUANTITIES",
           "EVIDENCE_COMPONENTS", "UNIT_SYSTEMS", "REAL_LINE", "lookup", "get",
           "evidence_components", "dimension_of", "value_text", "MPS_TO_KMH"]

#: The display systems a user may choose (``--units``).
UNIT_SYSTEMS = ("si", "us")

#: m/s to km/h, exact.
MPS_TO_KMH = 3.6

# exact definitions (NIST SP 811): foot, international pound, pound-force, mile per hour
_FOOT = 0.3048  # m
_INCH = 0.0254  # m
_POUND = 0.45359237  # kg
_POUND_FORCE = 4.4482216152605  # N
_MPH = 0.44704  # m/s
_DEGREE = 180.0 / math.pi  # deg per rad


@dataclass(frozen=True)
class Unit:
    """A display unit: ``symbol`` and ``factor``, the shown value being SI value x factor."""

    symbol: str
    factor: float = 1.0


@dataclass(frozen=True)
class Dimension:
    """A physical dimension: the SI unit computed in and the units it is shown in."""

    si_unit: str  #: the unit of values inside the package
    si: Unit  #: coherent SI as the command line prints it (angles in deg)
    report: Unit  #: SI-accepted reading unit of the report (km/h, kJ, ...)
    us: Unit  #: US customary
    maximum: float | None = None  #: plausible |value| of any number of this dimension (SI)
    angle: bool = False  #: an angle: compared by wrapped difference, summarised circularly
    ratio: bool = False  #: a true zero: "10 %" is 10 % of the value itself

    def unit(self, units: str = "si", *, report: bool = False) -> Unit:
        """The unit shown in system ``units`` ("si" or "us"); ``report`` for report tables."""
        if units == "us":
            return self.us
        if units == "si":
            return self.report if report else self.si
        raise ValueError(f"unknown unit system {units!r}, expected one of {UNIT_SYSTEMS}")


def _same(symbol: str, factor: float = 1.0, **fields) -> dict:
    return {"si": Unit(symbol, factor), "report": Unit(symbol, factor), **fields}


#: Every dimension of the package, with its units.
DIMENSIONS: MappingProxyType[str, Dimension] = MappingProxyType({
    "length": Dimension("m", **_same("m"), us=Unit("ft", 1.0 / _FOOT), maximum=1.0e5),
    "mass": Dimension("kg", **_same("kg"), us=Unit("lb", 1.0 / _POUND), maximum=1.0e5,
                      ratio=True),
    "time": Dimension("s", **_same("s"), us=Unit("s"), maximum=1.0e5),
    "speed": Dimension("m/s", si=Unit("m/s"), report=Unit("km/h", MPS_TO_KMH),
                       us=Unit("mph", 1.0 / _MPH), maximum=150.0, ratio=True),
    "acceleration": Dimension("m/s2", **_same("m/s2"), us=Unit("ft/s2", 1.0 / _FOOT)),
    "angle": Dimension("rad", **_same("deg", _DEGREE), us=Unit("deg", _DEGREE), maximum=100.0,
                       angle=True),
    #: an angle the package keeps in degrees (PDOF)
    "angle_degrees": Dimension("deg", **_same("deg"), us=Unit("deg"), angle=True),
    "yaw_rate": Dimension("rad/s", **_same("deg/s", _DEGREE), us=Unit("deg/s", _DEGREE),
                          maximum=100.0),
    "inertia": Dimension("kg m2", **_same("kg m2"),
                         us=Unit("slug ft2", 1.0 / (_POUND_FORCE * _FOOT)), maximum=1.0e7,
                         ratio=True),
    "energy": Dimension("J", si=Unit("J"), report=Unit("kJ", 1e-3),
                        us=Unit("ft lbf", 1.0 / (_POUND_FORCE * _FOOT)), maximum=1.0e8,
                        ratio=True),
    "force": Dimension("N", **_same("N"), us=Unit("lbf", 1.0 / _POUND_FORCE)),
    "impulse": Dimension("N s", si=Unit("N s"), report=Unit("kN s", 1e-3),
                         us=Unit("lbf s", 1.0 / _POUND_FORCE)),
    "stiffness_a": Dimension("N/m", si=Unit("N/m"), report=Unit("N/cm", 1e-2),
                             us=Unit("lbf/in", _INCH / _POUND_FORCE), maximum=1.0e8,
                             ratio=True),
    "stiffness_b": Dimension("N/m2", si=Unit("N/m2"), report=Unit("N/cm2", 1e-4),
                             us=Unit("lbf/in2", _INCH ** 2 / _POUND_FORCE), maximum=1.0e9,
                             ratio=True),
    "dimensionless": Dimension("", **_same(""), us=Unit(""), maximum=1.0e3),
    #: a rate (1/s): Campbell's slope b1 of barrier speed against crush
    "rate": Dimension("1/s", **_same("1/s"), us=Unit("1/s"), maximum=1.0e4, ratio=True),
})


@dataclass(frozen=True)
class Domain:
    """Allowed range of a quantity: [lower, upper], each end open or closed."""

    lower: float = -math.inf
    upper: float = math.inf
    lower_open: bool = False
    upper_open: bool = False

    def as_tuple(self) -> tuple[float, float, bool, bool]:
        return (self.lower, self.upper, self.lower_open, self.upper_open)


REAL_LINE = Domain()
_POSITIVE = Domain(0.0, math.inf, True, False)
_NON_NEGATIVE = Domain(0.0, math.inf, False, False)
_UNIT_INTERVAL = Domain(-1.0, 1.0, False, False)

_UNSET = object()


@dataclass(frozen=True)
class Quantity:
    """One named quantity. ``name`` and ``label`` may hold ``{i}``, the vehicle number."""

    name: str
    dimension: str
    label: str
    domain: Domain = REAL_LINE
    #: plausible |value| (SI), to catch unit slips; None: the dimension's
    maximum: float | None | object = _UNSET
    ratio: bool | None = None  #: on a ratio scale (a true zero); None: the dimension's
    report_unit: Unit | None = None  #: overrides the dimension's report unit

    @property
    def info(self) -> Dimension:
        return DIMENSIONS[self.dimension]

    @property
    def si_unit(self) -> str:
        return self.info.si_unit

    @property
    def angle(self) -> bool:
        return self.info.angle

    @property
    def ratio_scale(self) -> bool:
        return self.info.ratio if self.ratio is None else self.ratio

    @property
    def plausible_maximum(self) -> float | None:
        return self.info.maximum if self.maximum is _UNSET else self.maximum

    def unit(self, units: str = "si", *, report: bool = False) -> Unit:
        """The unit shown in ``units`` ("si" or "us"); ``report`` for the report's tables."""
        if report and units == "si" and self.report_unit is not None:
            return self.report_unit
        return self.info.unit(units, report=report)

    def display(self, value: float, units: str = "si", *, report: bool = False) -> float:
        """``value`` (SI) in the unit shown in ``units``."""
        return value * self.unit(units, report=report).factor


_I = "{i}"

#: Every named quantity of crashfit: inputs (fixed or unknown), derived quantities of the
#: forward chain, and the components of the evidence. ``{i}`` is the vehicle number.
QUANTITIES: tuple[Quantity, ...] = (
    # ---- inputs of a case (Case.inputs) -------------------------------------------------
    Quantity("speed_{i}", "speed", "impact speed, vehicle {i}", _NON_NEGATIVE),
    Quantity("sideslip_{i}", "angle", "sideslip at impact, vehicle {i}"),
    Quantity("yaw_rate_{i}", "yaw_rate", "yaw rate at impact, vehicle {i}"),
    Quantity("heading_{i}", "angle", "heading at impact, vehicle {i}"),
    Quantity("friction_{i}", "dimensionless", "tyre-road friction, vehicle {i}", _POSITIVE,
             maximum=3.0, ratio=True),
    Quantity("rolling_resistance_{i}", "dimensionless",
             "run-out drag as a rolling-resistance coefficient, vehicle {i}",
             Domain(0.0, 1.0, False, True), maximum=1.0, ratio=True),
    Quantity("front_steer_{i}", "angle",
             "steer of the front wheels during the run-out, vehicle {i}",
             Domain(-math.radians(89.0), math.radians(89.0), False, False),
             maximum=math.radians(89.0)),
    Quantity("mass_{i}", "mass", "mass, vehicle {i}", _POSITIVE),
    Quantity("yaw_inertia_{i}", "inertia", "yaw inertia, vehicle {i}", _POSITIVE),
    Quantity("stiffness_a_{i}", "stiffness_a", "crush stiffness A, vehicle {i}", _POSITIVE),
    Quantity("stiffness_b_{i}", "stiffness_b", "crush stiffness B, vehicle {i}", _POSITIVE),
    Quantity("campbell_b0_{i}", "speed", "Campbell no-damage speed b0, vehicle {i}",
             _POSITIVE, report_unit=Unit("m/s")),
    Quantity("campbell_b1_score_{i}", "dimensionless",
             "Campbell slope b1, standard score given b0, vehicle {i}", ratio=False),
    Quantity("damage_offset_{i}", "length", "damage-centre offset D, vehicle {i}",
             maximum=30.0),
    Quantity("x_{i}", "length", "CG x at impact, vehicle {i}"),
    Quantity("y_{i}", "length", "CG y at impact, vehicle {i}"),
    Quantity("restitution_normal", "dimensionless", "normal restitution e_n", _UNIT_INTERVAL,
             maximum=None),
    Quantity("restitution_tangential", "dimensionless", "tangential restitution e_t",
             _UNIT_INTERVAL, maximum=None),
    Quantity("normal_angle", "angle", "impact normal direction"),
    Quantity("impact_x", "length", "impact centre x"),
    Quantity("impact_y", "length", "impact centre y"),
    # ---- derived by the forward chain (inference.forward) -------------------------------
    Quantity("delta_v_{i}", "speed", "delta-V, vehicle {i}", _NON_NEGATIVE),
    Quantity("delta_v_{i}_with_discrepancy", "speed",
             "delta-V with the model discrepancy (real delta-V), vehicle {i}", _NON_NEGATIVE),
    Quantity("delta_v_{i}_longitudinal", "speed", "delta-V longitudinal, vehicle {i}",
             ratio=False),
    Quantity("delta_v_{i}_lateral", "speed", "delta-V lateral, vehicle {i}", ratio=False),
    Quantity("delta_yaw_rate_{i}", "yaw_rate", "yaw-rate change, vehicle {i}"),
    Quantity("pdof_{i}", "angle_degrees", "PDOF, vehicle {i}"),
    Quantity("energy_loss", "energy", "energy loss E_L"),
    Quantity("energy_loss_max", "energy", "maximum energy loss E_L,max (Eq. 6)"),
    Quantity("energy_ratio", "dimensionless", "E_L / E_L,max", ratio=True),
    Quantity("gir", "dimensionless", "generalized impulse ratio GIR"),
    Quantity("impulse", "impulse", "impulse |P|", _NON_NEGATIVE, ratio=True),
    Quantity("impulse_normal", "impulse", "impulse P_n (on vehicle 1)"),
    Quantity("impulse_tangential", "impulse", "impulse P_t (on vehicle 1)"),
    Quantity("collision_type", "dimensionless", "collision type (1-4) from the signs of e_n, e_t"),
    Quantity("rds0", "speed", "relative normal speed at the impact centre RDS0 (Eq. 1)",
             ratio=False, report_unit=Unit("m/s")),
    Quantity("rss0", "speed", "relative tangential speed at the impact centre RSS0 (Eq. 1)",
             ratio=False, report_unit=Unit("m/s")),
    Quantity("mass_normal", "mass", "effective mass m_n (Eq. 3)", ratio=False),
    Quantity("mass_tangential", "mass", "effective mass m_t (Eq. 3)", ratio=False),
    Quantity("mass_coupling", "mass", "effective coupling mass m_o (Eq. 3)", ratio=False),
    Quantity("separation_vx_{i}", "speed", "separation velocity x, vehicle {i}", ratio=False,
             report_unit=Unit("m/s")),
    Quantity("separation_vy_{i}", "speed", "separation velocity y, vehicle {i}", ratio=False,
             report_unit=Unit("m/s")),
    Quantity("separation_speed_{i}", "speed", "separation speed, vehicle {i}", _NON_NEGATIVE),
    Quantity("departure_angle_{i}", "angle", "departure direction, vehicle {i}"),
    Quantity("separation_yaw_rate_{i}", "yaw_rate", "separation yaw rate, vehicle {i}"),
    Quantity("crush_energy_{i}", "energy", "CRASH3 crush energy, vehicle {i}", _NON_NEGATIVE),
    Quantity("campbell_b1_{i}", "rate", "Campbell slope b1, vehicle {i}", _POSITIVE),
    Quantity("crush_stiffness_a_{i}", "stiffness_a", "CRASH3 stiffness A from Campbell's line, "
             "vehicle {i}", _POSITIVE),
    Quantity("crush_stiffness_b_{i}", "stiffness_b", "CRASH3 stiffness B from Campbell's line, "
             "vehicle {i}", _POSITIVE),
    Quantity("crush_energy_relative_sd_{i}", "dimensionless",
             "relative sd of the crush energy from the crush-depth error, vehicle {i}",
             _NON_NEGATIVE, ratio=True),
    Quantity("crush_energy_total_relative_sd", "dimensionless",
             "relative sd of the total crush energy from the crush-depth errors", _NON_NEGATIVE,
             ratio=True),
    Quantity("crush_energy_total", "energy", "CRASH3 crush energy, both vehicles",
             _NON_NEGATIVE),
    Quantity("crush_energy_total_log_slope", "dimensionless",
             "d log E_crush / d log k of the total crush energy, all depths scaled by k",
             _NON_NEGATIVE, ratio=True),
    Quantity("rest_x_{i}", "length", "rest x, vehicle {i}"),
    Quantity("rest_y_{i}", "length", "rest y, vehicle {i}"),
    Quantity("rest_heading_{i}", "angle", "rest heading, vehicle {i}"),
    Quantity("runout_time_{i}", "time", "run-out time to rest, vehicle {i}", _NON_NEGATIVE),
    Quantity("runout_start_x_{i}", "length", "run-out start x (impact pose), vehicle {i}"),
    Quantity("runout_start_y_{i}", "length", "run-out start y (impact pose), vehicle {i}"),
    Quantity("runout_start_heading_{i}", "angle",
             "run-out start heading (impact pose), vehicle {i}"),
    Quantity("obstacle_x_{i}", "length", "obstacle stop x, vehicle {i}"),
    Quantity("obstacle_y_{i}", "length", "obstacle stop y, vehicle {i}"),
)

#: Components of each evidence kind as (component name, quantity name); ``delta_v`` has the
#: magnitude form (one component) and the body-frame form (two).
EVIDENCE_COMPONENTS: MappingProxyType[str, tuple[tuple[str, str], ...]] = MappingProxyType({
    "rest_pose": (("x", "rest_x_{i}"), ("y", "rest_y_{i}"), ("heading", "rest_heading_{i}")),
    "rest_obstacle": (("x", "obstacle_x_{i}"), ("y", "obstacle_y_{i}")),
    "departure_direction": (("angle", "departure_angle_{i}"),),
    "separation_velocity": (("vx", "separation_vx_{i}"), ("vy", "separation_vy_{i}"),
                            ("yaw_rate", "separation_yaw_rate_{i}")),
    "energy_loss": (("E", "energy_loss"),),
    "crush_energy": (("E", "crush_energy_total"),),
    "speed": (("speed", "speed_{i}"),),
    "delta_v_magnitude": (("magnitude", "delta_v_{i}"),),
    "delta_v": (("longitudinal", "delta_v_{i}_longitudinal"),
                ("lateral", "delta_v_{i}_lateral")),
})


@lru_cache(maxsize=1)
def _index() -> tuple[dict[str, Quantity], tuple[tuple[re.Pattern, Quantity], ...]]:
    exact = {q.name: q for q in QUANTITIES}
    patterns = tuple((re.compile(re.escape(q.name).replace(re.escape(_I), r"(\d+)")), q)
                     for q in QUANTITIES if _I in q.name)
    return exact, patterns


@lru_cache(maxsize=1024)
def lookup(name: str) -> Quantity | None:
    """The entry of ``name`` with its vehicle number filled in (``mass_2``, or the pattern
    ``mass_{i}`` itself), or None when the registry does not know it."""
    exact, patterns = _index()
    if name in exact:
        return exact[name]
    for pattern, entry in patterns:
        match = pattern.fullmatch(name)
        if match:
            vehicle = match.group(1)
            return Quantity(name, entry.dimension, entry.label.replace(_I, vehicle),
                            entry.domain, entry.maximum, entry.ratio, entry.report_unit)
    return None


def get(name: str) -> Quantity:
    """The entry of ``name``; ``KeyError`` naming it when the registry does not know it."""
    entry = lookup(name)
    if entry is None:
        raise KeyError(f"{name!r} is not in the quantity registry (crashfit.quantities)")
    return entry


def dimension_of(name: str) -> str:
    """The dimension of ``name`` ("dimensionless" for a name the registry does not know)."""
    entry = lookup(name)
    return "dimensionless" if entry is None else entry.dimension


def evidence_components(kind: str, width: int, vehicle: int | None = None
                        ) -> tuple[tuple[str, Quantity], ...] | None:
    """(component, quantity) of an evidence item of ``kind`` with ``width`` components, or
    None when the kind is unknown or has another width (``delta_v`` of width 1 is the
    magnitude)."""
    if kind == "delta_v" and width == 1:
        kind = "delta_v_magnitude"
    parts = EVIDENCE_COMPONENTS.get(kind)
    if parts is None or len(parts) != width:
        return None
    number = "" if vehicle is None else str(vehicle)
    return tuple((component, get(name.replace(_I, number) if vehicle is not None else name))
                 for component, name in parts)


def value_text(name: str, value: float, units: str = "si", spec: str = ".6g") -> str:
    """``value`` (SI) of quantity ``name`` as table text: in "si" the bare SI number (tables
    headed "(SI)"), in "us" the number in US units followed by its unit. A name the registry
    does not know is printed as it is."""
    entry = lookup(name)
    if units == "si" or entry is None:
        return f"{value:{spec}}"
    shown = entry.unit(units)
    return f"{value * shown.factor:{spec}} {shown.symbol}".rstrip()
