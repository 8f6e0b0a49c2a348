# Source this file (bash) to use the workspace: `source scripts/env.sh`.
# Sets up ROS 2 Jazzy (system install or the venv's PyPI wheels), the venv, the built
# workspace (unless --no-install), and keeps DDS discovery on the loopback interface.
# ROS and colcon setup files read unset variables: relax `set -u` while sourcing them.
case $- in *u*) _wam_nounset=1; set +u ;; *) _wam_nounset= ;; esac
_wam_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
_wam_venv="$_wam_root/.venv"

if [ -f /opt/ros/jazzy/setup.bash ]; then
  # shellcheck source=/dev/null
  source /opt/ros/jazzy/setup.bash
fi
# shellcheck source=/dev/null
source "$_wam_venv/bin/activate"
if [ ! -f /opt/ros/jazzy/setup.bash ]; then
  export AMENT_PREFIX_PATH="$_wam_venv${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
  export CMAKE_PREFIX_PATH="$_wam_venv${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"
  _wam_libs="$_wam_venv/lib"
  for _d in "$_wam_venv"/lib/python3.11/site-packages/ros_*.libs; do
    [ -d "$_d" ] && _wam_libs="$_wam_libs:$_d"
  done
  export LD_LIBRARY_PATH="$_wam_libs${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}"
  unset _d _wam_libs
fi
if [ "${1:-}" != "--no-install" ] && [ -f "$_wam_root/install/setup.bash" ]; then
  # shellcheck source=/dev/null
  source "$_wam_root/install/setup.bash"
fi

# Never let Fast DDS discovery leave this machine.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
unset _wam_root _wam_venv
if [ -n "$_wam_nounset" ]; then set -u; fi
unset _wam_nounset
