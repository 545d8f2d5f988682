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

# cell_check_built BUILD: every program the cell runs is there.
cell_check_built() {
  local exe
  for exe in controller/service/tau-controller tools/tau-fake-drive/tau-fake-drive \
             tools/tau-cell/tau-cell tools/tau-calib/tau-calib tools/tau-kin/tau-kin; do
    [ -x "$1/$exe" ] || { echo "$(basename "$0"): $1/$exe is missing (build first)" >&2; exit 1; }
  done
}

# cell_sim_config FILE RATE_HZ [GEOMETRY TABLE]: the unit's configuration
# (/etc/tau/controller.toml) with supervision times and following windows for an emulated guest
# (UML: every system call a ptrace round trip; QEMU/TCG: every instruction translated), which
# schedules far less precisely than a PREEMPT_RT controller host: a guest stalled by a busy
# host catches a stream up in one step when it runs again. Without GEOMETRY, the design
# geometry and no table.
cell_sim_config() {
  local file=$1 rate=$2 geometry=${3:-} table=${4:-}
  cat >"$file" <<CONF
[can]
interface = "vcan0"
tpdo_timeout_cycles = 50
drive_consumer_timeout_ms = 3000
sdo_timeout_ms = 1000
drive_sync_supervision = false
[drives]
feedback_max_missed_syncs = 10
heartbeat_timeout_ms = 2000
following_error_window_counts = 1000000
[rt]
priority = 20
[loop]
rate_hz = $rate
following_window_rad = 0.1
feedback_loss_cycles = 50
enable_timeout_s = 20
[motion]
stream_delay_s = 1.0
[dds]
state_rate_hz = 25
link_timeout_ms = 5000
[robot]
CONF
  if [ -n "$geometry" ]; then
    printf 'geometry = "%s"\n' "$geometry" >>"$file"
  fi
  if [ -n "$table" ]; then
    printf 'table = "%s"\n' "$table" >>"$file"
  fi
}
