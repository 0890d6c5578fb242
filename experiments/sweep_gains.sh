#!/usr/bin/env bash
# Example sweep (docs/sweeps.md): case 1 over the visual-task gain gamma1 = 1, 3, 5 and the fuzzy
# planner on/off, 6 episodes in local parallel jobs (joblib launcher, one worker per core by default).
# Every job writes its own directory outputs/multirun/<date>/<time>-case1/<job>/ (config.yaml,
# metrics.json, timeseries.parquet, figures/); summary.csv/summary.parquet (one row per episode, the
# swept keys as columns) are written there and printed when the sweep ends.
# Usage: experiments/sweep_gains.sh [HYDRA OVERRIDES...]   e.g. hydra.launcher.n_jobs=2 record=save
# Exit code: 0 if every job ran (converged or not), 1 if any job errored.
source "$(dirname "$0")/_common.sh"
exec "$VSRUN" case1 -m gains.gamma1=1,3,5 fuzzy=on,off hydra/launcher=joblib record=off "$@"
