#!/usr/bin/env bash
# Compares the paper's controller with the baselines on both case studies (section IV.B): one multirun
# over experiment=case1,case2 x controller=paper,ibvs,abandon,additive,extended (10 episodes, joblib workers),
# then the summary table (status, final error, convergence time, minimum distance, relaxed/resume
# times...) printed and written as summary.csv/summary.parquet in the sweep directory.
#   paper     eq. (24): repulsion in the null space of the kept visual features (s1)
#   ibvs      eq. (27): the full visual task only, no safety term
#   abandon   the visual task is dropped for pure repulsion while nu2 > abandon_threshold
#   additive  the full visual task plus the repulsion velocity, no prioritisation
#   extended  vsrun's extension of eq. (24): anticipating proximity, pivot repulsion, posture term
# Usage: experiments/compare_controllers.sh [HYDRA OVERRIDES...]  e.g. hydra.launcher.n_jobs=4
# Exit code: 0 if every episode ran (converged or not), 1 if any job errored (see the table).
source "$(dirname "$0")/_common.sh"
sweep_dir="outputs/multirun/$(date +%Y-%m-%d)/$(date +%H-%M-%S)-compare_controllers"
status=0
"$VSRUN" run -m experiment=case1,case2 controller=paper,ibvs,abandon,additive,extended \
  hydra/launcher=joblib "hydra.sweep.dir=$sweep_dir" record=off "$@" || status=$?
if [[ -d "$sweep_dir" ]]; then
  echo
  "$VSRUN" summarize "$sweep_dir" || status=$?
fi
exit "$status"
