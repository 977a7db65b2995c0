"""A batched learner against single learners, query by query (shared by the active tests)."""

from torch import Tensor

from torchsym.active import Learner


def assert_lockstep(batched: Learner, singles: list[Learner], labels: Tensor, queries: int) -> None:
    """Ask ``queries`` times; run ``r`` of ``batched`` must choose what ``singles[r]`` chooses.

    Args:
        batched: A learner over ``R`` runs.
        singles: ``R`` single learners, run ``r`` seeded as the batch's run ``r``.
        labels: The teacher's answers, one per bank situation (``N``).
        queries: How many questions.
    """
    for _ in range(queries):
        p = batched.ask()
        batched.tell(p, labels[p.index])
        chosen = []
        for s in singles:
            q = s.ask()
            s.tell(q, labels[q.index])
            chosen.append(int(q.index))
        assert p.index.tolist() == chosen
