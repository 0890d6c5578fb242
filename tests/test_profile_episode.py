"""experiments/profile_episode.py: the sampling profile of the control loop, run as users run it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "experiments" / "profile_episode.py"
sys.path.insert(0, str(SCRIPT.parent))
import profile_episode  # noqa: E402


def test_top_entries_reads_only_the_loop(tmp_path):
    raw = tmp_path / "raw.txt"
    raw.write_text(
        "<module> (x.py:1);main (x.py:5);Episode.run (vsrun/episode/loop.py:210);World.step (w.py:9) 30\n"
        "<module> (x.py:1);main (x.py:5);Episode.run (vsrun/episode/loop.py:230);log (l.py:3) 10\n"
        "<module> (x.py:1);Episode.run (vsrun/episode/loop.py:230) 10\n"
        "<module> (x.py:1);import (y.py:2) 50\n")
    total, inclusive, own = profile_episode.top_entries(raw)
    assert total == 50  # the import outside the loop is not counted
    assert inclusive[0] == (100.0, "Episode.run (vsrun/episode/loop.py)")
    assert dict((name, pct) for pct, name in inclusive)["World.step (w.py)"] == 60.0
    assert dict((name, pct) for pct, name in own) == {"World.step (w.py)": 60.0, "log (l.py)": 20.0,
                                                      "Episode.run (vsrun/episode/loop.py)": 20.0}


def test_profile_script_end_to_end(tmp_path):
    out = tmp_path / "prof" / "case2.txt"
    proc = subprocess.run([sys.executable, str(SCRIPT), "case2", "scenario.duration_s=2", "--repeats", "1",
                           "--rate", "200", "--top", "5", "--out", str(out)],
                          capture_output=True, text=True, cwd=tmp_path, timeout=600)
    if proc.returncode == 1 and "ptrace" in proc.stderr.lower():
        pytest.skip("py-spy may not trace processes here (ptrace restricted)")
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.splitlines()
    assert lines[0].startswith("case2 scenario.duration_s=2: ") and "samples in Episode.run" in lines[0]
    assert "-- inclusive (% of the loop)" in lines and "-- self (% of the loop)" in lines
    assert "100.0  Episode.run (vsrun/episode/loop.py)" in [line.strip() for line in lines]
    assert out.is_file() and out.stat().st_size > 0


def test_profile_script_refuses_bad_arguments(tmp_path):
    proc = subprocess.run([sys.executable, str(SCRIPT), "case1", "--repeats", "0"], capture_output=True,
                          text=True, cwd=tmp_path)
    assert proc.returncode == 2 and "--repeats" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
