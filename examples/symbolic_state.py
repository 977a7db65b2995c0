"""The symbolic state of a scene by learned symbols, next to the oracles' state.

python examples/symbolic_state.py [OUT_DIR]
"""

import sys
from pathlib import Path

from scenegen.samplers import sample_scenes
from torchsym.active import Learner, OracleTeacher, SituationBank, first_positive
from torchsym.symbols import situations, symbol_spec, symbolic_state

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)

symbols = []
for name in ("upright", "on"):
    sym = symbol_spec(name).symbol()  # upright's spec applies it to objects with a main axis
    pool = situations(sample_scenes(name, 300, seed=0))
    teacher = OracleTeacher(name)
    learner = Learner(sym, "local", SituationBank(sym.features(pool), pool, candidates=100))
    first_positive(learner, teacher)
    learner.run(teacher, 12)
    symbols.append(sym)
    sym.save(out / f"{name}.pt")

scene = next(sample_scenes("on", 1, seed=42))
print("objects:", scene.names)
print("learned:", sorted(symbolic_state(scene, symbols)))  # learned symbols decide
print("oracles:", sorted(symbolic_state(scene, ["upright", "on"])))  # names: the oracles
