#!/usr/bin/env bash
# Compares the planners of the desired variance during interaction (section IV.A) on both case studies:
# hold (desired values held), fuzzy (the Mamdani planner, conf/fuzzy/on.yaml) and gradient (the analytic
# sensitivity of the obstacle distance to the desired variance), as one multirun (6 episodes), then the
# summary table: minimum distance, relaxed/resume times, camera retraction/approach during interaction.
# Usage: experiments/compare_planners.sh [HYDRA OVERRIDES...]   e.g. fuzzy=aggressive
# Exit code: 0 if every episode ran (converged or not), 1 if any job errored.
source "$(dirname "$0")/_common.sh"
sweep_dir="outputs/multirun/$(date +%Y-%m-%d)/$(date +%H-%M-%S)-compare_planners"
status=0
"$VSRUN" run -m experiment=case1,case2 planner=hold,fuzzy,gradient \
  hydra/launcher=joblib "hydra.sweep.dir=$sweep_dir" record=off "$@" || status=$?
if [[ -d "$sweep_dir" ]]; then
  echo
  "$VSRUN" summarize "$sweep_dir" || status=$?
fi
exit "$status"
