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

# cell_sim_config FILE [--rate HZ] [--interface IF] [--priority P] [--link-timeout-ms MS]
#                 [--topic-prefix P] [--geometry TOML] [--table BIN]: the unit's configuration
# (/etc/tau/controller.toml) with supervision times and following windows for an emulated guest
# (UML: every system call a ptrace round trip; QEMU/TCG: every instruction translated), which
# schedules far less precisely than a PREEMPT_RT controller host: the loop may run 30..100 of
# its 250 cycles a second there, so a late cycle makes up to 9 periods (40 ms) of motion
# (max_catch_up_periods; 1 on a real cell) and moves keep their planned duration.
# Defaults: 250 Hz, vcan0, real-time priority 20, link timeout 5000 ms, the design geometry and
# no table.
cell_sim_config() {
  local file=$1 rate=250 interface=vcan0 priority=20 link=5000 prefix="" geometry="" table=""
  shift
  while [ $# -gt 0 ]; do
    case "$1" in
      --rate) rate=$2 ;;
      --interface) interface=$2 ;;
      --priority) priority=$2 ;;
      --link-timeout-ms) link=$2 ;;
      --topic-prefix) prefix=$2 ;;
      --geometry) geometry=$2 ;;
      --table) table=$2 ;;
      *) echo "cell_sim_config: unknown option '$1'" >&2; return 2 ;;
    esac
    shift 2
  done
  cat >"$file" <<CONF
# Simulation timings (an emulated guest is not real time; tools/cell/common.sh).
[can]
interface = "$interface"
tpdo_timeout_cycles = 50
drive_consumer_timeout_ms = 3000
sdo_timeout_ms = 1000
drive_sync_supervision = false
[drives]
feedback_max_missed_syncs = 10
heartbeat_timeout_ms = 2000
following_error_window_counts = 1000000
[rt]
priority = $priority
[loop]
rate_hz = $rate
max_catch_up_periods = 9
following_window_rad = 0.1
feedback_loss_cycles = 50
enable_timeout_s = 20
[motion]
stream_delay_s = 1.0
[dds]
state_rate_hz = 25
link_timeout_ms = $link
CONF
  if [ -n "$prefix" ]; then
    printf 'topic_prefix = "%s"\n' "$prefix" >>"$file"
  fi
  printf '[robot]\n' >>"$file"
  if [ -n "$geometry" ]; then
    printf 'geometry = "%s"\n' "$geometry" >>"$file"
  fi
  if [ -n "$table" ]; then
    printf 'table = "%s"\n' "$table" >>"$file"
  fi
}
