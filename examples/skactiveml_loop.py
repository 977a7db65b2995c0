"""scikit-activeml's pool loop on the symbol ``on``, with torchsym's global criterion in it.

    python examples/skactiveml_loop.py [OUT_DIR]

The loop is scikit-activeml's own (``y = np.full(n, MISSING_LABEL)``, ``qs.query(X, y, clf)``,
``y[idx] = y_true[idx]``); torchsym gives the classifier (``GPSymbolSkClassifier``, with the
symbol's calibrated kernel) and the query strategy ``GlobalEntropyReduction``. Beside it run
scikit-activeml's ``UncertaintySampling`` (entropy) and ``MonteCarloEER`` (expected error
reduction, Roy and McCallum 2001) with the same classifier, from the same first label.
Expected error reduction refits the classifier for every candidate and label (2 fits per
candidate and query), so it scores a random subsample of 8 unlabelled candidates per query
(all 300 would take about 40 times as long); the other two score the whole pool. The seconds
per query include the fit of the classifier that each ``query`` does.
Writes ``OUT_DIR/skactiveml_loop.png`` (test accuracy after each query) and prints a table.
"""

import sys
import time
from pathlib import Path

import numpy as np
import torch
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from skactiveml.pool import MonteCarloEER, UncertaintySampling
from skactiveml.utils import MISSING_LABEL
from sklearn.base import clone

from torchsym.integrations.skactiveml import GlobalEntropyReduction, GPSymbolSkClassifier
from torchsym.symbols.data import symbol_data
from torchsym.symbols.registry import symbol_spec

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)
torch.set_num_threads(1)

QUERIES = 15
EER_CANDIDATES = 8

# a pool of 300 situations of on(X, Y) and 500 test situations, labelled by the oracle
data = symbol_data("on", bank=300, test=500, seed=0)
X, y_true = data.X_bank.numpy(), data.y_bank.numpy().astype(int)
X_test, y_test = data.X_test.numpy(), data.y_test.numpy().astype(int)
hp = symbol_spec("on").hyperparameters
clf = GPSymbolSkClassifier(
    classes=[0, 1], lengthscale=list(hp.lengthscale), outputscale=hp.outputscale, random_state=0
)
first = int(np.flatnonzero(y_true == 1)[0])  # the teacher starts with one positive example

strategies = {
    "global (torchsym)": GlobalEntropyReduction(random_state=0),
    "uncertainty (entropy)": UncertaintySampling(method="entropy", random_state=0),
    f"EER ({EER_CANDIDATES} candidates)": MonteCarloEER(random_state=0),
}
curves, seconds = {}, {}
for name, qs in strategies.items():
    rng = np.random.default_rng(0)
    y = np.full(len(X), MISSING_LABEL)
    y[first] = y_true[first]
    acc, spent = [clone(clf).fit(X, y).score(X_test, y_test)], 0.0
    for _ in range(QUERIES):
        kwargs = {}
        if name.startswith("EER"):
            unlabelled = np.flatnonzero(np.isnan(y))
            kwargs["candidates"] = rng.choice(unlabelled, EER_CANDIDATES, replace=False)
        t0 = time.perf_counter()
        idx = qs.query(X, y, clf, **kwargs)  # fits a clone of clf on (X, y), then scores
        spent += time.perf_counter() - t0
        y[idx] = y_true[idx]  # the oracle answers
        acc.append(clone(clf).fit(X, y).score(X_test, y_test))
    curves[name], seconds[name] = acc, spent / QUERIES

print(f"on: {len(X)} pool situations ({y_true.mean():.0%} positive), {len(X_test)} test")
print(f"{'strategy':<24} {'acc@0':>6} {'acc@5':>6} {'acc@10':>6} {'acc@15':>6} {'s/query':>8}")
for name, acc in curves.items():
    row = " ".join(f"{acc[q]:6.3f}" for q in (0, 5, 10, 15))
    print(f"{name:<24} {row} {seconds[name]:8.3f}")

fig = Figure(figsize=(5.5, 3.6))
FigureCanvasAgg(fig)
ax = fig.subplots()
for (name, acc), style in zip(curves.items(), ["-", "--", ":"], strict=True):
    ax.plot(range(len(acc)), acc, style, label=name)
ax.set_title("on: scikit-activeml pool loop, GPSymbolSkClassifier")
ax.set_xlabel("queries")
ax.set_ylabel("test accuracy")
ax.grid(alpha=0.3)
ax.legend()
fig.tight_layout()
fig.savefig(out / "skactiveml_loop.png")
print(f"wrote {out / 'skactiveml_loop.png'}")
