"""Test helpers for plug-in authors: mock posteriors and conformance test cases.

Shipped in the package, as BoTorch's ``botorch/utils/testing.py`` and GPyTorch's
``gpytorch/test/``, so that a third party's model or acquisition function is tested by the same
cases as ours:

* :mod:`~torchsym.testing.mocks`: :class:`IndexedGaussian` (a known joint Gaussian over ``M``
  points, index inputs, any batch shape), :func:`random_indexed_gaussian`, :func:`index_inputs`,
  :class:`MinimalPosterior` (only ``marginals`` and ``cross_covariance``).
* :mod:`~torchsym.testing.conformance`: :class:`LatentPosteriorTestCase` (the
  :class:`~torchsym.models.base.LatentPosterior` contract) and
  :class:`AcquisitionFunctionTestCase` (the
  :class:`~torchsym.acquisition.base.AcquisitionFunction` contract), mixins for pytest or
  unittest.
* :mod:`~torchsym.testing.units`: :class:`ExecutorTestCase` (the
  :class:`~torchsym.experiments.executors.Executor` contract) and the unit functions it runs
  (:func:`square_unit`, :func:`flaky_unit`, which fails by raising or by killing its worker).

Nothing here imports pytest.
"""

from torchsym.testing.conformance import AcquisitionFunctionTestCase, LatentPosteriorTestCase
from torchsym.testing.mocks import (
    IndexedGaussian,
    MinimalPosterior,
    index_inputs,
    random_indexed_gaussian,
)
from torchsym.testing.units import ExecutorTestCase, attempts, flaky_unit, square_unit

__all__ = [
    "AcquisitionFunctionTestCase",
    "ExecutorTestCase",
    "IndexedGaussian",
    "LatentPosteriorTestCase",
    "MinimalPosterior",
    "attempts",
    "flaky_unit",
    "index_inputs",
    "random_indexed_gaussian",
    "square_unit",
]
