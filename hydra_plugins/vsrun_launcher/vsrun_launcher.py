"""``hydra/launcher=vsrun``: a sweep's jobs on long-lived worker processes forked after vsrun's imports
and kernel load (see :mod:`vsrun.app.launcher`). Hydra finds launchers only in the ``hydra_plugins``
namespace, hence this thin module. ``n_jobs``: the number of workers (-1: one per core);
``start_method``: ``fork`` or ``spawn`` (null: fork where the platform has it)."""

# No ``from __future__ import annotations``: Hydra's plugin scan runs this module before it is in
# sys.modules, where dataclasses cannot resolve string annotations.
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Optional

from hydra.core.config_store import ConfigStore
from hydra.core.utils import JobReturn
from hydra.plugins.launcher import Launcher
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig


@dataclass
class VsrunLauncherConf:
    _target_: str = "hydra_plugins.vsrun_launcher.vsrun_launcher.VsrunLauncher"
    n_jobs: int = -1  # worker processes; <= 0: one per core
    start_method: Optional[str] = None  # fork | spawn; null: fork where available  # noqa: UP045 (Hydra's schema)


ConfigStore.instance().store(group="hydra/launcher", name="vsrun", node=VsrunLauncherConf, provider="vsrun")


class VsrunLauncher(Launcher):
    def __init__(self, n_jobs: int = -1, start_method: Optional[str] = None) -> None:  # noqa: UP045
        self.n_jobs = n_jobs
        self.start_method = start_method
        self.config: DictConfig | None = None
        self.task_function: TaskFunction | None = None
        self.hydra_context: HydraContext | None = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        from vsrun.app.launcher import start_method

        start_method(self.start_method)  # a bad value fails here, before the sweep writes anything
        self.config = config
        self.task_function = task_function
        self.hydra_context = hydra_context

    def launch(self, job_overrides: Sequence[Sequence[str]], initial_job_idx: int) -> Sequence[JobReturn]:
        from vsrun.app.launcher import launch

        return launch(self, job_overrides, initial_job_idx)

    def __getstate__(self) -> dict[str, Any]:  # the launcher itself never travels to the workers
        return {"n_jobs": self.n_jobs, "start_method": self.start_method}
