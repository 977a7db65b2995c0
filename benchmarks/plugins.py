"""Seconds per query of the global criterion through every plug-in door, side by side.

    python benchmarks/plugins.py [--N 2000] [--K 1000] [--n 20] [--eer-candidates 20] [--json F]

One ``on`` problem: ``n`` labelled situations, ``N`` candidates and ``K`` references from the
sampler (binary feature map). Each row scores the ``N`` candidates once (the work of one query)
and reports the best of three runs:

* ``torchsym``: our ``GPSymbolClassifier`` and ``GlobalEntropyReduction``: the baseline;
* ``gpytorch (same posterior)``: the classifier's own GPyTorch ``ApproximateGP`` (``clf.gp``),
  read through ``GPyTorchPosterior``'s lazy covariances: the same posterior, so the ratio is the
  adapter's overhead alone;
* ``gpytorch (user's ApproximateGP)``: a plain variational GP of the user's (own kernel and
  inducing points, trained 100 Adam steps);
* ``sklearn GaussianProcessClassifier``: scikit-learn's Laplace GP classifier through
  ``SklearnGPCPosterior`` (logistic, probit approximation);
* ``botorch SingleTaskVariationalGP (as is)``: a BoTorch model of the user's
  (``BernoulliLikelihood``, inducing points at the labelled inputs, 100 Adam steps) passed to
  the criterion as it is, and then through ``qGlobalEntropyReduction`` and
  ``optimize_acqf_discrete(q=1)`` over the ``N`` choices (botorch extra);
* ``botorch TorchsymModel(clf)``: ``optimize_acqf_discrete(q=1)`` with our classifier behind
  BoTorch's ``Model`` interface;
* ``skactiveml GlobalEntropyReduction``: the scikit-activeml strategy's ``query`` with our
  classifier wrapped (skactiveml extra);
* ``skactiveml MonteCarloEER``: scikit-activeml's own expected error reduction (log loss: the
  expected entropy after a label) with the same classifier wrapped; it refits per
  candidate and label, so it is timed on ``--eer-candidates`` candidates and scaled to ``N``
  (its cost is linear in the candidates).

Ratios are to the ``torchsym`` row of the same run (machines are shared and noisy: compare
within one run). The target of issue 12: every door within 2x of ``torchsym``.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import gpytorch
import torch
from timing import best_of  # benchmarks/timing.py, beside this script

from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym.acquisition import GlobalEntropyReduction
from torchsym.models import GPSymbolClassifier
from torchsym.symbols.features import feature_map, situations


class _UsersGP(gpytorch.models.ApproximateGP):
    def __init__(self, Z: torch.Tensor) -> None:
        dist = gpytorch.variational.CholeskyVariationalDistribution(Z.shape[0])
        strategy = gpytorch.variational.VariationalStrategy(self, Z, dist)
        super().__init__(strategy)
        self.mean_module = gpytorch.means.ConstantMean()
        self.covar_module = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel())

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def _users_gp(X: torch.Tensor, y: torch.Tensor) -> _UsersGP:
    torch.manual_seed(0)
    model = _UsersGP(X.clone()).to(X.dtype)
    likelihood = gpytorch.likelihoods.BernoulliLikelihood()
    model.likelihood = likelihood  # the link travels with the model
    mll = gpytorch.mlls.VariationalELBO(likelihood, model, num_data=len(y))
    opt = torch.optim.Adam(model.parameters(), lr=0.05)
    model.train()
    for _ in range(100):
        opt.zero_grad()
        (-mll(model(X), y)).backward()
        opt.step()
    return model.eval()


class _SameNumbers:
    """A door's posterior numbers held in memory: the criterion's own cost on that posterior.

    ``marginals`` and the cross-covariance chunks are read back from tensors computed once
    through the door, so timing the criterion on this isolates the door's overhead from the
    criterion's work (which depends on the posterior: strongly correlated pairs take Genz's
    quadrature).
    """

    batch_shape = torch.Size(())

    def __init__(self, model, cand: torch.Tensor, ref: torch.Tensor) -> None:
        from torchsym.models import as_latent_posterior

        post = as_latent_posterior(model)
        self.cand, self.ref = cand, ref
        self.m = {id(cand): post.marginals(cand), id(ref): post.marginals(ref)}
        self.cov = post.cross_covariance(cand, ref)
        self.dim = cand.shape[-1]

    def marginals(self, X: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.m[id(X)]

    def cross_covariance(self, X1: torch.Tensor, X2: torch.Tensor) -> torch.Tensor:
        start = (X1.data_ptr() - self.cand.data_ptr()) // (X1.stride(-2) * X1.element_size())
        return self.cov[start : start + X1.shape[-2]]


def _door(name: str, model, cand, ref, row, note: str = "", **kw) -> torch.Tensor:
    """Time the criterion through the door and on the same numbers held in memory."""
    with torch.no_grad():
        acq = GlobalEntropyReduction(model, ref, **kw)
        scores = acq(cand)
        seconds = best_of(lambda: acq(cand), 3, warmup=False)
        held = GlobalEntropyReduction(_SameNumbers(acq.model, cand, ref), ref)
        same = best_of(lambda: held(cand), 3, warmup=False)
    row(name, seconds, f"door overhead {seconds / same:4.2f}x  {note}")
    return scores


class _ExactGP(gpytorch.models.ExactGP):
    def __init__(self, X: torch.Tensor, y: torch.Tensor) -> None:
        super().__init__(X, y, gpytorch.likelihoods.GaussianLikelihood())
        self.mean_module = gpytorch.means.ConstantMean()
        self.covar_module = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel())

    def forward(self, x: torch.Tensor) -> gpytorch.distributions.MultivariateNormal:
        return gpytorch.distributions.MultivariateNormal(self.mean_module(x), self.covar_module(x))


def _exact_gp(X: torch.Tensor, y: torch.Tensor) -> _ExactGP:
    """A regression GP on the labels as +-1 (scored as a probit latent only with link=)."""
    return _ExactGP(X, 2 * y - 1).to(X.dtype).eval()


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--N", type=int, default=2000)
    p.add_argument("--K", type=int, default=1000)
    p.add_argument("--n", type=int, default=20)
    p.add_argument("--eer-candidates", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--json", default=None, help="also write the rows to this JSON file")
    a = p.parse_args()
    fmap = feature_map("binary")
    pool = situations(sample_scenes("on", a.n + a.N + a.K, seed=a.seed))
    X = fmap(pool)
    y = torch.tensor([holds("on", s.scene, *s.args) for s in pool[: a.n]], dtype=X.dtype)
    train, cand, ref = X[: a.n], X[a.n : a.n + a.N], X[a.n + a.N :]
    clf = GPSymbolClassifier().fit(train, y)
    print(
        f"on: n = {a.n} labels ({int(y.sum())} positive), N = {a.N} candidates, "
        f"K = {a.K} references, d = {X.shape[-1]}, threads = {torch.get_num_threads()}"
    )
    users_gp = _users_gp(train, y)
    rows: list[tuple[str, float, str]] = []

    def row(name: str, seconds: float, note: str = "") -> None:
        rows.append((name, seconds, note))
        base = rows[0][1]
        print(f"{name:38s} {seconds:8.3f} s/query  {seconds / base:6.2f}x  {note}", flush=True)

    want = _door("torchsym GPSymbolClassifier", clf, cand, ref, row)
    same = _door("gpytorch (same posterior: clf.gp)", clf.gp, cand, ref, row)
    row_note = f"max |diff| to torchsym {float((same - want).abs().max()):.1e}"
    print(f"  {row_note}")
    _door("gpytorch (user's ApproximateGP)", users_gp, cand, ref, row)
    _door("gpytorch ExactGP (link='probit')", _exact_gp(train, y), cand, ref, row, link="probit")
    try:
        from sklearn.gaussian_process import GaussianProcessClassifier
    except ImportError:
        print("sklearn: not installed (pip install torchsym[sklearn])")
    else:
        gpc = GaussianProcessClassifier(random_state=0).fit(train.numpy(), y.numpy())
        _door("sklearn GaussianProcessClassifier", gpc, cand, ref, row, "logistic")
    _botorch_row(clf, cand, ref, want, row)
    _skactiveml_rows(train, y, cand, ref, want, a.eer_candidates, row)
    if a.json:
        out = [{"door": n, "seconds": s, "ratio": s / rows[0][1], "note": t} for n, s, t in rows]
        Path(a.json).write_text(json.dumps(out, indent=1) + "\n")


def _train_variational(model, X: torch.Tensor, y: torch.Tensor) -> None:
    """100 Adam steps on the ELBO of a BoTorch variational GP (the user's own fit)."""
    mll = gpytorch.mlls.VariationalELBO(model.likelihood, model.model, num_data=len(y))
    opt = torch.optim.Adam(model.parameters(), lr=0.05)
    model.train()
    for _ in range(100):
        opt.zero_grad()
        (-mll(model.model(X), y)).backward()
        opt.step()
    model.eval()


def _botorch_row(clf, cand, ref, want, row) -> None:
    try:
        from botorch.optim import optimize_acqf_discrete

        from torchsym.integrations.botorch import TorchsymModel, qGlobalEntropyReduction
    except ImportError as e:
        print(f"botorch: not available ({e}; pip install torchsym[botorch])")
        return
    import warnings

    from botorch.exceptions import InputDataWarning
    from botorch.models import SingleTaskVariationalGP
    from gpytorch.likelihoods import BernoulliLikelihood

    train = clf.train_X
    with warnings.catch_warnings():  # labels are not standardised outcomes: they are labels
        warnings.simplefilter("ignore", InputDataWarning)
        stvgp = SingleTaskVariationalGP(
            train, clf.train_y[:, None], likelihood=BernoulliLikelihood(), inducing_points=train
        )
    _train_variational(stvgp, train, clf.train_y)
    _door("botorch SingleTaskVariationalGP (as is)", stvgp, cand, ref, row)
    q_stvgp = qGlobalEntropyReduction(stvgp, ref)
    row(
        "  ... through qGlobalEntropyReduction",
        best_of(lambda: optimize_acqf_discrete(q_stvgp, q=1, choices=cand), 3, warmup=False),
        "optimize_acqf_discrete",
    )
    acq = qGlobalEntropyReduction(TorchsymModel(clf), ref)

    def pick() -> torch.Tensor:
        return optimize_acqf_discrete(acq, q=1, choices=cand)[0]

    with torch.no_grad():
        best = pick()
    same = bool((best == cand[int(want.argmax())]).all())
    seconds = best_of(pick, 3, warmup=False)
    row("botorch TorchsymModel(clf), q=1", seconds, f"same pick as torchsym: {same}")


def _skactiveml_rows(train, y, cand, ref, want, eer_candidates, row) -> None:
    try:
        import numpy as np
        from skactiveml.pool import MonteCarloEER

        from torchsym.integrations.skactiveml import GlobalEntropyReduction as SkGlobal
        from torchsym.integrations.skactiveml import GPSymbolSkClassifier
    except ImportError as e:
        print(f"skactiveml: not available ({e}; pip install torchsym[skactiveml])")
        return
    Xall = np.concatenate([train.numpy(), cand.numpy()])
    yall = np.full(len(Xall), np.nan)
    yall[: len(train)] = y.numpy()
    sk_clf = GPSymbolSkClassifier(classes=[0, 1]).fit(Xall, yall)  # the same fit as clf's
    qs = SkGlobal(reference_X=ref.numpy(), random_state=0)
    cand_idx = np.arange(len(train), len(Xall))
    _, u = qs.query(Xall, yall, sk_clf, fit_clf=False, candidates=cand_idx, return_utilities=True)
    diff = float(np.abs(u[0, cand_idx] - want.numpy()).max())
    row(
        "skactiveml GlobalEntropyReduction",
        best_of(
            lambda: qs.query(Xall, yall, sk_clf, fit_clf=False, candidates=cand_idx),
            3,
            warmup=False,
        ),
        f"max |diff| {diff:.1e}",
    )
    eer = MonteCarloEER(method="log_loss", random_state=0)
    few = cand_idx[:eer_candidates]
    # it refits per candidate and label: once
    t = best_of(lambda: eer.query(Xall, yall, sk_clf, candidates=few), 1, warmup=False)
    row(
        "skactiveml MonteCarloEER (log loss)",
        t * len(cand_idx) / len(few),
        f"timed on {len(few)} candidates, scaled to {len(cand_idx)}",
    )


if __name__ == "__main__":
    main()
