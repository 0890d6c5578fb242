"""Figures of the fuzzy planner: membership functions (paper Figs. 5-8) and decision surfaces.

The paper gives its membership functions only as figures; these plots are how a designed or edited rule
set in ``conf/fuzzy/`` is checked against what Fig. 2 asks for (decrease above, increase below, 0 when
the variance has no lever).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no display (CLI and CI)
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from vsrun.planning.fuzzy import FuzzyPlanner, MamdaniEvaluator, fuzzy_planner_from_config  # noqa: E402
from vsrun.planning.rules import INPUT_NAMES, FuzzyVariable  # noqa: E402

__all__ = ["plot_fuzzy"]

_LABELS = {
    "distance": "obstacle distance (m)  [Fig. 5]",
    "side": "angle overhead direction / P→O (deg)  [Fig. 6]",
    "link": "exposed link index",
    "config": "retraction lever along overhead (normalised)  [Fig. 7]",
    "output": "rate of desired variance (× gain, 1/s)  [Fig. 8]",
}
_GRID = 101  # samples per surface axis


def _representative(var: FuzzyVariable, term: str) -> float:
    """A crisp input fully in ``term``: the middle of its core, kept in the universe (integer for link)."""
    lo, hi = var.terms[term].core
    x = float(np.clip(0.5 * (lo + hi), *var.universe))
    return float(round(x)) if var.name == "link" else x


def _plot_variable(var: FuzzyVariable, path: Path) -> Path:
    x = np.linspace(*var.universe, 501)
    fig, ax = plt.subplots(figsize=(6, 2.8), constrained_layout=True)
    for name, mf in var.terms.items():
        ax.plot(x, mf(x), label=name)
    ax.set(xlabel=_LABELS[var.name], ylabel="membership", ylim=(-0.02, 1.05), xlim=var.universe)
    ax.legend(loc="center right", fontsize="small")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _plot_surface(evaluator: MamdaniEvaluator, x_name: str, fixed: str, path: Path) -> Path:
    """Rows: link terms; columns: terms of ``fixed`` (held at their representative value);
    axes: ``x_name`` horizontally, config vertically."""
    rb = evaluator.rule_base
    link, fixed_var, x_var, config = rb.input("link"), rb.input(fixed), rb.input(x_name), rb.input("config")
    xs, cs = np.linspace(*x_var.universe, _GRID), np.linspace(*config.universe, _GRID)
    X, C = np.meshgrid(xs, cs)
    lo, hi = rb.output.universe
    fig, axes = plt.subplots(
        len(link.terms),
        len(fixed_var.terms),
        squeeze=False,
        sharex=True,
        sharey=True,
        figsize=(3.2 * len(fixed_var.terms) + 1, 2.6 * len(link.terms)),
        constrained_layout=True,
    )
    for row, link_term in enumerate(link.terms):
        for col, fixed_term in enumerate(fixed_var.terms):
            point = {
                "link": _representative(link, link_term),
                fixed: _representative(fixed_var, fixed_term),
                x_name: X,
                "config": C,
            }
            grid = np.stack(np.broadcast_arrays(*(point[name] for name in INPUT_NAMES)), axis=-1)
            ax = axes[row, col]
            image = ax.pcolormesh(X, C, evaluator(grid), cmap="RdBu", vmin=lo, vmax=hi, shading="auto")
            ax.set_title(f"link={link_term}, {fixed}={fixed_term}", fontsize="small")
            ax.set_xlabel(x_name if row == len(link.terms) - 1 else "")
            ax.set_ylabel("config" if col == 0 else "")
    fig.colorbar(image, ax=axes, label="output (− retract, + approach)")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_fuzzy(planner_or_cfg: FuzzyPlanner | Mapping, outdir: str | Path) -> list[Path]:
    """Write PNGs of every input's and the output's membership functions and two decision surfaces.

    ``surface_distance_config.png``: output over (distance, config) per link class and side;
    ``surface_side_config.png``: output over (side angle, config) per link class and distance term.
    Returns the written paths.
    """
    planner = (
        planner_or_cfg
        if isinstance(planner_or_cfg, FuzzyPlanner)
        else fuzzy_planner_from_config(planner_or_cfg)
    )
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    rb = planner.rule_base
    paths = [_plot_variable(var, out / f"mf_{var.name}.png") for var in (*rb.inputs, rb.output)]
    paths.append(_plot_surface(planner.evaluator, "distance", "side", out / "surface_distance_config.png"))
    paths.append(_plot_surface(planner.evaluator, "side", "distance", out / "surface_side_config.png"))
    return paths
