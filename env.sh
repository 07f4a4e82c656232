# Source this file (bash) to use the toolkit in a shell:   . ./env.sh
# With a run folder, the shell also joins that run's ROS domain and discovery range (as
# scripts/attach does), so `ros2 topic hz quarter_car/state` sees the running graph:
#                                                           . ./env.sh runs/my-run
# It activates .venv, makes the ROS 2 Jazzy of the setup (PyPI wheels or system) and the built
# workspace ros_ws/install visible, and puts a `ros2` with the `run` verb on PATH when the real
# ros2cli is not installed. Run scripts/setup first (scripts/demo and scripts/test do).
# Safe in a script under `set -u` (and `set -e`): colcon's and ROS's setup files read unset
# variables, so nounset is off while they run and restored afterwards.
case $- in *u*) _airspring_nounset=1; set +u ;; *) _airspring_nounset= ;; esac
_airspring_root="$(cd "$(dirname "${BASH_SOURCE[0]:-$0}")" && pwd)"
if [ ! -f "$_airspring_root/.venv/airspring-mode" ] || [ ! -f "$_airspring_root/ros_ws/install/local_setup.bash" ]; then
  echo "env.sh: not set up yet; run $_airspring_root/scripts/setup" >&2
  if [ -n "$_airspring_nounset" ]; then set -u; fi
  unset _airspring_nounset
  return 1 2>/dev/null || exit 1
fi
# shellcheck disable=SC1091
. "$_airspring_root/.venv/bin/activate"
if [ "$(cat "$_airspring_root/.venv/airspring-mode")" = wheels ]; then
  # The wheels install their ament index into the venv prefix; rclpy, ament_index_python and the
  # ros2 run shim find packages only through AMENT_PREFIX_PATH.
  case ":${AMENT_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *) export AMENT_PREFIX_PATH="$VIRTUAL_ENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}";; esac
  case ":${CMAKE_PREFIX_PATH:-}:" in *":$VIRTUAL_ENV:"*) ;; *) export CMAKE_PREFIX_PATH="$VIRTUAL_ENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}";; esac
fi
# shellcheck disable=SC1091
. "$_airspring_root/ros_ws/install/local_setup.bash"
export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export AIRSPRING_ROOT="$_airspring_root"
# The real ros2cli wins where it is installed (system ROS 2); otherwise our `run`-only shim.
if ! command -v ros2 >/dev/null 2>&1 || [ "$(command -v ros2)" = "$_airspring_root/tools/ros2cli/ros2" ]; then
  case ":$PATH:" in *":$_airspring_root/tools/ros2cli:"*) ;; *) export PATH="$_airspring_root/tools/ros2cli:$PATH";; esac
fi
# . ./env.sh RUN_DIR: join the run (its manifest.json names the domain). Only a folder with a
# manifest.json is taken: a script that sources env.sh without arguments passes its own.
if [ -n "${1:-}" ] && [ -f "${1:-}/manifest.json" ]; then
  _airspring_domain="$(python -c 'import json, sys; print(int(json.load(open(sys.argv[1]))["ros_domain_id"]))' "$1/manifest.json" 2>/dev/null)" || _airspring_domain=
  if [ -n "$_airspring_domain" ]; then
    export ROS_DOMAIN_ID="$_airspring_domain"
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
    # the run joined: `ros2 node list` waits for the nodes its manifest names (or says which)
    AIRSPRING_RUN="$(cd "$1" && pwd)"; export AIRSPRING_RUN
    export FASTRTPS_DEFAULT_PROFILES_FILE="${FASTRTPS_DEFAULT_PROFILES_FILE:-$_airspring_root/config/fastdds_profile.xml}"
    echo "env.sh: joined run $1 (ROS_DOMAIN_ID=$ROS_DOMAIN_ID, discovery LOCALHOST)" >&2
  else
    echo "env.sh: $1/manifest.json names no ros_domain_id; not joined" >&2
  fi
  unset _airspring_domain
elif [ -n "${1:-}" ] && [ -d "${1:-}" ] && [ -d "${1:-}/params" ]; then
  echo "env.sh: $1 looks like a run folder but has no manifest.json (not started yet?); not joined" >&2
fi
unset _airspring_root
if [ -n "$_airspring_nounset" ]; then unset _airspring_nounset; set -u; else unset _airspring_nounset; fi
