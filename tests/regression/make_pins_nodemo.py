"""Write the non-demo session pins with the code before the re-cut (kept for the record).

    git worktree add /tmp/old ee6e3bc && cd /tmp/old && \
        python /path/to/make_pins_nodemo.py /path/to/tests/regression/data
"""

import json
import sys
from pathlib import Path

sys.path.insert(0, ".")  # the old checkout
from torchsym.teaching import TeachingConfig, TeachingSession, open_session, prepare

from scenegen.oracles import ORACLES
from tests.torchsym.test_robot_learning import noisy

out = Path(sys.argv[1])
pins = {}
for robot in (False, True):
    config = TeachingConfig(
        "close",
        queries=3,
        pool=150,
        candidates=20,
        reference=20,
        test=150,
        seed=5,
        demo=False,
        robot=robot,
    )
    path = out / f"session-nodemo-{'robot' if robot else 'bank'}.jsonl"
    path.unlink(missing_ok=True)
    config, prev = open_session(path, config, resume=False)
    kw = {"robot": object(), "builder": noisy} if robot else {}
    s = TeachingSession(prepare(config), config, path, prev, clock=lambda: 0.0, **kw)
    answers = []
    while (q := s.current_question()) is not None:
        a = "yes" if ORACLES["close"](q.situation.scene, *q.situation.args) else "no"
        if q.phase == "initial" and len(answers) == 1:
            a = "skip"
        answers.append(a)
        s.answer(q.id, a)
    s.close()
    pins["session nodemo " + ("robot" if robot else "bank")] = {
        "answers": answers,
        "rates": s.rates,
        "records": path.read_text().splitlines(),
    }
(out / "pins-nodemo.json").write_text(json.dumps(pins, indent=1) + "\n")
print({k: v["answers"] for k, v in pins.items()})
