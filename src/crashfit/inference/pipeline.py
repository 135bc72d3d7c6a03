"""One fit, end to end: convex start -> least squares -> MCMC (or the linearised posterior).

This is the only place that strings the inference stages together; the public
:func:`crashfit.fit` (and through it the command line, the batch runner and the validation)
calls :func:`fit_case`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from crashfit.errors import InputError
from crashfit.inference.convex_case import convex_start
from crashfit.inference.discrepancy import (
    DISCREPANCY_SOURCE,
    delta_v_discrepancy,
    with_discrepancy,
)
from crashfit.inference.feasibility import check_fittable
from crashfit.inference.forward import CAMPBELL_QUANTITIES, DERIVED_QUANTITIES, ForwardModel
from crashfit.inference.likelihood import Posterior
from crashfit.inference.lsq import LeastSquaresFit, fit_least_squares
from crashfit.inference.mcmc import mode_masses
from crashfit.inference.rest_turns import turn_shares, turn_warnings
from crashfit.inference.result import Result
from crashfit.inference.runout_discrepancy import RunoutDiscrepancy
from crashfit.inference.samplers import check_walkers, run_sampler
from crashfit.version import __version__

__all__ = ["FitSettings", "best_fit", "fit_case", "diagnose"]

#: Thresholds of the convergence warnings (DESIGN.md: warn, never stay silent).
RHAT_LIMIT = 1.01
ESS_LIMIT = 400


@dataclass(frozen=True)
class FitSettings:
    method: str = "mcmc"  #: "mcmc" or "lsq"
    seed: int = 0
    walkers: int | None = None
    max_steps: int = 20000
    check_every: int = 50
    #: the MCMC sampler (crashfit.inference.samplers.SAMPLERS)
    sampler: str = "de"
    starts: int = 8
    robust: bool = False
    lsq_draws: int = 4000  #: draws from the linearised posterior when method = "lsq"
    max_derived_draws: int = 8000
    scene: bool = True  #: record run-out paths for the report's scene plot (costs run-outs)
    convex: bool = True  #: start least squares from the convex momentum solve where it applies
    progress: bool | None = None
    extra: dict = field(default_factory=dict)
    #: relative sd of the delta-V model discrepancy; None takes the case's [discrepancy], else
    #: the learned default for its evidence basis (crashfit.inference.discrepancy)
    discrepancy: float | None = None
    #: the run-out's own error on rest evidence; None takes the case's [runout_discrepancy],
    #: else the default (crashfit.inference.runout_discrepancy)
    runout_discrepancy: RunoutDiscrepancy | None = None


def fit_case(case, settings: FitSettings = FitSettings(), *, initial=None) -> Result:
    """Fit ``case`` (a crashfit Case); returns the Result with posterior and diagnostics.

    The least squares starts from the convex momentum solve where the case has separation
    velocities of both vehicles (``settings.convex``), and from ``initial`` when given.
    """
    started = time.perf_counter()
    forward = ForwardModel(case)
    posterior = Posterior(forward, robust=settings.robust, runout=settings.runout_discrepancy)
    registry = posterior.registry
    check_fittable(case, forward, settings.seed)
    if settings.method == "mcmc":  # the sampler's settings, before the least squares
        try:
            check_walkers(registry.size, settings.walkers, settings.max_steps,
                          settings.sampler)
        except InputError as exc:
            raise InputError(f"{case.path}: {exc}") from None
    lsq, convex = _least_squares(case, posterior, settings.seed, settings.starts,
                                 convex=settings.convex, initial=initial)
    sampler_info: dict = {}
    covariance_notes: list[str] = []
    if settings.method == "mcmc":
        run = run_mcmc_for(case, posterior, lsq, seed=settings.seed, walkers=settings.walkers,
                           max_steps=settings.max_steps, check_every=settings.check_every,
                           monitor=lambda theta: _delta_v(forward, theta),
                           progress=settings.progress, sampler=settings.sampler)
        chain = run.chain
        sampler_info = {
            # emcee's ensemble moves, or the batch sampler's i-SIR chains (batch_sampler.py)
            "sampler": "emcee" if run.sampler != "pmc+independence" else "i-SIR",
            "moves": run.sampler, "warmup": run.warmup,
            "independence_share": run.independence_share,
            "walkers": run.walkers, "steps": run.steps,
            "burn_in": run.burn_in, "thin": run.thin, "converged_50_tau": run.converged,
            "autocorrelation": run.autocorrelation.tolist(),
            "acceptance_mean": float(np.mean(run.acceptance)),
            "acceptance_min": float(np.min(run.acceptance)),
            "forward_evaluations": run.forward_evaluations,
        }
        if run.proposal:  # the batch sampler's proposal: importance ESS, Pareto k
            sampler_info["proposal"] = run.proposal
        masses = mode_masses(run.chain.reshape(-1, registry.size), lsq.modes, registry)
        sampler_info["mode_mass"] = [float(m) for m in masses]
    elif settings.method == "lsq":
        chain, covariance_notes = _linearised_draws(posterior, lsq, settings)
        sampler_info = {"sampler": "linearised", "draws": int(chain.shape[0] * chain.shape[1])}
    else:
        raise ValueError(f"method: must be 'lsq' or 'mcmc', got {settings.method!r}")

    chains, draws, _ = chain.shape
    stride = max(1, int(np.ceil(chains * draws / settings.max_derived_draws)))
    chain = chain[:, ::stride]
    draws = chain.shape[1]
    flat = chain.reshape(-1, registry.size)
    predictions = forward(flat)
    for name in ("pdof_1", "pdof_2"):  # circular: centre each on its circular mean
        predictions[name] = _unwrap_degrees(predictions[name])
    parameters = {name: chain[:, :, j] for j, name in enumerate(registry.names)}
    derived = {name: np.asarray(predictions[name], dtype=float).reshape(chains, draws)
               for name in DERIVED_QUANTITIES + CAMPBELL_QUANTITIES if name in predictions}
    given = (settings.discrepancy if settings.discrepancy is not None
             else case.discrepancy_delta_v)
    tau, basis = delta_v_discrepancy((item.kind for item in case.evidence), given)
    noise = np.random.default_rng([settings.seed, 2])
    for i in (1, 2):
        derived[f"delta_v_{i}_with_discrepancy"] = with_discrepancy(
            derived[f"delta_v_{i}"], tau, noise)
    if "crush_energy_total" in predictions:
        derived["crush_energy_total"] = predictions["crush_energy_total"].reshape(chains, draws)
    for i in (1, 2):
        for key in (f"rest_x_{i}", f"rest_y_{i}", f"rest_heading_{i}"):
            if key in predictions:
                derived[key] = predictions[key].reshape(chains, draws)
    predictive = {item.name: predictions[item.name].reshape(chains, draws, -1)
                  for item in case.evidence}
    observed = {item.name: np.asarray(item.value if item.kind != "crush_energy" else
                                      [float(np.median(predictions["crush_energy_total"]))])
                for item in case.evidence}
    feasible_fraction = float(np.mean(predictions["feasible"]))
    scene = _scene(forward, lsq.best, flat, settings.seed) if settings.scene else {}
    result = Result.build(parameters=parameters, derived=derived, predictive=predictive,
                          observed=observed, attrs={})
    summary = result.summary_dict()
    diagnostics = diagnose(summary, registry.names, sampler_info, lsq, feasible_fraction)
    rest_turns = turn_shares(case.evidence, predictions)
    if rest_turns:
        diagnostics["rest_turns"] = rest_turns
        diagnostics["warnings"] += turn_warnings(rest_turns)
    diagnostics["warnings"] += covariance_notes
    wall_time = time.perf_counter() - started
    attrs = {
        "case_name": case.name, "case_source": case.source, "case_path": str(case.path),
        "case_text": case.text, "case_sha256": case.sha256, "crashfit_version": __version__,
        "seed": int(settings.seed), "method": settings.method, "wall_time": wall_time,
        "settings": {"method": settings.method, "seed": settings.seed,
                     "walkers": settings.walkers, "max_steps": settings.max_steps,
                     "starts": settings.starts, "robust": settings.robust,
                     "discrepancy": {"delta_v": tau, "basis": basis,
                                     "source": DISCREPANCY_SOURCE if given is None
                                     else "given by the case or the caller"},
                     **({"runout_discrepancy": posterior.runout.as_dict()}
                        if forward.needs_runout else {}),
                     **sampler_info,
                     **settings.extra},
        "lsq": lsq.as_dict(), "convex": convex, "diagnostics": diagnostics,
        "scene": scene,
        "truth": dict(case.truth), "published": dict(case.published),
        "assumptions": list(case.assumptions),
        "evidence": [{"name": e.name, "kind": e.kind, "vehicle": e.vehicle,
                      "value": list(e.value), "sd": list(e.sd), "source": e.source}
                     for e in case.evidence],
        "labels": {p.name: {"label": p.label, "unit": p.unit, "display_unit": p.display_unit,
                            "display_factor": p.display_factor} for p in registry.parameters},
    }
    result.set_attrs(attrs)
    return result


def run_mcmc_for(case, *args, **kwargs):
    """:func:`run_sampler`, with the case file named in a bad-input error."""
    try:
        return run_sampler(*args, **kwargs)
    except InputError as exc:
        raise InputError(f"{case.path}: {exc}") from None


def best_fit(case, *, seed: int = 0, starts: int = 8, robust: bool = False,
             convex: bool = True, runout_discrepancy: RunoutDiscrepancy | None = None
             ) -> LeastSquaresFit:
    """The least-squares best fit of ``case``, started from the convex momentum solve."""
    posterior = Posterior(ForwardModel(case), robust=robust, runout=runout_discrepancy)
    return _least_squares(case, posterior, seed, starts, convex=convex)[0]


def _least_squares(case, posterior: Posterior, seed: int, starts: int, *, convex: bool,
                   initial=None) -> tuple[LeastSquaresFit, dict]:
    """Multi-start least squares from the convex start (where it applies) and ``initial``."""
    document: dict = {"status": "not run", "reason": "switched off in the fit settings"}
    if convex:
        convex_initial, document = convex_start(case)
        initial = convex_initial if initial is None else initial
    lsq = fit_least_squares(posterior, starts=starts, seed=seed, initial=initial)
    return lsq, document


def _delta_v(forward: ForwardModel, theta: np.ndarray) -> dict[str, np.ndarray]:
    """Both delta-Vs of theta, monitored for convergence (no run-out needed for them)."""
    predictions = forward(theta, runout=False)
    return {name: predictions[name] for name in ("delta_v_1", "delta_v_2")}


def _unwrap_degrees(angle_deg: np.ndarray) -> np.ndarray:
    """Angles (deg) re-expressed within +-180 of their circular mean, the mean in [0, 360)."""
    radians = np.radians(angle_deg)
    centre = np.degrees(np.arctan2(np.mean(np.sin(radians)), np.mean(np.cos(radians)))) % 360
    return centre + (angle_deg - centre + 180.0) % 360.0 - 180.0


def _scene(forward: ForwardModel, best: np.ndarray, flat: np.ndarray, seed: int) -> dict:
    """Impact pose at the best fit and run-out paths of the best fit and 12 posterior draws."""
    rng = np.random.default_rng(seed)
    picks = flat[rng.choice(flat.shape[0], size=min(12, flat.shape[0]), replace=False)]
    return forward.scene(np.vstack([best[None, :], picks]))


def _linearised_draws(posterior: Posterior, lsq: LeastSquaresFit, settings: FitSettings):
    """Draws from N(best, covariance), kept where the posterior is finite: 4 chains, and the
    warnings of :func:`_sampling_covariance`."""
    rng = np.random.default_rng(settings.seed)
    registry = posterior.registry
    n = settings.lsq_draws
    cov, notes = _sampling_covariance(lsq.covariance)
    cov = cov + 1e-12 * np.eye(registry.size)
    # checked (scale-aware) and repaired above: numpy's absolute-tolerance check would flag
    # mixed-scale matrices that are positive semi-definite
    draws = rng.multivariate_normal(lsq.best, cov, size=3 * n, method="svd",
                                    check_valid="ignore")
    inside = registry.in_support(draws)
    draws = draws[inside]
    draws = draws[np.isfinite(posterior.log_prob(draws))][:n]
    if draws.shape[0] < 4:
        draws = np.repeat(lsq.best[None, :], 4, axis=0)
    per_chain = draws.shape[0] // 4
    return draws[: 4 * per_chain].reshape(4, per_chain, registry.size), notes


def _sampling_covariance(covariance: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """The linearised covariance made fit to draw from, and warnings where it had to be.

    ``pinv(J^T J)`` is symmetric positive semi-definite in exact arithmetic. Its check is done
    on the correlation matrix, so that unknowns on very different scales (a stiffness in N/m
    beside a restitution coefficient) do not trip it through rounding alone, as numpy's own
    absolute-tolerance check does. Negative eigenvalues beyond rounding are set to zero (and
    said); directions of zero variance (unknowns the evidence and priors leave undetermined to
    first order) are said too, as the linearised draws do not move along them.
    """
    sd = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    scale = np.where(sd > 0, sd, 1.0)
    correlation = covariance / np.outer(scale, scale)
    correlation = 0.5 * (correlation + correlation.T)
    values, vectors = np.linalg.eigh(correlation)
    tolerance = 1e-10 * max(1.0, float(np.max(np.abs(values))))
    notes = []
    flat = int(np.sum(np.abs(values) <= tolerance))
    if values.min() < -tolerance:
        negative = int(np.sum(values < -tolerance))
        notes.append(f"least-squares method: the linearised covariance is not positive "
                     f"semi-definite ({negative} negative eigenvalue(s) of the correlation "
                     f"matrix, the smallest {values.min():.3g}); they were set to zero before "
                     f"drawing, so the intervals may be too narrow: use --method mcmc")
        values = np.clip(values, 0.0, None)
        covariance = (vectors * values) @ vectors.T * np.outer(scale, scale)
    if flat:
        notes.append(f"least-squares method: the linearised covariance is singular in {flat} "
                     f"direction(s): the evidence and priors do not determine every unknown to "
                     f"first order, and the linearised draws do not move along those "
                     f"directions; use --method mcmc")
    return covariance, notes


def diagnose(summary: dict, names, sampler_info: dict, lsq: LeastSquaresFit,
             feasible_fraction: float) -> dict:
    """Convergence and fit warnings in plain words, and the numbers behind them."""
    warnings = []
    watched = list(names) + ["delta_v_1", "delta_v_2"]
    for name in watched:
        s = summary.get(name)
        if s is None:
            continue
        if s["r_hat"] is not None and s["r_hat"] > RHAT_LIMIT:
            warnings.append(f"{name}: R-hat {s['r_hat']:.3f} > {RHAT_LIMIT}: the chains have not "
                            f"mixed; run longer (--steps) before trusting this number")
        if s["ess_bulk"] is not None and s["ess_bulk"] < ESS_LIMIT:
            warnings.append(f"{name}: bulk ESS {s['ess_bulk']:.0f} < {ESS_LIMIT}: too few "
                            f"independent draws for stable intervals")
    if sampler_info.get("sampler") in ("emcee", "i-SIR"):
        if not sampler_info["converged_50_tau"]:
            warnings.append(f"the chain ({sampler_info['steps']} steps) is shorter than 50 "
                            f"autocorrelation times: the step budget ran out")
        if sampler_info["acceptance_mean"] < 0.1:
            warnings.append(f"mean acceptance {sampler_info['acceptance_mean']:.2f} is low")
    if sampler_info.get("sampler") == "linearised":
        warnings.append("least-squares method: intervals come from the linearised covariance, "
                        "not from sampling the posterior")
    if lsq.multimodal:
        warnings.append(f"least squares found {len(lsq.modes)} distinct minima; the best is used "
                        f"to start, the others are listed under lsq.modes")
    held = [(k, m) for k, m in enumerate(sampler_info.get("mode_mass", [])) if m >= 0.05]
    if len(held) > 1:
        shares = ", ".join(f"mode {k + 1} (cost {lsq.modes[k].cost:.1f}): {m:.0%}"
                           for k, m in held)
        warnings.append(f"the posterior holds several least-squares modes: {shares} of the "
                        f"draws; intervals span them")
    worst = float(np.max(np.abs(lsq.residuals))) if lsq.residuals.size else 0.0
    if worst > 3:
        warnings.append(f"an evidence item is {worst:.1f} sd from the best fit: check it or use "
                        f"--robust")
    return {"warnings": warnings, "feasible_fraction": feasible_fraction,
            "max_abs_residual_sd": worst}
