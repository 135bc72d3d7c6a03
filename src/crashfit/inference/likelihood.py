"""Likelihood of the evidence and the log posterior density, vectorized over samples.

Each evidence item contributes whitened residuals (predicted - observed) / sd; angles use the
wrapped difference. ``crush_energy`` compares the model's E_L with the total CRASH3 crush energy
at this sample's stiffness on the log scale, ``log(E_L / E_crush) / sd``, with ``sd`` widened
in quadrature by the relative sd that crush-depth measurement errors give the crush energy
(when the profiles carry a ``depth_sd``). Crush-energy errors are multiplicative (a stiffness
off by a factor, crush measured at the wrong height), so a factor of 2 too high and a factor
of 2 too low cost the same. What is measured is the profiles, not their energy: read as the
density of the profiles' common scale k, the term carries the Jacobian ``d log E_crush / d log
k`` (``crush_energy_total_log_slope``, :func:`crush_log_jacobian`), which depends on the
stiffness and the PDOF factors. Where a run-out discrepancy is set (none by default), rest poses
and obstacle stops are compared at the combined sd of their measurement and of the run-out
model's own error, which grows with the predicted path and rotation
(:mod:`crashfit.inference.runout_discrepancy`), with the density's normaliser.

The default Gaussian suits evidence whose sds are honest. The Student-t option
(``robust=True``, 4 degrees of freedom) down-weights one bad measurement: use it when one item
may be a gross error (a misread skid mark, a wrong rest pose) and you would rather see it
flagged by a large residual than have it drag the fit.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from crashfit.case.model import REST_KINDS
from crashfit.inference.forward import ForwardModel
from crashfit.inference.runout_discrepancy import (
    RunoutDiscrepancy,
    case_runout_discrepancy,
    rest_log_normaliser,
    rest_normaliser_residuals,
    rest_scales,
)
from crashfit.physics.frames import wrap_angle
from crashfit.quantities import evidence_components

__all__ = ["Posterior", "crush_log_jacobian", "evidence_parts"]


def evidence_parts(item) -> tuple[tuple[str, bool], ...]:
    """(component name, is angle) of each predicted component of an evidence item, from the
    quantity registry; angles are compared by wrapped difference."""
    width = max(len(item.value), 1)  # crush_energy holds no value, one predicted component
    parts = evidence_components(item.kind, width, item.vehicle)
    if parts is None:
        raise ValueError(f"evidence {item.name}: kind {item.kind!r} with {width} components is "
                         f"not in the quantity registry")
    return tuple((component, quantity.angle) for component, quantity in parts)


def _crush_scale(predictions: dict, sd: float) -> np.ndarray:
    """(N, 1) sd of log(E_L / E_crush): the item's sd, widened by the relative sd of the crush
    energy that crush-depth errors give (``crush_energy_total_relative_sd``), in quadrature."""
    n = predictions["feasible"].shape[0]
    relative = predictions.get("crush_energy_total_relative_sd")
    if relative is None:
        return np.full((n, 1), sd)
    # log(E (1 + delta)) ~ log E + delta for small relative errors delta
    return np.sqrt(sd * sd + np.square(relative))[:, None]


def crush_log_jacobian(predictions: dict) -> np.ndarray:
    """(N,) ``log(d log E_crush / d log k)``: the log Jacobian from the crush-energy error eps to
    the common scale k of the measured profiles.

    The soft constraint ``log E_L = log E_crush(k) + eps``, eps ~ N(0, sd^2), read as how the
    profiles arise (their shapes given, their scale k set by the energy), gives the profiles'
    scale the density ``N(eps; 0, sd^2) |d eps / d log k|`` (change of variables, with
    ``E_crush(k) = sum_i f_i (A_i k area_i + B_i k^2 half_square_i + G_i L_i)``, CRASH3). With
    a stiffness prior the slope varies between samples: a stiffer no-damage threshold G L (a
    larger b0) leaves a smaller share of the energy to the crush and a smaller slope. Where
    nothing is crushed (slope 0) the profiles have no scale, and the term is 0.
    """
    slope = predictions["crush_energy_total_log_slope"]
    return np.log(np.where(slope > 0, slope, 1.0))


@dataclass(frozen=True)
class Posterior:
    """log p(theta | evidence) = log prior + log likelihood, -inf where infeasible."""

    forward: ForwardModel
    robust: bool = False
    degrees_of_freedom: float = 4.0
    #: the run-out's own error on rest evidence; None: the case's, else the default
    runout: RunoutDiscrepancy | None = None
    _layout: tuple = field(init=False, repr=False)

    def __post_init__(self):
        object.__setattr__(self, "runout", case_runout_discrepancy(self.forward.case,
                                                                   self.runout))
        layout = []
        for item in self.forward.evidence:
            angles = [angle for _, angle in evidence_parts(item)]
            layout.append((item, np.asarray(item.value, dtype=float),
                           np.asarray(item.sd, dtype=float), np.asarray(angles, dtype=bool)))
        object.__setattr__(self, "_layout", tuple(layout))

    @property
    def registry(self):
        return self.forward.registry

    @property
    def residual_names(self) -> tuple[str, ...]:
        """One label per residual column, e.g. ``rest_1[heading]``."""
        names = []
        for item, _, _, _ in self._layout:
            names.extend(f"{item.name}[{part}]" for part, _ in evidence_parts(item))
        return tuple(names)

    def _rest_scale(self, item, sd, angles, predicted, predictions) -> np.ndarray | None:
        """(N, K) combined sd of a rest item under the run-out discrepancy, or None."""
        if item.kind not in REST_KINDS or self.runout.is_zero:
            return None
        i = item.vehicle
        start = np.column_stack([predictions[f"runout_start_x_{i}"],
                                 predictions[f"runout_start_y_{i}"]])
        path = np.hypot(*(predicted[:, :2] - start).T)
        rotation = predictions[f"rest_heading_{i}"] - predictions[f"runout_start_heading_{i}"]
        return rest_scales(sd, angles, path, rotation, self.runout)

    def residuals(self, predictions: dict) -> np.ndarray:
        """Whitened residuals (N, M) of every evidence item, in ``residual_names`` order."""
        columns = []
        n = predictions["feasible"].shape[0]
        for item, value, sd, angles in self._layout:
            predicted = np.reshape(predictions[item.name], (n, -1))
            if item.kind == "crush_energy":
                crush = predictions["crush_energy_total"][:, None]
                with np.errstate(divide="ignore", invalid="ignore"):
                    columns.append(np.log(predicted / crush) / _crush_scale(predictions, sd[0]))
                continue
            difference = predicted - value
            if angles.any():
                difference = np.where(angles, wrap_angle(difference), difference)
            scale = self._rest_scale(item, sd, angles, predicted, predictions)
            # a component the scene does not give (NaN, partial rest evidence) adds nothing
            columns.append(np.where(np.isnan(value), 0.0,
                                    difference / (sd if scale is None else scale)))
        return np.concatenate(columns, axis=1) if columns else np.zeros((n, 0))

    def log_likelihood(self, predictions: dict) -> np.ndarray:
        r = self.residuals(predictions)
        if self.robust:
            nu = self.degrees_of_freedom
            per_item = -0.5 * (nu + 1.0) * np.log1p(r * r / nu)
        else:
            per_item = -0.5 * r * r
        # crush_energy is a soft constraint log E_L = log E_crush + eps, eps ~ N(0, sd^2); the
        # observed variable is the profiles' scale k, so the density carries the Jacobian
        # d eps / d log k (crush_log_jacobian), and where a crush-depth error makes the sd differ
        # between samples also -log(scale / sd) = -log1p((relative / sd)^2) / 2 per sample (the
        # density's own normaliser)
        total = per_item.sum(axis=1)
        relative = predictions.get("crush_energy_total_relative_sd")
        for item, _, sd, _ in self._layout:
            if item.kind == "crush_energy":
                # the density of the profiles' scale: the Jacobian d log E_crush / d log k
                total = total + crush_log_jacobian(predictions)
                if relative is not None:
                    total = total - 0.5 * np.log1p(np.square(relative / sd[0]))
        # the run-out discrepancy's sd differs between samples: its normaliser, likewise
        for sd, scale, present in self._rest_scales(predictions):
            total = total + rest_log_normaliser(sd, scale, present)
        return total

    def _rest_scales(self, predictions: dict):
        """(sd, combined sd (N, K), given components) of each rest item, when the run-out
        discrepancy is not zero."""
        if self.runout.is_zero:
            return
        n = predictions["feasible"].shape[0]
        for item, value, sd, angles in self._layout:
            if item.kind in REST_KINDS:
                predicted = np.reshape(predictions[item.name], (n, -1))
                yield sd, self._rest_scale(item, sd, angles, predicted, predictions), \
                    ~np.isnan(value)

    def normaliser_residuals(self, predictions: dict) -> np.ndarray:
        """(N, M') pseudo-residuals for least squares of the crush-energy Jacobian and of the
        run-out discrepancy's normaliser (none when its size is zero): 0.5 |r|^2 over them is
        minus their log density, up to a constant. The Jacobian's is
        ``sqrt(2 (log 2 - log slope))``, the slope ``d log E_crush / d log k`` being at most 2.
        """
        n = predictions["feasible"].shape[0]
        columns = [np.sqrt(2.0 * np.maximum(np.log(2.0) - crush_log_jacobian(predictions),
                                            0.0))[:, None]
                   for item, _, _, _ in self._layout if item.kind == "crush_energy"]
        columns += [rest_normaliser_residuals(sd, scale, present)
                    for sd, scale, present in self._rest_scales(predictions)]
        return np.concatenate(columns, axis=1) if columns else np.zeros((n, 0))

    def log_parts(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(log prior, log likelihood) of theta (N, P), both -inf outside the support or where
        infeasible: the tempered sampler weighs the two apart."""
        theta = np.atleast_2d(theta)
        prior = np.full(theta.shape[0], -np.inf)
        likelihood = np.full(theta.shape[0], -np.inf)
        inside = self.registry.in_support(theta)
        if not inside.any():
            return prior, likelihood
        predictions = self.forward(theta[inside])
        with np.errstate(all="ignore"):
            log_prior = self.registry.log_prior(theta[inside])
            log_likelihood = self.log_likelihood(predictions)
        good = (predictions["feasible"] & np.isfinite(log_prior)
                & np.isfinite(log_likelihood))
        where = np.flatnonzero(inside)[good]
        prior[where], likelihood[where] = log_prior[good], log_likelihood[good]
        return prior, likelihood

    def log_prob(self, theta: np.ndarray) -> np.ndarray:
        """Vectorized log posterior density for emcee (``vectorize=True``)."""
        prior, likelihood = self.log_parts(theta)
        return prior + likelihood
