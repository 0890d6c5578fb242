"""What a safety campaign leaves behind: the results table merged from its parts, the per-controller
summary with 95 % Wilson intervals, and its figures.

A campaign directory holds ``campaign.yaml``, ``passes.parquet`` (one row per pass) and ``parts/``
(one JSON file per finished pass: a row per controller, written atomically). Everything here is read
from those files, so a directory can be summarised again after an interrupted or resumed run.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from vsrun.errors import EpisodeError
from vsrun.outputs.io import atomic_path

__all__ = ["RATES", "is_campaign_dir", "part_path", "finished_passes", "read_results", "wilson",
           "summary_table", "format_summary", "write_tables", "write_campaign_figures"]

PARTS = "parts"
Z95 = 1.959963984540054  # two-sided 95 % normal quantile

# the rates of the summary, each with its 95 % Wilson interval (defined in _flags)
RATES = ("obstacle_collision", "environment_contact", "rho2_violated", "fov_lost", "converged", "timeout",
         "resumed", "pose_reached")


def is_campaign_dir(root: str | Path) -> bool:
    root = Path(root)
    return (root / "campaign.yaml").is_file() and (root / "passes.parquet").is_file()


def part_path(root: Path, index: int) -> Path:
    return root / PARTS / f"pass_{index:06d}.json"


def finished_passes(root: Path) -> set[int]:
    """Indices of the passes whose part file exists (temporary files of an interrupted write are ignored)."""
    return {int(p.stem.removeprefix("pass_")) for p in (root / PARTS).glob("pass_*.json")}


def read_results(root: str | Path) -> pd.DataFrame:
    """One row per finished pass × controller: the pass parameters, then the outcome columns."""
    root = Path(root)
    passes = pd.read_parquet(root / "passes.parquet")
    rows = []
    for f in sorted((root / PARTS).glob("pass_*.json")):
        rows += json.loads(f.read_text())
    if not rows:
        raise EpisodeError(f"campaign {root}: no finished pass yet (parts/ is empty)")
    outcomes = pd.DataFrame(rows)
    table = passes.merge(outcomes, on="pass", how="inner")
    # the reference first, as the worker ran them: a stable order whatever the worker count
    order = {name: i for i, name in enumerate(dict.fromkeys(outcomes["controller"]))}
    table["_order"] = table["controller"].map(order)
    return table.sort_values(["pass", "_order"], kind="stable").drop(columns="_order").reset_index(drop=True)


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a proportion k/n (NaN for n = 0)."""
    if n == 0:
        return math.nan, math.nan
    p = k / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n))
    # exact ends at k = 0 and k = n (the formula leaves rounding residue of order 1e-18 there)
    return (0.0 if k == 0 else centre - half), (1.0 if k == n else centre + half)


def _flags(rows: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per rate: (event, counted) boolean arrays over the rows."""
    status = rows["status"].to_numpy()
    ran = status != "error"
    get = lambda col: rows[col].fillna(False).astype(bool).to_numpy() if col in rows else np.zeros(len(rows), bool)  # noqa: E731
    env = rows.get("environment_contact", pd.Series([""] * len(rows))).fillna("").astype(str).to_numpy() != ""
    interacted = rows["interaction_start_s"].notna().to_numpy() if "interaction_start_s" in rows else ~ran
    resumed = rows["resume_time_s"].notna().to_numpy() if "resume_time_s" in rows else ~ran
    return {
        "obstacle_collision": (get("obstacle_collision"), ran),
        "environment_contact": (env, ran),
        "rho2_violated": (get("safety_violated"), ran),
        "fov_lost": ((status == "lost_features") | get("features_left_fov"), ran),
        "converged": (status == "converged", ran),
        "timeout": (status == "timeout", ran),
        # of the passes where the task was relaxed, the share where it converged again afterwards
        "resumed": (resumed & interacted, ran & interacted),
        # the camera at the desired pose (modulo the target's symmetry) at the end, by the metric's tolerances
        "pose_reached": (get("pose_reached"), ran),
    }


def _summary_row(rows: pd.DataFrame) -> dict:
    out: dict = {"n": int((rows["status"] != "error").sum()), "errors": int((rows["status"] == "error").sum())}
    for name, (event, counted) in _flags(rows).items():
        k, n = int((event & counted).sum()), int(counted.sum())
        lo, hi = wilson(k, n)
        out[name] = k / n if n else math.nan
        out[f"{name}_lo"], out[f"{name}_hi"] = lo, hi
    d = rows["min_distance_m"].dropna().astype(float) if "min_distance_m" in rows else pd.Series(dtype=float)
    r = rows["resume_time_s"].dropna().astype(float) if "resume_time_s" in rows else pd.Series(dtype=float)
    out["min_distance_median_m"] = float(d.median()) if len(d) else math.nan
    out["min_distance_p5_m"] = float(d.quantile(0.05)) if len(d) else math.nan
    out["resume_time_median_s"] = float(r.median()) if len(r) else math.nan
    # the final pose error, median over the episodes that report it
    for key, col in (("pose_error_median_m", "pose_error_m"), ("pose_error_median_deg", "pose_error_deg")):
        v = rows[col].dropna().astype(float) if col in rows else pd.Series(dtype=float)
        out[key] = float(v.median()) if len(v) else math.nan
    return out


def summary_table(results: pd.DataFrame) -> pd.DataFrame:
    """Per controller, over all passes and over the avoidable ones: the rates with their intervals."""
    rows = []
    unavoidable = results.drop_duplicates("pass")["label"].eq("unavoidable").sum()
    for controller in dict.fromkeys(results["controller"]):
        mine = results[results["controller"] == controller]
        for subset, part in (("all", mine), ("avoidable", mine[mine["label"] == "avoidable"])):
            sensing = mine["sensing"].iloc[0] if "sensing" in mine and mine["sensing"].notna().any() else "oracle"
            rows.append({"controller": controller.partition("@")[0], "sensing": sensing, "passes": subset,
                         "unavoidable": int(unavoidable), **_summary_row(part)})
    return pd.DataFrame(rows)


def format_summary(summary: pd.DataFrame) -> str:
    """The summary as a fixed-width text table: rates in % with their 95 % intervals."""
    def rate(r, name):
        if not np.isfinite(r[name]):
            return "-"
        return f"{100 * r[name]:.1f} [{100 * r[name + '_lo']:.1f}, {100 * r[name + '_hi']:.1f}]"

    shown = pd.DataFrame({
        "controller": summary["controller"], "sensing": summary["sensing"], "passes": summary["passes"],
        "n": summary["n"],
        "unavoid.": summary["unavoidable"], "errors": summary["errors"],
        **{name.replace("_", " "): [rate(r, name) for _, r in summary.iterrows()] for name in RATES},
        "min d med": summary["min_distance_median_m"].map(lambda x: f"{x:.3f}"),
        "min d p5": summary["min_distance_p5_m"].map(lambda x: f"{x:.3f}"),
        "resume med": summary["resume_time_median_s"].map(lambda x: "-" if not np.isfinite(x) else f"{x:.2f}"),
        "pose err med": [_pose(r) for _, r in summary.iterrows()],
    })
    return ("rates in % of the episodes with their 95 % Wilson intervals; min distance in m, resume time in s, "
            "final pose error in mm / deg\n"
            + shown.to_string(index=False))


def _pose(r) -> str:
    m, deg = r.get("pose_error_median_m", math.nan), r.get("pose_error_median_deg", math.nan)
    return "-" if not (np.isfinite(m) and np.isfinite(deg)) else f"{1e3 * m:.1f} / {deg:.2f}"


def _write_frame(table: pd.DataFrame, path: Path) -> None:
    with atomic_path(path, overwrite=True) as tmp:
        if path.suffix == ".csv":
            table.to_csv(tmp, index=False)
        else:
            table.to_parquet(tmp, index=False)


def write_tables(root: str | Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """results.parquet, results.csv and summary.csv of the finished passes (rewritten from the parts)."""
    root = Path(root)
    results = read_results(root)
    summary = summary_table(results)
    _write_frame(results, root / "results.parquet")
    _write_frame(results, root / "results.csv")
    _write_frame(summary, root / "summary.csv")
    return results, summary


def write_campaign_figures(results: pd.DataFrame, summary: pd.DataFrame, rho2: float, out: Path) -> list[Path]:
    """min distance vs speed per controller, rates with intervals, ρ2 violations per threatened link."""
    import matplotlib.pyplot as plt

    from vsrun.outputs.figures import _save

    controllers = list(dict.fromkeys(results["controller"]))
    ran = results[results["status"] != "error"]
    paths = []

    cols = min(3, len(controllers))
    grid_rows = -(-len(controllers) // cols)
    fig, axes = plt.subplots(grid_rows, cols, figsize=(3.6 * cols, 3.0 * grid_rows), sharey=True, sharex=True,
                             layout="constrained", squeeze=False)
    for ax in axes.flat[len(controllers):]:
        ax.set_visible(False)
    for ax, c in zip(axes.flat, controllers, strict=False):
        mine = ran[ran["controller"] == c]
        for label, marker in (("avoidable", "o"), ("unavoidable", "x"), ("unknown", "s")):
            part = mine[mine["label"] == label]
            if len(part):
                ax.scatter(part["o1_speed_mps"], part["min_distance_m"], s=10, marker=marker, label=label)
        ax.axhline(rho2, color="tab:red", ls="--", label=f"ρ2 = {rho2:g} m")
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_title(c)
        ax.grid(True, alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("obstacle speed [m/s]")
    for ax in axes[:, 0]:
        ax.set_ylabel("min distance [m]")
    axes[0, 0].legend(fontsize="small")
    paths.append(_save(fig, out / "min_distance_vs_speed.png", True))

    every = summary[summary["passes"] == "all"]
    fig, ax = plt.subplots(figsize=(10, 3.8), layout="constrained")
    width = 0.8 / max(len(every), 1)
    x = np.arange(len(RATES))
    for i, (_, r) in enumerate(every.iterrows()):
        p = np.array([r[k] for k in RATES])
        err = np.array([p - [r[k + "_lo"] for k in RATES], [r[k + "_hi"] for k in RATES] - p]).clip(min=0.0)
        ax.bar(x + i * width, 100 * p, width, yerr=100 * np.nan_to_num(err), capsize=2, label=r["controller"])
    ax.set_xticks(x + 0.4 - width / 2, [k.replace("_", "\n", 1) for k in RATES])
    ax.set_ylabel("% of passes (95 % Wilson interval)")
    ax.set_ylim(0, 119)
    ax.legend(fontsize="small", ncol=len(every), loc="upper center")
    ax.grid(True, axis="y", alpha=0.3)
    paths.append(_save(fig, out / "rates.png", True))

    links = list(ran.sort_values("o1_link")["o1_capsule"].dropna().unique())  # in chain order
    fig, ax = plt.subplots(figsize=(8, 3.6), layout="constrained")
    width = 0.8 / max(len(controllers), 1)
    for i, c in enumerate(controllers):
        mine = ran[ran["controller"] == c]
        counts = [int(mine[(mine["o1_capsule"] == link)]["safety_violated"].fillna(False).astype(bool).sum())
                  for link in links]
        ax.bar(np.arange(len(links)) + i * width, counts, width, label=c)
    ax.set_xticks(np.arange(len(links)) + 0.4 - width / 2, links)
    ax.set_ylabel("ρ2 violations")
    ax.yaxis.get_major_locator().set_params(integer=True)
    ax.set_xlabel("threatened capsule (first obstacle)")
    ax.legend(fontsize="small", ncol=len(controllers))
    ax.grid(True, axis="y", alpha=0.3)
    paths.append(_save(fig, out / "violations_per_link.png", True))
    return paths
