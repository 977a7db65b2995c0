"""The prior of a classifier before any label: what the criteria score at a cold start.

A learner that starts with no label at all (``Learner(..., start="none")``, issue 15 item 5)
asks its first question with the latent ``f`` at its GP prior: mean 0 and covariance the
kernel ``k(x, x') = s2 exp(-|x - x'|^2_ls / 2)`` of the classifier it will fit, on the same
standardised inputs. :class:`PriorPosterior` is that prior as a
:class:`~torchsym.models.base.LatentPosterior` (``marginals``, ``cross_covariance``,
``cross_covariance_with``, ``posterior``), plus ``predict_proba`` and ``predict`` so that a
test rate can be read before the first label.

At the prior every prediction is ``Phi(0) = 1/2``: the local criterion scores every candidate
``log 2`` (a tie, so the first of the drawn candidates is asked, a random one), and ``predict``
says no everywhere (``mean > 0`` is false). The global criterion's prior-only score is the
mean mutual information between the candidate's label and the references' under the kernel
alone: it prefers the candidate most correlated with the references (the densest region).

Example:
    >>> import torch
    >>> from torchsym.models.gp_classifier import GPSymbolClassifier
    >>> prior = PriorPosterior.of(GPSymbolClassifier(lengthscale=1.0, outputscale=4.0))
    >>> mean, var = prior.marginals(torch.zeros(3, 2, dtype=torch.float64))  # s2 + jitter
    >>> mean.tolist(), var.tolist()
    ([0.0, 0.0, 0.0], [4.000001, 4.000001, 4.000001])
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from gpytorch.distributions import MultivariateNormal
from torch import Tensor

from torchsym.errors import InputDataError
from torchsym.models.base import check_features
from torchsym.models.gp_classifier import GPSymbolClassifier
from torchsym.models.link import Link
from torchsym.models.posterior import posterior_mvn
from torchsym.models.variational import rbf

__all__ = ["PriorPosterior"]


class PriorPosterior(torch.nn.Module):
    """The GP prior of the latent ``f`` (no labels), ``R`` identical copies for a batch.

    Args:
        lengthscale: RBF lengthscale, a number or ``d`` values (standardised units); ``None``:
            ``sqrt(d)`` of the inputs, as :class:`~torchsym.models.GPSymbolClassifier` does.
        outputscale: The prior variance ``s2``.
        batch_shape: ``()`` or ``(R,)``: the outputs are ``batch x N``.
        loc: Offset subtracted from the inputs (``d``), as the classifier's.
        scale: Scale dividing the inputs (``d``), as the classifier's.
        jitter: Added to the prior variance (the classifier's ``k** + jitter``).
        label_noise: The teacher's flip rate ``eps`` the criteria read (a number).

    Raises:
        InputDataError: For a non-positive output scale or lengthscale, or a batch shape of
            more than one dimension.
    """

    link: Link = "probit"

    def __init__(
        self,
        lengthscale: float | Tensor | None = None,
        outputscale: float = 16.0,
        batch_shape: torch.Size | tuple[int, ...] = (),
        *,
        loc: Tensor | None = None,
        scale: Tensor | None = None,
        jitter: float = 1e-6,
        label_noise: float = 0.0,
    ) -> None:
        super().__init__()
        if outputscale <= 0:
            raise InputDataError(f"PriorPosterior: outputscale must be positive, got {outputscale}")
        ls = None if lengthscale is None else torch.as_tensor(lengthscale, dtype=torch.float64)
        if ls is not None and (ls.dim() > 1 or bool((ls <= 0).any())):
            raise InputDataError(f"PriorPosterior: lengthscale must be positive, got {lengthscale}")
        if len(batch_shape) > 1:
            raise InputDataError(f"PriorPosterior: batch shape () or (R,), got {batch_shape}")
        self.lengthscale = ls
        self.outputscale = float(outputscale)
        self._batch_shape = torch.Size(batch_shape)
        self.loc, self.scale = loc, scale
        self.jitter = float(jitter)
        self.label_noise = float(label_noise)

    @classmethod
    def of(
        cls, classifier: GPSymbolClassifier, batch_shape: torch.Size | tuple[int, ...] = ()
    ) -> PriorPosterior:
        """The prior of an (unfitted) classifier: its kernel, standardisation and noise.

        A classifier that learns its flip rate (``label_noise="learn"``) has not learned one
        yet: its prior is scored noise-free.
        """
        c = classifier.config
        noise = c["label_noise"]
        return cls(
            c["lengthscale"],
            c["outputscale"],
            batch_shape,
            loc=classifier.loc,
            scale=classifier.scale,
            jitter=c["jitter"],
            label_noise=noise if isinstance(noise, float) else 0.0,
        )

    @property
    def batch_shape(self) -> torch.Size:
        """``(R,)`` or ``()``."""
        return self._batch_shape

    @property
    def fitted(self) -> bool:
        """Always false: no label has been seen."""
        return False

    def _scaled(self, X: Tensor) -> Tensor:
        """Standardised inputs divided by the lengthscales."""
        check_features(X, "X")
        if self.loc is not None:
            X = X - self.loc.to(X)
        if self.scale is not None:
            X = X / self.scale.to(X)
        ls = self.lengthscale
        if ls is None:
            return X / X.shape[-1] ** 0.5
        if ls.numel() not in (1, X.shape[-1]):
            raise InputDataError(
                f"PriorPosterior: {ls.numel()} lengthscales for inputs of d = {X.shape[-1]}"
            )
        return X / ls.to(X)

    def _out(self, X: Tensor) -> torch.Size:
        """``batch x N`` for inputs ``X``."""
        return torch.Size((*torch.broadcast_shapes(X.shape[:-2], self._batch_shape), X.shape[-2]))

    def marginals(self, X: Tensor) -> tuple[Tensor, Tensor]:
        """``(0, s2 + jitter)`` at each input, each ``batch x N``."""
        check_features(X, "X")
        shape = self._out(X)
        mean = torch.zeros(shape, dtype=X.dtype, device=X.device)
        return mean, torch.full_like(mean, self.outputscale + self.jitter)

    def cross_covariance_with(self, X2: Tensor) -> Callable[[Tensor], Tensor]:
        """``X1 -> k(X1, X2)``, ``batch x N x K``, with ``X2`` scaled once."""
        X2s = self._scaled(X2)
        log_s2 = torch.tensor(self.outputscale, dtype=X2.dtype, device=X2.device).log()

        def cov(X1: Tensor) -> Tensor:
            k = rbf(self._scaled(X1), X2s, log_s2)
            shape = torch.broadcast_shapes(k.shape[:-2], self._batch_shape)
            return k.expand(*shape, *k.shape[-2:])

        return cov

    def cross_covariance(self, X1: Tensor, X2: Tensor) -> Tensor:
        """The prior covariance ``k(X1, X2)``, ``batch x N x K``."""
        return self.cross_covariance_with(X2)(X1)

    def posterior(self, X: Tensor) -> MultivariateNormal:
        """The prior of ``f(X)`` as a ``MultivariateNormal`` (batch ``batch``, event ``N``)."""
        mean, var = self.marginals(X)
        cov = self.cross_covariance(X, X).expand(*mean.shape, mean.shape[-1])
        return posterior_mvn(mean, cov, var)

    def predict_proba(self, X: Tensor) -> Tensor:
        """``Phi(0) = 1/2`` everywhere, ``batch x N``."""
        mean, _ = self.marginals(X)
        return torch.full_like(mean, 0.5)

    def predict(self, X: Tensor) -> Tensor:
        """``mean > 0``: no everywhere, ``batch x N`` (bool)."""
        mean, _ = self.marginals(X)
        return mean > 0
