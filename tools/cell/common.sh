# Shared by tools/run-cell and tools/fault-campaign (sourced): the build of the cell's programs
# and the controller's configuration for a simulated cell.

# cell_build: the dev preset's cell programs, a line per finished target; the whole output if
# the build fails (then exit 1).
cell_build() {
  cmake --preset dev >/dev/null
  local blog build_rc
  blog=$(mktemp /tmp/cell-build.XXXXXX)
  set +e
  cmake --build --preset dev --target tau-controller tau-fake-drive tau-cell tau-calib tau-kin \
    2>&1 | tee "$blog" | { grep --line-buffered -E '^\[ *[0-9]+%\] Built target' |
                           sed -u -E 's/^\[ *([0-9]+)%\] Built target (.*)/  [\1%] \2/'; true; }
  build_rc=${PIPESTATUS[0]}
  set -e
  if [ "$build_rc" != 0 ]; then
    cat "$blog" >&2
    rm -f "$blog"
    echo "$(basename "$0"): the build failed (above)" >&2
    exit 1
  fi
  rm -f "$blog"
}

# cell_host_load FILE: the host's load for the report (tools/cell/report.py): the time, the
# load averages, the CPU count and /proc/stat's aggregate CPU times twice, 1 s apart (busy and
# steal time over that second).
cell_host_load() {
  { echo "time $(date +%s.%N)"; echo "loadavg $(cat /proc/loadavg)"; echo "cpus $(nproc)"
    sed -n 's/^cpu  */stat /p' /proc/stat; sleep 1; sed -n 's/^cpu  */stat /p' /proc/stat
  } >"$1"
}

# cell_check_built BUILD: every program the cell runs is there.
cell_check_built() {
  local exe
  for exe in controller/service/tau-controller tools/tau-fake-drive/tau-fake-drive \
             tools/tau-cell/tau-cell tools/tau-calib/tau-calib tools/tau-kin/tau-kin; do
    [ -x "$1/$exe" ] || { echo "$(basename "$0"): $1/$exe is missing (build first)" >&2; exit 1; }
  done
}

# The simulated cell's controller configuration (the timings of an emulated guest, explained
# there), next to this file: callers source it from the source tree, which the guests mount.
cell_sim_toml=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)/sim-controller.toml

# cell_sim_config TAU_CONTROLLER FILE [--rate HZ] [--interface IF] [--priority P]
#                 [--link-timeout-ms MS] [--topic-prefix P] [--geometry TOML] [--table BIN]
#                 [--set SECTION.KEY=VALUE]...: the unit's configuration (/etc/tau/controller.toml)
# for a simulated cell, written to FILE by TAU_CONTROLLER: tools/cell/sim-controller.toml with
# the options as tau-controller --set overrides, printed with --print-config (every key, as
# the controller reads it). Defaults (the TOML's): 250 Hz, vcan0, real-time priority 20, link
# timeout 5000 ms, the design geometry and no table; an empty value leaves the default.
cell_sim_config() {
  local ctl=$1 file=$2 set=() key
  shift 2
  while [ $# -gt 0 ]; do
    case "$1" in
      --rate) key=loop.rate_hz ;;
      --interface) key=can.interface ;;
      --priority) key=rt.priority ;;
      --link-timeout-ms) key=dds.link_timeout_ms ;;
      --topic-prefix) key=dds.topic_prefix ;;
      --geometry) key=robot.geometry ;;
      --table) key=robot.table ;;
      --set) set+=(--set "$2"); shift 2; continue ;;
      *) echo "cell_sim_config: unknown option '$1'" >&2; return 2 ;;
    esac
    # Strings as TOML strings (numbers are TOML already): a path is never read as a number.
    case "$key" in
      can.interface|dds.topic_prefix|robot.*) [ -z "$2" ] || set+=(--set "$key=$(cell_toml_string "$2")") ;;
      *) [ -z "$2" ] || set+=(--set "$key=$2") ;;
    esac
    shift 2
  done
  { echo "# Simulation timings (an emulated guest is not real time): tools/cell/sim-controller.toml"
    echo "# with ${set[*]:-no overrides} (tools/cell/common.sh cell_sim_config)."
    "$ctl" --config "$cell_sim_toml" "${set[@]}" --print-config
  } >"$file"
}

# cell_toml_string TEXT: TEXT as a TOML basic string (quotes and backslashes escaped).
cell_toml_string() {
  local s=${1//\\/\\\\}
  printf '"%s"' "${s//\"/\\\"}"
}
