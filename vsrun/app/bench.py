"""``vsrun bench``: how fast the experiment runs, measured in this process.

For case 1 and case 2 (headless, ``record=off`` unless the overrides choose a record mode) it reports the
episode wall time, simulated time, real-time factor, control steps per second, the median cost per control
step of every phase of :data:`vsrun.episode.loop.PHASES` (µs, from ``Episode.run(profile=True)``), the
median of the control step proper (kinematics + features + distance + planner + controller: no physics,
no logging) and the ratio of the whole episode to bare MuJoCo stepping (``mj_step(model, data, nstep)``
on the same compiled scene model, the same number of physics steps, timed in the same run).

Everything is a median over ``repeats`` episodes (or over all their control steps) measured here and
now: the machine is shared and noisy, so compare ratios and medians of one run, not absolute times
across runs. ``record=save`` adds the cost of writing the Rerun recording and the Parquet table (into a
temporary directory); ``camera.source=image`` adds the cost of rendering the eye-in-hand image at the
configured size and the camera's rate (``camera=image30``: 30 Hz), and of measuring it. ``sweep=True``
adds the throughput of a 16-episode multirun (``sweep_jobs``) on 2 joblib workers (``sweep_workers``; a
``vsrun`` subprocess in a temporary directory), what each of its jobs costs against its own episode
(:func:`job_costs`), and the resident-memory growth of this process over a 100-episode in-process loop.
"""

from __future__ import annotations

import gc
import json
import math
import os
import platform
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from vsrun import jit
from vsrun.app.config import episode_spec
from vsrun.episode.loop import PHASES, Episode

__all__ = ["CASES", "CONTROL_PHASES", "run_bench", "bench_case", "format_report"]

CASES = ("case1", "case2")
CONTROL_PHASES = ("kinematics", "features", "distance", "planner", "controller")
DEFAULT_REPEATS = 3
SWEEP_EPISODES = 16
SWEEP_WORKERS = 2
SWEEP_LAUNCHER = "joblib"
MEMORY_EPISODES = 100
MEMORY_EPISODE_S = 1.0  # s simulated per episode of the memory loop: the loop is about building episodes
RENDER_SAMPLES = 30
_SWEEP_TIMEOUT_S = 3600.0


def _key(override: str) -> str:
    return override.split("=", 1)[0].lstrip("+~")


def _user_sets_record(overrides: list[str]) -> bool:
    return any(_key(o) in ("record", "record.mode") for o in overrides)


def _value(overrides: list[str], key: str) -> str | None:
    found = None
    for o in overrides:
        if "=" in o and _key(o) == key:
            found = o.split("=", 1)[1]
    return found


def _rss_mb() -> float:
    """Current resident set size (MB); the peak on systems without /proc."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return float(line.split()[1]) / 1024.0
    except OSError:
        pass
    return _peak_rss_mb()


def _peak_rss_mb() -> float:
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / (1024.0 * 1024.0) if sys.platform == "darwin" else peak / 1024.0  # bytes on macOS, KB on Linux


def _median(values: list[float] | np.ndarray) -> float:
    return float(np.median(np.asarray(values, dtype=float)))


def _bare_physics_s(ep: Episode, n_steps: int) -> tuple[float, float]:
    """Wall and CPU time of ``n_steps`` bare ``mj_step`` calls (one C call) on the episode's own model, from
    the episode's initial state with a zero velocity command (the arm holds its posture)."""
    world = ep.world
    world.reset(ep.q_init)
    data = mujoco.MjData(world.model)
    mujoco.mj_copyData(data, world.model, world.data)
    data.ctrl[:] = 0.0
    data.qfrc_applied[:] = 0.0
    t0, c0 = time.perf_counter(), time.process_time()
    mujoco.mj_step(world.model, data, nstep=max(int(n_steps), 1))
    return time.perf_counter() - t0, time.process_time() - c0


def _render_cost(ep: Episode, samples: int = RENDER_SAMPLES) -> dict[str, Any]:
    """Median time of ``World.render`` at the configured camera size (first call, which builds the
    renderer, reported apart)."""
    w, h = ep.camera.width, ep.camera.height
    try:
        ep.world.reset(ep.q_init)
        t0 = time.perf_counter()
        ep.world.render(w, h)
        first = time.perf_counter() - t0
        times = []
        for _ in range(samples):
            t0 = time.perf_counter()
            ep.world.render(w, h)
            times.append(time.perf_counter() - t0)
    except Exception as e:  # no GL context on this machine: say so, keep the rest of the report
        return {"width": w, "height": h, "error": f"{type(e).__name__}: {e}"}
    median = _median(times)
    return {
        "width": w, "height": h, "render_median_us": median * 1e6, "first_render_s": first,
        "render_over_control_period": median / ep.control_dt,
    }


def _recording_cost(result: Any, cfg: Any, episode_s: float) -> dict[str, Any]:
    """Time of writing the Rerun recording and the Parquet table of ``result`` into a temporary directory."""
    from vsrun.outputs.record import record_episode
    from vsrun.outputs.settings import RecordSettings
    from vsrun.outputs.tables import write_timeseries

    with tempfile.TemporaryDirectory(prefix="vsrun-bench-") as tmp:
        t0 = time.perf_counter()
        record_episode(result, Path(tmp) / "recording.rrd", RecordSettings(decimate=int(cfg.record.decimate)))
        t1 = time.perf_counter()
        write_timeseries(result.timeseries, result.scene, Path(tmp) / "timeseries.parquet")
        t2 = time.perf_counter()
        rrd_mb = (Path(tmp) / "recording.rrd").stat().st_size / 1e6
        parquet_mb = (Path(tmp) / "timeseries.parquet").stat().st_size / 1e6
    total = t2 - t0
    return {
        "recording_s": t1 - t0, "parquet_s": t2 - t1, "total_s": total,
        "overhead_pct": 100.0 * total / episode_s, "recording_mb": rrd_mb, "parquet_mb": parquet_mb,
    }


def bench_case(cfg: Any, repeats: int = DEFAULT_REPEATS) -> dict[str, Any]:
    """Everything measured for one composed config (see the module docstring)."""
    ep = Episode(episode_spec(cfg))
    try:
        walls, cpus, bares, bare_cpus, phase_runs = [], [], [], [], []
        result = ep.run(profile=True)  # warm-up (first-call costs), also profiled
        phase_runs.append(result.phase_seconds)
        sim_time = float(ep.world.time)
        for _ in range(repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            result = ep.run(profile=False)
            walls.append(time.perf_counter() - t0)
            cpus.append(time.process_time() - c0)
            sim_time = float(ep.world.time)
            n_physics = round(sim_time / ep.world.dt)
            bare_wall, bare_cpu = _bare_physics_s(ep, n_physics)
            bares.append(bare_wall)
            bare_cpus.append(bare_cpu)
            phase_runs.append(ep.run(profile=True).phase_seconds)
        steps = int(result.timeseries.n)
        phases = np.concatenate([p for p in phase_runs if p is not None and len(p)]) * 1e6  # µs
        if len(phases) == 0:
            phases = np.zeros((1, len(PHASES)))
        control_cols = [PHASES.index(p) for p in CONTROL_PHASES]
        control = phases[:, control_cols].sum(axis=1)
        wall, bare = _median(walls), _median(bares)
        cpu, bare_cpu = _median(cpus), _median(bare_cpus)
        report: dict[str, Any] = {
            "status": result.metrics.get("status"),
            "control_step_median_us": _median(control),
            "control_step_p90_us": float(np.percentile(control, 90)),
            "control_step_p99_us": float(np.percentile(control, 99)),
            # the part of a step ViSP's IBVS loop also does (image features, L̂, the control law)
            "features_controller_median_us": _median(phases[:, PHASES.index("features")]
                                                     + phases[:, PHASES.index("controller")]),
            # CPU time of this process: on a shared machine other processes' preemptions, which wall time
            # of a millisecond-long bare run picks up at random, stay out of the ratio.
            "episode_over_bare_physics": cpu / bare_cpu,
            "episode_over_bare_physics_wall": wall / bare,
            "episode_cpu_s": cpu,
            "bare_physics_cpu_s": bare_cpu,
            "real_time_factor": sim_time / wall,
            "episode_wall_s": wall,
            "simulated_s": sim_time,
            "control_steps": steps,
            "control_steps_per_s": steps / wall,
            "control_rate_hz": float(cfg.sim.control_rate_hz),
            "physics_substeps": int(ep.substeps),
            "bare_physics_s": bare,
            "bare_physics_per_control_step_us": bare / max(steps, 1) * 1e6,
            "phase_median_us": {name: _median(phases[:, i]) for i, name in enumerate(PHASES)},
            "phase_p90_us": {name: float(np.percentile(phases[:, i], 90)) for i, name in enumerate(PHASES)},
            "repeats": repeats,
        }
        if cfg.record.mode == "save":
            report["recording"] = _recording_cost(result, cfg, wall)
        elif cfg.record.mode != "off":
            report["recording"] = {"note": f"record.mode={cfg.record.mode}: only 'save' is timed (no viewer)"}
        if cfg.camera.source == "image":
            report["render"] = _render_cost(ep)
        return report
    finally:
        ep.close()


def _vsrun_command() -> list[str]:
    script = Path(sys.executable).with_name("vsrun")
    if script.is_file():
        return [str(script)]
    found = shutil.which("vsrun")
    if found:
        return [found]
    return [sys.executable, "-c", "import sys; from vsrun.app.cli import main; sys.argv[0] = 'vsrun'; main()"]


_SWEEP_OWN_KEYS = ("record", "record.mode", "record.figures", "scenario.duration_s", "gains.gamma1", "gains.gamma2",
                   "hydra/launcher", "hydra.launcher.n_jobs")


def _children_cpu_s() -> float:
    """CPU time (user + system) of this process's finished children and theirs: the sweep's parent and
    its workers, which it reaps before exiting."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def sweep_grid(jobs: int) -> list[str]:
    """The swept overrides of an ``jobs``-job benchmark sweep: gains.gamma1 x gains.gamma2, 4 x 4 for 16
    jobs (the grid of earlier measurements), 4 x ``jobs / 4`` when 4 divides ``jobs``, else 1 x ``jobs``."""
    rows = 4 if jobs % 4 == 0 else 1
    cols = jobs // rows
    spread = [f"{1 + 3 * k / max(cols - 1, 1):.4g}" for k in range(cols)]
    return [f"gains.gamma1={','.join(str(1 + k) for k in range(rows))}", f"gains.gamma2={','.join(spread)}"]


def _timed_jobs(root: Path) -> list[tuple[int, float, float]]:
    """(worker pid, ``metrics.json`` mtime, episode s) of every finished job under ``root``'s sweeps."""
    out = []
    for timing in root.glob("outputs/multirun/**/timing.json"):
        t = json.loads(timing.read_text())
        metrics = timing.with_name("metrics.json")
        if "pid" in t and metrics.is_file():
            out.append((int(t["pid"]), metrics.stat().st_mtime, float(t["episode_s"])))
    return out


def job_costs(jobs: list[tuple[int, float, float]]) -> dict[str, Any]:
    """What a sweep job costs against its own episode, the issue's "a multirun job costs <= 1.5 x its
    episode": a job's cost is the time its worker took from finishing its previous job to finishing this
    one (composition, Hydra's files, the episode, the outputs, the round trip to the parent), so each
    worker's first job, which pays the worker's start, is left out. ``jobs``: (worker pid, time its
    ``metrics.json`` was written, its ``episode_s``)."""
    costs, episodes = [], []
    last: dict[int, float] = {}
    for pid, done, episode in sorted(jobs, key=lambda j: j[1]):
        if pid in last:
            costs.append(done - last[pid])
            episodes.append(episode)
        last[pid] = done
    if not costs:
        return {}
    ratios = [c / e for c, e in zip(costs, episodes, strict=True)]
    return {"job_over_own_episode_median": _median(ratios), "job_over_own_episode_sum": sum(costs) / sum(episodes),
            "job_overhead_median_ms": 1e3 * _median([c - e for c, e in zip(costs, episodes, strict=True)]),
            "jobs_timed": len(costs)}


def bench_sweep(overrides: list[str], duration_s: float, episodes_ref_s: float | None = None,
                episode_cpu_s: float | None = None, launcher: str = SWEEP_LAUNCHER, jobs: int = SWEEP_EPISODES,
                workers: int = SWEEP_WORKERS) -> dict[str, Any]:
    """Episodes per minute of a ``jobs``-episode multirun on ``workers`` workers of ``launcher`` (a
    subprocess in a temporary cwd), and its CPU time per job over one episode's CPU time here: the ratio
    other processes on a shared machine do not move (wall time on 2 busy cores does, by several times)."""
    extra = [o for o in overrides if _key(o) not in _SWEEP_OWN_KEYS]
    cmd = _vsrun_command() + [
        "case1", "-m", f"hydra/launcher={launcher}", f"hydra.launcher.n_jobs={workers}", "record=off",
        "record.figures=false", f"scenario.duration_s={duration_s:g}", *sweep_grid(jobs), *extra,
    ]
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    with tempfile.TemporaryDirectory(prefix="vsrun-bench-sweep-") as tmp:
        t0, c0 = time.perf_counter(), _children_cpu_s()
        proc = subprocess.run(cmd, cwd=tmp, env=env, capture_output=True, text=True, timeout=_SWEEP_TIMEOUT_S)
        wall, cpu = time.perf_counter() - t0, _children_cpu_s() - c0
        finished = sorted(f.stat().st_mtime for f in Path(tmp).glob("outputs/multirun/**/metrics.json"))
        done = len(finished)
        jobs_timed = _timed_jobs(Path(tmp))
        # each job's own episode (spec, construction and run, timed inside the job): under the same load
        # as the job, unlike the reference episode of this process, timed minutes apart
        own = [episode for _, _, episode in jobs_timed]
    report: dict[str, Any] = {
        "launcher": launcher, "episodes": jobs, "workers": workers, "scenario_duration_s": duration_s,
        "wall_s": wall, "episodes_per_min": 60.0 * jobs / wall, "cpu_s": cpu, "episodes_written": done,
        "returncode": proc.returncode, "command": " ".join(cmd[1:]),
    }
    if episodes_ref_s:
        # the same episodes one after the other in this process, from the case-1 measurement above
        report["in_process_serial_episodes_per_min"] = 60.0 / episodes_ref_s
        # worker-seconds per job (process start-up, composition, outputs included) over one episode here
        report["job_over_episode"] = wall * workers / jobs / episodes_ref_s
        if done > workers + 1:
            # once the workers run (imports done, kernels loaded): the jobs after each worker's first one
            span = finished[-1] - finished[workers - 1]
            steady = done - workers
            report["steady_job_over_episode"] = workers * span / steady / episodes_ref_s
            report["steady_episodes_per_min"] = 60.0 * steady / span
            report["start_up_s"] = wall - span * done / steady  # what the sweep costs beyond steady jobs
            if own:
                report["jobs_episode_median_s"] = _median(own)
                report["steady_job_over_own_episode"] = workers * span / steady / _median(own)
    report.update(job_costs(jobs_timed))
    if episode_cpu_s:
        # everything the sweep's processes computed (start-up, composition, outputs, summary) per job
        report["job_over_episode_cpu"] = cpu / jobs / episode_cpu_s
    if proc.returncode != 0:
        report["stderr_tail"] = proc.stderr.strip().splitlines()[-5:]
    return report


def bench_memory(cfg_overrides: list[str], episodes: int = MEMORY_EPISODES) -> dict[str, Any]:
    """RSS of this process before and after ``episodes`` episodes built and run in a loop (case 1)."""
    from vsrun.app.config import compose_config
    from vsrun.episode.loop import run_episode

    cfg = compose_config("case1", cfg_overrides)
    run_episode(episode_spec(cfg))  # first-episode allocations (caches, imports) are not growth
    gc.collect()
    before = _rss_mb()
    t0 = time.perf_counter()
    for _ in range(episodes):
        run_episode(episode_spec(cfg))
    wall = time.perf_counter() - t0
    gc.collect()
    after = _rss_mb()
    return {
        "episodes": episodes, "scenario_duration_s": float(cfg.scenario.duration_s), "rss_before_mb": before,
        "rss_after_mb": after, "growth_mb": after - before, "growth_per_episode_kb": (after - before) * 1024 / episodes,
        "wall_s": wall,
    }


def bench_jit_load() -> dict[str, Any]:
    """What a fresh process (a sweep worker) pays for the compiled kernels: ``vsrun.jit.warm()`` in a
    subprocess, with the cache ``make install`` filled (misses > 0 means it compiled)."""
    code = "import json; from vsrun.jit import warm; print(json.dumps(warm()))"
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=_SWEEP_TIMEOUT_S)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        return {"error": proc.stderr.strip().splitlines()[-1:]}
    warm = json.loads(proc.stdout.strip().splitlines()[-1])
    return {"enabled": warm["enabled"], "load_s": warm["seconds"], "process_s": wall, "kernels": len(warm["kernels"]),
            "compiled": sum(k["misses"] for k in warm["kernels"].values())}


def run_bench(overrides: list[str], sweep: bool = False, repeats: int = DEFAULT_REPEATS,
              sweep_jobs: int = SWEEP_EPISODES, sweep_workers: int = SWEEP_WORKERS) -> dict[str, Any]:
    """The benchmark report (a JSON-ready dict): case-1 headline keys first, then ``cases``, ``peak_rss_mb``
    and, with ``sweep``, ``sweep`` (the sweep on joblib), ``memory`` and ``jit_load``."""
    from vsrun.app.config import compose_config

    overrides = list(overrides)
    composed = overrides if _user_sets_record(overrides) else ["record=off", *overrides]
    cases: dict[str, Any] = {}
    configs = {}
    for case in CASES:
        cfg = compose_config(case, composed)
        configs[case] = cfg
        cases[case] = bench_case(cfg, repeats=repeats)
    c1 = cases["case1"]
    report: dict[str, Any] = {
        "control_step_median_us": c1["control_step_median_us"],
        "episode_over_bare_physics": c1["episode_over_bare_physics"],
        "real_time_factor": c1["real_time_factor"],
    }
    if "recording" in c1 and "overhead_pct" in c1["recording"]:
        report["recording_overhead_pct"] = c1["recording"]["overhead_pct"]
    if "render" in c1 and "render_median_us" in c1["render"]:
        report["render_median_us"] = c1["render"]["render_median_us"]
    report["cases"] = cases
    if sweep:
        duration = float(configs["case1"].scenario.duration_s)
        ref = {"episodes_ref_s": c1["episode_wall_s"], "episode_cpu_s": c1["episode_cpu_s"]}
        sw = report["sweep"] = bench_sweep(overrides, duration, jobs=sweep_jobs, workers=sweep_workers, **ref)
        if sweep_jobs > SWEEP_EPISODES:
            # CPU of the larger sweep beyond the 16-job one, per extra job: what one more job costs
            # once start-up is paid, in the one measure a shared machine's load does not move
            small = bench_sweep(overrides, duration, workers=sweep_workers, **ref)
            sw["marginal_job_over_episode_cpu"] = (
                (sw["cpu_s"] - small["cpu_s"]) / (sweep_jobs - SWEEP_EPISODES) / c1["episode_cpu_s"])
            sw[f"cpu_s_{SWEEP_EPISODES}_jobs"] = small["cpu_s"]
        mem_duration = min(duration, MEMORY_EPISODE_S)
        report["memory"] = bench_memory([*composed, f"scenario.duration_s={mem_duration:g}"])
        report["jit_load"] = bench_jit_load()
    report["peak_rss_mb"] = _peak_rss_mb()
    report["settings"] = {
        "overrides": overrides, "repeats": repeats, "cpu_count": os.cpu_count(), "python": platform.python_version(),
        "numpy": np.__version__, "mujoco": mujoco.__version__, "jit": jit.ENABLED,
        "note": "medians of this run on a possibly shared machine; compare ratios, not absolute times",
    }
    return _finite(report)


def _finite(x: Any) -> Any:
    """JSON-safe: numpy scalars to Python, non-finite floats to None."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_finite(v) for v in x]
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x


def format_report(report: dict[str, Any]) -> str:
    """The report as a few aligned lines per case."""
    lines = []
    for case, c in report["cases"].items():
        lines.append(
            f"{case}: {c['status']}, {c['simulated_s']:.2f} s simulated in {c['episode_wall_s']:.3f} s "
            f"(real-time factor {c['real_time_factor']:.1f}, {c['control_steps_per_s']:.0f} control steps/s, "
            f"{c['physics_substeps']} physics steps each)"
        )
        lines.append(
            f"  control step median {c['control_step_median_us']:.1f} us (p90 {c['control_step_p90_us']:.1f}, "
            f"p99 {c['control_step_p99_us']:.1f}; features + controller {c['features_controller_median_us']:.1f}); "
            f"episode / bare mj_step {c['episode_over_bare_physics']:.2f}x "
            f"(bare {c['bare_physics_per_control_step_us']:.1f} us per control step)"
        )
        lines.append("  phase median us: " + ", ".join(f"{k} {v:.1f}" for k, v in c["phase_median_us"].items()))
        rec = c.get("recording")
        if rec and "overhead_pct" in rec:
            lines.append(f"  recording: rrd {rec['recording_s']:.3f} s + parquet {rec['parquet_s']:.3f} s = "
                         f"{rec['overhead_pct']:.1f}% of the episode")
        elif rec:
            lines.append(f"  recording: {rec['note']}")
        ren = c.get("render")
        if ren and "render_median_us" in ren:
            lines.append(f"  render {ren['width']}x{ren['height']}: median {ren['render_median_us']:.0f} us "
                         f"({100 * ren['render_over_control_period']:.1f}% of a control period)")
        elif ren:
            lines.append(f"  render: {ren['error']}")
    if "sweep" in report:
        lines.extend(_sweep_lines(report["sweep"]))
    jl = report.get("jit_load")
    if jl and "load_s" in jl:
        lines.append(f"jit: {jl['kernels']} kernels loaded in {jl['load_s']:.2f} s by a fresh process "
                     f"({jl['compiled']} compiled)")
    mem = report.get("memory")
    if mem:
        lines.append(f"memory: RSS {mem['rss_before_mb']:.1f} -> {mem['rss_after_mb']:.1f} MB over {mem['episodes']} "
                     f"in-process episodes ({mem['growth_per_episode_kb']:.1f} KB/episode)")
    kernels = "compiled (numba)" if report["settings"]["jit"] else "numpy (VSRUN_JIT=0)"
    lines.append(f"peak RSS {report['peak_rss_mb']:.1f} MB; kernels {kernels}")
    return "\n".join(lines)


def _sweep_lines(sw: dict[str, Any]) -> list[str]:
    lines = [f"sweep ({sw['launcher']} launcher): {sw['episodes']} episodes of {sw['scenario_duration_s']:g} s on "
             f"{sw['workers']} workers in {sw['wall_s']:.1f} s = {sw['episodes_per_min']:.1f} episodes/min "
             f"({sw['episodes_written']} written, exit {sw['returncode']})"]
    if "job_over_episode" in sw:
        lines.append(f"  a job costs {sw['job_over_episode']:.2f} x its episode in this process, whole sweep "
                     f"(in-process serial: {sw['in_process_serial_episodes_per_min']:.1f} episodes/min)")
    if "job_over_episode_cpu" in sw:
        lines.append(f"  in CPU time: {sw['job_over_episode_cpu']:.2f} x ({sw['cpu_s']:.1f} s for the sweep's "
                     "processes)")
    if "steady_job_over_episode" in sw:
        lines.append(f"  once the workers run: {sw['steady_job_over_episode']:.2f} x "
                     f"({sw['steady_episodes_per_min']:.1f} episodes/min); start-up {sw['start_up_s']:.1f} s")
    if "steady_job_over_own_episode" in sw:
        lines.append(f"  once the workers run, against the jobs' own episodes (median "
                     f"{sw['jobs_episode_median_s']:.3f} s, timed in the jobs): "
                     f"{sw['steady_job_over_own_episode']:.2f} x")
    if "job_over_own_episode_median" in sw:
        lines.append(f"  a job (its worker's time from its previous job to this one) over its own episode: median "
                     f"{sw['job_over_own_episode_median']:.2f} x, all {sw['jobs_timed']} together "
                     f"{sw['job_over_own_episode_sum']:.2f} x; overhead median {sw['job_overhead_median_ms']:.0f} ms")
    if "marginal_job_over_episode_cpu" in sw:
        lines.append(f"  one more job (CPU beyond a {SWEEP_EPISODES}-job sweep, per job): "
                     f"{sw['marginal_job_over_episode_cpu']:.2f} x its episode")
    return lines
