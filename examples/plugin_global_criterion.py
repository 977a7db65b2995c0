"""Score a pool with the global criterion on your own GPyTorch classifier (the plug-in use).

    python examples/plugin_global_criterion.py [OUT_DIR]

Any GPyTorch model in eval mode works: ``global_entropy_reduction`` wraps it
(``torchsym.models.GPyTorchPosterior``) to read the posterior of candidates and references from
``model(X)``, through lazy covariances. The link of its labels lives in the likelihood, which a
GPyTorch model does not hold: say it (``link="probit"`` for a ``BernoulliLikelihood``,
``"logistic"`` for a sigmoid one), or keep the likelihood on the model (``model.likelihood``).
The same scores come from scikit-learn's ``GaussianProcessClassifier`` (logistic, Laplace). To
check a model of your own against the contract torchsym relies on, subclass
``torchsym.testing.LatentPosteriorTestCase`` in your tests.
"""

import sys
from pathlib import Path

import gpytorch
import torch

from torchsym.acquisition import global_entropy_reduction, local_entropy
from torchsym.models import GPyTorchPosterior

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)
torch.manual_seed(0)


class MyGP(gpytorch.models.ApproximateGP):
    def __init__(self, Z):
        dist = gpytorch.variational.CholeskyVariationalDistribution(Z.shape[0])
        strategy = gpytorch.variational.VariationalStrategy(self, Z, dist)
        super().__init__(strategy)
        self.mean = gpytorch.means.ZeroMean()
        self.cov = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel())

    def forward(self, x):
        return gpytorch.distributions.MultivariateNormal(self.mean(x), self.cov(x))


# a 2-D toy problem: the label is whether the point lies in the unit disc
X = torch.rand(12, 2, dtype=torch.float64) * 4 - 2
y = (X.norm(dim=-1) < 1).double()
model, lik = MyGP(X).double(), gpytorch.likelihoods.BernoulliLikelihood()
mll = gpytorch.mlls.VariationalELBO(lik, model, num_data=len(y))
opt = torch.optim.Adam(model.parameters(), lr=0.05)
model.train()
for _ in range(200):
    opt.zero_grad()
    (-mll(model(X), y)).backward()
    opt.step()
model.eval()

pool = torch.rand(500, 2, dtype=torch.float64) * 4 - 2  # N candidates
ref = torch.rand(300, 2, dtype=torch.float64) * 4 - 2  # K references
with torch.no_grad():
    g = global_entropy_reduction(model, pool, ref, link="probit")  # N scores, closed form
    h = local_entropy(model, pool, link="probit")
best = int(g.argmax())
print(f"best candidate {pool[best].tolist()}: global {g[best]:.4f}, local {h[best]:.4f}")
try:  # the same question to scikit-learn's GP classifier (the sklearn extra)
    from sklearn.gaussian_process import GaussianProcessClassifier
except ImportError:
    print("scikit-learn not installed: pip install 'torchsym[sklearn]' for its GP classifier")
else:
    gpc = GaussianProcessClassifier(random_state=0).fit(X.numpy(), y.numpy())
    g_sk = global_entropy_reduction(gpc, pool, ref)  # logistic: the probit approximation
    top = int(g_sk.argmax())
    print(f"scikit-learn's GaussianProcessClassifier picks {pool[top].tolist()}")
# the same posterior, jointly at all N candidates: factorised only to draw the samples
draws = GPyTorchPosterior(model).posterior(pool).sample(torch.Size([3]))  # 3 x N
print(f"3 draws of f at the {len(pool)} candidates: shape {tuple(draws.shape)}")
torch.save({"pool": pool, "global": g, "local": h, "draws": draws}, out / "scores.pt")
