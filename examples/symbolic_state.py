"""The symbolic state of a scene by learned symbols, next to the oracles' state.

python examples/symbolic_state.py [OUT_DIR]
"""

import sys
from pathlib import Path

from scenegen.samplers import sample_scenes
from torchsym import (
    ActiveLearner,
    OracleTeacher,
    Symbol,
    feature_map,
    oracle_state,
    situations,
    symbol_classifier,
    symbolic_state,
)

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)

symbols = []
for name, fmap_name in [("upright", "unary"), ("on", "binary")]:
    fmap = feature_map(fmap_name)
    bank = situations(sample_scenes(name, 300, seed=0))
    sym = Symbol(name, fmap.arity, fmap, symbol_classifier(name))
    ActiveLearner(sym, "local", bank, OracleTeacher(name), candidates=100).run(12)
    if name == "upright":  # upright applies to objects with a main axis
        sym.domain = lambda scene, args: scene[args[0]].main_axis() is not None
    symbols.append(sym)
    sym.save(out / f"{name}.pt")

scene = next(sample_scenes("on", 1, seed=42))
print("objects:", scene.names)
print("learned:", sorted(symbolic_state(scene, symbols)))
print("oracles:", sorted(oracle_state(scene, ["upright", "on"])))
