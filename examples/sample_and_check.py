"""Sample a pool of steady situations for a symbol, check it, save it and draw one scene.

python examples/sample_and_check.py [OUT_DIR]
"""

import sys
from pathlib import Path

from scenegen import load_scenes, save_scenes
from scenegen.oracles import holds
from scenegen.render import render_scene
from scenegen.samplers import sample_scenes
from scenegen.stability import check_steady

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out")
out.mkdir(parents=True, exist_ok=True)

# 200 steady situations for on(X, Y), each carrying its query
pool = list(sample_scenes("on", 200, seed=0))
labels = [holds("on", s, *s.query.args) for s in pool]
print(f"{len(pool)} situations, {sum(labels)} positive ({sum(labels) / len(pool):.0%})")

# every sampled scene passes the analytic steadiness check
assert all(check_steady(s).steady for s in pool)

# JSON lines on disk, read back exactly
save_scenes(out / "on.jsonl", pool)
assert load_scenes(out / "on.jsonl") == pool

# draw the first positive and the first negative situation
for want in (True, False):
    i = labels.index(want)
    path = out / f"on_{str(want).lower()}.png"
    render_scene(pool[i], path, highlight=pool[i].query.args)
    print(f"{pool[i].query.atom()} = {want}: {path}")
