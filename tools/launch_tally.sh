#!/usr/bin/env bash
# launch_tally.sh [options] MODE RUNS OUT [-- LAUNCH_ARGS...]: the issue 25 launch
# figures with the real `ros2 launch` (not in the PyPI wheels: a ROS 2 install or a
# scratch venv with ros2cli/launch/launch_ros, DEVELOPERS.md), RUNS times, one line each
# and a tally; every run judged by tools/check_launch_bag.py from its bag and log.
#
#   MODE complete: `ros2 launch piezo_openloop openloop.launch.py bag:=OUT/run_K
#                  LAUNCH_ARGS` runs to its end (every node status 0, every sample in
#                  the bag)
#   MODE ctrlc:    the same with a scenario of --duration s (realtime pacing), SIGINT to
#                  the launch's process group (as Ctrl-C in a terminal) --stop-after s
#                  after the generator's "publishing from" line (the generator exits 1,
#                  every other node 0, the bag holds every sample it published up to
#                  the stop on every chain topic)
# Options:
#   --ros DIR      activate DIR/bin/activate (a venv with ros2 launch) or source
#                  DIR/setup.bash (a ROS 2 install); required
#   --ws DIR       colcon install space with piezo_openloop (DIR/local_setup.bash);
#                  required
#   --domain N     ROS_DOMAIN_ID (default 3)
#   --graph G      open_loop (default) or closed_loop: passed as graph:=G, and the graph
#                  the bag is checked against
#   --duration S   scenario.duration_s: ctrlc: of a realtime 60 um step (default 20);
#                  complete: of the config's own scenario (default: the launch's default
#                  scenario file, config/scenarios/default.yaml)
#   --stop-after S ctrlc: seconds from "publishing from" to the SIGINT (default 6)
#   --load L       keep the 1-min load average near L with busy loops (bash `while :`,
#                  each started with setsid, one at a time between runs, at most
#                  --max-busy; killed at exit by their own process ids); 0 = none (default)
#   --max-busy K   (default 8)
#   --timeout S    a launch still running after S s is a failure (default 600)
# Example (the figures of DEVELOPERS.md "Launch figures"):
#   tools/launch_tally.sh --ros /tmp/ros2venv --ws ~/ws/install --load 15 \
#       --graph closed_loop complete 10 /tmp/tally_closed
set -o pipefail
here=$(cd "$(dirname "$0")" && pwd)
ros="" ws="" domain=3 graph=open_loop duration="" stop_after=6 load=0 max_busy=8 timeout_s=600
while [ $# -gt 0 ]; do
  case "$1" in
    --ros) ros=$2; shift 2 ;;
    --ws) ws=$2; shift 2 ;;
    --domain) domain=$2; shift 2 ;;
    --graph) graph=$2; shift 2 ;;
    --duration) duration=$2; shift 2 ;;
    --stop-after) stop_after=$2; shift 2 ;;
    --load) load=$2; shift 2 ;;
    --max-busy) max_busy=$2; shift 2 ;;
    --timeout) timeout_s=$2; shift 2 ;;
    -*) echo "launch_tally.sh: unknown option $1" >&2; exit 2 ;;
    *) break ;;
  esac
done
[ $# -ge 3 ] || { echo "usage: launch_tally.sh --ros DIR --ws DIR [options] MODE RUNS OUT [-- ARGS]" >&2; exit 2; }
mode=$1 runs=$2 out=$(realpath -m "$3"); shift 3
[ "${1:-}" = "--" ] && shift
case "$mode" in complete|ctrlc) ;; *) echo "launch_tally.sh: MODE is complete or ctrlc" >&2; exit 2 ;; esac
[ -n "$ros" ] && [ -n "$ws" ] || { echo "launch_tally.sh: --ros and --ws are required" >&2; exit 2; }
if [ -f "$ros/bin/activate" ]; then
  source "$ros/bin/activate"
  export AMENT_PREFIX_PATH="$ros${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
else
  source "$ros/setup.bash"
fi
source "$ws/local_setup.bash"
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=$domain PYTHONUNBUFFERED=1
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1
mkdir -p "$out"

busy=()
stop_busy() { for p in "${busy[@]}"; do kill -- "-$p" 2>/dev/null; done; busy=(); }
trap stop_busy EXIT
load1() { cut -d' ' -f1 /proc/loadavg; }
adjust_load() {  # one busy loop more or less, toward --load
  [ "$load" = 0 ] && return
  local now; now=$(load1)
  if awk "BEGIN{exit !($now < $load - 2)}" && [ ${#busy[@]} -lt "$max_busy" ]; then
    setsid bash -c 'while :; do :; done' & busy+=($!)
  elif awk "BEGIN{exit !($now > $load + 3)}" && [ ${#busy[@]} -gt 0 ]; then
    kill -- "-${busy[-1]}" 2>/dev/null; unset 'busy[-1]'
  fi
}
if [ "$load" != 0 ]; then  # the first loops, started apart
  for _ in $(seq "$max_busy"); do adjust_load; sleep 8; done
fi

args=(graph:="$graph")
check=(--graph "$graph")
if [ "$mode" = ctrlc ]; then
  cat > "$out/scenario.yaml" <<EOF
/**/reference_generator:
  ros__parameters:
    pacing: realtime
    scenario:
      type: step
      amplitude_m: 60.0e-6
      start_time_s: 0.1
      duration_s: ${duration:-20}
EOF
  args+=(scenario:="$out/scenario.yaml")
  check+=(--stopped)
elif [ -n "$duration" ]; then  # the config's own scenario, this long
  printf '/**/reference_generator:\n  ros__parameters:\n    scenario:\n      duration_s: %s\n' \
    "$duration" > "$out/scenario.yaml"
  args+=(scenario:="$out/scenario.yaml")
fi
ok=0
for k in $(seq "$runs"); do
  adjust_load
  bag=$out/run_$k log=$out/run_$k.log
  rm -rf "$bag" "$log"
  l0=$(load1) t0=$(date +%s)
  # job control on for this one job: its own process group (pid = pgid), and SIGINT
  # not ignored (bash makes a background job ignore SIGINT without job control: the
  # launch would then not see the Ctrl-C its nodes see)
  set -m
  ros2 launch piezo_openloop openloop.launch.py "${args[@]}" bag:="$bag" "$@" > "$log" 2>&1 &
  pid=$!
  set +m
  if [ "$mode" = ctrlc ]; then
    for _ in $(seq $((timeout_s * 5))); do
      grep -q "publishing from" "$log" && break
      kill -0 $pid 2>/dev/null || break
      sleep 0.2
    done
    sleep "$stop_after"
    kill -INT -- "-$pid" 2>/dev/null
  fi
  for _ in $(seq "$timeout_s"); do kill -0 $pid 2>/dev/null || break; sleep 1; done
  if kill -0 $pid 2>/dev/null; then
    echo "timeout after $timeout_s s" >> "$log"; kill -KILL -- "-$pid" 2>/dev/null
  fi
  wait $pid; rc=$?
  line=$(python3 "$here/check_launch_bag.py" "$bag" "$log" "${check[@]}" 2>&1 | tail -1)
  # complete: the launch's own status 0 too (after SIGINT it is launch's to choose)
  [ "${line#*: OK}" != "$line" ] && { [ "$mode" = ctrlc ] || [ $rc = 0 ]; } && ok=$((ok + 1))
  echo "$mode $k: launch rc $rc, $(( $(date +%s) - t0 )) s, load $l0 -> $(load1)," \
    "busy loops ${#busy[@]}; $line"
done
echo "$mode ${args[*]} $*: $ok of $runs as documented"
