"""The one registry of unknowns: names, units, labels, priors, supports and transforms.

Units and labels come from the quantity registry (``crashfit.quantities``). Built once from a
Case. The least-squares vector, the MCMC vector, tables and plots all read
the order and metadata from here; nothing else keeps a list of parameter names.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from crashfit.quantities import dimension_of, lookup

#: Inputs that only the run-out reads.
_RUNOUT_ONLY = re.compile(r"(friction|rolling_resistance|front_steer)_\d+")

__all__ = ["Parameter", "ParameterRegistry", "describe", "input_dimension", "nominal_values"]


def describe(name: str, units: str = "si") -> tuple[str, str, float, str]:
    """(SI unit, display unit, SI-to-display factor, label) of an input, from the quantity
    registry (``crashfit.quantities``): the report's unit in system ``units`` ("si" or "us").
    A name the registry does not know is shown as a bare number labelled by its name."""
    entry = lookup(name)
    if entry is None:
        return "", "", 1.0, name.replace("_", " ")
    shown = entry.unit(units, report=True)
    return entry.si_unit, shown.symbol, shown.factor, entry.label


def input_dimension(name: str) -> str:
    """The physical dimension of an input (for unit strings such as ``--set speed_1="30 mph"``)."""
    return dimension_of(name)


@dataclass(frozen=True)
class Parameter:
    """One unknown. ``transform`` is "identity": samplers work in SI on the prior's support."""

    name: str
    unit: str
    display_unit: str
    display_factor: float
    label: str
    prior: object  #: crashfit.case.priors.Prior
    transform: str = "identity"

    @property
    def support(self) -> tuple[float, float]:
        return self.prior.support


@dataclass(frozen=True)
class ParameterRegistry:
    """Ordered unknowns plus the fixed inputs of a case, mapping theta <-> named values."""

    parameters: tuple[Parameter, ...]
    fixed: Mapping[str, float]

    @classmethod
    def from_case(cls, case) -> ParameterRegistry:
        """Unknowns of ``case``; run-out inputs (friction, rolling resistance) are unknowns only
        when rest evidence is active: otherwise no evidence depends on them, and they are fixed
        at their prior medians (the run-out that ``simulate`` and the report draw)."""
        from crashfit.case.model import REST_KINDS

        parameters = []
        fixed = {name: float(value) for name, value in case.inputs.items()
                 if name not in case.unknowns()}
        runout = any(item.kind in REST_KINDS for item in case.evidence)
        for name, prior in case.unknowns().items():
            if not runout and _RUNOUT_ONLY.fullmatch(name):
                fixed[name] = float(prior.median)
                continue
            unit, display_unit, factor, label = describe(name)
            parameters.append(Parameter(name, unit, display_unit, factor, label, prior))
        return cls(tuple(parameters), MappingProxyType(fixed))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.parameters)

    @property
    def size(self) -> int:
        return len(self.parameters)

    def index(self, name: str) -> int:
        return self.names.index(name)

    @property
    def lower(self) -> np.ndarray:
        return np.array([p.support[0] for p in self.parameters], dtype=float)

    @property
    def upper(self) -> np.ndarray:
        return np.array([p.support[1] for p in self.parameters], dtype=float)

    def values(self, theta: np.ndarray) -> dict[str, np.ndarray]:
        """Every input by name: columns of theta (N, P) for unknowns, 0-d arrays for the fixed."""
        theta = np.atleast_2d(theta)
        values = {name: np.asarray(value, dtype=float) for name, value in self.fixed.items()}
        for column, name in enumerate(self.names):
            values[name] = theta[:, column]
        return values

    def clip_inside(self, theta: np.ndarray) -> np.ndarray:
        """Theta moved strictly inside the prior supports (by 1e-6 of each finite width)."""
        lower, upper = self.lower, self.upper
        width = np.where(np.isfinite(upper - lower), upper - lower, 1.0)
        return np.clip(theta, lower + 1e-6 * width, upper - 1e-6 * width)

    def log_prior(self, theta: np.ndarray) -> np.ndarray:
        """Sum of the independent prior log densities, -inf outside any support."""
        theta = np.atleast_2d(theta)
        total = np.zeros(theta.shape[0])
        for column, parameter in enumerate(self.parameters):
            total += parameter.prior.logpdf(theta[:, column])
        return total

    def in_support(self, theta: np.ndarray) -> np.ndarray:
        theta = np.atleast_2d(theta)
        return np.all((theta >= self.lower) & (theta <= self.upper), axis=1)

    def sample_prior(self, rng: np.random.Generator, size: int) -> np.ndarray:
        return np.column_stack([p.prior.sample(rng, size) for p in self.parameters]) \
            if self.parameters else np.zeros((size, 0))

    def from_unit_cube(self, u: np.ndarray) -> np.ndarray:
        """Map points of the unit cube (N, P) through each prior's inverse CDF."""
        u = np.atleast_2d(u)
        return np.column_stack([p.prior.ppf(u[:, j]) for j, p in enumerate(self.parameters)])

    def medians(self) -> np.ndarray:
        return np.array([p.prior.median for p in self.parameters], dtype=float)

    def prior_pseudo_residuals(self, theta: np.ndarray) -> np.ndarray:
        """Priors as pseudo-observations for least squares: sqrt(-2 log p) up to a constant.

        Normal and truncated normal give (x - mean) / sd, lognormal (log x - log median) /
        sd_log. A prior of a positive scale (lognormal, loguniform) enters through the density
        of log x, without the Jacobian 1/x: so loguniform, flat in log x, gives no column, as
        uniform gives none; the bounds of both enter least squares as box bounds. (With the
        Jacobian a loguniform would pull a weakly determined speed to its lower bound and, in
        the Gauss-Newton curvature, pose as information it does not carry.) The samplers draw
        from the posterior in x, Jacobian included (``log_prior``).
        """
        theta = np.atleast_2d(theta)
        columns = []
        for column, parameter in enumerate(self.parameters):
            prior, x = parameter.prior, theta[:, column]
            if prior.kind in ("normal", "truncnormal"):
                columns.append((x - prior.params[0]) / prior.params[1])
            elif prior.kind == "lognormal":
                columns.append(np.log(np.maximum(x, 1e-300) / prior.params[0]) / prior.params[1])
        return np.column_stack(columns) if columns else np.zeros((theta.shape[0], 0))


def nominal_values(case) -> dict[str, np.ndarray]:
    """Every input of a case at its fixed value or prior median, as 1-element arrays."""
    return {name: np.array([value.median if hasattr(value, "median") else float(value)])
            for name, value in case.inputs.items()}
