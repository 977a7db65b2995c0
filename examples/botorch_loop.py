"""A BoTorch active-learning loop that picks its queries with torchsym's global criterion.

    python examples/botorch_loop.py [OUT_DIR]

BoTorch's ``optimize_acqf_discrete`` chooses from a pool of candidates; the acquisition function
is ``torchsym.integrations.botorch.qGlobalEntropyReduction``, the expected reduction of the
predictive entropy over reference points, exact for GP classifiers (``pip install
torchsym[botorch]``). Two loops:

(a) one of our symbols, ``close``: our GP classifier (calibrated kernel) as a BoTorch model
    through ``TorchsymModel``, one query per round, the oracle answering;
(b) a toy problem of your own (is a point above the parabola ``x1 = x0^2 - 1``?) with BoTorch's
    ``SingleTaskVariationalGP`` and a Bernoulli likelihood, two queries per round: BoTorch's
    sequential greedy sets the first pick pending (``X_pending``) while it scores the second.

Prints the test classification rate after each query and writes ``botorch_loop.png`` (the two
curves) to OUT_DIR (default ``out/``). About 30 s on one core.
"""

import sys
from pathlib import Path

import botorch
import matplotlib
import torch
from botorch.models import SingleTaskVariationalGP
from botorch.optim import optimize_acqf_discrete
from gpytorch.likelihoods import BernoulliLikelihood
from gpytorch.mlls import VariationalELBO

from torchsym.integrations.botorch import TorchsymModel, qGlobalEntropyReduction
from torchsym.symbols import symbol_spec
from torchsym.symbols.data import symbol_data

matplotlib.use("Agg")
import matplotlib.pyplot as plt

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)
torch.manual_seed(0)

# --------------------------------------------------------------------------- (a) our symbol
data = symbol_data("close", bank=150, test=200, seed=0)  # features and oracle labels
X_pool, y_pool = data.X_bank, data.y_bank  # N x d, N
first = [int(y_pool.argmax()), int(y_pool.argmin())]  # one yes and one no to start from
labelled = list(first)
rates_a = []
for _ in range(12):
    clf = symbol_spec("close").classifier().fit(X_pool[labelled], y_pool[labelled])
    rates_a.append(float((clf.predict(data.X_test) == data.y_test.bool()).double().mean()))
    free = [i for i in range(len(X_pool)) if i not in labelled]
    acq = qGlobalEntropyReduction(TorchsymModel(clf), X_ref=X_pool)  # K = the whole bank
    x, value = optimize_acqf_discrete(acq, q=1, choices=X_pool[free])
    labelled.append(free[int((X_pool[free] == x).all(-1).nonzero()[0])])  # the oracle answers
print("close (our classifier via TorchsymModel), test rate per query:")
print("  " + " ".join(f"{r:.2f}" for r in rates_a))


# --------------------------------------------------------------------------- (b) a toy problem
def above(X):
    return (X[..., 1] > X[..., 0] ** 2 - 1).double()  # above the parabola x1 = x0^2 - 1


def fit_vgp(X, y, steps=100):
    with botorch.settings.validate_input_scaling(False):  # binary outcomes: not standardised
        model = SingleTaskVariationalGP(X, y[:, None], likelihood=BernoulliLikelihood())
    mll = VariationalELBO(model.likelihood, model.model, num_data=len(y))
    opt = torch.optim.Adam(model.parameters(), lr=0.1)
    model.train()
    for _ in range(steps):
        opt.zero_grad()
        (-mll(model.model(X), y)).backward()
        opt.step()
    return model.eval()


g = torch.Generator().manual_seed(1)
pool = torch.rand(300, 2, generator=g, dtype=torch.float64) * 4 - 2  # N x d
test = torch.rand(500, 2, generator=g, dtype=torch.float64) * 4 - 2
X_train = torch.cat([torch.tensor([[0.0, 0.0]], dtype=torch.float64), pool[:5]])  # 6 to start from
rates_b, queries_b = [], []
for _ in range(7):
    model = fit_vgp(X_train, above(X_train))
    with torch.no_grad():
        p = model.posterior(test).mean.squeeze(-1)  # latent mean: > 0 means "above"
    rates_b.append(float(((p > 0).double() == above(test)).double().mean()))
    queries_b.append(len(X_train) - 6)
    acq = qGlobalEntropyReduction(model, X_ref=pool[::3])  # K = 100 references
    batch, values = optimize_acqf_discrete(acq, q=2, choices=pool, X_avoid=X_train)
    X_train = torch.cat([X_train, batch])
print("parabola (SingleTaskVariationalGP, q = 2 per round), test rate per round:")
print("  " + " ".join(f"{r:.2f}" for r in rates_b))
print(f"  last batch: values {values.tolist()} nats (the second given the first pending)")

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(range(len(rates_a)), rates_a, "o-", label="close: GPSymbolClassifier, q = 1")
ax.plot(queries_b, rates_b, "s-", label="parabola: SingleTaskVariationalGP, q = 2")
ax.set_xlabel("queries")
ax.set_ylabel("test classification rate")
ax.set_ylim(0.4, 1.02)
ax.legend(loc="lower right")
fig.tight_layout()
fig.savefig(out / "botorch_loop.png", dpi=120)
print(f"wrote {out / 'botorch_loop.png'}")
