"""The factored-frontier step of PRADA on compiled rules (Lang & Toussaint, JAIR 2010).

:func:`applicability` gives, for ``N`` beliefs, the probability that each ground rule is *the*
applicable rule of its action; :func:`frontier_step` the next beliefs after one action per row.
The equations and their approximations are in :mod:`torchsym.relational.prada`.
"""

from __future__ import annotations

import torch

from torchsym.relational.prada.compiled import CompiledRules

__all__ = ["applicability", "exclusive_prod", "frontier_step"]


def exclusive_prod(q: torch.Tensor) -> torch.Tensor:
    """``out[..., k] = prod_{j != k} q[..., j]`` without division (exact with zeros).

    Args:
        q: ``... x K`` factors.

    Returns:
        ``... x K`` products of the other factors.

    Example:
        >>> exclusive_prod(torch.tensor([2.0, 0.0, 3.0]))
        tensor([0., 6., 0.])
    """
    ones = torch.ones_like(q[..., :1])
    left = torch.cat([ones, q[..., :-1]], -1).cumprod(-1)
    right = torch.cat([ones, q.flip(-1)[..., :-1]], -1).cumprod(-1).flip(-1)
    return left * right


def applicability(c: CompiledRules, b: torch.Tensor) -> torch.Tensor:
    """P(ground rule applies) for every action.

    Args:
        c: The compiled rules.
        b: ``N x (A+1)`` beliefs (column 0 the constant 1; ``A >= A0``).

    Returns:
        ``N x G x J x S``: the probability that ground rule ``layout[g, j, s]`` is the one that
        applies when action ``g`` is taken (0 for padding).
    """
    n = b.shape[0]
    base = b[:, : c.n_cols]
    lp = torch.cat([base, 1.0 - base], 1)  # N x 2(A0+1): P(literal) for both signs
    pctx = torch.cat(
        [
            *(lp.index_select(1, cc.reshape(-1)).view(n, *cc.shape).prod(-1) for cc in c.ctx_cols),
            b.new_zeros(n, 1),  # the padding rule never applies
        ],
        1,
    )  # N x (R+1)
    p = pctx.index_select(1, c.layout.reshape(-1)).view(n, *c.layout.shape)
    unique = p * exclusive_prod(1.0 - p)  # the deictic binding is the only one
    cover = unique.sum(-1)  # N x G x J: the rule covers
    return unique * exclusive_prod(1.0 - cover).unsqueeze(-1)


def frontier_step(
    c: CompiledRules, b: torch.Tensor, papply: torch.Tensor, act: torch.Tensor
) -> torch.Tensor:
    """Factored-frontier step: the beliefs after one action per row.

    Args:
        c: The compiled rules.
        b: ``N x (A+1)`` beliefs (column 0 the constant 1).
        papply: ``N x G x J x S`` from :func:`applicability` on ``b``.
        act: ``N`` indices into ``c.actions``.

    Returns:
        ``N x (A+1)`` next beliefs, clipped to ``[0, 1]``.
    """
    n = b.shape[0]
    rows = torch.arange(n, device=b.device)
    pk = papply[rows, act].reshape(n, -1)  # N x K
    rid = c.layout[act].reshape(n, -1)  # N x K
    ptot = pk.sum(1)
    pdef = (1.0 - ptot).clamp_min(0.0)
    sa = c.slot_atom[rid].reshape(n, -1)  # N x K*M
    m = c.slot_atom.shape[1]
    pe = pk.repeat_interleave(m, dim=1)
    cmask = c.slot_cmask[rid].reshape(n, -1)
    cval = c.slot_cval[rid].reshape(n, -1)
    t = c.slot_t[rid].reshape(n, -1)
    s = c.slot_s[rid].reshape(n, -1)
    bs = b.gather(1, sa)
    cond = bs + cmask * (cval - bs)  # belief given the context holds
    x = b * ptot.unsqueeze(1)  # sum_g P(g) c_gi
    x = x.scatter_add(1, sa, pe * cmask * (cval - bs))
    y = x.scatter_add(1, sa, pe * (s - cond * t))  # sum_g P(g) P(i | g)
    resid = torch.minimum((b - x).clamp_min(0.0), pdef.unsqueeze(1))
    out = y + resid
    da = c.def_atom[act]
    out = out.scatter_add(
        1, da, pdef.unsqueeze(1) * c.def_s[act] - resid.gather(1, da) * c.def_t[act]
    )
    out = out.clamp(0.0, 1.0)
    out[:, 0] = 1.0
    return out
