"""Learn upright(X) with the simulated teacher and the global criterion, then save it.

python examples/learn_a_symbol.py [OUT_DIR]
"""

import sys
from pathlib import Path

import torch

from scenegen.oracles import holds
from scenegen.samplers import sample_scenes
from torchsym import (
    ActiveLearner,
    OracleTeacher,
    Symbol,
    classification_rate,
    feature_map,
    situations,
    symbol_classifier,
)

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)

fmap = feature_map("unary")  # upright is unary: centre, size, tilt of the main axis
bank = situations(sample_scenes("upright", 400, seed=0))  # candidates to ask about
test = situations(sample_scenes("upright", 400, seed=1))  # for measuring, never asked
X_test = fmap(test)
y_test = torch.tensor([holds("upright", s.scene, *s.args) for s in test], dtype=X_test.dtype)

symbol = Symbol("upright", 1, fmap, symbol_classifier("upright"))  # calibrated kernel
learner = ActiveLearner(symbol, "global", bank, OracleTeacher("upright"), candidates=100)
for q in range(1, 11):
    rec = learner.step()
    rate = float(classification_rate(symbol.classifier, X_test, y_test))
    print(f"query {q:2d}: {'yes' if rec.label else 'no '}  test rate {rate:.3f}")

symbol.save(out / "upright.pt")
print(f"saved {out / 'upright.pt'}")
