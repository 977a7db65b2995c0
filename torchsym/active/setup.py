"""What a single learner of one symbol starts from: the bank, the symbol, references, a test set.

:func:`learning_setup` is the setup of ``torchsym learn`` and of a teaching session, so that the
same seed gives the same bank and questions in both.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal

import torch
from torch import Tensor

from torchsym.acquisition import Strategy
from torchsym.errors import InputDataError
from torchsym.models.noise import LabelNoise, check_label_noise
from torchsym.seeds import TEST_SEED_OFFSET
from torchsym.symbols.features import Situation, situations
from torchsym.symbols.registry import symbol_spec
from torchsym.symbols.sampling import sample_stages
from torchsym.symbols.symbol import Symbol

__all__ = ["LearningSetup", "SetupProgress", "SetupStage", "learning_setup"]

SetupStage = Literal["bank", "test"]
"""What :func:`learning_setup` is sampling: the bank or the test set."""

SetupProgress = Callable[[SetupStage, int, int], None]
"""``progress(stage, done, total)``: called once before a stage's first scene (``done = 0``)
and after each of its scenes."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class LearningSetup:
    """What a learner of one symbol starts from (:func:`learning_setup`).

    Attributes:
        symbol: The symbol, with an unfitted classifier (its registry spec's).
        pool: The bank of situations, ``N``.
        reference: Reference situations (``"global"``), or ``None``.
        X_test: Test features, ``T x d``, or ``None`` (no test set).
        y_test: Oracle labels of the test set, ``T``, or ``None``.
    """

    symbol: Symbol
    pool: list[Situation]
    reference: list[Situation] | None
    X_test: Tensor | None
    y_test: Tensor | None


def learning_setup(
    symbol: str,
    pool: int,
    test: int | None,
    strategy: Strategy,
    reference: int,
    seed: int = 0,
    *,
    workers: int = 1,
    progress: SetupProgress | None = None,
    label_noise: LabelNoise = 0.0,
) -> LearningSetup:
    """Seed torch, sample the bank and the test set, and make the symbol and the references.

    ``torch.manual_seed(seed)``, the bank (``seed``), the test set (``seed + TEST_SEED_OFFSET``,
    labelled by the oracle), an unfitted symbol, and for ``"global"`` the first ``reference``
    situations of a seeded permutation of the bank.

    Args:
        symbol: A registered symbol.
        pool: Bank size ``N``.
        test: Test set size ``T``, or ``None`` for no test set (and no oracle).
        strategy: ``"random"``, ``"local"`` or ``"global"`` (only ``"global"`` has references).
        reference: Reference situations for ``"global"``.
        seed: The seed.
        workers: Processes that sample the scenes (``1``: this one); any number gives the same
            setup.
        progress: Told of each sampled scene (:data:`SetupProgress`), or ``None``.
        label_noise: The flip rate the symbol's classifier assumes of the teacher's answers,
            or ``"learn"`` (:mod:`torchsym.models.noise`; default 0: every answer exact).

    Returns:
        The setup.

    Raises:
        UnknownSymbolError: For a symbol that is not registered (or, with a test set, has no
            oracle).
        InputDataError: For a negative ``pool`` or ``test``, ``workers < 1``, or a
            ``label_noise`` that is not a flip rate in ``[0, 0.5)`` or ``"learn"``.
    """
    spec = symbol_spec(symbol)
    label_noise = check_label_noise(label_noise, "learning_setup: label_noise")  # before sampling
    for name, value, least in (("pool", pool, 0), ("test", test or 0, 0), ("workers", workers, 1)):
        if value < least:
            raise InputDataError(f"learning_setup: {name} must be at least {least}, got {value}")
    torch.manual_seed(seed)
    fmap = spec.feature_map()
    stages: list[tuple[SetupStage, int, int]] = [("bank", pool, seed)]
    if test is not None:
        stages.append(("test", test, seed + TEST_SEED_OFFSET))
    scenes = sample_stages(symbol, stages, workers, progress)  # type: ignore[arg-type]
    bank = situations(scenes["bank"])
    X_test = y_test = None
    if test is not None:
        tests = situations(scenes["test"])
        X_test = fmap(tests)
        y_test = torch.tensor([spec.label(s.scene, s.args) for s in tests], dtype=X_test.dtype)
    ref = None
    if strategy == "global":
        g = torch.Generator().manual_seed(seed)
        idx = torch.randperm(len(bank), generator=g)[:reference].tolist()
        ref = [bank[i] for i in idx]
    symbol_ = spec.symbol(label_noise=label_noise) if label_noise else spec.symbol()
    return LearningSetup(symbol=symbol_, pool=bank, reference=ref, X_test=X_test, y_test=y_test)
