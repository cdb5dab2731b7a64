"""Experiments: every figure the docs quote, as a named definition with stored, verified results.

The layer above ``sweep``: :mod:`.base` (what an experiment is), :mod:`.jobs` (the ``run`` and ``sweep`` job
kinds), :mod:`.compare` (compare-shaped experiments), :mod:`.execute` (jobs here or on Dask),
:mod:`.results` (``results/NAME.json``), :mod:`.docs` (the docs' generated blocks), :mod:`.verify`
(a stratified, bit-exact rerun of stored rows) and :mod:`.catalog` (the definitions, one module per topic).
``pantilt-mj experiments`` is the command (docs/experiments.md).
"""

from .base import Experiment, ExperimentError, Results, evaluator, job
from .catalog import catalog

__all__ = ["Experiment", "ExperimentError", "Results", "evaluator", "job", "catalog"]
