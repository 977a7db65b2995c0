"""PRADA's sampler of action sequences, vectorised over the sequences.

``N`` sequences of length ``H`` are sampled together, a Python loop only over the horizon. At
every step each sequence draws its action with probability proportional to
``P(some non-default rule of the action applies)`` under its own belief, floored at
``default_weight`` (so actions that only their default rule covers keep a small chance, and when
nothing applies anywhere the draw is uniform), then takes one factored-frontier step
(:mod:`~torchsym.relational.prada.frontier`). The value of a sequence is
``sum_{t=1..H} discount^t * E[reward(s_t)]``, ``s_t`` the belief after action ``t``.

``benchmarks/prada.py`` holds the same algorithm one sequence at a time in plain Python
(``reference_rollout``), which the tests check this sampler against on the same draws.
"""

from __future__ import annotations

import dataclasses

import torch

from torchsym.errors import InputDataError
from torchsym.relational.atoms import Atom
from torchsym.relational.prada.belief import AtomIndex
from torchsym.relational.prada.compiled import CompiledRules
from torchsym.relational.prada.frontier import applicability, frontier_step
from torchsym.relational.prada.rewards import Reward

__all__ = ["Rollout", "sample_rollout"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class Rollout:
    """All sampled sequences of one planning call.

    Attributes:
        actions: The ground actions (``G``), in the column order of ``choices``.
        choices: ``N x H`` indices into ``actions``.
        values: ``N`` sequence values.
        rewards: ``N x H`` expected rewards after each action (undiscounted).
    """

    actions: tuple[Atom, ...]
    choices: torch.Tensor
    values: torch.Tensor
    rewards: torch.Tensor

    def sequence(self, i: int) -> tuple[Atom, ...]:
        """The ``i``-th sampled action sequence."""
        return tuple(self.actions[int(k)] for k in self.choices[i])


def sample_rollout(
    compiled: CompiledRules,
    index: AtomIndex,
    b0: torch.Tensor,
    reward: Reward,
    *,
    samples: int,
    horizon: int,
    discount: float,
    default_weight: float,
    generator: torch.Generator,
    uniforms: torch.Tensor | None = None,
) -> Rollout:
    """Sample ``N`` action sequences from one belief and evaluate them.

    Args:
        compiled: The compiled rules.
        index: The belief's atoms (``compiled.index``, maybe extended by atoms no rule
            mentions).
        b0: ``A+1`` initial belief (column 0 the constant 1) on the planner's device and dtype.
        reward: Its ``expected`` values the beliefs after each action.
        samples: ``N`` (ignored when ``uniforms`` are given).
        horizon: ``H``.
        discount: The discount factor.
        default_weight: Floor of an action's sampling weight.
        generator: Draws the actions (advanced by the call).
        uniforms: Optional ``N x H`` draws in ``[0, 1)``; action ``t`` of sequence ``n`` is
            then the inverse of the weights' cumulative distribution at ``uniforms[n, t]``
            instead of a ``torch.multinomial`` draw (for testing).

    Returns:
        The sampled sequences, their values and expected rewards.

    Raises:
        InputDataError: If ``uniforms`` is not ``N x H``.
    """
    device, dtype = b0.device, b0.dtype
    n, h = samples, horizon
    if uniforms is not None:
        n = uniforms.shape[0]
        if uniforms.shape != (n, h):
            raise InputDataError(f"PRADA: uniforms must be N x {h}, got {tuple(uniforms.shape)}")
        uniforms = uniforms.to(device=device, dtype=torch.float64)
    b = b0.unsqueeze(0).expand(n, -1).contiguous()
    choices = torch.empty(n, h, dtype=torch.long, device=device)
    rewards = torch.empty(n, h, dtype=dtype, device=device)
    for t in range(h):
        papply = applicability(compiled, b)
        w = papply.sum((-1, -2)).clamp_min(default_weight)  # N x G
        if uniforms is None:
            act = torch.multinomial(w, 1, generator=generator).squeeze(1)
        else:
            cdf = w.double().cumsum(1)
            cdf = cdf / cdf[:, -1:]
            act = torch.searchsorted(cdf, uniforms[:, t : t + 1].contiguous(), right=True)
            act = act.squeeze(1)
            act = act.clamp_max(w.shape[1] - 1)
        choices[:, t] = act
        b = frontier_step(compiled, b, papply, act)
        rewards[:, t] = reward.expected(b[:, 1:], index)
    disc = discount ** torch.arange(1, h + 1, device=device, dtype=dtype)
    return Rollout(
        actions=compiled.actions, choices=choices, values=(rewards * disc).sum(1), rewards=rewards
    )
