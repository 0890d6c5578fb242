"""The paper's result figures (section IV.B) as PNG files, drawn with matplotlib's Agg backend.

- ``distance_nu.png``: distance robot–obstacle with ρ1, ρ2, and ν1, ν2 (Figs. 10/14);
- ``centroid_variance.png``: centroid and variance features with their desired values (Figs. 11/15);
- ``paths.png``: camera (end-effector) 3-D path and image-plane corner trajectories (Figs. 12/16);
- ``features.png``: every feature with its desired value, and the feature error;
- ``snapshots.png``: the arm, the obstacle and the target rendered at the interaction's instants (Figs. 9/13,
  :mod:`vsrun.outputs.snapshots`), when the episode's scene is given;
- ``sweep.png`` (:func:`write_sweep_figure`): the jobs of a sweep side by side, drawn once after the sweep
  from their Parquet files: distance, ν2 and feature error of every job.

Lines are decimated to at most :data:`MAX_PLOT_POINTS` points (a 1 kHz episode has far more samples
than a figure has pixels), which keeps a 15 000-step episode to about a second.
"""

from __future__ import annotations

import io
import math
import os
from collections.abc import Callable
from dataclasses import fields
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed, and no GUI toolkit import
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from vsrun.episode.spec import EpisodeSpec  # noqa: E402
from vsrun.episode.timeseries import SceneInfo, Timeseries  # noqa: E402
from vsrun.outputs.io import atomic_write_bytes  # noqa: E402
from vsrun.outputs.snapshots import (  # noqa: E402
    SnapshotSettings,
    render_snapshots,
    snapshot_figure,
    snapshot_instants,
)
from vsrun.outputs.tables import image_points_px, kept_features, step_rows  # noqa: E402

__all__ = ["MAX_PLOT_POINTS", "figure_writers", "write_figures", "write_sweep_figure"]

MAX_PLOT_POINTS = 2000
_DPI = 120


def _save(fig: Figure, path: Path, overwrite: bool) -> Path:
    buf = io.BytesIO()
    # Fixed metadata (no Software/date), so the same episode gives the same bytes.
    fig.savefig(buf, format="png", dpi=_DPI, metadata={"Software": None})
    plt.close(fig)
    return atomic_write_bytes(path, buf.getvalue(), overwrite=overwrite)


def _grid(bottom: float, left: float, top: float, right: float, hspace: float, wspace: float = 0.2) -> dict:
    """Fixed margins (figure fractions) for these known layouts: matplotlib's constrained layout spent
    most of the drawing time measuring every label's extent."""
    return {"bottom": bottom, "left": left, "top": top, "right": right, "hspace": hspace, "wspace": wspace}


def _plot_pairs(ax, t: np.ndarray, names: list[str], values: np.ndarray, desired: np.ndarray,
                title: str) -> None:
    """Each column of ``values`` solid with its desired value dashed in the same colour."""
    for name, v, d in zip(names, values.T, desired.T, strict=True):
        (line,) = ax.plot(t, v, label=name)
        ax.plot(t, d, "--", color=line.get_color(), label=f"{name} desired")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", ncol=2)


def _distance_nu(ts: Timeseries, scene: SceneInfo) -> Figure:
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 5), gridspec_kw=_grid(0.1, 0.11, 0.97, 0.98, 0.08))
    finite = np.isfinite(ts.distance)
    top.plot(ts.t[finite], ts.distance[finite], label="‖D(P, O)‖ min")
    if not np.array_equal(ts.sensed_distance, ts.distance):  # what the controller saw, under a sensor
        top.plot(ts.t[finite], ts.sensed_distance[finite], ":", label="sensed")
    top.axhline(scene.rho1, color="tab:orange", ls="--", label=f"ρ1 = {scene.rho1:g} m")
    top.axhline(scene.rho2, color="tab:red", ls="--", label=f"ρ2 = {scene.rho2:g} m")
    top.set_ylabel("distance [m]")
    top.legend(fontsize="small")
    bottom.plot(ts.t, ts.nu1, label="ν1")
    bottom.plot(ts.t, ts.nu2, "--", label="ν2")
    bottom.set_ylabel("ν")
    bottom.set_xlabel("time [s]")
    bottom.set_ylim(-0.05, 1.05)
    bottom.legend(fontsize="small")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
    return fig


def _centroid_variance(ts: Timeseries, scene: SceneInfo) -> Figure:
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5), gridspec_kw=_grid(0.1, 0.1, 0.95, 0.98, 0.25))
    names, s1, s1_des = kept_features(ts, scene)
    for ax, cols, title in zip(axes, (slice(0, 2), slice(2, None)), ("Centroid", "Variance"), strict=True):
        _plot_pairs(ax, ts.t, names[cols], s1[:, cols], s1_des[:, cols], title)
    axes[1].set_xlabel("time [s]")
    return fig


def _paths(ts: Timeseries, scene: SceneInfo) -> Figure:
    fig = plt.figure(figsize=(11, 4.8))
    fig.subplots_adjust(**_grid(0.11, 0.03, 0.93, 0.98, 0.0, wspace=0.2))
    ax3 = fig.add_subplot(1, 2, 1, projection="3d")
    p = ts.camera_pose[:, :3, 3]
    ax3.plot(p[:, 0], p[:, 1], p[:, 2], label="camera path")
    ax3.scatter(*p[0], marker="o", color="tab:green", label="start")
    ax3.scatter(*p[-1], marker="s", color="tab:red", label="end")
    ax3.set(xlabel="x [m]", ylabel="y [m]", zlabel="z [m]", title="End-effector position")
    ax3.legend(fontsize="small")

    ax2 = fig.add_subplot(1, 2, 2)
    px = image_points_px(ts.image_points, scene)
    for c in range(px.shape[1]):
        (line,) = ax2.plot(px[:, c, 0], px[:, c, 1], label=f"corner {c + 1}")
        ax2.plot(*px[0, c], "o", color=line.get_color())
        ax2.plot(*px[-1, c], "s", color=line.get_color())
    w, h = scene.image_width, scene.image_height
    ax2.plot([0, w, w, 0, 0], [0, 0, h, h, 0], color="0.5", lw=1, label="image border")
    ax2.set(xlim=(-0.05 * w, 1.05 * w), ylim=(1.05 * h, -0.05 * h), aspect="equal",  # v grows downwards
            xlabel="u [px]", ylabel="v [px]", title="Image-plane trajectories (o start, □ end)")
    ax2.legend(fontsize="small")
    return fig


def _features(ts: Timeseries, scene: SceneInfo) -> Figure:
    n = len(scene.feature_names)
    cols = 2
    rows = math.ceil((n + 1) / cols)
    fig, axes = plt.subplots(rows, cols, sharex=True, figsize=(10, 2.2 * rows), squeeze=False,
                             gridspec_kw=_grid(0.5 / rows, 0.07, 1.0 - 0.25 / rows, 0.98, 0.45, wspace=0.2))
    flat = axes.ravel()
    for i in range(n):
        name = scene.feature_names[i]
        _plot_pairs(flat[i], ts.t, [name], ts.s[:, i:i + 1], ts.s_des[:, i:i + 1], name)
    flat[n].plot(ts.t, ts.feature_error, color="k")
    flat[n].set_title("‖s − s*‖")
    flat[n].grid(True, alpha=0.3)
    for i in range(n + 1, flat.size):
        flat[i].set_visible(False)
        flat[i - cols].tick_params(labelbottom=True)  # shared x hides labels above the last row
        flat[i - cols].set_xlabel("time [s]")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    return fig


def _decimated(ts: Timeseries) -> Timeseries:
    stride = max(1, math.ceil(ts.n / MAX_PLOT_POINTS))
    if stride == 1:
        return ts
    rows = step_rows(ts.n, stride)
    return Timeseries(**{f.name: getattr(ts, f.name)[rows] for f in fields(ts) if f.name != "n"}, n=len(rows))


def _snapshots(ts: Timeseries, spec: EpisodeSpec, settings: SnapshotSettings) -> Figure:
    instants = snapshot_instants(ts, spec.metrics.relaxed_nu2, settings)
    return snapshot_figure(ts, instants, render_snapshots(ts, spec.scene, instants, settings.view))


def figure_writers(ts: Timeseries, scene: SceneInfo, outdir: str | os.PathLike[str], *,
                   spec: EpisodeSpec | None = None, snapshots: SnapshotSettings = SnapshotSettings(),
                   overwrite: bool = False) -> dict[str, Callable[[], Path]]:
    """One call per figure, by file name, each drawing and writing its figure into ``outdir`` (created if
    needed) and returning its path: a caller can run them one at a time, so that one that fails (the
    snapshots need an OpenGL platform) costs only its own file.

    The four plots always; ``snapshots.png`` too when the episode's ``spec`` is given (its scene is
    rebuilt and rendered from the full-rate series, so the closest approach is the logged one). A call
    raises EpisodeError when its file exists and ``overwrite`` is False.
    """
    full = ts.trimmed()
    ts = _decimated(full)
    outdir = Path(outdir)
    makers = {"distance_nu.png": _distance_nu, "centroid_variance.png": _centroid_variance,
              "paths.png": _paths, "features.png": _features}

    def call(name: str, make: Callable[[Timeseries, SceneInfo], Figure]) -> Callable[[], Path]:
        return lambda: _save(make(ts, scene), outdir / name, overwrite)

    calls = {name: call(name, make) for name, make in makers.items()}
    if spec is not None:
        calls["snapshots.png"] = lambda: _save(_snapshots(full, spec, snapshots), outdir / "snapshots.png", overwrite)
    return calls


def write_figures(ts: Timeseries, scene: SceneInfo, outdir: str | os.PathLike[str], *,
                  spec: EpisodeSpec | None = None, snapshots: SnapshotSettings = SnapshotSettings(),
                  overwrite: bool = False) -> list[Path]:
    """Write the figures of :func:`figure_writers` into ``outdir``; returns their paths in order.

    Raises:
        EpisodeError: a figure file exists and ``overwrite`` is False.
    """
    calls = figure_writers(ts, scene, outdir, spec=spec, snapshots=snapshots, overwrite=overwrite)
    return [write() for write in calls.values()]


_SWEEP_COLUMNS = ("time_s", "distance_m", "nu2", "feature_error")
_SWEEP_LEGEND_MAX = 16  # more lines than this make a legend no one can read


def write_sweep_figure(runs: list[tuple[str, Path]], path: str | os.PathLike[str], *,
                       overwrite: bool = False) -> Path | None:
    """One figure comparing the jobs of a sweep: distance to the obstacle, ν2 and the feature error
    against time, one line per ``(label, timeseries.parquet)``; jobs without a table are left out.
    Returns ``path``, or None when no job has a table."""
    import pyarrow.parquet as pq

    tables = [(label, pq.read_table(f, columns=list(_SWEEP_COLUMNS))) for label, f in runs if Path(f).is_file()]
    if not tables:
        return None
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7), gridspec_kw=_grid(0.07, 0.1, 0.95, 0.98, 0.1))
    for label, table in tables:
        t, d, nu2, err = (table.column(c).to_numpy() for c in _SWEEP_COLUMNS)
        d = np.where(np.isfinite(d), d, np.nan)  # no obstacle: infinite distance, no line
        rows = step_rows(len(t), max(1, math.ceil(len(t) / MAX_PLOT_POINTS)))
        (line,) = axes[0].plot(t[rows], d[rows], lw=1, label=label)
        axes[1].plot(t[rows], nu2[rows], lw=1, color=line.get_color())
        axes[2].semilogy(t[rows], err[rows], lw=1, color=line.get_color())
    axes[0].set(ylabel="distance [m]", title=f"{len(tables)} jobs of the sweep")
    axes[1].set(ylabel="ν2", ylim=(-0.05, 1.05))
    axes[2].set(ylabel="‖s − s*‖", xlabel="time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    if len(tables) <= _SWEEP_LEGEND_MAX:
        axes[0].legend(fontsize="x-small", ncol=2)
    return _save(fig, Path(path), overwrite)
