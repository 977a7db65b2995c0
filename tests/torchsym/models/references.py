"""Reference optima for the fit tests: a long Adam run with a decaying step size."""

from __future__ import annotations

import torch

from torchsym.models import GPSymbolClassifier


def long_adam_fit(X, y, steps=4000, **options) -> GPSymbolClassifier:
    """Adam on the fixed-kernel ELBO (``elbo_fixed``), cosine-decayed, from the prior.

    ``options`` go to :class:`GPSymbolClassifier` (lengthscale 1 and output scale 16 unless
    given); a learned flip rate is optimised with the variational parameters.
    """
    kw = {"lengthscale": 1.0, "outputscale": 16.0, **options}
    clf = GPSymbolClassifier(**kw, fit_method="adam", iterations=1, lr=0.0).fit(X, y)
    with torch.no_grad():
        L = clf._chol(clf.gp.variational_strategy.inducing_points)
    params = [p for p in (*clf.gp.parameters(), *clf.likelihood.parameters()) if p.requires_grad]
    opt = torch.optim.Adam(params, lr=0.05)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps, eta_min=1e-5)
    for _ in range(steps):
        opt.zero_grad()
        (-clf.elbo_fixed(L, y).sum()).backward()
        opt.step()
        sched.step()
    return clf
