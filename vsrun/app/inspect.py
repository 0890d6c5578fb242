"""``vsrun inspect``: the desired features, eq. (30)'s interaction matrix and the case-study poses."""

from __future__ import annotations

from typing import Any

import numpy as np

from vsrun.app.config import episode_spec
from vsrun.episode.loop import Episode, camera_view
from vsrun.episode.spec import resolve_model_path

__all__ = ["inspect_preset", "format_inspection"]


def inspect_preset(cfg: Any) -> dict[str, Any]:
    """JSON-ready facts of the configured task at its desired and initial configurations."""
    ep = Episode(episode_spec(cfg))
    try:
        fv = ep.desired
        views = {}
        for key, q in (("des", ep.q_des), ("init", ep.q_init)):
            ep.robot.update(q)
            T = ep.robot.camera_pose()
            xy, Z = camera_view(T, ep.corners, ep.camera)
            views[key] = (T, bool(np.all(Z > 0.0) and ep.camera.in_view(xy)), ep.camera.fov_margin_px(xy))
        model = "free camera (no model file)" if cfg.robot.name == "camera" else str(
            resolve_model_path(cfg.robot.model).resolve())
        return {
            "features": cfg.features.name,
            "names": list(fv.names),
            "kept_names": list(fv.names1),
            "s_des": fv.s.tolist(),
            "L_des": fv.L.tolist(),
            "L_des_condition_number": float(np.linalg.cond(fv.L)),
            "n_joints": int(ep.robot.nq),
            "q_des": ep.q_des.tolist(),
            "q_init": ep.q_init.tolist(),
            "camera_pose_des": views["des"][0].tolist(),
            "camera_pose_init": views["init"][0].tolist(),
            "target_in_view_des": views["des"][1],
            "target_in_view_init": views["init"][1],
            "fov_margin_px_des": views["des"][2],
            "fov_margin_px_init": views["init"][2],
            "depth_des": float(cfg.target.depth_des),
            "model_path": model,
        }
    finally:
        ep.close()


def _matrix(rows: list[list[float]], row_names: list[str]) -> str:
    head = " " * 8 + "".join(f"{c:>9}" for c in ("v_x", "v_y", "v_z", "w_x", "w_y", "w_z"))
    lines = [head] + [f"{name:>8}" + "".join(f"{v:9.4f}" for v in row) for name, row in zip(row_names, rows,
                                                                                          strict=True)]
    return "\n".join(lines)


def format_inspection(info: dict[str, Any]) -> str:
    s = ", ".join(f"{n}={v:.4f}" for n, v in zip(info["names"], info["s_des"], strict=True))
    pose = lambda T: np.array(T)[:3, 3].round(4).tolist()  # noqa: E731
    return "\n".join([
        f"feature set {info['features']} (kept during interaction: {', '.join(info['kept_names'])})",
        f"s_des: {s}",
        "L at the desired pose (eq. 30 for s_prime):",
        _matrix(info["L_des"], info["names"]),
        f"condition number {info['L_des_condition_number']:.2f}",
        f"robot: {info['n_joints']} joints, model {info['model_path']}",
        f"q_des  = {np.round(info['q_des'], 4).tolist()}",
        f"q_init = {np.round(info['q_init'], 4).tolist()}",
        f"camera position des {pose(info['camera_pose_des'])}, init {pose(info['camera_pose_init'])} (world, m)",
        f"target in view: des {info['target_in_view_des']} (margin {info['fov_margin_px_des']:.1f} px), "
        f"init {info['target_in_view_init']} (margin {info['fov_margin_px_init']:.1f} px)",
    ])
