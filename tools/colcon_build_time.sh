#!/bin/bash
# colcon_build_time.sh [DISTRO]: wall and CPU time of `colcon build` of this repository's
# HEAD in a scratch workspace, piezo_openloop alone and with piezo_openloop_interfaces (the
# rosidl package), with the wheels of .venv-DISTRO (default jazzy; `make install` first).
# What the install-space test (test/ros/test_ros2_run_resolution.py) spends on its build.
set -e
distro=${1:-jazzy}
repo=$(git -C "$(dirname "$0")" rev-parse --show-toplevel)
venv=$repo/.venv-$distro
export OPENBLAS_NUM_THREADS=1 OMP_NUM_THREADS=1 AMENT_PREFIX_PATH=$venv
for variant in alone with_interfaces; do
  ws=$(mktemp -d)
  mkdir -p "$ws/src"
  git -C "$repo" archive HEAD --prefix=piezo_openloop/ | tar -x -C "$ws/src"
  paths=(src)
  [ "$variant" = with_interfaces ] && paths+=(src/piezo_openloop/piezo_openloop_interfaces)
  load=$(cut -d' ' -f1 /proc/loadavg)
  TIMEFORMAT="$distro $variant (load $load at start): %R s wall, %U s user + %S s sys CPU"
  time (cd "$ws" && "$venv/bin/colcon" build --base-paths "${paths[@]}" > build.log 2>&1) ||
    { tail -30 "$ws/build.log"; exit 1; }
  rm -rf "$ws"
done
