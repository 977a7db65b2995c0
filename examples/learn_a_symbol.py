"""Learn upright(X) with the simulated teacher and the global criterion, then save it.

python examples/learn_a_symbol.py [OUT_DIR]
"""

import sys
from pathlib import Path

from scenegen.samplers import sample_scenes
from torchsym.active import (
    Learner,
    OracleTeacher,
    SituationBank,
    classification_rate,
    first_positive,
)
from torchsym.symbols import labelled, situations, symbol_spec

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)

symbol = symbol_spec("upright").symbol()  # unary features, calibrated kernel, unfitted
pool = situations(sample_scenes("upright", 400, seed=0))  # candidates to ask about
X_test, y_test = labelled("upright", 400, seed=1)  # for measuring, never asked

teacher = OracleTeacher("upright")
bank = SituationBank(symbol.features(pool), pool, candidates=100)
learner = Learner(symbol, "global", bank, seed=0)
first_positive(learner, teacher)  # the paper's learner starts from one situation that holds
for q in range(1, 11):
    rec = learner.step(teacher)  # ask, the teacher labels, tell
    rate = float(classification_rate(symbol.classifier, X_test, y_test))
    print(f"query {q:2d}: {'yes' if rec.label else 'no '}  test rate {rate:.3f}")

symbol.save(out / "upright.pt")
print(f"saved {out / 'upright.pt'}")
