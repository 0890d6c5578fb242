#!/usr/bin/env bash
# The limits of the published law (issue #4): the obstacle of each case study passes at 0.36 (the
# presets), 0.5, 0.7 and 1.0 m/s along the same straight line, centred on the same instant, with the
# paper's controller and vsrun's `extended` law (anticipating proximity, pivot, posture). One episode
# per combination, then one table of all of them (minimum distance, safety_violated, resume time).
# Usage: experiments/obstacle_speed.sh [HYDRA OVERRIDES...]
# Exit code: 0 if every episode ran (converged or not), 1 otherwise.
source "$(dirname "$0")/_common.sh"
root="outputs/obstacle_speed/$(date +%Y-%m-%d)/$(date +%H-%M-%S)"
declare -A line=(  # start and end points (x y z, m) of the pass in each case study
  [case1]="0.16 -0.9 0.822 0.16 0.9 0.822"
  [case2]="0.67 -0.9 0.57 0.67 0.9 0.57"
)
status=0
for case in case1 case2; do
  read -r x0 y0 z0 x1 y1 z1 <<<"${line[$case]}"
  for speed in 0.36 0.5 0.7 1.0; do
    t0=$(awk -v v="$speed" 'BEGIN { printf "%.4f", 5.5 - 0.9 / v }')
    t1=$(awk -v v="$speed" 'BEGIN { printf "%.4f", 5.5 + 0.9 / v }')
    pass="scenario.obstacles=[{radius:0.06,waypoints:[[$t0,$x0,$y0,$z0],[$t1,$x1,$y1,$z1]]}]"
    for controller in paper extended; do
      "$VSRUN" "$case" "controller=$controller" "$pass" record=off \
        "hydra.run.dir=$root/$case-$controller-$speed" "$@" >/dev/null
      rc=$?
      (( rc > 1 )) && status=1  # 1 is an episode that did not converge: still a row of the table
    done
  done
done
"$VSRUN" summarize "$root" || status=1
exit "$status"
