# Sourced by every script, test run and CI job of suspension_analysis.
# Keeps ROS 2 / DDS traffic on the loopback interface and points ament at the project venv.
_sa_root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export SUSPENSION_ANALYSIS_ROOT="$_sa_root"
export SUSPENSION_VENV="${SUSPENSION_VENV:-$_sa_root/.venv}"
# NETWORK RULE: discovery on this host only, and a Fast DDS profile whitelisting 127.0.0.1.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export FASTRTPS_DEFAULT_PROFILES_FILE="$_sa_root/config/fastdds_localhost.xml"
export FASTDDS_DEFAULT_PROFILES_FILE="$_sa_root/config/fastdds_localhost.xml"
export RMW_IMPLEMENTATION=rmw_fastrtps_cpp
# ament_index lookups (packages, rosidl interfaces) resolve inside the venv.
export AMENT_PREFIX_PATH="$SUSPENSION_VENV"
export PATH="$SUSPENSION_VENV/bin:$PATH"
export MPLBACKEND=Agg
unset _sa_root
