"""Batched optimisers of the planner: many seeds of one problem, each on its own.

The planner (:mod:`kinematics.planning`) optimises ``B`` initial guesses (seeds) of a problem
together, as tensors with the seed dimension first. :func:`lbfgs` is a batched L-BFGS with a
batched backtracking line search, :func:`adam` a batched Adam; in both every seed has its own
step lengths and stopping test and a stopped seed leaves the batch, so a seed's result does not
depend on the others. :func:`run_seeds` runs one of them on the whole batch or seed by seed
(:attr:`~kinematics.planning.PlannerConfig.batched`), :func:`limited_threads` bounds torch's
threads while planning.

Shapes: ``B`` seeds; parameters are lists of tensors ``B x ...``; costs are ``B``.
"""

from __future__ import annotations

import contextlib
import logging
import math
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import torch
from torch import Tensor

if TYPE_CHECKING:
    from kinematics.planning.config import PlannerConfig

__all__ = ["adam", "lbfgs", "limited_threads", "run_seeds"]

logger = logging.getLogger(__name__)


def adam(
    params: list[Tensor],
    cost: Callable[[list[Tensor]], Tensor],
    project: Callable[[list[Tensor]], list[Tensor]],
    config: PlannerConfig,
    iterations: int,
    lr: float,
) -> tuple[list[Tensor], Tensor, int]:
    """Adam on batched parameters with per-seed freezing; keeps each seed's best iterate.

    The step size decays from ``lr`` to ``lr / 10`` (cosine). A seed whose cost has not
    improved by ``config.rel_tol`` for ``config.patience`` iterations is frozen, so each seed's
    result does not depend on the others in the batch.

    Args:
        params: Tensors with the seed dimension ``B`` first.
        cost: Parameters -> total cost per seed, ``B``.
        project: Projection onto the feasible set (joint limits), applied after every step.
        config: Patience and tolerance.
        iterations: Iterations at most.
        lr: Initial step size.

    Returns:
        ``(best parameters, best costs B, iterations run)``.
    """
    b1, b2, eps = 0.9, 0.99, 1e-8
    x = project([p.detach().clone() for p in params])
    m = [torch.zeros_like(p) for p in x]
    v = [torch.zeros_like(p) for p in x]
    n = x[0].shape[0]
    best_x = [p.clone() for p in x]
    best = torch.full((n,), math.inf, dtype=x[0].dtype)
    stall = torch.zeros(n, dtype=torch.long)
    active = torch.ones(n, dtype=torch.bool)
    it = 0
    for it in range(1, iterations + 1):
        xs = [p.requires_grad_(True) for p in x]
        c = cost(xs)
        grads = torch.autograd.grad(c.sum(), xs)
        with torch.no_grad():
            c = c.detach()
            better = c < best * (1.0 - config.rel_tol) - 1e-9
            improved = c < best
            stall = torch.where(better, 0, stall + 1)
            best = torch.where(improved, c, best)
            for bx, p in zip(best_x, x, strict=True):
                mask = improved.view(-1, *([1] * (p.dim() - 1)))
                bx.copy_(torch.where(mask, p.detach(), bx))
            active = active & (stall < config.patience)
            if not bool(active.any()):
                break
            new = []
            for k, (p, g) in enumerate(zip(x, grads, strict=True)):
                g = torch.nan_to_num(g)
                m[k] = b1 * m[k] + (1 - b1) * g
                v[k] = b2 * v[k] + (1 - b2) * g * g
                mh = m[k] / (1 - b1**it)
                vh = v[k] / (1 - b2**it)
                rate = lr * (0.55 + 0.45 * math.cos(math.pi * (it - 1) / iterations))
                step = rate * mh / (vh.sqrt() + eps)
                mask = active.view(-1, *([1] * (p.dim() - 1)))
                new.append(p.detach() - torch.where(mask, step, 0.0))
            x = project(new)
    return best_x, best, it


def _flat(xs: list[Tensor]) -> Tensor:
    return torch.cat([x.reshape(x.shape[0], -1) for x in xs], 1)


def _unflat(x: Tensor, like: list[Tensor]) -> list[Tensor]:
    out, i = [], 0
    for t in like:
        n = t[0].numel()
        out.append(x[:, i : i + n].reshape(x.shape[0], *t.shape[1:]))
        i += n
    return out


_STEPS = (0.5, 0.2, 0.05)
"""Backtracking step lengths of the line search of :func:`lbfgs` (fractions of the
quasi-Newton step, tried after the full step)."""


def lbfgs(
    params: list[Tensor],
    make_cost: Callable[[Tensor], Callable[[list[Tensor]], Tensor]],
    project: Callable[[list[Tensor]], list[Tensor]],
    config: PlannerConfig,
    iterations: int,
    lr: float,
    memory: int = 8,
) -> tuple[list[Tensor], Tensor, int]:
    """Batched L-BFGS with a batched backtracking (Armijo) line search, one problem per seed.

    Every seed has its own curvature history, step length and stopping test: the two-loop
    recursion runs on ``B x n`` tensors with per-seed dot products; the full quasi-Newton step
    of every seed is evaluated in one batch, with its gradient, and the seeds whose full step
    fails the Armijo test evaluate the shorter steps :data:`_STEPS` together in a second batch
    and take the longest that passes (or the best that decreases the cost). The first step
    of a seed, and the step after a failed one, is steepest descent scaled to a largest joint
    change of ``lr``. A seed stops when its cost has improved by less than ``config.rel_tol``
    (relative) for ``config.patience`` iterations or no trial step decreases it; stopped seeds
    leave the batch. So a seed's result does not depend on the other seeds of the batch.

    Args:
        params: Tensors with the seed dimension ``B`` first.
        make_cost: Seed indices ``I`` (long) -> cost of those seeds, parameters with ``len(I)``
            rows -> ``len(I)`` costs.
        project: Projection onto the feasible set (joint limits), after every step.
        config: Patience, tolerance and the largest joint step ``config.max_step``.
        iterations: Iterations at most.
        lr: Largest joint change of the first (steepest-descent) step of a seed, radians.
        memory: Curvature pairs kept.

    Returns:
        ``(parameters, costs B, iterations run)``.
    """
    like = [p.detach() for p in params]
    x = _flat(project([p.clone() for p in like]))
    B, n = x.shape
    dt = x.dtype
    everyone = torch.arange(B)

    def cost_grad(idx: Tensor, xf: Tensor) -> tuple[Tensor, Tensor]:
        """Cost and projected gradient: components pushing against a bound are zeroed."""
        xf = xf.detach().requires_grad_(True)
        c = make_cost(idx)(_unflat(xf, like))
        (g,) = torch.autograd.grad(c.sum(), xf)
        g = torch.nan_to_num(g)
        with torch.no_grad():
            probe = xf - g * (1e-6 / g.abs().amax(-1, keepdim=True).clamp(min=1e-30))
            blocked = _flat(project(_unflat(probe, like))) != probe
        return c.detach(), torch.where(blocked, 0.0, g)

    f, g = cost_grad(everyone, x)
    S = torch.zeros(memory, B, n, dtype=dt)
    Y = torch.zeros(memory, B, n, dtype=dt)
    rho = torch.zeros(memory, B, dtype=dt)  # 0 marks an empty slot
    head = torch.zeros(B, dtype=torch.long)  # next slot per seed
    stall = torch.zeros(B, dtype=torch.long)
    active = torch.ones(B, dtype=torch.bool)
    steps = torch.tensor(_STEPS, dtype=dt)
    K = len(steps)
    it = 0
    while it < iterations:
        idx = torch.nonzero(active).flatten()
        if len(idx) == 0:
            break
        it += 1
        xa, ga, fa = x[idx], g[idx], f[idx]
        Sa, Ya, ra = S[:, idx], Y[:, idx], rho[:, idx]
        rows = torch.arange(len(idx))
        # two-loop recursion, newest pair first (each seed's pairs are a ring of slots)
        q = ga.clone()
        alphas = []
        hd = head[idx]
        for k in range(memory):
            slot = (hd - 1 - k) % memory
            s_k, y_k, r_k = Sa[slot, rows], Ya[slot, rows], ra[slot, rows]
            a_k = r_k * (s_k * q).sum(-1)  # 0 for an empty slot (rho = 0)
            q = q - a_k[:, None] * y_k
            alphas.append((s_k, y_k, r_k, a_k))
        s0, y0, r0, _ = alphas[0]
        has = r0 > 0
        gamma = torch.where(has, (s0 * y0).sum(-1) / (y0 * y0).sum(-1).clamp(min=1e-20), 1.0)
        r = gamma[:, None] * q
        for s_k, y_k, r_k, a_k in reversed(alphas):
            b_k = r_k * (y_k * r).sum(-1)
            r = r + s_k * (a_k - b_k)[:, None]
        d = -r
        gmax = ga.abs().amax(-1, keepdim=True).clamp(min=1e-12)
        sd = -ga * (lr / gmax)
        gd = (ga * d).sum(-1)
        fresh = ~has | (gd >= 0)
        d = torch.where(fresh[:, None], sd, d)
        big = d.abs().amax(-1, keepdim=True)
        d = d * (config.max_step / big.clamp(min=1e-12)).clamp(max=1.0)
        gd = (ga * d).sum(-1)
        # line search: the full step for every active seed (with its gradient), then the
        # shorter trial steps, in one batch, for the seeds whose full step was not good enough
        x1 = _flat(project(_unflat(xa + d, like)))
        f_new, g_new = cost_grad(idx, x1)
        x_new = x1
        moved = f_new <= fa + 1e-4 * gd
        bad = torch.nonzero(~moved).flatten()
        if len(bad):
            nb = len(bad)
            trial = xa[bad][None] + steps[:, None, None] * d[bad][None]  # K x nb x n
            trial = _flat(project(_unflat(trial.reshape(K * nb, n), like)))
            with torch.no_grad():
                ft = make_cost(idx[bad].repeat(K))(_unflat(trial, like)).reshape(K, nb)
            armijo = ft <= fa[bad][None] + 1e-4 * steps[:, None] * gd[bad][None]
            first_ok = torch.where(armijo.any(0), armijo.float().argmax(0), ft.argmin(0))
            f_pick = ft.gather(0, first_ok[None])[0]
            ok_b = f_pick < fa[bad]
            pick = trial.reshape(K, nb, n)[first_ok, torch.arange(nb)]
            x_b = torch.where(ok_b[:, None], pick, xa[bad])
            f_b, g_b = cost_grad(idx[bad], x_b)
            x_new = x_new.clone()
            x_new[bad], f_new[bad], g_new[bad] = x_b, f_b, g_b
            moved = moved.clone()
            moved[bad] = ok_b
        s_vec, y_vec = x_new - xa, g_new - ga
        sy = (s_vec * y_vec).sum(-1)
        upd = moved & (sy > 1e-10)
        slot = hd % memory
        S[slot[upd], idx[upd]] = s_vec[upd]
        Y[slot[upd], idx[upd]] = y_vec[upd]
        rho[slot[upd], idx[upd]] = 1.0 / sy[upd]
        head[idx[upd]] = hd[upd] + 1
        # a failed step clears that seed's history (the next one is steepest descent)
        reset = idx[~moved]
        rho[:, reset] = 0.0
        gain = (fa - f_new) / fa.abs().clamp(min=1e-12)
        st = torch.where(gain < config.rel_tol, stall[idx] + 1, 0)
        st = torch.where(moved, st, st + config.patience)  # no decrease: done
        st = torch.where(f_new < 1e-9, st + config.patience, st)
        stall[idx] = st
        x[idx], f[idx], g[idx] = x_new, f_new, g_new
        active[idx] = st < config.patience
    return [p.detach() for p in _unflat(x, like)], f, it


def run_seeds(
    params: list[Tensor],
    make_cost: Callable[[Tensor], Callable[[list[Tensor]], Tensor]],
    project: Callable[[list[Tensor]], list[Tensor]],
    config: PlannerConfig,
    iterations: int | None = None,
    lr: float | None = None,
) -> tuple[list[Tensor], Tensor]:
    """Optimise all seeds in one batch, or one at a time when ``config.batched`` is false.

    Args:
        params: Tensors with the seed dimension ``B`` first.
        make_cost: Seed indices ``I`` (long) -> cost of those seeds, parameters with ``len(I)``
            rows -> ``len(I)`` costs.
        project: Projection onto the feasible set (joint limits), after every step.
        config: The optimiser (``config.optimizer``), batching, patience and tolerances.
        iterations: Iterations at most (default ``config.iterations``).
        lr: First step size (default ``config.lr``).

    Returns:
        ``(parameters, costs B)``, the seeds in their order.
    """
    iterations = config.iterations if iterations is None else iterations
    lr = config.lr if lr is None else lr
    B = params[0].shape[0]

    def solve(ps: list[Tensor], idx: Tensor) -> tuple[list[Tensor], Tensor, int]:
        if config.optimizer == "adam":
            return adam(ps, make_cost(idx), project, config, iterations, lr)
        return lbfgs(ps, lambda sub: make_cost(idx[sub]), project, config, iterations, lr)

    if config.batched:
        x, c, it = solve(params, torch.arange(B))
        logger.debug("optimised %d seeds in one batch, %d iterations", B, it)
        return x, c
    xs, cs = [], []
    for i in range(B):
        x, c, _ = solve([p[i : i + 1] for p in params], torch.tensor([i]))
        xs.append(x)
        cs.append(c)
    return [torch.cat(parts) for parts in zip(*xs, strict=True)], torch.cat(cs)


@contextlib.contextmanager
def limited_threads(n: int | None) -> Iterator[None]:
    """``torch.set_num_threads(n)`` while the block runs, the old number restored after it.

    Args:
        n: Threads; ``None`` leaves the number as it is.

    Yields:
        Nothing.
    """
    if n is None:
        yield
        return
    old = torch.get_num_threads()
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)
