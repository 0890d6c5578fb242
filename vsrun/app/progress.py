"""Progress bars for long work: drawn on a terminal, silent in CI logs, pipes and worker processes.

The episode loop does not know about terminals. It takes an optional ``on_progress(done)`` callable and
calls it once per control step with the simulated time; :func:`progress` hands out that callable::

    with progress(cfg.scenario.duration_s, "case1") as tick:
        result = run_episode(spec, on_progress=tick)

When bars are off (see :func:`progress_enabled`) ``tick`` is a no-op and rich is never imported. When
on, the bar is drawn on stderr (stdout keeps the headline lines scripts parse), it is redrawn at most
``steps`` times over the whole run whatever the control rate, and it is removed when the run ends.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import sys
from collections.abc import Callable, Iterator
from typing import TextIO

__all__ = ["progress", "progress_enabled", "ENV_VAR"]

# VSRUN_PROGRESS=1 forces bars on, VSRUN_PROGRESS=0 forces them off; unset: automatic.
ENV_VAR = "VSRUN_PROGRESS"
_FALSE = ("", "0", "false", "no", "off")


def progress_enabled(stream: TextIO | None = None) -> bool:
    """Whether to draw a bar on ``stream`` (default stderr).

    Off when ``VSRUN_PROGRESS`` says so, when ``CI`` is set to a true value (GitHub Actions, GitLab,
    ...), when the stream is not a terminal (log files, pipes, Ray workers), when ``TERM=dumb``, and in
    a child process (joblib/loky workers inherit the terminal: parallel bars would garble it).
    """
    forced = os.environ.get(ENV_VAR)
    if forced is not None and forced.strip() != "":
        return forced.strip().lower() not in _FALSE
    if os.environ.get("CI", "").strip().lower() not in _FALSE:
        return False
    if os.environ.get("TERM") == "dumb" or multiprocessing.parent_process() is not None:
        return False
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # closed or not a real file
        return False


def _noop(done: float, note: str | None = None) -> None:
    pass


@contextlib.contextmanager
def progress(total: float, description: str = "", *, unit: str = "s", enabled: bool | None = None,
             stream: TextIO | None = None, steps: int = 200, digits: int = 1) -> Iterator[Callable[..., None]]:
    """Yield ``tick(done, note=None)``: report that ``done`` out of ``total`` (in ``unit``) is finished;
    ``note`` (e.g. a running count) is shown right of the bar until the next note.

    Args:
        total: the amount of work (simulated seconds of an episode, number of jobs...), > 0.
        description: shown left of the bar.
        enabled: None picks :func:`progress_enabled` for ``stream``.
        stream: where to draw (default stderr).
        steps: the bar is redrawn at most this many times (``tick`` is cheap between redraws).
        digits: decimals of the done/total counts (0 for whole jobs or passes).
    """
    stream = sys.stderr if stream is None else stream
    if not (enabled if enabled is not None else progress_enabled(stream)) or not total > 0:
        yield _noop
        return

    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

    total = float(total)
    stride = total / max(int(steps), 1)
    bar = Progress(
        TextColumn("{task.description}"), BarColumn(),
        TextColumn(f"{{task.completed:.{digits}f}}/{{task.total:.{digits}f}} {unit}"),
        TimeElapsedColumn(), TimeRemainingColumn(), TextColumn("{task.fields[note]}"),
        console=Console(file=stream), transient=True, auto_refresh=False,
    )
    task = bar.add_task(description, total=total, note="")
    next_at = 0.0

    def tick(done: float, note: str | None = None) -> None:
        nonlocal next_at
        if done >= next_at or done >= total:
            fields = {} if note is None else {"note": note}
            bar.update(task, completed=min(float(done), total), refresh=True, **fields)
            next_at = done + stride

    with bar:
        yield tick
