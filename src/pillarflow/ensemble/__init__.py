"""Ensembles: probabilistic hazard maps and parameter studies on dask.distributed.

N members drawn from a declared distribution of inputs (a fit's joint posterior, ranges and
lists; plain Monte Carlo, Latin hypercube or Sobol' points) run a scenario (the steady
model, the virtual lab, a terrain case) as independent dask tasks; their results are
reduced on the fly into exceedance-probability maps with Monte-Carlo standard errors,
per-cell quantiles and the distributions of runout, affected area and flow rate; each
finished member is cached so a killed ensemble resumes. See docs/ensemble.md.

Modules: :mod:`.distributions`, :mod:`.posterior`, :mod:`.members`, :mod:`.execute`,
:mod:`.cache`, :mod:`.reduce`, :mod:`.outputs`, :mod:`.report`, :mod:`.sensitivity`,
:mod:`.run` (:func:`run_ensemble`), :mod:`.design` (:func:`design_with_confidence`).
Importing this package imports neither dask nor the solvers.
"""

from __future__ import annotations

from .distributions import Choice, InputSpace, Posterior, Sampling, Uniform, parse_vary
from .members import FieldGrid, LabScenario, MemberOutput, SteadyScenario, make_scenario
from .posterior import load_posterior, posterior_from_fit
from .run import EnsembleResult, run_ensemble
from .sensitivity import sobol_indices

__all__ = ["Choice", "EnsembleResult", "FieldGrid", "InputSpace", "LabScenario",
           "MemberOutput", "Posterior", "Sampling", "SteadyScenario", "Uniform",
           "load_posterior", "make_scenario", "parse_vary", "posterior_from_fit",
           "run_ensemble", "sobol_indices"]
