# Sourced by the experiment scripts: which vsrun to call, and headless rendering by default.
# VSRUN=/path/to/vsrun overrides the command (default: `vsrun` on PATH, else the repo's .venv).
set -uo pipefail
export MUJOCO_GL="${MUJOCO_GL:-egl}"
if [[ -z "${VSRUN:-}" ]]; then
  if command -v vsrun >/dev/null 2>&1; then
    VSRUN=vsrun
  else
    VSRUN="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)/.venv/bin/vsrun"
  fi
fi

# run_case CASE [OVERRIDES...]: run one preset, then print where its figures are. Exit code: vsrun's
# (0 converged, 1 the episode ended otherwise, 2 bad input).
run_case() {
  local case="$1"; shift
  local log status=0 dir
  log="$(mktemp)"
  "$VSRUN" "$case" "$@" | tee "$log" || status=$?
  dir="$(sed -n 's/^outputs: //p' "$log" | tail -n 1)"
  rm -f "$log"
  if [[ -z "$dir" ]]; then
    echo "$case: no run directory (vsrun exit code $status)" >&2
    return "$(( status == 0 ? 1 : status ))"
  fi
  echo "run directory: $dir"
  echo "figures:       $dir/figures"
  [[ -d "$dir/figures" ]] && ls -1 "$dir/figures" | sed 's/^/  /'
  [[ -f "$dir/recording.rrd" ]] && echo "recording:     vsrun view $dir/recording.rrd"
  return "$status"
}
