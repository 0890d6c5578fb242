"""Cost of the barrier QP per control step: daqp's own solve+setup time and the wall time of the Python
call, with the QP's size (variables, inequality rows in use), over case 1 / case 2 and a few random passes.

    MUJOCO_GL=egl .venv/bin/python experiments/qp_cost.py [n_passes]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

import vsrun
from vsrun.control.solvers.qp import DenseQP

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from passes import draw_passes, run_pass  # noqa: E402

samples: list[tuple[float, float, int]] = []  # (daqp s, wall s, rows)
_solve = DenseQP.solve


def timed(self: DenseQP, rows: int) -> bool:
    t0 = time.perf_counter()
    ok = _solve(self, rows)
    samples.append((self.solve_seconds, time.perf_counter() - t0, rows))
    return ok


DenseQP.solve = timed


def report(label: str) -> None:
    a = np.array(samples)
    print(f"{label}: {len(a)} solves, inequality rows max {int(a[:, 2].max())}, "
          f"median rows {np.median(a[:, 2]):.0f}; daqp median {1e6 * np.median(a[:, 0]):.1f} us "
          f"(p99 {1e6 * np.percentile(a[:, 0], 99):.1f}); python call median {1e6 * np.median(a[:, 1]):.1f} us "
          f"(p99 {1e6 * np.percentile(a[:, 1], 99):.1f})")
    samples.clear()


if __name__ == "__main__":
    for case in ("case1", "case2"):
        vsrun.run_episode(vsrun.compose_spec(case, ["controller=qp"]))
        report(f"{case} qp (8 variables: 7 joint rates + FOV slack)")
    base = vsrun.compose_spec("case1", [])
    params = vsrun.compose_spec("case1", ["controller=qp"]).controller
    for p in draw_passes(base, int(sys.argv[1]) if len(sys.argv) > 1 else 4):
        run_pass(base, p, params)
    report("random passes qp")
