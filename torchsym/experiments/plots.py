"""The experiments' figures, drawn from their CSV files (Agg: no display needed).

:func:`plot_fig2` (experiment 1: rate against queries per symbol, and the std of one learner),
:func:`plot_fig3` (experiment 2: rate, planned-vs-sensed feature error and failed builds) and
:func:`plot_fig5` (experiment 3: discounted cumulative reward per grounding), and
:func:`plot_learn_curve` (one ``torchsym learn`` run: the rate after each answer).
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import numpy as np

__all__ = ["plot_fig2", "plot_fig3", "plot_fig5", "plot_learn_curve"]

STYLES = {"random": ":", "local": "--", "global": "-"}
"""Line style per strategy."""


def plot_fig2(curves: str | Path, path: str | Path, std_panel: bool = True) -> None:
    """Draw Fig. 2 from ``curves.csv``: mean rate per symbol, and the std of one learner.

    Args:
        curves: The CSV written by :func:`run_experiment` (or :func:`run_robot_experiment`).
        path: The PNG to write.
        std_panel: Add the panel of the std of one learner (Fig. 2; Fig. 3 has none).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = Path(curves).read_text(encoding="utf-8").splitlines()[1:]
    table: dict[tuple[str, str], list[tuple[int, float, float]]] = {}
    for line in rows:
        sym, strat, q, mean, std, _ = line.split(",")
        table.setdefault((sym, strat), []).append((int(q), float(mean), float(std)))
    symbols = list(dict.fromkeys(k[0] for k in table))
    panels = len(symbols) + (1 if std_panel else 0)
    fig = Figure(figsize=(4 * panels, 3.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, panels, squeeze=False)[0]
    styles = STYLES
    for ax, sym in zip(axes, symbols, strict=False):
        for (s, strat), pts in table.items():
            if s == sym:
                q, m, _ = zip(*pts, strict=True)
                ax.plot(q, m, styles.get(strat, "-"), label=strat)
        ax.set_title(sym)
        ax.set_xlabel("queries")
        ax.set_ylabel("classification rate")
        ax.legend()
        ax.grid(alpha=0.3)
    if not std_panel:
        fig.tight_layout()
        fig.savefig(path)
        return
    ax = axes[-1]
    for (sym, strat), pts in table.items():
        q, _, sd = zip(*pts, strict=True)
        ax.plot(q, sd, styles.get(strat, "-"), label=f"{sym} {strat}")
    ax.set_title("std of one learner")
    ax.set_xlabel("queries")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)


def plot_fig3(
    curves: str | Path,
    builds: str | Path,
    path: str | Path,
    reference: str | Path | None = None,
) -> None:
    """Draw Fig. 3 of experiment 2: per symbol the rate, the feature error and failed builds.

    Row 1: mean classification rate per strategy against queries, with the noise-free curves
    of experiment 1 (``reference``, thin grey) for the gap. Row 2: mean distance between the
    planned and the sensed features. Row 3: share of queries whose build had a failed
    operation.

    Args:
        curves: ``curves.csv`` of :func:`run_robot_experiment`.
        builds: Its ``builds.csv``.
        path: The PNG to write.
        reference: ``curves.csv`` of experiment 1 (:func:`run_experiment`), optional.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    def table(file: str | Path) -> dict[tuple[str, str], list[tuple[int, float]]]:
        out: dict[tuple[str, str], list[tuple[int, float]]] = {}
        with open(file, encoding="utf-8") as f:
            for r in csv.DictReader(f):
                out.setdefault((r["symbol"], r["strategy"]), []).append(
                    (int(r["query"]), float(r["mean"]))
                )
        return out

    rates = table(curves)
    ref = table(reference) if reference is not None else {}
    per_query: dict[tuple[str, str, int], list[tuple[float, bool]]] = {}
    with open(builds, encoding="utf-8") as f:
        for r in csv.DictReader(f):
            key = (r["symbol"], r["strategy"], int(r["query"]))
            per_query.setdefault(key, []).append(
                (float(r["feature_error"]), int(r["failed_operations"]) > 0)
            )
    symbols = list(dict.fromkeys(k[0] for k in rates))
    fig = Figure(figsize=(4.2 * len(symbols), 8.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, len(symbols), squeeze=False)
    styles = STYLES
    for j, sym in enumerate(symbols):
        top, mid, low = axes[0, j], axes[1, j], axes[2, j]
        for (s, strat), pts in sorted(ref.items()):
            if s == sym:
                q, m = zip(*pts, strict=True)
                top.plot(q, m, styles.get(strat, "-"), color="0.7", lw=1)
        for (s, strat), pts in rates.items():
            if s != sym:
                continue
            q, m = zip(*pts, strict=True)
            line = top.plot(q, m, styles.get(strat, "-"), lw=2, label=f"{strat} (robot)")[0]
            qs = sorted(k[2] for k in per_query if k[0] == sym and k[1] == strat)
            err = [
                sum(e for e, _ in per_query[sym, strat, k]) / len(per_query[sym, strat, k])
                for k in qs
            ]
            bad = [
                sum(b for _, b in per_query[sym, strat, k]) / len(per_query[sym, strat, k])
                for k in qs
            ]
            mid.plot(qs, err, styles.get(strat, "-"), color=line.get_color())
            low.plot(qs, bad, styles.get(strat, "-"), color=line.get_color())
        top.set_title(sym + (" (grey: experiment 1, no robot)" if ref else ""), fontsize=9)
        top.set_ylabel("classification rate")
        top.legend(fontsize=7)
        mid.set_ylabel("planned vs sensed features")
        low.set_ylabel("builds with a failed operation")
        low.set_ylim(-0.05, 1.05)
        low.set_xlabel("queries")
        for ax in (top, mid, low):
            ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)


def plot_fig5(rewards: str | Path, path: str | Path) -> None:
    """Draw Fig. 5 from ``rewards.csv``: mean discounted cumulative reward ± std per setting.

    Args:
        rewards: The CSV written by :func:`run_cleanup_experiment`.
        path: The PNG to write.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    rows = Path(rewards).read_text(encoding="utf-8").splitlines()[1:]
    table: dict[tuple[str, int], list[tuple[int, float, float]]] = {}
    for line in rows:
        g, q, t, mean, std, _ = line.split(",")
        table.setdefault((g, int(q)), []).append((int(t), float(mean), float(std)))
    fig = Figure(figsize=(6.4, 4.2))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    styles = {"optimal": "-", "oracle": "-.", "active": "-", "random": ":"}
    colors = {"optimal": "black", "oracle": "tab:green"}
    shades = {"active": ("tab:blue", "navy"), "random": ("tab:orange", "darkred")}
    qs = sorted({q for (g, q) in table if g in shades})
    for (g, q), pts in table.items():
        t, m, sd = (np.array(v) for v in zip(*pts, strict=True))
        if g in shades:
            lo, hi = shades[g]
            color = lo if len(qs) < 2 or q == qs[0] else hi
            label = f"{g}, {q} queries"
        else:
            color, label = colors.get(g, "grey"), g
        ax.plot(
            t, m, styles.get(g, "--"), color=color, label=label, lw=2 if g == "optimal" else 1.5
        )
        if g != "optimal":
            ax.fill_between(t, m - sd, m + sd, color=color, alpha=0.12, lw=0)
    ax.set_xlabel("actions")
    ax.set_ylabel("discounted cumulative reward")
    ax.set_title("Experiment 3: clean-up with learned symbols")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)


def plot_learn_curve(
    path: str | Path, title: str, rates: Sequence[float], labels: Sequence[bool]
) -> None:
    """The test rate after each query of one run (query 0: the initial example), answers marked.

    Args:
        path: The PNG to write.
        title: The figure's title.
        rates: The test rate after each query, ``queries + 1``.
        labels: The answer of each query (``True``: yes), as many.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=(5.5, 3.4))
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    ax.plot(range(len(rates)), rates, "-", color="0.5", zorder=1)
    for want, marker, colour, name in (
        (True, "o", "tab:green", "yes"),
        (False, "s", "tab:red", "no"),
    ):
        q = [i for i, y in enumerate(labels) if y == want]
        if q:
            ax.plot(q, [rates[i] for i in q], marker, color=colour, label=f"answer {name}")
    ax.set_title(title)
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("queries (0: the initial example)")
    ax.set_ylabel("test classification rate")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    fig.savefig(path)
