"""vsrun.app: the Hydra application: config schema and validation, the Typer CLI, jobs and sweeps,
the benchmark. The only package that imports Hydra."""
