"""Every MCMC sampler behind one call: emcee's ensembles (``crashfit.inference.mcmc``), the
batch sampler (``crashfit.inference.batch_sampler``) and the tempered ensembles
(``crashfit.inference.tempering``)."""

from __future__ import annotations

from crashfit.errors import InputError
from crashfit.inference import batch_sampler, mcmc, tempering
from crashfit.inference.mcmc import SamplerRun

__all__ = ["SAMPLERS", "check_walkers", "run_sampler"]

SAMPLERS = mcmc.SAMPLERS + (batch_sampler.SAMPLER, tempering.SAMPLER)


def _known(sampler: str) -> None:
    if sampler not in SAMPLERS:
        raise InputError(f"sampler: must be one of {', '.join(SAMPLERS)}, got {sampler!r}")


def check_walkers(ndim: int, walkers: int | None, max_steps: int, sampler: str) -> int:
    """The walkers (chains) of ``sampler``, checked before sampling (bad input: InputError)."""
    _known(sampler)
    if sampler == batch_sampler.SAMPLER:
        return batch_sampler.independence_chains_count(ndim, walkers, max_steps)
    return mcmc.sampler_walkers(ndim, walkers, max_steps)


def run_sampler(posterior, fit, *, sampler: str = "de", seed: int = 0,
                walkers: int | None = None, max_steps: int = 20000, check_every: int = 50,
                rhat_target: float = 1.01, ess_target: float = 1000.0, monitor=None,
                progress: bool | None = None) -> SamplerRun:
    """Sample the posterior with ``sampler``, under the stopping rule every sampler shares
    (> 50 autocorrelation times, R-hat and bulk ESS on the parameters and ``monitor``'s
    quantities). ``check_every`` concerns emcee's and the tempered samplers, ``progress``
    emcee's only."""
    _known(sampler)
    if sampler == batch_sampler.SAMPLER:
        return batch_sampler.run_batch_sampler(
            posterior, fit, seed=seed, walkers=walkers, max_steps=max_steps,
            rhat_target=rhat_target, ess_target=ess_target, monitor=monitor)
    if sampler == tempering.SAMPLER:
        return tempering.run_tempered(
            posterior, fit, seed=seed, walkers=walkers, max_steps=max_steps,
            check_every=check_every, rhat_target=rhat_target, ess_target=ess_target,
            monitor=monitor)
    return mcmc.run_mcmc(posterior, fit, seed=seed, walkers=walkers, max_steps=max_steps,
                         check_every=check_every, rhat_target=rhat_target,
                         ess_target=ess_target, monitor=monitor, progress=progress,
                         sampler=sampler)
