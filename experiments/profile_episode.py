"""Where an episode's time goes: a sampling profile (py-spy) of the control loop, top entries printed.

    python experiments/profile_episode.py [case1|case2] [OVERRIDES...] [--repeats N] [--rate HZ] [--out FILE]

The script re-runs itself under ``py-spy record`` (a dev dependency), runs the case ``N`` times in one
process after one warm-up episode (so imports, model building and numba loading are outside the measured
loop), and prints the functions that hold the most samples inside ``Episode.run``: inclusive (the
function and what it calls) and self (the function's own lines), in % of the loop's samples. The raw
stacks go to ``--out`` (default ``outputs/profile/<case>.txt``) for flame-graph tools. Samples are of wall
time: on a shared machine, compare shares of one run rather than absolute counts across runs.
"""

from __future__ import annotations

import argparse
import collections
import os
import shutil
import subprocess
import sys
from pathlib import Path

ROOT_FRAME = "Episode.run"


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line naming the bad argument, exit 2 (no usage block)
        self.exit(2, f"profile_episode: {message}\n")


def _parse(argv: list[str]) -> argparse.Namespace:
    p = _Parser(description=__doc__.split("\n\n")[0])
    p.add_argument("case", nargs="?", default="case1", choices=("case1", "case2"))
    p.add_argument("overrides", nargs="*", help="Hydra overrides, e.g. controller=qp robot=camera")
    p.add_argument("--repeats", type=int, default=8, help="episodes profiled (after one warm-up)")
    p.add_argument("--rate", type=int, default=1000, help="py-spy samples per second")
    p.add_argument("--top", type=int, default=25, help="entries printed per table")
    p.add_argument("--out", type=Path, default=None, help="raw py-spy stacks (default outputs/profile/<case>.txt)")
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.repeats < 1 or args.rate < 1 or args.top < 1:
        p.error("--repeats, --rate and --top must be positive")
    return args


def _run_episodes(case: str, overrides: list[str], repeats: int) -> None:
    import vsrun
    from vsrun import jit
    from vsrun.episode.loop import Episode

    spec = vsrun.compose_spec(case, overrides)
    jit.warm()  # numba kernels loaded before any episode: no loading inside Episode.run
    Episode(spec).run()  # warm-up: in-process caches filled (sampled too, like any episode)
    for _ in range(repeats):
        episode = Episode(spec)
        try:
            episode.run()
        finally:
            episode.close()


def top_entries(raw: Path, root: str = ROOT_FRAME, n: int = 25) -> tuple[int, list[tuple[float, str]],
                                                                          list[tuple[float, str]]]:
    """(samples inside ``root``, top inclusive, top self) from py-spy's raw output (``frames count`` lines);
    shares in % of the samples inside ``root``, functions named ``name (file)``."""
    inclusive: collections.Counter[str] = collections.Counter()
    own: collections.Counter[str] = collections.Counter()
    total = 0
    for line in raw.read_text().splitlines():
        stack, _, count = line.rpartition(" ")
        if not stack or not count.isdigit():
            continue
        frames = stack.split(";")
        start = next((i for i, f in enumerate(frames) if f.startswith(root + " ")), None)
        if start is None:
            continue
        frames = frames[start:]
        samples = int(count)
        total += samples
        names = [f.rsplit(":", 1)[0] + ")" if f.endswith(")") and ":" in f else f for f in frames]
        own[names[-1]] += samples
        for name in set(names):
            inclusive[name] += samples
    if total == 0:
        return 0, [], []

    def share(counter: collections.Counter[str]) -> list[tuple[float, str]]:
        return [(100.0 * c / total, name) for name, c in counter.most_common(n)]

    return total, share(inclusive), share(own)


def main(argv: list[str]) -> int:
    args = _parse(argv)
    if args.child:
        _run_episodes(args.case, args.overrides, args.repeats)
        return 0
    spy = shutil.which("py-spy") or str(Path(sys.executable).with_name("py-spy"))
    if not Path(spy).exists():
        print("profile_episode: py-spy not found (install the dev extra: make install)", file=sys.stderr)
        return 2
    out = args.out or Path("outputs") / "profile" / f"{args.case}.txt"
    out.parent.mkdir(parents=True, exist_ok=True)
    child = [sys.executable, __file__, args.case, *args.overrides, "--repeats", str(args.repeats), "--child"]
    # --nonblocking: py-spy reads the stacks without pausing the process, which keeps its overhead low
    cmd = [spy, "record", "--nonblocking", "-r", str(args.rate), "-f", "raw", "-o", str(out), "--", *child]
    proc = subprocess.run(cmd, env=os.environ.copy(), capture_output=True, text=True)
    if proc.returncode != 0:
        print(f"profile_episode: the profiled run failed (exit {proc.returncode}): "
              f"{proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ''}", file=sys.stderr)
        return 1
    total, inclusive, own = top_entries(out, n=args.top)
    if total == 0:
        print(f"profile_episode: no sample inside {ROOT_FRAME} in {out}", file=sys.stderr)
        return 1
    label = " ".join([args.case, *args.overrides])
    print(f"{label}: {total} samples in {ROOT_FRAME} ({args.repeats} episodes at {args.rate} Hz); raw stacks {out}")
    for title, rows in (("inclusive", inclusive), ("self", own)):
        print(f"-- {title} (% of the loop)")
        for pct, name in rows:
            print(f"{pct:6.1f}  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
