"""Conformance test cases: a third party's model or acquisition function, tested by our cases.

As GPyTorch's ``gpytorch/test/base_likelihood_test_case.py`` and
``gpytorch/test/variational_test_case.py``: mixins whose ``test_*`` methods check the contract
of :class:`~torchsym.models.base.LatentPosterior` (:class:`LatentPosteriorTestCase`) or of
:class:`~torchsym.acquisition.base.AcquisitionFunction` (:class:`AcquisitionFunctionTestCase`)
at no, one and two batch dimensions, in float32 and float64, on the CPU (and CUDA when there
is one). A subclass says how to make its object; pytest collects it as it is, unittest with
:class:`unittest.TestCase` mixed in::

    from torchsym.testing import LatentPosteriorTestCase

    class TestMyModel(LatentPosteriorTestCase):  # or (LatentPosteriorTestCase, unittest.TestCase)
        d = 3
        batch_shapes = ((), (4,))  # the batch shapes the model supports

        def make_model(self, batch_shape, dtype, device):
            return MyModel(...).to(dtype=dtype, device=device)

Failures raise :class:`AssertionError` (also under ``python -O``); nothing here imports pytest.
Tolerances are relative to the size of the model's variances: ``1e-3`` in float32 (a variational
GP's covariance in float32 has round-off of that order), ``1e-7`` in float64
(:meth:`LatentPosteriorTestCase.tolerance`, which a subclass may override).
"""

from __future__ import annotations

import torch
from torch import Tensor
from torch.testing import assert_close

from torchsym.acquisition.base import AcquisitionFunction
from torchsym.acquisition.entropy import GlobalEntropyReduction, LocalEntropy
from torchsym.errors import InputDataError
from torchsym.models.base import LatentPosterior
from torchsym.testing.mocks import random_indexed_gaussian

__all__ = ["AcquisitionFunctionTestCase", "LatentPosteriorTestCase"]

BatchShapes = tuple[tuple[int, ...], ...]


def _expect(condition: bool, message: str) -> None:
    if not condition:
        raise AssertionError(message)


def _devices() -> list[torch.device]:
    devices = [torch.device("cpu")]
    if torch.cuda.is_available():
        devices.append(torch.device("cuda"))
    return devices


class LatentPosteriorTestCase:
    """The :class:`~torchsym.models.base.LatentPosterior` contract, as test methods.

    A subclass implements :meth:`make_model` and sets :attr:`d` (and :attr:`batch_shapes` to
    those it supports); :meth:`make_inputs` may be overridden for models with special inputs
    (indices, say).

    Attributes:
        d: The feature dimension of the model's inputs.
        batch_shapes: The batch shapes to test (no, one and two batch dimensions by default).
        dtypes: The dtypes to test.
        n: Inputs per set (``N``) in the small cases; the second set has ``n - 3`` (``K``).
        n_large: Inputs in the large cases (a few thousand), float32 and float64.
        seed: Seeds the inputs.
    """

    d: int = 2
    batch_shapes: BatchShapes = ((), (2,), (2, 3))
    dtypes: tuple[torch.dtype, ...] = (torch.float32, torch.float64)
    n: int = 10
    n_large: int = 2000
    seed: int = 0

    # ------------------------------------------------------------------ to implement
    def make_model(
        self, batch_shape: torch.Size, dtype: torch.dtype, device: torch.device
    ) -> LatentPosterior:
        """A valid (fitted) model with this batch shape, dtype and device."""
        raise NotImplementedError

    def make_inputs(
        self,
        n: int,
        batch_shape: torch.Size,
        dtype: torch.dtype,
        device: torch.device,
        seed: int = 0,
    ) -> Tensor:
        """Inputs ``batch_shape x n x d``: standard normal by default (seeded, drawn in float64)."""
        g = torch.Generator().manual_seed(self.seed + seed)
        X = torch.randn(*batch_shape, n, self.d, generator=g, dtype=torch.float64)
        return X.to(dtype=dtype, device=device)

    def tolerance(self, dtype: torch.dtype) -> float:
        """Agreement expected between the methods, relative to the largest variance."""
        return 1e-7 if dtype == torch.float64 else 1e-3

    def diagonal_jitter(self, dtype: torch.dtype) -> float:
        """The most a model may add to the diagonal of ``posterior(X)``'s covariance.

        GPyTorch's variational strategies add ``1e-4`` in float32 and ``1e-6`` in float64.
        """
        return 1e-6 if dtype == torch.float64 else 1e-4

    # ------------------------------------------------------------------ helpers
    def _cases(self) -> list[tuple[torch.Size, torch.dtype, torch.device]]:
        return [
            (torch.Size(b), dt, dev)
            for dev in _devices()
            for dt in self.dtypes
            for b in self.batch_shapes
        ]

    def _atol(self, var: Tensor) -> float:
        return self.tolerance(var.dtype) * max(1.0, float(var.abs().max()))

    def _check_joint(self, cov: Tensor, C: Tensor, var: Tensor, what: str) -> None:
        """``cov`` (the posterior's) is ``C`` (``cross_covariance(X, X)``) plus a jitter."""
        atol = self._atol(var)
        eye = torch.eye(C.shape[-1], dtype=torch.bool, device=C.device)
        assert_close(
            cov.masked_fill(eye, 0),
            C.masked_fill(eye, 0),
            atol=atol,
            rtol=0,
            msg=f"{what}: posterior covariance vs cross_covariance, off the diagonal",
        )
        gap = torch.diagonal(cov, dim1=-2, dim2=-1) - torch.diagonal(C, dim1=-2, dim2=-1)
        jitter = self.diagonal_jitter(var.dtype)
        _expect(
            bool((gap >= -atol).all() and (gap <= jitter + atol).all()),
            f"{what}: the posterior's diagonal exceeds cross_covariance's by "
            f"{float(gap.min()):.3g} to {float(gap.max()):.3g}, not in [0, {jitter:.0e}]",
        )

    # ------------------------------------------------------------------ shapes
    def test_marginals_shapes(self) -> None:
        """``marginals`` gives ``batch x N`` for shared ``N x d`` and batched inputs."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            shared = self.make_inputs(self.n, torch.Size(), dtype, device)
            for X in (shared, shared.expand(*batch, *shared.shape)):
                mean, var = model.marginals(X)
                want = (*batch, self.n)
                _expect(
                    mean.shape == want and var.shape == want,
                    f"marginals at {tuple(X.shape)} (batch {tuple(batch)}): got "
                    f"{tuple(mean.shape)} and {tuple(var.shape)}, expected {want}",
                )

    def test_cross_covariance_shapes(self) -> None:
        """``cross_covariance`` gives ``batch x N x K``; ``cross_covariance_with`` agrees."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            X1 = self.make_inputs(self.n, torch.Size(), dtype, device, seed=1)
            X2 = self.make_inputs(self.n - 3, batch, dtype, device, seed=2)
            C = model.cross_covariance(X1, X2)
            want = (*batch, self.n, self.n - 3)
            _expect(C.shape == want, f"cross_covariance: got {tuple(C.shape)}, expected {want}")
            with_ref = getattr(model, "cross_covariance_with", None)
            if with_ref is not None:
                assert_close(with_ref(X2)(X1), C, msg="cross_covariance_with(X2)(X1)")

    def test_posterior_shapes(self) -> None:
        """``posterior`` has batch shape ``batch`` and event shape ``N``; samples lead."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            post = model.posterior(self.make_inputs(self.n, batch, dtype, device))
            _expect(
                post.batch_shape == batch and post.event_shape == (self.n,),
                f"posterior: batch shape {tuple(post.batch_shape)}, event shape "
                f"{tuple(post.event_shape)}; expected {tuple(batch)} and {(self.n,)}",
            )
            s = post.rsample(torch.Size([3]))
            _expect(s.shape == (3, *batch, self.n), f"rsample: shape {tuple(s.shape)}")

    # ------------------------------------------------------------------ consistency
    def test_marginals_agree_with_posterior(self) -> None:
        """``posterior(X).mean`` / ``.variance`` are ``marginals(X)``."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            X = self.make_inputs(self.n, batch, dtype, device)
            mean, var = model.marginals(X)
            post = model.posterior(X)
            atol = self._atol(var)
            assert_close(post.mean, mean, atol=atol, rtol=0, msg="posterior mean vs marginals")
            assert_close(
                post.variance, var, atol=atol, rtol=0, msg="posterior variance vs marginals"
            )

    def test_covariance_agrees_with_cross_covariance(self) -> None:
        """``posterior(X)``'s covariance is ``cross_covariance(X, X)``, a jitter on the diagonal."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            X = self.make_inputs(self.n, batch, dtype, device)
            _, var = model.marginals(X)
            cov = model.posterior(X).covariance_matrix
            self._check_joint(cov, model.cross_covariance(X, X), var, f"batch {tuple(batch)}")

    def test_cross_covariance_is_a_block_of_the_joint(self) -> None:
        """``cross_covariance(X1, X2)`` is the off-diagonal block at ``[X1, X2]``; transposes."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            X1 = self.make_inputs(self.n, batch, dtype, device, seed=1)
            X2 = self.make_inputs(self.n - 3, batch, dtype, device, seed=2)
            both = torch.cat([X1, X2], dim=-2)
            joint = model.cross_covariance(both, both)
            _, var = model.marginals(both)
            atol = self._atol(var)
            C = model.cross_covariance(X1, X2)
            assert_close(C, joint[..., : self.n, self.n :], atol=atol, rtol=0, msg="block")
            assert_close(
                model.cross_covariance(X2, X1), C.mT, atol=atol, rtol=0, msg="Cov(X2, X1)^T"
            )

    def test_shared_inputs_equal_expanded_inputs(self) -> None:
        """``N x d`` inputs mean the same points for every batch member."""
        for batch, dtype, device in self._cases():
            if not batch:
                continue
            model = self.make_model(batch, dtype, device)
            X = self.make_inputs(self.n, torch.Size(), dtype, device)
            mean, var = model.marginals(X)
            me, ve = model.marginals(X.expand(*batch, *X.shape))
            atol = self._atol(var)
            assert_close(mean, me, atol=atol, rtol=0, msg="mean, shared vs expanded")
            assert_close(var, ve, atol=atol, rtol=0, msg="variance, shared vs expanded")

    def test_covariance_is_symmetric_psd(self) -> None:
        """``cross_covariance(X, X)`` and the posterior's covariance are symmetric, PSD."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            X = self.make_inputs(self.n, batch, dtype, device)
            _, var = model.marginals(X)
            atol = self._atol(var)
            for name, C in (
                ("cross_covariance(X, X)", model.cross_covariance(X, X)),
                ("posterior(X).covariance_matrix", model.posterior(X).covariance_matrix),
            ):
                assert_close(C, C.mT, atol=atol, rtol=0, msg=f"{name} is not symmetric")
                low = float(torch.linalg.eigvalsh(((C + C.mT) / 2).double()).min())
                _expect(low > -atol, f"{name}: smallest eigenvalue {low:.3g} < -{atol:.3g}")
            _expect(bool((var >= 0).all()), "negative marginal variance")

    def test_dtype_and_device_follow_the_inputs(self) -> None:
        """Every output is in the dtype and on the device of the model and its inputs."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            X = self.make_inputs(self.n, batch, dtype, device)
            post = model.posterior(X)
            outs = {
                "mean": model.marginals(X)[0],
                "variance": model.marginals(X)[1],
                "cross_covariance": model.cross_covariance(X, X),
                "posterior mean": post.mean,
                "posterior covariance": post.covariance_matrix,
                "posterior sample": post.rsample(torch.Size([2])),
            }
            for name, t in outs.items():
                _expect(
                    t.dtype == dtype and t.device.type == device.type,
                    f"{name}: {t.dtype} on {t.device}, expected {dtype} on {device}",
                )

    # ------------------------------------------------------------------ scale
    def test_a_few_thousand_inputs_stay_finite(self) -> None:
        """``n_large`` inputs, float32 and float64: finite marginals, posterior and samples."""
        for dtype in self.dtypes:
            for device in _devices():
                batch = torch.Size(self.batch_shapes[0])
                model = self.make_model(batch, dtype, device)
                X = self.make_inputs(self.n_large, batch, dtype, device, seed=3)
                mean, var = model.marginals(X)
                _expect(
                    bool(torch.isfinite(mean).all() and torch.isfinite(var).all()),
                    f"marginals not finite on {self.n_large} inputs in {dtype}",
                )
                _expect(bool((var > 0).all()), f"variance <= 0 on {self.n_large} inputs")
                post = model.posterior(X)  # must not factorise, let alone fail
                atol = self._atol(var)
                assert_close(post.mean, mean, atol=atol, rtol=0, msg="large: posterior mean")
                assert_close(post.variance, var, atol=atol, rtol=0, msg="large: variance")
                s = post.rsample(torch.Size([2]))
                _expect(
                    s.shape == (2, *batch, self.n_large) and bool(torch.isfinite(s).all()),
                    f"samples on {self.n_large} inputs in {dtype}: shape {tuple(s.shape)}, "
                    "or not finite",
                )
                idx = torch.arange(0, self.n_large, max(1, self.n_large // 50), device=device)
                sub = X[..., idx, :]
                cov = post.covariance_matrix[..., idx[:, None], idx]
                self._check_joint(
                    cov, model.cross_covariance(sub, sub), var, f"{self.n_large} inputs"
                )

    # ------------------------------------------------------------------ acquisition
    def test_acquisition_functions_run(self) -> None:
        """Local entropy and the global criterion (closed form, ADF) score the model."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            X = self.make_inputs(self.n, torch.Size(), dtype, device, seed=1)
            ref = self.make_inputs(self.n - 3, torch.Size(), dtype, device, seed=2)
            for name, acq in (
                ("LocalEntropy", LocalEntropy(model)),
                ("GlobalEntropyReduction", GlobalEntropyReduction(model, ref)),
                ("GlobalEntropyReduction adf", GlobalEntropyReduction(model, ref, "adf")),
            ):
                s = acq(X)
                _expect(
                    s.shape == (*batch, self.n) and bool(torch.isfinite(s).all()),
                    f"{name}: shape {tuple(s.shape)}, expected {(*batch, self.n)}, or not finite",
                )
                _expect(s.dtype == dtype, f"{name}: {s.dtype}, expected {dtype}")
            s = GlobalEntropyReduction(model, ref)(X)
            _expect(bool((s >= 0).all()), "the closed-form global criterion is negative")


class AcquisitionFunctionTestCase:
    """The :class:`~torchsym.acquisition.base.AcquisitionFunction` contract, as test methods.

    A subclass implements :meth:`make_acquisition`; the model is a
    :func:`~torchsym.testing.mocks.random_indexed_gaussian` (index inputs, ``d = 1``) unless
    :meth:`make_model` and :meth:`make_inputs` are overridden together.

    Attributes:
        batch_shapes: The model batch shapes to test.
        dtypes: The dtypes to test.
        n: Candidates per pool (``N``).
        points: Points of the default mock model.
    """

    batch_shapes: BatchShapes = ((), (2,), (2, 3))
    dtypes: tuple[torch.dtype, ...] = (torch.float32, torch.float64)
    n: int = 9
    points: int = 30

    def make_acquisition(
        self, model: LatentPosterior, dtype: torch.dtype, device: torch.device
    ) -> AcquisitionFunction:
        """The acquisition function under test, for ``model``."""
        raise NotImplementedError

    def make_model(
        self, batch_shape: torch.Size, dtype: torch.dtype, device: torch.device
    ) -> LatentPosterior:
        """A mock posterior over :attr:`points` points (index inputs)."""
        return random_indexed_gaussian(
            self.points, tuple(batch_shape), seed=1, dtype=dtype, device=device
        )

    def make_inputs(
        self,
        n: int,
        batch_shape: torch.Size,
        dtype: torch.dtype,
        device: torch.device,
        seed: int = 0,
    ) -> Tensor:
        """Candidates ``batch_shape x n x d`` for the model: random indices by default."""
        g = torch.Generator().manual_seed(seed)
        i = torch.randint(self.points, (*batch_shape, n, 1), generator=g)
        return i.to(dtype=dtype, device=device)

    def _cases(self) -> list[tuple[torch.Size, torch.dtype, torch.device]]:
        return [
            (torch.Size(b), dt, dev)
            for dev in _devices()
            for dt in self.dtypes
            for b in self.batch_shapes
        ]

    def test_is_a_module_with_forward(self) -> None:
        """An :class:`AcquisitionFunction` (so a :class:`torch.nn.Module`)."""
        for batch, dtype, device in self._cases():
            acq = self.make_acquisition(self.make_model(batch, dtype, device), dtype, device)
            _expect(
                isinstance(acq, AcquisitionFunction) and isinstance(acq, torch.nn.Module),
                f"{type(acq).__name__} is not an AcquisitionFunction",
            )

    def test_scores_are_batch_x_n_finite_in_dtype_and_device(self) -> None:
        """``batch x N`` finite scores for shared and batched candidates, dtype and device kept."""
        for batch, dtype, device in self._cases():
            model = self.make_model(batch, dtype, device)
            acq = self.make_acquisition(model, dtype, device)
            for X in (
                self.make_inputs(self.n, torch.Size(), dtype, device),
                self.make_inputs(self.n, batch, dtype, device, seed=1),
            ):
                s = acq(X)
                want = (*batch, self.n)
                _expect(s.shape == want, f"scores at {tuple(X.shape)}: {tuple(s.shape)} != {want}")
                _expect(bool(torch.isfinite(s).all()), "scores are not finite")
                _expect(
                    s.dtype == dtype and s.device.type == device.type,
                    f"scores: {s.dtype} on {s.device}, expected {dtype} on {device}",
                )

    def test_bad_candidates_raise_input_data_error(self) -> None:
        """NaN, an empty pool or a 1-D tensor: :class:`~torchsym.errors.InputDataError`."""
        for batch, dtype, device in self._cases():
            acq = self.make_acquisition(self.make_model(batch, dtype, device), dtype, device)
            X = self.make_inputs(self.n, torch.Size(), dtype, device)
            bad = X.clone()
            bad[1, 0] = float("nan")
            for name, Xb in (("NaN", bad), ("empty", X[:0]), ("1-D", X[:, 0])):
                try:
                    acq(Xb)
                except InputDataError:
                    continue
                raise AssertionError(f"{name} candidates: no InputDataError")
