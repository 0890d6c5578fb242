"""``vsrun campaign``: every controller on seeded random obstacle passes, in parallel, resumable.

The campaign config (``conf/campaign/``, schema :class:`CampaignConfig`, generated from
:class:`vsrun.campaign.params.CampaignParams`) and the episode config (the
preset plus the user's overrides, one composition per controller) are composed once here, with
Hydra's compose API; workers only get typed :class:`vsrun.episode.spec.EpisodeSpec` objects. An
obstacle-free dry run of the episode gives the configurations the passes aim at
(:mod:`vsrun.campaign.passes`); each pass × controller is one episode
(:mod:`vsrun.campaign.worker`). Each finished pass is one atomic ``parts/pass_*.json``, so a killed
campaign resumes where it stopped and the merged tables are the same for any worker count or order.
"""

from __future__ import annotations

import json
import pickle
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from datetime import datetime
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import yaml
from omegaconf import OmegaConf

from vsrun import jit
from vsrun.app.config import compose_config, episode_spec, params_of, schema_of
from vsrun.app.job import FAILED_OUTPUTS
from vsrun.campaign.params import CampaignParams
from vsrun.campaign.passes import DryRun, Pass, generate_passes, passes_frame
from vsrun.campaign.worker import PassTask, episode_of, run_pass, run_pass_pickled, warm_worker
from vsrun.episode.spec import EpisodeSpec
from vsrun.errors import ConfigError, EpisodeError
from vsrun.outputs.campaign import finished_passes, format_summary, part_path, write_campaign_figures, write_tables
from vsrun.outputs.io import atomic_path, atomic_write_json, atomic_write_text, failure_line
from vsrun.outputs.settings import RecordSettings, recorded_spec

__all__ = ["CampaignConfig", "BACKENDS", "compose_campaign", "Plan", "make_plan",
           "run_campaign", "resume_campaign", "CampaignOutcome"]

BACKENDS = ("joblib", "ray")
ROOT = Path("outputs/campaigns")


CampaignConfig = schema_of(CampaignParams, "CampaignConfig")  # vsrun.campaign.params.CampaignParams


def split_overrides(overrides: list[str]) -> tuple[str, list[str], list[str]]:
    """(campaign preset, campaign overrides without the ``campaign.`` prefix, episode overrides)."""
    preset, mine, episode = "default", [], []
    for o in overrides:
        if o.startswith("campaign="):
            preset = o.partition("=")[2]
        elif o.startswith("campaign."):
            mine.append(o.removeprefix("campaign."))
        elif o.split("=")[0].lstrip("+~") in ("controller", "experiment"):
            raise ConfigError(f"{o}: a campaign chooses controllers with --controllers and the scene with "
                              "campaign.preset")
        else:
            episode.append(o)
    return preset, mine, episode


def compose_campaign(preset: str = "default", overrides: list[str] = ()) -> Any:
    """The composed campaign config ``conf/campaign/<preset>.yaml`` with ``overrides`` (keys without prefix)."""
    from hydra import compose, initialize_config_module
    from hydra.core.config_store import ConfigStore
    from hydra.errors import HydraException

    ConfigStore.instance().store(name="campaign_schema", node=CampaignConfig)
    try:
        with initialize_config_module("vsrun.conf", version_base="1.3"):
            return compose(f"campaign/{preset}", overrides=list(overrides))
    except HydraException as e:  # Hydra names the key without the campaign. prefix the user typed
        cause = f" -- {str(e.__cause__).splitlines()[0]}" if e.__cause__ else ""
        given = ", ".join("campaign." + o for o in overrides) or "none"
        raise ConfigError(f"campaign: {str(e).splitlines()[0]}{cause} (campaign overrides: {given}; "
                          f"preset campaign={preset})") from None


def _known_controllers() -> list[str]:
    return sorted(p.name.removesuffix(".yaml") for p in (files("vsrun.conf") / "controller").iterdir()
                  if p.name.endswith(".yaml"))


@dataclass(frozen=True)
class Plan:
    """Everything a campaign run needs: the specs per controller (reference first), the dry run, the passes."""

    cfg: CampaignParams
    overrides: list[str]
    specs: dict[str, EpisodeSpec]
    dry: DryRun
    passes: list[Pass]
    episode_config: dict


def _table_box(spec: EpisodeSpec) -> tuple[np.ndarray, np.ndarray] | None:
    import mujoco

    from vsrun.sim.scene import build_scene

    model = build_scene(spec.scene)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "table")
    return None if g < 0 else (model.geom_pos[g].copy(), model.geom_size[g].copy())


def make_plan(cfg: Any, overrides: list[str]) -> Plan:
    """Compose each controller's spec, run the dry run, draw the passes (raises ConfigError on bad input)."""
    from vsrun.episode.loop import Episode

    cfg = params_of(CampaignParams, OmegaConf.to_container(cfg, resolve=True), "campaign")
    known = _known_controllers()
    names = list(dict.fromkeys([cfg.reference, *cfg.controllers]))
    for key, value in [("campaign.reference", cfg.reference), ("campaign.dry_run_controller", cfg.dry_run_controller),
                       *(("--controllers", c) for c in cfg.controllers)]:
        if value not in known:
            raise ConfigError(f"{key}: unknown controller {value!r} (valid: {', '.join(known)})")
    g = cfg.generator
    preset = None if cfg.preset == "none" else cfg.preset
    base = [*overrides, "record=off", "record.figures=false"]
    # the reference under oracle sensing first (it labels the passes), then every controller under each sensing;
    # a run under another sensing is named controller@sensing
    runs = [(name, "oracle") for name in names] if "oracle" in cfg.sensing else [(cfg.reference, "oracle")]
    runs += [(name, s) for s in dict.fromkeys(cfg.sensing) if s != "oracle" for name in names]
    configs = {run_name(name, s): compose_config(preset, [*base, f"controller={name}", f"sensing={s}"])
               for name, s in runs}
    specs = {name: episode_spec(c) for name, c in configs.items()}
    dry_spec = episode_spec(compose_config(preset, [*base, f"controller={cfg.dry_run_controller}"]))
    dry_spec = dry_spec.with_(scene=replace(dry_spec.scene, obstacles=[]), duration_s=g.max_duration_s)
    # On the numpy path whatever VSRUN_JIT says: the generator aims at the dry run's configuration, and the
    # kernels' last-bit rounding (a convergence time one step apart, a capsule draw at a boundary) would
    # otherwise give some passes another geometry.
    with jit.disabled():
        dry_episode = Episode(dry_spec)
        try:
            result = dry_episode.run()
            links = tuple(int(v) for v in dry_episode.robot.capsule_link)
        finally:
            dry_episode.close()
    m = result.metrics
    if m["convergence_time_s"] is None:
        raise ConfigError(f"campaign: the obstacle-free dry run did not converge (status {m['status']}: "
                          f"{m['reason']}); the pass timing needs its convergence time")
    ts = result.timeseries.trimmed()
    dry = DryRun(t=ts.t.copy(), capsules=ts.capsules.copy(), capsule_radii=result.scene.capsule_radii,
                 capsule_names=tuple(result.scene.capsule_names), capsule_links=links,
                 convergence_time_s=float(m["convergence_time_s"]), table=_table_box(dry_spec),
                 sight=np.stack([ts.camera_pose[:, :3, 3],
                                 np.broadcast_to(result.scene.target_corners_world.mean(axis=0), (len(ts.t), 3))],
                                axis=1),
                 target=dry_spec.scene.target.center.copy())
    passes = generate_passes(cfg.n, cfg.seed, dry, g)
    episode_config = OmegaConf.to_container(configs[cfg.reference], resolve=True)
    return Plan(cfg=cfg, overrides=list(overrides), specs=specs, dry=dry, passes=passes,
                episode_config=episode_config)


def run_name(controller: str, sensing: str) -> str:
    """The campaign's name of a controller's run under a sensing: the controller's own under oracle."""
    return controller if sensing == "oracle" else f"{controller}@{sensing}"


def _results(tasks: list[PassTask], specs: dict[str, EpisodeSpec], reference: str, workers: int,
             backend: str, address: str | None):
    """Rows of each pass as it finishes (any order)."""
    if backend == "joblib":
        from joblib import Parallel, delayed

        yield from Parallel(n_jobs=workers, return_as="generator_unordered")(
            delayed(run_pass)(t, specs, reference) for t in tasks)
        return
    import ray

    started = not ray.is_initialized()
    if started:
        ray.init(address=address, num_cpus=None if address else workers, include_dashboard=False,
                 log_to_driver=False)
    try:
        remote = ray.remote(run_pass_pickled)
        shared = ray.put(pickle.dumps(specs))  # once in the object store, not once per task
        pending = [remote.remote(t, shared, reference) for t in tasks]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            yield ray.get(ready[0])
    finally:
        if started:
            ray.shutdown()


def _start_workers(workers: int, backend: str):
    """Start the joblib worker processes now, with their imports and kernels,
    while the parent composes the configs and runs the dry run; the campaign's ``Parallel`` then reuses
    them (joblib keeps one process pool for calls with the same settings). Returns what to wait on."""
    if backend != "joblib" or workers < 2:
        return ()
    from joblib import Parallel, delayed

    return Parallel(n_jobs=workers, return_as="generator_unordered")(delayed(warm_worker)() for _ in range(workers))


def _json_ready(rows: list[dict]) -> list[dict]:
    """Non-finite floats (a diverged episode) as None: JSON has no NaN."""
    return [{k: (None if isinstance(v, float) and not np.isfinite(v) else v) for k, v in r.items()} for r in rows]


@dataclass
class CampaignOutcome:
    directory: Path
    summary: pd.DataFrame
    episodes_run: int
    wall_s: float
    errors: int
    failed_outputs: dict[str, str] = field(default_factory=dict)  # output name → why it failed (one line)

    @property
    def episodes_per_min(self) -> float:
        return 60.0 * self.episodes_run / self.wall_s if self.wall_s > 0 else 0.0


def _execute(plan: Plan, out: Path, workers: int, backend: str, address: str | None) -> tuple[int, float]:
    from vsrun.app.progress import progress

    done_before = finished_passes(out)
    todo = [p for p in plan.passes if p.index not in done_before]
    tasks = [PassTask(p.index, p.duration_s, tuple(p.obstacle_specs()), tuple(p.arm_specs())) for p in todo]
    episodes, collisions, t0 = 0, 0, time.perf_counter()
    with progress(len(plan.passes), "campaign", unit="passes", digits=0) as tick:
        tick(len(done_before))
        for i, rows in enumerate(_results(tasks, plan.specs, plan.cfg.reference, workers, backend, address)):
            atomic_write_json(part_path(out, rows[0]["pass"]), _json_ready(rows))
            episodes += len(rows)
            collisions += sum(bool(r.get("obstacle_collision")) for r in rows)
            rate = 60.0 * episodes / max(time.perf_counter() - t0, 1e-9)
            tick(len(done_before) + i + 1, note=f"{rate:.0f} episodes/min, {collisions} obstacle collisions")
    return episodes, time.perf_counter() - t0


def _record_worst(plan: Plan, results: pd.DataFrame, out: Path, failed: dict[str, str]) -> None:
    """worst/<controller>-pass<i>.rrd: the passes with the smallest minimum distance, rerun with recording as
    a single run records (``record_episode``: the camera's frames, the depth data). Avoidable passes come
    first: there the controller failed where the reference did not. Each file that fails is named in
    ``failed`` and costs only itself."""
    from vsrun.episode.loop import run_episode
    from vsrun.outputs.record import record_episode

    # the campaign's episodes record nothing (record=off); these are recorded as a single run's would be
    settings = replace(params_of(RecordSettings, plan.episode_config["record"], "record"), mode="save")
    by_index = {p.index: p for p in plan.passes}
    ran = results[results["status"] != "error"].dropna(subset=["min_distance_m"])
    ran = ran.assign(_unavoidable=ran["label"] != "avoidable")
    for name, spec in plan.specs.items():
        mine = ran[ran["controller"] == name].sort_values(["_unavoidable", "min_distance_m", "pass"], kind="stable")
        recorded = recorded_spec(spec, settings)
        for index in mine["pass"].head(int(plan.cfg.worst)).tolist():
            path = out / "worst" / f"{name}-pass{index:06d}.rrd"
            if path.exists():
                continue
            p = by_index[index]

            def record(p: Pass = p, spec: EpisodeSpec = recorded, path: Path = path, index: int = index) -> None:
                result = run_episode(episode_of(spec, PassTask(p.index, p.duration_s, tuple(p.obstacle_specs()),
                                                               tuple(p.arm_specs()))))
                record_episode(result, path, settings, case=plan.cfg.preset, campaign_pass=index)

            _attempt(failed, f"worst/{path.name}", record)


def _attempt(failed: dict[str, str], name: str, write: Callable[[], object]) -> None:
    """Write one output; its failure is recorded in ``failed`` (one line), never raised: the campaign's
    results are already written and stay."""
    try:
        write()
    except Exception as e:  # an output's failure is reported, the results stay
        failed[name] = failure_line(e)


def _finish(plan: Plan, out: Path, episodes: int, wall: float, workers: int, backend: str) -> CampaignOutcome:
    """The tables (the results), then the figures and worst-pass recordings, each on its own: one that fails is
    named in ``failed_outputs.json`` (and the session's timing entry) and the outcome's ``failed_outputs``."""
    results, summary = write_tables(out)
    rho2 = plan.specs[plan.cfg.reference].controller.nu1.rho2
    failed: dict[str, str] = {}
    _attempt(failed, "figures", lambda: write_campaign_figures(results, summary, rho2, out / "figures"))
    if len(finished_passes(out)) == len(plan.passes):
        _record_worst(plan, results, out, failed)
    timing_file = out / "timing.json"
    sessions = json.loads(timing_file.read_text())["sessions"] if timing_file.is_file() else []
    session = {"episodes": episodes, "wall_s": wall, "workers": workers, "backend": backend,
               "episodes_per_min": 60.0 * episodes / wall if wall > 0 else 0.0}
    if failed:
        session[FAILED_OUTPUTS] = failed
    sessions.append(session)
    atomic_write_json(timing_file, {"sessions": sessions}, overwrite=True)
    failed_file = out / f"{FAILED_OUTPUTS}.json"
    if failed:
        atomic_write_json(failed_file, failed, overwrite=True)
    else:
        failed_file.unlink(missing_ok=True)  # a resume that wrote them all clears an earlier failure
    return CampaignOutcome(directory=out, summary=summary, episodes_run=episodes, wall_s=wall,
                           errors=int((results["status"] == "error").sum()), failed_outputs=failed)


def _check_execution(workers: int, backend: str) -> None:
    if backend not in BACKENDS:
        raise ConfigError(f"--backend: unknown backend {backend!r} (valid: {', '.join(BACKENDS)})")
    if workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {workers}")


def new_directory(root: Path = ROOT) -> Path:
    out = root / datetime.now().strftime("%Y-%m-%d/%H-%M-%S-%f")
    out.mkdir(parents=True, exist_ok=False)  # microseconds in the name: never an existing directory
    return out


def run_campaign(overrides: list[str] = (), *, n: int | None = None, seed: int | None = None,
                 controllers: list[str] | None = None, sensing: list[str] | None = None, workers: int = 1,
                 backend: str = "joblib", address: str | None = None, root: Path = ROOT,
                 on_start: Callable[[Path], None] | None = None) -> CampaignOutcome:
    """A new campaign in ``root/<date>/<time>/``; ``overrides`` are episode and ``campaign.*`` overrides.
    ``on_start(directory)`` is called once the directory exists (the CLI names it, for ``--resume``)."""
    _check_execution(workers, backend)
    preset, mine, episode = split_overrides(list(overrides))
    cfg = compose_campaign(preset, mine)
    for key, value in (("n", n), ("seed", seed), ("controllers", controllers), ("sensing", sensing)):
        if value is not None:
            cfg[key] = value
    warming = _start_workers(workers, backend)
    plan = make_plan(cfg, episode)
    out = new_directory(Path(root))
    atomic_write_text(out / "campaign.yaml", yaml.safe_dump({
        "campaign": OmegaConf.to_container(cfg, resolve=True), "overrides": episode,
        "episode": plan.episode_config}, sort_keys=False))
    with atomic_path(out / "passes.parquet") as tmp:
        passes_frame(plan.passes).to_parquet(tmp, index=False)
    if on_start is not None:
        on_start(out)
    list(warming)
    episodes, wall = _execute(plan, out, workers, backend, address)
    return _finish(plan, out, episodes, wall, workers, backend)


def resume_campaign(directory: str | Path, *, workers: int = 1, backend: str = "joblib",
                    address: str | None = None) -> CampaignOutcome:
    """Finish the campaign in ``directory``: the passes without a part file are run, then the tables."""
    _check_execution(workers, backend)
    out = Path(directory)
    try:
        stored = yaml.safe_load((out / "campaign.yaml").read_text())
        cfg = OmegaConf.merge(OmegaConf.structured(CampaignConfig), stored["campaign"])
        overrides = list(stored["overrides"])
    except (OSError, yaml.YAMLError, KeyError, TypeError) as e:
        raise EpisodeError(f"--resume {out}: not a campaign directory ({type(e).__name__}: {e})") from None
    warming = _start_workers(workers, backend)
    plan = make_plan(cfg, overrides)
    try:
        pd.testing.assert_frame_equal(passes_frame(plan.passes), pd.read_parquet(out / "passes.parquet"))
    except (AssertionError, OSError) as e:
        raise EpisodeError(f"--resume {out}: the passes drawn now differ from passes.parquet (code or "
                           f"environment changed?): {str(e).splitlines()[0]}") from None
    list(warming)
    episodes, wall = _execute(plan, out, workers, backend, address)
    return _finish(plan, out, episodes, wall, workers, backend)


def report(outcome: CampaignOutcome) -> str:
    return "\n".join([
        format_summary(outcome.summary),
        f"campaign: {outcome.directory} ({outcome.episodes_run} episodes in {outcome.wall_s:.1f} s, "
        f"{outcome.episodes_per_min:.0f} episodes/min)",
    ])
