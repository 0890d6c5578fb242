"""The ``vsrun`` Hydra launcher (``hydra/launcher=vsrun``): a sweep's jobs on a pool of long-lived worker
processes forked from the parent once it has imported vsrun and loaded the compiled kernels.

A joblib (loky) worker starts a fresh interpreter: Python, Hydra, vsrun, numpy, MuJoCo, Pinocchio and the
30 kernels again, 2-4 s per worker before its first job, and every job recomposes its config from scratch
(issue 13). A worker forked here starts with all of that in memory, in a few milliseconds, and keeps the
per-process composition caches (:mod:`vsrun.app.config_cache`) from one job to the next. Where ``fork`` is
not available (macOS, Windows) the workers are spawned and receive Hydra's state as joblib's do.

Each job runs exactly as in Hydra's own launchers: its config composed from the sweep's config and the
job's overrides (``load_sweep_config``), ``hydra.job.num``/``hydra.job.id`` set, then the steps of Hydra's
``run_job`` (output directory, ``.hydra/*.yaml``, logging, the callbacks' ``on_job_start``/``on_job_end``)
without its copies of the config (:func:`_run_job`); the ``JobReturn`` travels back to the parent without
its configs, and the results come back in job order. Jobs are handed out
one at a time, in order, to whichever worker is free.

A worker that dies (killed, out of memory, a crash in C) fails the job it was running, not the sweep:
the parent writes that job's ``metrics.json`` with status ``error`` and the reason (the exit code), as
vsrun's task does for an error inside a job, starts a new worker and goes on. Ctrl-C stops the workers
(they ignore SIGINT themselves, so that the parent decides) and leaves the jobs that were running
without ``metrics.json`` (``incomplete`` in ``vsrun summarize``).
"""

from __future__ import annotations

import copy
import gc
import logging
import multiprocessing
import os
import pickle
import signal
from collections.abc import Sequence
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from hydra.core.hydra_config import HydraConfig
from hydra.core.singleton import Singleton
from hydra.core.utils import JobReturn, JobStatus, configure_log, filter_overrides, setup_globals
from omegaconf import DictConfig, OmegaConf, flag_override, open_dict, read_write

from vsrun.errors import ConfigError

__all__ = ["launch", "register", "start_method", "workers", "LauncherError", "WorkerDied"]

log = logging.getLogger(__name__)


class LauncherError(RuntimeError):
    """A job the launcher could not run to a JobReturn."""


class WorkerDied(LauncherError):
    """The worker process running a job ended before returning it."""


def register() -> None:
    """Make ``hydra/launcher=vsrun`` known to Hydra in this process. An installed wheel puts the plugin in
    the ``hydra_plugins`` namespace, where Hydra's scan finds it; an editable install maps the package
    from the source tree, which the scan (a directory walk) does not see. Importing it stores its config
    node, and registering the class lets Hydra instantiate it, in both cases."""
    from hydra.core.plugins import Plugins

    from hydra_plugins.vsrun_launcher.vsrun_launcher import VsrunLauncher

    Plugins.instance().register(VsrunLauncher)


def start_method(asked: str | None = None) -> str:
    """``asked`` (``fork`` or ``spawn``), or ``fork`` where the platform has it (Linux), else ``spawn``."""
    available = multiprocessing.get_all_start_methods()
    if asked is None:
        return "fork" if "fork" in available else "spawn"
    if asked not in ("fork", "spawn") or asked not in available:
        valid = ", ".join(m for m in ("fork", "spawn") if m in available)
        raise ConfigError(f"hydra.launcher.start_method: {asked!r} is not available here (valid: {valid}, null)")
    return asked


def _job_config(hydra_context: Any, config: Any, idx: int, overrides: Sequence[str]) -> Any:
    """The job's config, as Hydra's joblib and basic launchers compose it."""
    sweep_config = hydra_context.config_loader.load_sweep_config(config, list(overrides))
    with open_dict(sweep_config):
        sweep_config.hydra.job.id = f"{sweep_config.hydra.job.name}_{idx}"
        sweep_config.hydra.job.num = idx
    return sweep_config


def _hydra_view(config: DictConfig) -> DictConfig:
    """HydraConfig's config for the job ``config``: ``{"hydra": config.hydra}``, the hydra node read-only and
    parented to the full config, as ``HydraConfig.set_config`` makes it, but the node itself rather than
    its copy (``OmegaConf.masked_copy`` deep-copies it: 5 ms, twice a job in Hydra's ``run_job``)."""
    node = config._get_node("hydra")
    OmegaConf.set_readonly(node, True)
    view = DictConfig({})
    with flag_override(view, "no_deepcopy_set_nodes", True):
        view["hydra"] = node
    node._set_parent(config)
    return view


def _task_config(config: DictConfig) -> DictConfig:
    """``config`` without its hydra node, what Hydra's ``run_job`` gives the task (a deep copy of the job's
    config, 6-11 ms, then ``del cfg["hydra"]``): a new root with the config's type, flags and resolver
    cache, holding the job's own nodes. The job's config is composed for this job alone, so nothing else
    sees its nodes change parent; their interpolations resolve against the task's config, as in Hydra."""
    task = DictConfig({}, flags=dict(config._metadata.flags))
    task._metadata.object_type = config._metadata.object_type
    task._metadata.resolver_cache = copy.deepcopy(config._metadata.resolver_cache)
    with flag_override(task, ["no_deepcopy_set_nodes", "struct"], [True, False]):
        for key in config:
            if key != "hydra":
                task[key] = config._get_node(key)
    return task


def _save_config(text: str, filename: str, output_dir: Path) -> None:
    """Hydra's ``hydra.core.utils._save_config``: one of ``.hydra/config.yaml``, ``hydra.yaml``,
    ``overrides.yaml``."""
    output_dir.mkdir(parents=True, exist_ok=True)
    with open(str(output_dir / filename), "w", encoding="utf-8") as file:
        file.write(text)


def _run_job(hydra_context: Any, config: DictConfig, task_function: Any) -> JobReturn:
    """Hydra's ``run_job`` (``hydra.core.utils``, 1.3) step for step on a job's freshly composed config:
    HydraConfig set, the output directory resolved into ``hydra.runtime.output_dir``, the ``.hydra/`` files
    (the same text, through libyaml's emitter: :func:`vsrun.outputs.io.config_yaml`), the job's logging,
    ``hydra.job.env_set``, the callbacks, the task, HydraConfig and the working directory restored. What
    differs is that it copies nothing: Hydra's masked copy twice and its two deep copies were 25-30 ms of
    a 200 ms case-1 job (issue 13); see :func:`_hydra_view` and :func:`_task_config`. The JobReturn's
    ``cfg`` and ``hydra_cfg`` are the task's config and HydraConfig's view rather than copies of them."""
    from hydra import version
    from hydra.core.utils import JobRuntime, _flush_loggers, env_override

    from vsrun.outputs.io import config_yaml

    callbacks = hydra_context.callbacks
    old_cwd = os.getcwd()
    instance = HydraConfig.instance()
    orig_hydra_cfg = instance.cfg
    view = instance.cfg = _hydra_view(config)  # the node itself: no second set_config after output_dir
    output_dir = os.path.join(str(OmegaConf.select(config, "hydra.sweep.dir")),
                              str(OmegaConf.select(config, "hydra.sweep.subdir")))
    with read_write(config.hydra.runtime), open_dict(config.hydra.runtime):
        config.hydra.runtime.output_dir = os.path.abspath(output_dir)
    chdir = False
    try:
        ret = JobReturn()
        ret.cfg = task_cfg = _task_config(config)
        ret.hydra_cfg = view
        ret.overrides = OmegaConf.to_container(config.hydra.overrides.task)
        Path(output_dir).mkdir(parents=True, exist_ok=True)
        chdir = config.hydra.job.chdir
        if chdir is None:  # Hydra's default by version_base (below 1.2 it also warns that this will change)
            chdir = not version.base_at_least("1.2")
        if chdir:
            os.chdir(output_dir)
            ret.working_dir = output_dir
        else:
            ret.working_dir = os.getcwd()
        configure_log(config.hydra.job_logging, config.hydra.verbose)
        if config.hydra.output_subdir is not None:
            hydra_output = Path(config.hydra.runtime.output_dir) / Path(config.hydra.output_subdir)
            _save_config(config_yaml(task_cfg), "config.yaml", hydra_output)
            _save_config(config_yaml(view), "hydra.yaml", hydra_output)
            _save_config(config_yaml(config.hydra.overrides.task), "overrides.yaml", hydra_output)
        with env_override(config.hydra.job.env_set):
            callbacks.on_job_start(config=config, task_function=task_function)
            try:
                ret.return_value = task_function(task_cfg)
                ret.status = JobStatus.COMPLETED
            except Exception as e:
                ret.return_value = e
                ret.status = JobStatus.FAILED
        ret.task_name = JobRuntime.instance().get("name")
        _flush_loggers()
        callbacks.on_job_end(config=config, job_return=ret)
        return ret
    finally:
        instance.cfg = orig_hydra_cfg
        if chdir:
            os.chdir(old_cwd)


def _sent(ret: JobReturn) -> JobReturn:
    """The JobReturn as it goes back to the parent: without its two configs, which Hydra's sweeper never
    reads and whose pickling (OmegaConf's ``__getstate__``, node by node) cost 7 ms a job; each job's are
    in its ``.hydra/`` files."""
    ret.cfg = ret.hydra_cfg = None
    return ret


def _worker(conn: Connection, payload: tuple | bytes) -> None:
    """Run the jobs ``(idx, overrides)`` received on ``conn`` until ``None`` or the parent goes away.
    ``payload``: (Hydra context, sweep config, task function), inherited when forked; pickled with
    Hydra's singletons (cloudpickle, as joblib does: the task is a closure) when spawned."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C reaches the whole process group: the parent decides
    if isinstance(payload, bytes):  # spawned: Hydra's state as the parent had it, and vsrun's caches
        from vsrun.app.config_cache import install

        *payload, singleton_state = pickle.loads(payload)
        setup_globals()
        Singleton.set_state(singleton_state)
        install()
    hydra_context, config, task_function = payload
    while True:
        try:
            message = conn.recv()
        except (EOFError, OSError):
            return
        if message is None:
            return
        idx, overrides = message
        # The JobReturn, or the reason this launcher could not get one (run_job catches the task's own
        # errors), which the parent records as the job's error row.
        try:
            ret = _sent(_run_job(hydra_context, _job_config(hydra_context, config, idx, overrides), task_function))
        except Exception as e:
            ret = f"composing the job failed: {type(e).__name__}: {e}"
        try:
            data = _dumps(ret)
        except Exception as e:
            data = _dumps(f"its result cannot be sent back: {type(e).__name__}: {e}")
        conn.send_bytes(data)


def _dumps(obj: Any) -> bytes:
    """``obj`` pickled (1.5 ms less than cloudpickle for a JobReturn), or by cloudpickle, as joblib does,
    where pickle refuses (in a spawned worker Hydra's schema classes are no longer those of their modules
    once Hydra has rescanned its plugins)."""
    try:
        return pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception:
        from joblib.externals import cloudpickle

        return cloudpickle.dumps(obj)


class _Pool:
    """Worker processes, each with its own pipe and at most one job at a time."""

    def __init__(self, launcher: Any, size: int, method: str) -> None:
        self.launcher = launcher
        self.context = multiprocessing.get_context(method)
        self.busy: dict[Connection, tuple[Any, int]] = {}  # conn -> (process, job index)
        self.idle: list[tuple[Connection, Any]] = []
        for _ in range(size):
            self.idle.append(self._start())

    def _start(self) -> tuple[Connection, Any]:
        parent, child = self.context.Pipe()
        payload: tuple | bytes = (self.launcher.hydra_context, self.launcher.config, self.launcher.task_function)
        if self.context.get_start_method() != "fork":
            from joblib.externals import cloudpickle

            payload = cloudpickle.dumps((*payload, Singleton.get_state()))
        process = self.context.Process(target=_worker, args=(child, payload), daemon=True,
                                       name="vsrun-launcher-worker")
        process.start()
        child.close()
        return parent, process

    def stop(self, kill: bool = False) -> None:
        every = self.idle + [(c, p) for c, (p, _) in self.busy.items()]
        for conn, process in every:
            if kill:
                process.kill()
            else:
                try:
                    conn.send(None)
                except OSError:
                    pass
        for conn, process in every:
            process.join(timeout=None if not kill else 5)
            conn.close()
        self.idle, self.busy = [], {}

    def run(self, jobs: list[tuple[int, Sequence[str]]]) -> dict[int, JobReturn]:
        results: dict[int, JobReturn] = {}
        pending = list(reversed(jobs))
        while pending or self.busy:
            while pending and self.idle:
                conn, process = self.idle.pop()
                if not process.is_alive():  # died while idle: it held no job, replace it
                    conn.close()
                    self.idle.append(self._start())
                    continue
                idx, overrides = pending.pop()
                conn.send((idx, list(overrides)))
                self.busy[conn] = (process, idx)
            sentinels = {p.sentinel: c for c, (p, _) in self.busy.items()}
            for ready in wait(list(self.busy) + list(sentinels)):
                conn = ready if ready in self.busy else sentinels.get(ready)
                if conn is None or conn not in self.busy:
                    continue
                process, idx = self.busy.pop(conn)
                try:
                    result = pickle.loads(conn.recv_bytes())
                    self.idle.append((conn, process))
                except (EOFError, OSError):
                    process.join()
                    conn.close()
                    exitcode = process.exitcode
                    how = f"killed by signal {-exitcode}" if exitcode is not None and exitcode < 0 else \
                        f"exit code {exitcode}"
                    result = WorkerDied(f"the worker process running this job died ({how})")
                    if pending:
                        self.idle.append(self._start())
                if not isinstance(result, JobReturn):
                    overrides = dict(jobs)[idx]
                    error = result if isinstance(result, WorkerDied) else LauncherError(result)
                    log.error(f"job #{idx} ({' '.join(filter_overrides(overrides))}): {error}")
                    result = _record_error(self.launcher, idx, overrides, error)
                results[idx] = result
        return results


def _record_error(launcher: Any, idx: int, overrides: Sequence[str], error: Exception) -> JobReturn:
    """The error row of a job this launcher could not run to its JobReturn (its worker died, composing
    failed there), as vsrun's task writes one for an error inside a job: ``metrics.json`` with status
    ``error`` (unless the job got that far) and ``.hydra/overrides.yaml`` for the summary's override
    columns. Returned as a completed job, so that the sweep goes on to its summary."""
    from vsrun.outputs.io import atomic_write_json, atomic_write_text

    cfg = _job_config(launcher.hydra_context, launcher.config, idx, overrides)
    out = Path(str(cfg.hydra.sweep.dir)) / str(cfg.hydra.sweep.subdir)
    metrics = {"status": "error", "reason": f"{type(error).__name__}: {error}"}
    (out / ".hydra").mkdir(parents=True, exist_ok=True)
    if not (out / ".hydra" / "overrides.yaml").exists():
        atomic_write_text(out / ".hydra" / "overrides.yaml", OmegaConf.to_yaml(OmegaConf.create(list(overrides))))
    if not (out / "metrics.json").exists():
        atomic_write_json(out / "metrics.json", metrics)
    ret = JobReturn(overrides=list(overrides), cfg=cfg, working_dir=str(out), status=JobStatus.COMPLETED)
    ret.return_value = metrics
    return ret


def _preload() -> None:
    """What every job needs, loaded once here so that forked workers inherit it: the episode's modules,
    the Parquet writer (pandas, pyarrow) and the compiled kernels (about 1 s a process would otherwise
    pay on its first job)."""
    from vsrun import jit
    from vsrun.episode import loop  # noqa: F401  (imports MuJoCo, Pinocchio and the control stack)
    from vsrun.outputs import tables  # noqa: F401

    jit.warm()
    # Everything loaded so far lives as long as the workers: out of the collector's reach, the workers'
    # full collections no longer walk the kernels' objects, nor touch (copy) the pages they share.
    gc.freeze()


def workers(n_jobs: int, jobs: int) -> int:
    """The pool size: ``n_jobs`` (<= 0: one per core, as joblib's -1), never more than there are jobs."""
    n = n_jobs if n_jobs > 0 else (os.cpu_count() or 1)
    return max(1, min(n, jobs))


def launch(launcher: Any, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> list[JobReturn]:
    """Hydra's ``Launcher.launch``: run the jobs, return their ``JobReturn``s in job order."""
    setup_globals()
    configure_log(launcher.config.hydra.hydra_logging, launcher.config.hydra.verbose)
    sweep_dir = Path(str(launcher.config.hydra.sweep.dir))
    sweep_dir.mkdir(parents=True, exist_ok=True)
    size = workers(int(launcher.n_jobs), len(job_overrides))
    method = start_method(launcher.start_method)
    log.info(f"vsrun launcher: {len(job_overrides)} jobs on {size} {method}ed workers, sweep output dir: {sweep_dir}")
    jobs = [(initial_job_idx + i, list(o)) for i, o in enumerate(job_overrides)]
    for idx, overrides in jobs:
        log.info(f"\t#{idx} : {' '.join(filter_overrides(overrides))}")
    if method == "fork":
        _preload()
    pool = _Pool(launcher, size, method)
    try:
        results = pool.run(jobs)
    except BaseException:  # Ctrl-C or a bug here: no worker outlives the sweep
        pool.stop(kill=True)
        raise
    pool.stop()
    return [results[idx] for idx, _ in jobs]
