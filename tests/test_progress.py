"""The progress helper: a bar on a terminal, nothing in CI, pipes or worker processes; bounded redraws."""

from __future__ import annotations

import io
import multiprocessing

import pytest

from vsrun.app import progress as progress_mod
from vsrun.app.progress import ENV_VAR, progress, progress_enabled


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def clean_env(monkeypatch):
    for var in (ENV_VAR, "CI", "TERM"):
        monkeypatch.delenv(var, raising=False)
    return monkeypatch


def test_terminal_only(clean_env):
    assert progress_enabled(FakeTTY())
    assert not progress_enabled(io.StringIO())  # a log file or a pipe


@pytest.mark.parametrize("value", ["true", "1", "yes"])
def test_quiet_in_ci(clean_env, value):
    clean_env.setenv("CI", value)
    assert not progress_enabled(FakeTTY())


def test_ci_false_and_dumb_terminal(clean_env):
    clean_env.setenv("CI", "false")
    assert progress_enabled(FakeTTY())
    clean_env.setenv("TERM", "dumb")
    assert not progress_enabled(FakeTTY())


def test_env_var_forces(clean_env):
    clean_env.setenv("CI", "true")
    clean_env.setenv(ENV_VAR, "1")
    assert progress_enabled(io.StringIO())
    clean_env.setenv(ENV_VAR, "0")
    assert not progress_enabled(FakeTTY())


def _child_enabled(queue) -> None:
    queue.put(progress_enabled(FakeTTY()))


def test_off_in_worker_processes(clean_env):
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    p = ctx.Process(target=_child_enabled, args=(queue,))
    p.start()
    enabled = queue.get(timeout=60)
    p.join(timeout=60)
    assert enabled is False


def test_disabled_is_noop_and_silent(clean_env):
    out = io.StringIO()
    with progress(10.0, "case1", stream=out) as tick:
        for i in range(1000):
            tick(i * 0.01)
    assert tick is progress_mod._noop
    assert out.getvalue() == ""


def test_enabled_draws_with_bounded_redraws(clean_env, monkeypatch):
    from rich.progress import Progress

    calls = []
    original = Progress.update

    def counting(self, *args, **kwargs):
        calls.append(kwargs.get("completed"))
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Progress, "update", counting)
    out = FakeTTY()
    with progress(15.0, "case1", stream=out, steps=50) as tick:
        for i in range(15001):  # a 1 kHz episode of 15 s
            tick(i * 1e-3)
    assert 2 <= len(calls) <= 52
    assert calls[-1] == pytest.approx(15.0)
    assert "case1" in out.getvalue()


def test_zero_total_is_noop(clean_env):
    with progress(0.0, "x", enabled=True, stream=FakeTTY()) as tick:
        tick(1.0)
    assert tick is progress_mod._noop
