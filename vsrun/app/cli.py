"""The ``vsrun`` command line (Typer in front, Hydra behind).

Episode commands rebuild ``sys.argv`` as ``[prog, <hydra flags>, experiment=<preset>, <overrides>]`` and call
an ordinary ``@hydra.main`` function, so Hydra owns launchers, run/sweep directories, callbacks and
``--cfg``. Every failure a user can cause ends in one line on stderr and a non-zero exit (``--debug``
shows the traceback).
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import typer

from vsrun import __version__
from vsrun.errors import VsrunError

app = typer.Typer(
    name="vsrun",
    help="Image-moment visual servoing with safe human-robot interaction: run, sweep, inspect, view.",
    no_args_is_help=True,
    epilog=("Examples: vsrun case1 | vsrun case2 fuzzy=off | vsrun case1 -m gains.gamma1=1,3,5 "
            "hydra/launcher=joblib | vsrun inspect case1 --json | vsrun summarize DIR | vsrun view FILE.rrd"),
    add_completion=False,
    pretty_exceptions_enable=False,
)

# Exit code of a single run whose episode converged (or a campaign without failed episodes) but one of whose
# outputs (figure, snapshots, recording, table) failed; 1 (the episode did not converge) takes precedence.
OUTPUT_FAILED = 4
EPISODE_CONTEXT = {"allow_extra_args": True, "ignore_unknown_options": True}
PRESETS = ("case1", "case2")


def _version(value: bool) -> None:
    if value:
        typer.echo(f"vsrun {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """vsrun: experiment runner for IBVS with safe interaction."""


def _fail(message: str, code: int = 2) -> None:
    typer.echo(f"vsrun: error: {message}", err=True)
    raise typer.Exit(code)


@contextlib.contextmanager
def _errors(debug: bool) -> Iterator[None]:
    """The one error boundary of every command: a user's mistake is one line and exit 2, a bug one line
    and exit 3 (``--debug`` re-raises both with their traceback)."""
    try:
        yield
    except (typer.Exit, KeyboardInterrupt):
        raise
    except Exception as e:
        _report(e, debug)


def _report(e: Exception, debug: bool) -> None:
    """``e`` as one line and its exit code: 2 for a user's mistake, 3 for a bug (``--debug``: raised)."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    if debug:
        raise e
    if isinstance(e, HydraException | OmegaConfBaseException | VsrunError):
        _fail(_one_line(e))
    _fail(f"internal error: {type(e).__name__}: {_one_line(e)} (rerun with --debug for the traceback)", 3)


def _one_line(e: BaseException) -> str:
    """The message of ``e`` (and the first line of its cause, where Hydra hides the detail) on one line."""
    text = " ".join(str(e).split()) or type(e).__name__
    text = text.split(" Config search path")[0]  # Hydra appends its whole search path
    cause = e.__cause__ or (None if e.__suppress_context__ else e.__context__)
    if cause is not None:
        detail = str(cause).strip().splitlines()[0] if str(cause).strip() else ""
        if detail and detail not in text:
            text = f"{text} -- {detail}"
    return text


def config_groups() -> dict[str, list[str]]:
    """Every config group of an episode in ``conf/`` and its options (file names); ``campaign/`` is the
    campaign's own config, composed apart (``vsrun campaign``)."""
    from importlib.resources import files

    root = files("vsrun.conf")
    return {d.name: sorted(f.name.removesuffix(".yaml") for f in d.iterdir() if f.name.endswith(".yaml"))
            for d in root.iterdir() if d.is_dir() and not d.name.startswith("_") and d.name != "campaign"}


def _schema_key(key: str) -> str | None:
    """Whether ``key`` is in the episode schema: "typed" (a field of the dataclasses), "free" (inside a
    field typed as a free dict, ``fuzzy``), or None (unknown)."""
    import dataclasses
    import typing

    from vsrun.app.config import VsrunConfig

    node: Any = VsrunConfig
    for part in key.split("[")[0].split("."):
        fields = {f.name: f for f in dataclasses.fields(node)} if dataclasses.is_dataclass(node) else None
        if fields is None:
            return "free" if typing.get_origin(node) is dict else "typed"  # below a list or a leaf
        if part not in fields:
            return None
        node = typing.get_type_hints(node)[part]
    return "typed"


def _check_overrides(overrides: list[str], roots: tuple[str, ...] = ()) -> None:
    """Refuse, naming the key, what Hydra's parser rejects or would pass on to the internals: unparsable
    values, config groups given something other than option names (numbers, booleans, dicts, also in a
    deletion ``~group=value``), deleting a key every episode needs (``~seed``), adding a key the schema
    does not have (``+foo=1``). ``roots``: top-level keys beyond the episode schema that the command composes
    itself (the campaign's ``campaign.*``)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import HydraException

    parser = OverridesParser.create()
    groups = config_groups()
    for text in (t for t in overrides if not t.startswith("-")):
        key = text.partition("=")[0].lstrip("+~")
        try:
            [o] = parser.parse_overrides([text])
            values = list(o.sweep_iterator()) if o.is_sweep_override() else [o.value()]
        except HydraException as e:
            _fail(f"{key}: cannot parse {text!r}: {str(e).splitlines()[0]}")
        except Exception:  # interval sweeps have no iterator; Hydra checks them itself
            continue
        key = o.key_or_group
        if key not in groups:
            if key.split(".")[0].split("/")[0] in ("hydra", *roots) or "/" in key:
                continue  # Hydra's own keys and group paths: Hydra checks them
            kind = _schema_key(key)
            if o.is_delete() and kind == "typed":
                _fail(f"{key}: cannot be deleted (every episode needs it; set a value instead)")
            if (o.is_add() or o.is_force_add() or o.is_delete()) and kind is None:
                _fail(f"{key}: unknown key")
            continue
        if o.is_delete() and values == [None]:
            continue  # ~group: back to the schema's defaults
        for v in values:
            names = v if isinstance(v, list) else [v]
            if not names or not all(isinstance(n, str) for n in names):
                _fail(f"{key}: takes an option name (valid: {', '.join(groups[key])}), got {v!r}")


def _launch(preset: str | None, overrides: list[str], multirun: bool, cfg: str | None, debug: bool) -> None:
    """Run a Hydra job (or sweep) in this process; exit non-zero on bad input or a failed episode."""
    import hydra

    from vsrun.app import job
    from vsrun.app.callbacks import LAST_SWEEP
    from vsrun.app.config import register_configs

    for o in overrides:
        if o.startswith("-") and o not in ("--info", "--help", "-h"):
            _fail(f"unknown option {o!r} (Hydra overrides look like key=value)")
    _check_overrides(overrides)
    register_configs()

    @hydra.main(version_base="1.3", config_path="pkg://vsrun.conf", config_name="config")
    def entry(c):  # an ordinary Hydra app: launchers, output dirs and callbacks come with it
        return job.run_job(c)

    argv = [sys.argv[0]]
    if multirun:
        argv.append("--multirun")
    if cfg:
        argv += ["--cfg", cfg]
    if preset:
        argv.append(f"experiment={preset}")
    argv += overrides
    saved_argv, saved_env = sys.argv, os.environ.get("HYDRA_FULL_ERROR")
    sys.argv = argv
    os.environ["HYDRA_FULL_ERROR"] = "1"  # Hydra re-raises instead of printing its own traceback
    job.LAST_RESULT.clear()
    job.LAST_ERROR.clear()
    LAST_SWEEP.clear()
    try:
        with _errors(debug):
            entry()
    finally:
        sys.argv = saved_argv
        if saved_env is None:
            os.environ.pop("HYDRA_FULL_ERROR", None)
        else:
            os.environ["HYDRA_FULL_ERROR"] = saved_env
    if job.LAST_ERROR:  # a single run's job does not raise (Hydra would add a line of its own): its error
        _report(job.LAST_ERROR[0], debug)
    if multirun and LAST_SWEEP:  # exit-code policy of a sweep: see docs/sweeps.md
        if not LAST_SWEEP["summary"]:
            typer.echo(f"vsrun: error: sweep {LAST_SWEEP['dir']} ended without a summary", err=True)
            raise typer.Exit(1)
        if LAST_SWEEP["failed"]:
            typer.echo(f"vsrun: {LAST_SWEEP['failed']} of {LAST_SWEEP['rows']} jobs failed "
                       f"(status error in {LAST_SWEEP['dir']}/summary.csv)", err=True)
            raise typer.Exit(1)
    status = job.LAST_RESULT.get("status")
    if not multirun and status not in (None, "converged"):
        typer.echo(f"vsrun: episode ended with status {status}: {job.LAST_RESULT.get('reason', '')}", err=True)
        raise typer.Exit(1)
    if not multirun and job.FAILED_OUTPUTS in job.LAST_RESULT:  # each already named on stderr by the job
        raise typer.Exit(OUTPUT_FAILED)


_MULTIRUN = typer.Option(False, "-m", "--multirun", help="Sweep: comma lists in overrides form a grid.")
_CFG = typer.Option(None, "--cfg", help="Print the config instead of running: job | hydra | all.")
_DEBUG = typer.Option(False, "--debug", help="Show tracebacks.")


def _preset_command(preset: str):
    def command(ctx: typer.Context, multirun: bool = _MULTIRUN, cfg: str | None = _CFG,
                debug: bool = _DEBUG) -> None:
        _launch(preset, list(ctx.args), multirun, cfg, debug)

    command.__doc__ = (
        f"Run the paper's {preset} (section IV.B). Extra arguments are Hydra overrides.\n\n"
        f"Examples:\n\n  vsrun {preset}\n\n  vsrun {preset} gains.gamma1=5 fuzzy=off\n\n"
        f"  vsrun {preset} -m gains.gamma1=1,3,5 fuzzy=on,off hydra/launcher=joblib"
    )
    return command


for _preset in PRESETS:
    app.command(_preset, context_settings=EPISODE_CONTEXT)(_preset_command(_preset))


@app.command("run", context_settings=EPISODE_CONTEXT)
def run_cmd(ctx: typer.Context, multirun: bool = _MULTIRUN, cfg: str | None = _CFG, debug: bool = _DEBUG) -> None:
    """Run any episode composed from the config groups (features, scenario, controller, gains, fuzzy,
    estimator, robot, camera, target, record, sim).

    Examples:

      vsrun run scenario=free features=s

      vsrun run 'scenario.obstacles=[{radius:0.06,waypoints:[[0,0.6,-0.5,0.9],[6,0.6,0.5,0.9]]}]'
    """
    _launch(None, list(ctx.args), multirun, cfg, debug)


@app.command("campaign", context_settings=EPISODE_CONTEXT)
def campaign_cmd(
    ctx: typer.Context,
    n: int | None = typer.Option(None, "--n", help="Number of passes (default: campaign.n)."),
    seed: int | None = typer.Option(None, "--seed", help="Seed of the passes (default: campaign.seed)."),
    controllers: str | None = typer.Option(None, "--controllers", help="Comma list, e.g. paper,ibvs,extended."),
    sensing: str | None = typer.Option(None, "--sensing", help="Comma list of sensings, e.g. oracle,tracked: "
                                       "every controller under each (runs named controller@sensing)."),
    workers: int = typer.Option(1, "--workers", help="Parallel worker processes (or Ray CPUs)."),
    backend: str = typer.Option("joblib", "--backend", help="joblib (process pool) or ray."),
    address: str | None = typer.Option(None, "--address", help="Ray cluster address (default: a local one)."),
    resume: Path | None = typer.Option(None, "--resume", help="Finish the campaign in this directory."),
    debug: bool = _DEBUG,
) -> None:
    """The safety campaign: every controller on seeded random obstacle passes (docs/campaign.md).
    Extra arguments are episode overrides (features, gains, fuzzy, ...) and campaign.* keys.

    Examples:

      vsrun campaign --n 200 --workers 2

      vsrun campaign --n 50 --controllers paper,extended features=points campaign.generator.speed_mps=[0.1,0.4]

      vsrun campaign --n 200 --sensing oracle,tracked --controllers qp,extended sensing.latency_s=0.1

      vsrun campaign --resume outputs/campaigns/2026-12-16/03-00-00-000000
    """
    from vsrun.app.campaign import report, resume_campaign, run_campaign

    where: list[Path] = [resume] if resume is not None else []
    try:
        with _errors(debug):
            if resume is not None:
                if ctx.args or n is not None or seed is not None or controllers is not None or sensing is not None:
                    _fail("--resume takes no overrides, --n, --seed, --controllers or --sensing (they are in "
                          "campaign.yaml)")
                outcome = resume_campaign(resume, workers=workers, backend=backend, address=address)
            else:
                for o in ctx.args:
                    if o.startswith("-"):
                        _fail(f"unknown option {o!r} (overrides look like key=value)")
                _check_overrides(list(ctx.args), roots=("campaign",))
                names = [c.strip() for c in controllers.split(",") if c.strip()] if controllers else None
                sensings = [s.strip() for s in sensing.split(",") if s.strip()] if sensing else None
                outcome = run_campaign(list(ctx.args), n=n, seed=seed, controllers=names, sensing=sensings,
                                       workers=workers,
                                       backend=backend, address=address, on_start=where.append)
    except KeyboardInterrupt:
        hint = f": finished passes are kept, go on with vsrun campaign --resume {where[0]}" if where else ""
        typer.echo(f"vsrun: campaign interrupted{hint}", err=True)
        raise typer.Exit(130) from None
    typer.echo(report(outcome))
    for name, reason in outcome.failed_outputs.items():  # the results are written; these outputs are not
        typer.echo(f"vsrun: output {name} failed: {reason}", err=True)
    if outcome.errors:
        typer.echo(f"vsrun: {outcome.errors} episodes failed (status error in {outcome.directory}/results.csv)",
                   err=True)
        raise typer.Exit(1)
    if outcome.failed_outputs:
        raise typer.Exit(OUTPUT_FAILED)


@app.command("summarize")
def summarize_cmd(
    directory: Path = typer.Argument(..., help="A run directory or a sweep directory."),
    debug: bool = _DEBUG,
) -> None:
    """Write summary.csv and summary.parquet (one row per episode, overrides as columns) and print it.

    Example:

      vsrun summarize outputs/multirun/2026-12-13/10-00-00-000000-case1
    """
    from vsrun.outputs.summarize import format_table, summarize

    with _errors(debug):
        table, csv, parquet = summarize(directory)
    typer.echo(format_table(table))
    typer.echo(f"summary: {csv} {parquet}")


@app.command("view")
def view_cmd(
    recording: Path = typer.Argument(..., help="A .rrd file written by an episode."),
    web: bool = typer.Option(False, "--web", help="Serve it to a browser (the bundled web viewer) instead."),
    web_port: int = typer.Option(9090, "--web-port", help="With --web: the viewer's HTTP port."),
    grpc_port: int = typer.Option(9876, "--grpc-port", help="With --web: the recording's gRPC port."),
    debug: bool = _DEBUG,
) -> None:
    """Open the Rerun viewer on a recording (or say how, when this machine has no display); with --web, serve
    it to a browser until Ctrl-C.

    Examples:

      vsrun view outputs/2026-12-13/10-00-00-000000-case1/recording.rrd

      vsrun view --web outputs/2026-12-13/10-00-00-000000-case1/recording.rrd
    """
    from vsrun.outputs.view import open_viewer, serve_web, verify_recording

    with _errors(debug):
        verify_recording(recording)
        if web:
            serve_web(recording, web_port, grpc_port)
        else:
            open_viewer(recording)


@app.command("inspect", context_settings=EPISODE_CONTEXT)
def inspect_cmd(
    ctx: typer.Context,
    preset: str = typer.Argument("case1", help="case1, case2, or none (the plain config)."),
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object."),
    debug: bool = _DEBUG,
) -> None:
    """The desired feature vector, the interaction matrix at the desired pose (eq. 30) and the poses.

    Examples:

      vsrun inspect case1

      vsrun inspect case1 --json features=s
    """
    import json

    from vsrun.app.config import compose_config
    from vsrun.app.inspect import format_inspection, inspect_preset

    if preset not in PRESETS + ("none",):
        _fail(f"unknown preset {preset!r} (valid: {', '.join(PRESETS)}, none)")
    _check_overrides(list(ctx.args))
    with _errors(debug):
        info = inspect_preset(compose_config(None if preset == "none" else preset, list(ctx.args)))
    typer.echo(json.dumps(info, indent=2) if json_out else format_inspection(info))


@app.command("bench", context_settings=EPISODE_CONTEXT)
def bench_cmd(
    ctx: typer.Context,
    json_out: bool = typer.Option(False, "--json", help="Print one JSON object (case 1 headline keys first)."),
    sweep: bool = typer.Option(False, "--sweep", help="Also time a sweep on 2 joblib workers "
                               "(16 episodes unless --sweep-jobs)."),
    sweep_jobs: int = typer.Option(16, "--sweep-jobs", min=4, help="Episodes of the --sweep sweeps."),
    sweep_workers: int = typer.Option(2, "--sweep-workers", min=1, help="Workers of the --sweep sweeps."),
    debug: bool = _DEBUG,
) -> None:
    """Time case 1 and case 2 headless: wall time, real-time factor, per-phase cost of a control step,
    and the ratio to bare MuJoCo stepping of the same model, measured in this process.

    Examples:

      vsrun bench

      vsrun bench --json record=save

      vsrun bench --sweep --sweep-jobs 128

      vsrun bench --sweep --sweep-jobs 40 --sweep-workers 1
    """
    import json

    from vsrun.app.bench import format_report, run_bench

    _check_overrides(list(ctx.args))
    with _errors(debug):
        report = run_bench(list(ctx.args), sweep=sweep, sweep_jobs=sweep_jobs, sweep_workers=sweep_workers)
    typer.echo(json.dumps(report, indent=2) if json_out else format_report(report))


@app.command("fuzzy-plot", context_settings=EPISODE_CONTEXT)
def fuzzy_plot_cmd(
    ctx: typer.Context,
    outdir: Path | None = typer.Option(None, "--out", help="Directory for the PNG files "
                                       "(default: a new outputs/fuzzy/<date>/<time> directory)."),
    overwrite: bool = typer.Option(False, "--overwrite", help="Replace PNG files already in --out."),
    debug: bool = _DEBUG,
) -> None:
    """Draw the fuzzy planner's membership functions and decision surfaces (section IV.A, Figs. 5-8).

    Examples:

      vsrun fuzzy-plot

      vsrun fuzzy-plot fuzzy=aggressive --out outputs/fuzzy-aggressive
    """
    from datetime import datetime

    from vsrun.app.config import compose_config, plain_config
    from vsrun.planning.fuzzy import fuzzy_planner_from_config
    from vsrun.planning.plots import plot_fuzzy

    if outdir is None:
        outdir = Path("outputs/fuzzy") / datetime.now().strftime("%Y-%m-%d/%H-%M-%S-%f")
    elif not overwrite and any(outdir.glob("*.png")):
        _fail(f"{outdir} already holds PNG files; pass --overwrite to replace them")
    overrides = list(ctx.args)
    _check_overrides(overrides)
    if not any(o.startswith("fuzzy=") for o in overrides):
        overrides.append("fuzzy=on")
    with _errors(debug):
        cfg = compose_config(None, overrides)
        paths = plot_fuzzy(fuzzy_planner_from_config(plain_config(cfg)["fuzzy"]), outdir)
    for p in paths:
        typer.echo(str(p))


def main() -> None:
    try:
        app()
    finally:
        # Python's last collection at exit walks every object of the loaded kernels (numba's types and
        # LLVM handles): a noticeable share of every vsrun process's exit, for memory the OS frees anyway.
        gc.freeze()
