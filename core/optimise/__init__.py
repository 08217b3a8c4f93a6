"""Optimisers behind one API: :func:`minimise` (run to the end) and :func:`make_optimiser` (step-wise)."""
from __future__ import annotations

from ..errors import InputError
from .base import OptimiseResult, Optimiser, StopRun, scalar_score
from .exchange import Exchange
from .hybrid import DEMinimax
from .mga import MGA
from .random_search import RandomSearch

OPTIMISERS = {cls.name: cls for cls in (DEMinimax, MGA, RandomSearch, Exchange)}
DEFAULT = DEMinimax.name


def make_optimiser(problem, method: str = DEFAULT, seed: int | None = 0, max_evaluations: int | None = None,
                   max_seconds: float | None = None, callback=None, **options) -> Optimiser:
    """The step-wise form: call ``step()`` until ``done``, then ``result()``."""
    if method == "default":
        method = DEFAULT
    if method not in OPTIMISERS:
        raise InputError(f"optimiser name must be one of {', '.join(OPTIMISERS)} (or \"default\"), got {method!r}")
    return OPTIMISERS[method](problem, seed=seed, max_evaluations=max_evaluations, max_seconds=max_seconds,
                              callback=callback, **options)


def minimise(problem, method: str = DEFAULT, seed: int | None = 0, max_evaluations: int | None = None,
             max_seconds: float | None = None, callback=None, **options) -> OptimiseResult:
    """Minimise the problem's criterion; ``callback(intermediate_result)`` returning True stops the run."""
    return make_optimiser(problem, method, seed, max_evaluations, max_seconds, callback, **options).run()


__all__ = ["DEFAULT", "OPTIMISERS", "OptimiseResult", "Optimiser", "StopRun", "make_optimiser", "minimise",
           "scalar_score"]
