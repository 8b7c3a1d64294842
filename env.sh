# Source me: the environment a ROS 2 user has after `source install/setup.bash`, on a machine
# whose ROS 2 comes from PyPI wheels in a venv of this checkout (made by `make venv`).
#
#   . ./env.sh            # ROS 2 Kilted (default)
#   . ./env.sh jazzy      # ROS 2 Jazzy
#
# It activates the venv, sources the colcon install (AMENT_PREFIX_PATH, PYTHONPATH, ...), keeps
# DDS on this host unless ROS_AUTOMATIC_DISCOVERY_RANGE is already set, and, where no real
# `ros2` exists, defines a `ros2 run` that resolves executables as ros2cli does.

_hoist_root=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
_hoist_distro=${1:-${HOIST_ROS_DISTRO:-kilted}}
if [ "$_hoist_distro" = kilted ]; then _hoist_suffix=''; else _hoist_suffix="-$_hoist_distro"; fi

if [ ! -x "$_hoist_root/.venv-$_hoist_distro/bin/python" ]; then
  echo "env.sh: no venv for ROS 2 $_hoist_distro: run 'make venv ROS_DISTRO=$_hoist_distro'" >&2
  return 1
fi
# shellcheck disable=SC1091
. "$_hoist_root/.venv-$_hoist_distro/bin/activate"
export ROS_DISTRO=$_hoist_distro
export HOIST_ROS_DISTRO=$_hoist_distro

# The wheels find their shared libraries through LD_LIBRARY_PATH; ros_wheels_bootstrapper would
# set it by re-executing every Python process. Setting it once here avoids that re-exec.
_hoist_site=$(python -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
for _hoist_lib in "$VIRTUAL_ENV/lib" "$_hoist_site"/ros_*.libs; do
  case ":${LD_LIBRARY_PATH:-}:" in *":$_hoist_lib:"*) ;; *) LD_LIBRARY_PATH="$_hoist_lib${LD_LIBRARY_PATH:+:$LD_LIBRARY_PATH}";; esac
done
export LD_LIBRARY_PATH
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1

if [ -f "$_hoist_root/install$_hoist_suffix/setup.bash" ]; then
  # shellcheck disable=SC1090
  . "$_hoist_root/install$_hoist_suffix/setup.bash"
else
  echo "env.sh: install$_hoist_suffix/ is not built yet: run 'make build ROS_DISTRO=$_hoist_distro'" >&2
fi

# Keep DDS discovery on this machine unless the user chose otherwise.
export ROS_AUTOMATIC_DISCOVERY_RANGE=${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}
# ... and its sockets: with LOCALHOST and no Fast DDS profile of the user's, the package's profile
# (shared memory, UDP on the loopback interface only, unicast discovery to 127.0.0.1) puts every
# DDS listening port on 127.0.0.1 (docs/security.md). Fast DDS 3 (Kilted) reads FASTDDS_...,
# Fast DDS 2 (Jazzy) FASTRTPS_...; the other name is left unset (Kilted warns about it).
_hoist_profile="$_hoist_root/install$_hoist_suffix/hoist_rig_sim/share/hoist_rig_sim/config/dds_local_only.xml"
if [ -n "${HOIST_DDS_PROFILE:-}" ]; then  # sourced again (another distro?): choose anew
  [ "${FASTDDS_DEFAULT_PROFILES_FILE:-}" = "$HOIST_DDS_PROFILE" ] && unset FASTDDS_DEFAULT_PROFILES_FILE
  [ "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" = "$HOIST_DDS_PROFILE" ] && unset FASTRTPS_DEFAULT_PROFILES_FILE
  unset HOIST_DDS_PROFILE
fi
if [ "$ROS_AUTOMATIC_DISCOVERY_RANGE" = LOCALHOST ] && [ -z "${FASTDDS_DEFAULT_PROFILES_FILE:-}" ] \
    && [ -z "${FASTRTPS_DEFAULT_PROFILES_FILE:-}" ] && [ -f "$_hoist_profile" ]; then
  if [ "$_hoist_distro" = jazzy ]; then
    export FASTRTPS_DEFAULT_PROFILES_FILE="$_hoist_profile"
  else
    export FASTDDS_DEFAULT_PROFILES_FILE="$_hoist_profile"
  fi
  export HOIST_DDS_PROFILE="$_hoist_profile"  # the profile env.sh chose (tests look at it)
fi

if ! command -v ros2 >/dev/null 2>&1 || [ "$(type -t ros2)" = function ]; then
  ros2() {
    if [ "${1:-}" != run ] || [ $# -lt 3 ]; then
      echo "ros2: this venv provides only 'ros2 run PACKAGE EXECUTABLE [ARGS...]' (ros2cli is not on PyPI)" >&2
      return 2
    fi
    local prefix
    prefix=$(python -c 'import sys; from ament_index_python.packages import get_package_prefix as p; print(p(sys.argv[1]))' "$2") || return 1
    if [ ! -x "$prefix/lib/$2/$3" ]; then
      echo "No executable found: $3 in package $2 (looked in $prefix/lib/$2)" >&2
      return 1
    fi
    "$prefix/lib/$2/$3" "${@:4}"
  }
fi
unset _hoist_root _hoist_distro _hoist_suffix _hoist_site _hoist_lib _hoist_profile
