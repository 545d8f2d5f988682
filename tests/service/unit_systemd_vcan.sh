#!/usr/bin/env bash
# tau-controller.service under a real systemd (issue 13): systemd as PID 1 in the vcan guest
# (tools/vcan-run --root DIR --init systemd) on a Debian 12 root made by
#   mmdebstrap --variant=minbase --include=systemd,systemd-sysv,udev,iproute2,kmod,<the .deb's Depends>
# (cached per machine, keyed by that list), with the built .deb installed (chroot dpkg -i),
# simulation timings in /etc/tau/controller.toml, tau-fake-drive@can0 and tau-controller
# enabled, can0 a vcan made before network-pre.target.
#   unit_systemd_vcan.sh [VCAN-RUN OPTIONS...]      (as root; TAU_VCAN_MODE=qemu for QEMU)
# The .deb: $TAU_SYSTEMD_DEB; else, with $TAU_SYSTEMD_BUILD (ctest sets it to its build),
# tools/package --from that build (no second compilation); else, or when that build is not one
# the package can come from (tools/package says why), tools/package (incremental in build/pkg).
# In the guest, with evidence from systemctl show, the journal and /proc (printed as "E key
# value" lines, checked here on the host):
#  1. READY=1 only once the drives are configured (ActiveEnterTimestamp after the journal's
#     "drives configured"), STATUS= carries the mode (disabled, holding, moving);
#  2. the loop thread SCHED_FIFO at [rt] priority (chrt -p, /proc/TID/sched), VmLck > 0, the
#     unit's limits, no capabilities, seccomp, NoNewPrivs, its own user namespace, / read-only;
#  3. systemctl stop during a move: controlled stop (exit 0, Result=success) on the path (the
#     TCP where the robot stands is on the line from the move's start to its goal, short of
#     it), drives disabled (last controlword in the fake drives' target log), no target step
#     beyond a cycle's;
#  4. SIGSTOP: watchdog -> restart; SIGSEGV during a move and SIGKILL: restart, and enabling
#     again (after FAULT_RESET: the drives' heartbeat consumer saw the master die) starts at
#     the drives' actual positions (tau-cell state vs the first targets);
#  5. a bad /etc/tau/controller.toml: the start fails with file:line in the journal, and
#     StartLimitBurst ends the restart loop ("Start request repeated too quickly", the unit
#     failed, an operator's start refused too).
# Never skipped: a failing mmdebstrap, package build or boot fails the test with the reason.
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
start_s=$(date +%s)
move_goal="1.25 0.30 -0.15"  # [m]: the moves' goal, far enough that no move reaches it
say() { echo "systemd-e2e: [$(($(date +%s) - start_s)) s] $*"; }

# ================================ inside the guest (systemd is PID 1) =========================
inside() {
  export CYCLONEDDS_URI=file:///etc/tau/cyclonedds.xml
  ev() { echo "E $*"; }
  prop() { systemctl show -P "$1" tau-controller.service; }
  active() { [ "$(prop ActiveState)" = active ]; }
  wait_for() {  # wait_for SECONDS COMMAND...: until COMMAND succeeds
    local deadline=$((SECONDS + $1)); shift
    until "$@"; do [ "$SECONDS" -lt "$deadline" ] || return 1; sleep 0.5; done
  }
  cell() { timeout 200 tau-cell --timeout 150 "$@" 2>&1 | sed 's/^/  tau-cell: /'; return "${PIPESTATUS[0]}"; }
  status_has() { [[ "$(prop StatusText)" == *"$1"* ]]; }
  show() { systemctl show -p "$1" tau-controller.service | sed 's/^/  /'; }
  journal_since() { journalctl -b -u tau-controller.service -o short-monotonic --no-pager --since "@$1" 2>/dev/null; }
  tlog=/run/tau-fake-drive-can0/t.csv
  tlines() { wc -l <"$tlog"; }
  # The joints' actual positions [counts] from a state sample (counts_per_rad, zero offset 0).
  actual_counts() {
    cell state | awk '/joints act/ {for (i = 4; i <= 6; i++) printf "%.0f ", $i * 10680707.430881744; exit}'
  }
  # Per node, from target log line FROM on: the first target with controlword Enable operation
  # (0x000F) and the largest step between consecutive targets. Prints "node first maxstep".
  # The drives append the log while it is read: a last line cut short (fewer than 7 fields, its
  # target missing) is not a record (it once read as a step from target 0).
  enable_targets() {
    tail -n +"$1" "$tlog" | awk -F, '$1 ~ /^[0-9]+$/ && NF >= 7 {
        n = $1; t = $6 + 0
        if (n in last) { d = t - last[n]; if (d < 0) d = -d; if (d > step[n]) step[n] = d }
        last[n] = t
        if (!(n in first) && ($5 + 0) % 16 == 15) first[n] = t
      } END {for (n in last) print n, (n in first ? first[n] : "none"), step[n] + 0}' | sort -n
  }
  # A slow move, its tau-cell in the background: the controller stops a move whose client is
  # no longer heard ([dds] link_timeout_ms), so tau-cell must keep running (--wait) during it.
  move_bg() {
    # shellcheck disable=SC2086 # the goal's three coordinates
    tau-cell --timeout 150 move $move_goal --speed 0.01 --wait >/run/move.log 2>&1 &
    mover=$!
  }
  # move_end NAME: the controller the move's tau-cell talked to is gone (stopped or crashed);
  # it would wait out its --timeout for a robot at rest: killed here (SIGKILL: it sends nothing
  # more, as a SIGTERMed one would its STOP), its output as evidence.
  move_end() {
    kill -KILL "$mover" 2>/dev/null; wait "$mover" 2>/dev/null; ev "$1" $?
    tr '\n' ' ' </run/move.log | cut -c1-300 | sed 's/^/  move: /'; echo
  }
  # The TCP's actual position [m] from a state sample (the drives' actual positions).
  tcp_actual() { cell state | awk '/tcp actual/ {print $4, $5, $6; exit}'; }

  echo "== [${SECONDS} s] boot: $(systemctl is-system-running 2>&1); $(systemctl --version | head -n 1)"
  ev boot_state "$(systemctl is-system-running 2>&1)"
  # ---- 1. READY only once the drives are configured; STATUS= the mode ------------------------
  wait_for 240 active || echo "  (tau-controller not active after 240 s)"
  show Type,ActiveState,SubState,Result,StatusText,MainPID,NRestarts,ExecMainStartTimestampMonotonic,ActiveEnterTimestampMonotonic
  journalctl -b -u tau-controller.service -u tau-fake-drive@can0.service -o short-monotonic --no-pager | sed 's/^/  journal: /'
  ev active "$(prop ActiveState)"
  ev type "$(prop Type)"
  ev ready_us "$(prop ActiveEnterTimestampMonotonic)"
  ev exec_us "$(prop ExecMainStartTimestampMonotonic)"
  # (the main process's own line: a restart during boot leaves earlier ones)
  line_us() {  # line_us PATTERN: journald's stamp of the main process's first line matching it
    journalctl -b _PID="$(prop MainPID)" -o short-monotonic --no-pager |
      awk -F'[][]' -v p="$1" '$0 ~ p {printf "%.0f", $2 * 1e6; exit}'
  }
  ev configured_us "$(line_us 'tau-controller: drives configured')"
  ev ready_line_us "$(line_us 'tau-controller: ready;')"  # written just after READY=1
  ev boot_restarts "$(prop NRestarts)"
  ev status_ready "$(prop StatusText)"

  # ---- 2. real time under the unit's limits and sandbox -------------------------------------
  pid=$(prop MainPID)
  fifo=""
  for t in /proc/"$pid"/task/*; do
    tid=${t##*/}
    pol=$(awk '$1 == "policy" {print $3}' "$t/sched")
    pr=$(awk '$1 == "prio" {print $3}' "$t/sched")
    echo "  tid $tid ($(cat "$t/comm")): /proc/$tid/sched policy $pol prio $pr; $(chrt -p "$tid" | tr '\n' ' ')"
    [ "$pol" = 1 ] && fifo+="$tid:$(chrt -p "$tid" | awk '/priority/ {print $NF}'):$pr "
  done
  ev fifo_threads "${fifo:-none}"
  ev vmlck_kb "$(awk '/^VmLck/ {print $2}' /proc/"$pid"/status)"
  ev rt_budget "$(cat /run/tau-rt-budget 2>/dev/null)"
  journalctl -b -u tau-test-rt-budget.service -o short-monotonic --no-pager | sed 's/^/  journal: /'
  grep -E '^(Uid|Gid|CapPrm|CapEff|CapBnd|CapAmb|NoNewPrivs|Seccomp|Seccomp_filters|VmLck):' /proc/"$pid"/status | sed 's/^/  status: /'
  for f in CapEff CapBnd CapAmb NoNewPrivs Seccomp; do
    ev "$f" "$(awk -v k="$f:" '$1 == k {print $2}' /proc/"$pid"/status)"
  done
  ev uid "$(awk '/^Uid/ {print $3}' /proc/"$pid"/status)"
  ev user "$(stat -c %U /proc/"$pid")"
  ev rtprio_limit "$(awk '/^Max realtime priority/ {print $4}' /proc/"$pid"/limits)"
  ev memlock_limit "$(awk '/^Max locked memory/ {print $4}' /proc/"$pid"/limits)"
  ev own_userns "$([ "$(readlink /proc/"$pid"/ns/user)" != "$(readlink /proc/1/ns/user)" ] && echo yes || echo no)"
  ev own_mntns "$([ "$(readlink /proc/"$pid"/ns/mnt)" != "$(readlink /proc/1/ns/mnt)" ] && echo yes || echo no)"
  ev root_ro "$(awk '$5 == "/" {print ($6 ~ /(^|,)ro(,|$)/) ? "yes" : "no"; exit}' /proc/"$pid"/mountinfo)"
  ev etc_tau_ro "$(awk '$5 == "/etc/tau" {print ($6 ~ /(^|,)ro(,|$)/) ? "yes" : "no"; exit}' /proc/"$pid"/mountinfo)"
  show DropInPaths,LimitRTPRIO,LimitMEMLOCK,User,DynamicUser,PrivateUsers,ProtectSystem,CapabilityBoundingSet,RestrictRealtime,NoNewPrivileges,WatchdogUSec
  journalctl -b -u tau-controller.service --no-pager | grep -c 'real-time:' | sed 's/^/E rt_failures /'

  # ---- 3. systemctl stop during a move ----------------------------------------------------------
  echo "== [${SECONDS} s] 3. systemctl stop during a move"
  if ! cell enable --wait; then  # the controller's own account of why (a fault's line and its drives')
    journalctl -b -u tau-controller.service -o short-monotonic --no-pager | grep -A4 -E 'fault|overrun|late' | tail -n 40 | sed 's/^/  journal: /'
    cell state
  fi
  ev status_enabled "$(prop StatusText)"
  ev move_from "$(tcp_actual)"
  move_bg
  wait_for 60 status_has "mode moving"
  ev status_moving "$(prop StatusText)"
  sleep 1
  n0=$(tlines); t0=$(date +%s)
  systemctl stop tau-controller.service
  ev stop_rc $?
  move_end stop_move_rc
  ev stop_s $(($(date +%s) - t0))
  show ActiveState,Result,ExecMainCode,ExecMainStatus
  ev stop_result "$(prop Result)/$(prop ExecMainCode)/$(prop ExecMainStatus)"
  journal_since "$t0" | sed 's/^/  journal: /'
  ev stop_logged "$(journal_since "$t0" | grep -c 'tau-controller: stopped after')"
  # the controller is gone: once the fake drives' log (flushed lazily) stops growing it is complete
  log_settled() { local a; a=$(tlines); sleep 1; [ "$a" = "$(tlines)" ]; }
  wait_for 30 log_settled
  # the last controlword each node received, and the largest target step since the stop began
  ev stop_last_cw "$(awk -F, '$1 ~ /^[0-9]+$/ {cw[$1] = $5} END {for (n in cw) printf "%s:%s ", n, cw[n]}' "$tlog")"
  ev stop_steps "$(tail -n +"$n0" "$tlog" | awk -F, '$1 ~ /^[0-9]+$/ {t = $6 + 0; if ($1 in l) {d = t - l[$1]; if (d < 0) d = -d; if (d > s[$1]) s[$1] = d}; l[$1] = t} END {for (n in s) printf "%s:%d ", n, s[n]}')"
  systemctl reset-failed tau-controller.service
  systemctl start tau-controller.service; wait_for 120 active
  ev restarted_after_stop "$(prop ActiveState)"
  ev stop_at "$(tcp_actual)"

  # ---- 4a. a hung loop: SIGSTOP -> watchdog -> restart ---------------------------------------
  echo "== [${SECONDS} s] 4a. SIGSTOP"
  systemctl reset-failed tau-controller.service
  pid=$(prop MainPID); r0=$(prop NRestarts); t0=$(date +%s)
  kill -STOP "$pid"
  wait_for 120 bash -c "[ \"\$(systemctl show -P MainPID tau-controller)\" != $pid ] && [ \"\$(systemctl show -P ActiveState tau-controller)\" = active ]"
  ev hang_restart_s $(($(date +%s) - t0))
  ev hang_restarts "$r0->$(prop NRestarts)"
  journal_since "$t0" | sed 's/^/  journal: /'
  ev hang_watchdog "$(journal_since "$t0" | grep -c 'Watchdog timeout')"
  ev hang_result "$(journal_since "$t0" | grep -c "Failed with result 'watchdog'")"

  # ---- 4b. a crash during a move: SIGSEGV -> restart, enable from the actual positions --------
  echo "== [${SECONDS} s] 4b. SIGSEGV during a move"
  systemctl reset-failed tau-controller.service
  cell enable --wait
  move_bg
  wait_for 60 status_has "mode moving"
  ev status_moving2 "$(prop StatusText)"
  sleep 1
  pid=$(prop MainPID); r0=$(prop NRestarts); t0=$(date +%s)
  kill -SEGV "$pid"
  move_end crash_move_rc
  wait_for 120 bash -c "[ \"\$(systemctl show -P MainPID tau-controller)\" != $pid ] && [ \"\$(systemctl show -P ActiveState tau-controller)\" = active ]"
  ev crash_restart_s $(($(date +%s) - t0))
  ev crash_restarts "$r0->$(prop NRestarts)"
  journal_since "$t0" | sed 's/^/  journal: /'
  ev crash_segv "$(journal_since "$t0" | grep -c 'status=11/SEGV')"
  ev status_after_crash "$(prop StatusText)"
  # The drives fault once the dead master's heartbeat is missed (0x1016, drive_consumer_timeout_ms),
  # before or after the new controller is up (how fast the restart is decides): an enable the
  # controller refuses for a latched fault gets the operator's reset, then enable again.
  n1=$(tlines)
  ev actual_before_enable "$(actual_counts)"
  if ! cell enable --wait; then
    cell reset --wait; ev reset_rc $?
    ev actual_before_enable "$(actual_counts)"
    cell enable --wait
  fi
  ev enable_rc $?
  # until the fake drives' log holds each node's first Enable-operation target (flushed lazily)
  all_enabled_logged() { [ "$(enable_targets "$n1" | awk '$2 != "none"' | wc -l)" = 3 ]; }
  wait_for 60 all_enabled_logged || echo "  (not every node's Enable-operation target logged)"
  ev actual_after_enable "$(actual_counts)"
  enable_targets "$n1" | while read -r n first step; do ev enable_node "$n $first $step"; done
  cell disable --wait

  # ---- 4c. SIGKILL -> restart -------------------------------------------------------------------
  echo "== [${SECONDS} s] 4c. SIGKILL"
  systemctl reset-failed tau-controller.service
  pid=$(prop MainPID); r0=$(prop NRestarts); t0=$(date +%s)
  kill -KILL "$pid"
  wait_for 120 bash -c "[ \"\$(systemctl show -P MainPID tau-controller)\" != $pid ] && [ \"\$(systemctl show -P ActiveState tau-controller)\" = active ]"
  ev kill_restart_s $(($(date +%s) - t0))
  ev kill_restarts "$r0->$(prop NRestarts)"
  ev kill_logged "$(journal_since "$t0" | grep -c 'status=9/KILL')"
  journal_since "$t0" | sed 's/^/  journal: /'

  # ---- 5. a bad configuration: file:line, StartLimitBurst ends the loop --------------------
  echo "== [${SECONDS} s] 5. a bad /etc/tau/controller.toml"
  cp /etc/tau/controller.toml /run/controller.toml.good
  sed -i 's/^rate_hz = /rate_hzz = /' /etc/tau/controller.toml
  grep -n 'rate_hzz' /etc/tau/controller.toml | sed 's/^/  bad line: /'
  ev bad_line "$(grep -n '^rate_hzz' /etc/tau/controller.toml | cut -d: -f1)"
  systemctl reset-failed tau-controller.service
  t0=$(date +%s)
  systemctl restart tau-controller.service
  ev bad_start_rc $?
  # systemd 252 keeps Result=exit-code (the failure before the limit) when an automatic restart
  # hits the limit; the journal says so, and the unit stays failed.
  limit_hit() { [ "$(prop ActiveState)" = failed ] && journal_since "$t0" | grep -q 'Start request repeated too quickly'; }
  wait_for 180 limit_hit || echo "  (no start limit hit within 180 s)"
  show ActiveState,Result,NRestarts,StartLimitBurst,StartLimitIntervalUSec
  ev bad_result "$(prop ActiveState)/$(prop Result)"
  ev bad_restarts "$(prop NRestarts)"
  # Within StartLimitIntervalSec an operator's start is refused too, without running anything.
  systemctl start tau-controller.service
  ev bad_manual_start_rc $?
  journal_since "$t0" | sed 's/^/  journal: /'
  ev bad_fileline "$(journal_since "$t0" | grep -c "/etc/tau/controller.toml:$(grep -n '^rate_hzz' /etc/tau/controller.toml | cut -d: -f1): unknown key 'rate_hzz'")"
  ev bad_checks "$(journal_since "$t0" | grep -c 'Control process exited, code=exited, status=1')"
  ev bad_limit "$(journal_since "$t0" | grep -c 'Start request repeated too quickly')"
  ev bad_main_started "$(journal_since "$t0" | grep -c 'tau-controller: bus load')"
  cp /run/controller.toml.good /etc/tau/controller.toml
  echo "== [${SECONDS} s] done"
}
if [ "${1:-}" = --inside ]; then
  inside
  exit 0
fi

# ================================ on the host =================================================
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
die() { echo "FAIL: $*"; echo "0 passed, 1 failed"; exit 1; }
[ "$(id -u)" = 0 ] || die "needs root (mmdebstrap, chroot dpkg -i, the guest's overlay)"
for tool in mmdebstrap mkfs.ext4 dpkg-deb chroot flock; do
  command -v "$tool" >/dev/null || die "$tool is missing (run tools/deps)"
done
work=$(mktemp -d /var/tmp/tau-systemd-e2e.XXXXXX)
trap 'rm -rf "$work"' EXIT

# ---- the .deb -------------------------------------------------------------------------------
deb=${TAU_SYSTEMD_DEB:-}
if [ -z "$deb" ] && [ -n "${TAU_SYSTEMD_BUILD:-}" ]; then
  # The build ctest runs from (the dev preset's has the prefix /usr and the man pages): its
  # binaries are the package's code, so nothing is compiled again.
  say "packaging the build the tests come from: tools/package --from $TAU_SYSTEMD_BUILD"
  mkdir -p "$work/pkg"
  "$root/tools/package" --jobs "$(nproc)" --from "$TAU_SYSTEMD_BUILD" "$work/pkg" >"$work/package.log" 2>&1
  rc=$?
  if [ "$rc" = 2 ] && grep -q 'the package cannot come from this build' "$work/package.log"; then
    say "$(grep -m 1 'cannot come from' "$work/package.log"); building the package's own tree instead"
  elif [ "$rc" != 0 ]; then
    tail -n 30 "$work/package.log"; die "tools/package --from $TAU_SYSTEMD_BUILD failed"
  else
    deb=$(ls "$work"/pkg/tau-controller_*.deb 2>/dev/null | head -n 1)
  fi
fi
if [ -z "$deb" ]; then
  say "building the .deb: tools/package (incremental in ${TAU_PACKAGE_BUILD_DIR:-build/pkg})"
  mkdir -p "$work/pkg"
  "$root/tools/package" --jobs "$(nproc)" "$work/pkg" >"$work/package.log" 2>&1 ||
    { tail -n 30 "$work/package.log"; die "tools/package failed"; }
  deb=$(ls "$work"/pkg/tau-controller_*.deb 2>/dev/null | head -n 1)
fi
grep -E '^package: lintian: ' "$work/package.log" 2>/dev/null | sed 's/^/  /'
[ -f "$deb" ] || die "no .deb ($deb)"
say "package $(basename "$deb") ($(($(date +%s) - start_s)) s)"

# ---- the Debian root, cached per machine and package list -----------------------------------
# The .deb's dependencies (first alternative, no versions) join mmdebstrap's list: dpkg -i
# needs them in the root, and no apt run is needed afterwards. mmdebstrap rather than
# debootstrap: the same packages (plus usrmerge and perl, which its merged-/usr set-up takes)
# in 31 s instead of 49 s here (apt downloads them side by side and unpacks them at once).
depends=$(dpkg-deb -f "$deb" Depends | tr ',' '\n' | sed 's/|.*//; s/(.*)//; s/[[:space:]]//g' | grep . | sort -u | tr '\n' ,)
include="systemd,systemd-sysv,udev,iproute2,kmod,${depends%,}"
suite=bookworm
mirror=${TAU_DEBIAN_MIRROR:-http://deb.debian.org/debian}
key=$(printf 'mmdebstrap %s minbase %s\n' "$suite" "$include" | sha256sum | cut -c1-16)
cache=${TAU_VCAN_CACHE:-${XDG_CACHE_HOME:-${HOME:-/root}/.cache}/tau-vcan-run}
rootfs=$cache/debian-root-$key
mkdir -p "$cache" || die "cannot create $cache"
(
  flock 9
  [ -f "$rootfs/.tau-complete" ] && exit 0
  say "mmdebstrap --variant=minbase --include=$include $suite (once per machine; cached in $rootfs)"
  t=$(date +%s)
  rm -rf "$rootfs.tmp"
  if ! mmdebstrap --variant=minbase --include="$include" "$suite" "$rootfs.tmp" "$mirror" \
       >"$cache/mmdebstrap-$key.log" 2>&1; then
    tail -n 20 "$cache/mmdebstrap-$key.log"
    exit 1
  fi
  rm -f "$rootfs.tmp"/var/cache/apt/archives/*.deb
  printf '%s\n' "$suite $include" >"$rootfs.tmp/.tau-complete"
  rm -rf "$rootfs"; mv "$rootfs.tmp" "$rootfs"
  say "mmdebstrap took $(($(date +%s) - t)) s"
) 9>"$cache/.debootstrap.lock" || die "mmdebstrap of the Debian root failed (see above)"

# ---- this run's root: a copy with the .deb installed and the cell configured ------------------
r=$work/root
cp -a "$rootfs" "$r" || die "cannot copy the root"
cp "$deb" "$r/tmp/tau-controller.deb"
chroot "$r" dpkg -i /tmp/tau-controller.deb >"$work/dpkg.log" 2>&1 ||
  { cat "$work/dpkg.log"; die "dpkg -i of the .deb in the root failed"; }
rm -f "$r/tmp/tau-controller.deb"
say "installed: $(chroot "$r" dpkg-query -W -f='${Package} ${Version}' tau-controller); user $(chroot "$r" getent passwd tau)"
# Simulation timings (an emulated guest is not real time; tools/cell/sim-controller.toml), can0,
# the shipped real-time priority; written by the installed controller (run here, on the host).
# TPDO1 supervision at 1 s (250 SYNCs), not the simulation's 200 ms: in QEMU/TCG beside a busy
# core, right after each restart of the controller all three simulated drives (one process)
# went unanswered for 50 SYNCs at once, and the robot was in fault before this test's enable.
# The drives answered again by themselves: the guest, not the drive or the master, had stopped.
# This test is about the unit; the fault campaign tests the supervision's timing.
priority=$(sed -n '/^\[rt\]/,/^\[/s/^priority *= *\([0-9]*\).*/\1/p' "$root/systemd/controller.toml")
# shellcheck source=../../tools/cell/common.sh
. "$root/tools/cell/common.sh"
cell_sim_config "$r/usr/bin/tau-controller" "$r/etc/tau/controller.toml" --interface can0 \
  --priority "$priority" --link-timeout-ms 10000 --set can.tpdo_timeout_cycles=250 \
  --set drives.feedback_max_missed_syncs=50 --set loop.feedback_loss_cycles=250 ||
  die "cannot write the simulation's configuration with $r/usr/bin/tau-controller"
grep -q '^tpdo_timeout_cycles = 250 ' "$r/etc/tau/controller.toml" || die "cannot set the supervision times"
cp "$root/tests/dds/cyclonedds-loopback.xml" "$r/etc/tau/cyclonedds.xml"
cat >"$r/etc/tau/fake-drive-can0.env" <<'EOF'
TAU_FAKE_DRIVE_NODES=1,2,3
TAU_FAKE_DRIVE_OPTIONS=--target-log /run/tau-fake-drive-can0/t.csv --max-velocity 40000000 --max-accel 400000000
EOF
# The real-time budget of an emulated guest: its one CPU is slow (a system call costs tens to
# hundreds of microseconds under UML or TCG), so the 250 Hz SCHED_FIFO loop overruns most
# cycles, re-phases and hardly sleeps, and the kernel's default budget (950 ms of each second
# for real-time threads) left the fake drives, tau-cell, journald and PID 1 about 5 %: a run
# took 25+ minutes and timed out. Here half of each 100 ms for real-time threads, set before
# the drives and the controller start (the loop still runs SCHED_FIFO at its priority; it only
# gets fewer cycles per second, which the simulation timings above allow). Debian's kernels:
# the sysctl. The UML kernel has CONFIG_RT_GROUP_SCHED, where the sysctl cannot go below the
# root task group's budget (EINVAL): that is set through a cgroup v1 cpu hierarchy, mounted
# for the moment (systemd leaves the cpu controller off the unified hierarchy). Runtime first:
# it may never exceed the period.
install -D -m 755 /dev/stdin "$r/usr/local/lib/tau-test/rt-budget" <<'EOF2'
#!/bin/sh
if echo 50000 >/proc/sys/kernel/sched_rt_runtime_us 2>/dev/null; then
  echo 100000 >/proc/sys/kernel/sched_rt_period_us || exit 1
  how=sysctl; budget="$(cat /proc/sys/kernel/sched_rt_runtime_us)/$(cat /proc/sys/kernel/sched_rt_period_us)"
else
  d=/run/tau-rt-cpu
  mkdir -p $d && mount -t cgroup -o cpu none $d || exit 1
  echo 50000 >$d/cpu.rt_runtime_us && echo 100000 >$d/cpu.rt_period_us || { umount $d; exit 1; }
  how="root task group (cgroup v1 cpu)"; budget="$(cat $d/cpu.rt_runtime_us)/$(cat $d/cpu.rt_period_us)"
  umount $d && rmdir $d
fi
echo "$budget" >/run/tau-rt-budget
echo "real-time budget $budget us via $how"
EOF2
cat >"$r/etc/systemd/system/tau-test-rt-budget.service" <<'EOF2'
[Unit]
Description=Real-time budget of the emulated test guest (half of each 100 ms)
DefaultDependencies=no
Before=tau-fake-drive@can0.service tau-controller.service
[Service]
Type=oneshot
RemainAfterExit=yes
ExecStart=/usr/local/lib/tau-test/rt-budget
[Install]
WantedBy=multi-user.target
EOF2
# The watchdog for an emulated guest: the main thread pets it; starved of the one guest CPU by
# the loop for seconds at a time (before the budget above), the shipped WatchdogSec=2s killed a
# healthy controller at boot. A drop-in, as an administrator would write one: 10 s, a margin
# for the slow guest (a SIGSTOPped loop is still caught).
mkdir -p "$r/etc/systemd/system/tau-controller.service.d"
printf '[Service]\nWatchdogSec=10s\n' >"$r/etc/systemd/system/tau-controller.service.d/50-simulation.conf"
# ([dds] link_timeout_ms = 10000 and a slow move: in the guest the SCHED_FIFO loop and fake
# drives catching up on overruns leave the rest (tau-cell, systemctl, PID 1) little CPU.)
# Enabled as an administrator would; units a test guest does not need are masked (boot time).
systemctl --root="$r" enable tau-test-rt-budget.service tau-controller.service tau-fake-drive@can0.service >/dev/null 2>&1 ||
  die "systemctl --root enable failed"
systemctl --root="$r" mask getty@tty1.service getty-static.service e2scrub_reap.service \
  apt-daily.timer apt-daily-upgrade.timer dpkg-db-backup.timer e2scrub_all.timer fstrim.timer \
  systemd-tmpfiles-clean.timer >/dev/null 2>&1
install -D -m 755 "$0" "$r/usr/local/lib/tau-test/unit_systemd_vcan.sh"
say "root ready ($(du -sm "$r" | cut -f1) MB)"

# ---- boot ------------------------------------------------------------------------------------
"$root/tools/vcan-run" -t 1500 --root "$r" --init systemd -i can0 "$@" -- \
  /usr/local/lib/tau-test/unit_systemd_vcan.sh --inside >"$work/guest.log" 2>"$work/guest.err"
rc=$?
cat "$work/guest.err" "$work/guest.log"
[ "$rc" = 0 ] || fail "the guest part ended with exit $rc (see above)"
say "guest done"

# ---- the evidence ----------------------------------------------------------------------------
e() { awk -v k="$1" '$1 == "E" && $2 == k {sub(/^E [^ ]+ ?/, ""); v = $0} END {print v}' "$work/guest.log"; }
check() {  # check WHAT CONDITION...
  local what=$1; shift
  if "$@"; then echo "ok: $what"; else fail "$what"; fi
}
num() { [[ "$1" =~ ^-?[0-9]+$ ]]; }
lt() { num "$1" && num "$2" && [ "$1" -lt "$2" ]; }
[ -n "$(e active)" ] || die "no evidence came back from the guest"
check "1. Type=notify, active after boot ($(e active))" [ "$(e type)/$(e active)" = notify/active ]
# journald stamps a line of the service's output when it reads it, not when it was written: in
# QEMU/TCG beside a busy core it read 'drives configured' 0.13 s after systemd had taken the
# READY=1 sent after it, in one batch with the 'ready;' line the controller writes after READY=1
# (same stamp); in another run 6 ms after READY=1 and 44 ms before the 'ready;' line. Then the
# stamps cannot order the two; what still shows the order is that journald read the line no
# later than the 'ready;' line written after READY=1, within a bound of the lag.
ready_order() {
  lt "$(e exec_us)" "$(e configured_us)" || return 1
  lt "$(e configured_us)" "$(e ready_us)" && return 0
  num "$(e ready_line_us)" && ! lt "$(e ready_line_us)" "$(e configured_us)" && lt "$(e configured_us)" $(($(e ready_us) + 2000000)) &&
    echo "  (journald read 'drives configured' after READY=1, no later than the 'ready;' line written after it)"
}
check "1. READY=1 ($(e ready_us) us) after 'drives configured' ($(e configured_us) us, 'ready;' $(e ready_line_us) us), after exec ($(e exec_us) us)" \
  ready_order
check "1. no restart before the first ready (NRestarts $(e boot_restarts))" [ "$(e boot_restarts)" = 0 ]
check "1. STATUS= the mode: ready '$(e status_ready)'" bash -c "[[ '$(e status_ready)' == 'mode disabled'* ]]"
check "1. STATUS= the mode: enabled '$(e status_enabled)'" bash -c "[[ '$(e status_enabled)' == 'mode holding'* ]]"
check "1. STATUS= the mode: moving '$(e status_moving)'" bash -c "[[ '$(e status_moving)' == 'mode moving'* ]]"
fifo=$(e fifo_threads)
check "2. exactly one SCHED_FIFO thread, chrt priority $priority (tid:chrt:sched-prio $fifo)" \
  bash -c "[[ '$fifo' =~ ^[0-9]+:$priority:$((99 - priority))\ $ ]]"
check "2. memory locked (VmLck $(e vmlck_kb) kB)" lt 0 "$(e vmlck_kb)"
check "2. the emulated guest's real-time budget applied (runtime/period $(e rt_budget) us)" [ "$(e rt_budget)" = 50000/100000 ]
check "2. limits RTPRIO $(e rtprio_limit), MEMLOCK $(e memlock_limit)" [ "$(e rtprio_limit)/$(e memlock_limit)" = 95/unlimited ]
check "2. no real-time set-up failure logged ($(e rt_failures))" [ "$(e rt_failures)" = 0 ]
check "2. no capabilities (CapEff $(e CapEff), CapAmb $(e CapAmb))" [ "$(e CapEff)/$(e CapAmb)" = 0000000000000000/0000000000000000 ]
check "2. NoNewPrivs $(e NoNewPrivs), Seccomp $(e Seccomp) (filter)" [ "$(e NoNewPrivs)/$(e Seccomp)" = 1/2 ]
check "2. not root (uid $(e uid), user $(e user)), own user namespace ($(e own_userns)), own mount namespace ($(e own_mntns))" \
  bash -c "[ '$(e uid)' != 0 ] && [ '$(e own_userns)/$(e own_mntns)' = yes/yes ]"
check "2. / read-only ($(e root_ro)) for the service" [ "$(e root_ro)" = yes ]
check "3. systemctl stop during a move: exit 0, Result=success ($(e stop_rc), $(e stop_result), $(e stop_s) s)" \
  [ "$(e stop_rc)/$(e stop_result)" = 0/success/1/0 ]
check "3. the controller logged its stop ($(e stop_logged))" [ "$(e stop_logged)" = 1 ]
cws=$(e stop_last_cw)
check "3. the robot was moving at the stop ('$(e status_moving)', largest target steps since $(e stop_steps))" \
  bash -c "[[ '$(e status_moving)' == 'mode moving'* ]] && for c in $(e stop_steps); do [ \${c#*:} -gt 0 ] && exit 0; done; exit 1"
# On the path: the TCP where the stopped robot stands (read by the next controller from the
# drives) lies on the segment from where the move began to its goal, short of the goal.
onpath=$(awk -v a="$(e move_from)" -v b="$move_goal" -v p="$(e stop_at)" 'BEGIN {
    if (split(a, A, " ") != 3 || split(b, B, " ") != 3 || split(p, P, " ") != 3) {print "? ? "; exit}
    for (i = 1; i <= 3; i++) {d[i] = B[i] - A[i]; dd += d[i] * d[i]; t += (P[i] - A[i]) * d[i]}
    t /= dd
    for (i = 1; i <= 3; i++) {o = P[i] - A[i] - t * d[i]; off += o * o}
    printf "%.4f %.6f", t, sqrt(off)}')
check "3. stopped on the path short of the goal: from ($(e move_from)) toward ($move_goal), stopped at ($(e stop_at)): fraction ${onpath% *} of the way, ${onpath#* } m off the line" \
  bash -c "awk -v t='${onpath% *}' -v o='${onpath#* }' 'BEGIN {exit !(t > 0 && t < 0.95 && o < 0.001)}'"
check "3. drives disabled: last controlword per node not Enable operation ($cws)" \
  bash -c "for c in $cws; do v=\${c#*:}; [ \$((v & 15)) != 15 ] || exit 1; done; [ -n '$cws' ]"
steps=$(e stop_steps)
# A cycle's step at 0.05 m/s is a few hundred counts; a jump to the goal would be ~1e6.
check "3. no jump while stopping: largest target step per node ($steps) below 20000 counts" \
  bash -c "for c in $steps; do [ \${c#*:} -lt 20000 ] || exit 1; done; [ -n '$steps' ]"
check "4a. SIGSTOP: 'Watchdog timeout' logged ($(e hang_watchdog)), result watchdog ($(e hang_result)), restarts $(e hang_restarts) in $(e hang_restart_s) s" \
  bash -c "[ '$(e hang_watchdog)' -ge 1 ] && [ '$(e hang_result)' -ge 1 ] && r='$(e hang_restarts)' && [ \$((\${r#*->} - \${r%->*})) = 1 ]"
check "4b. moving at the crash ('$(e status_moving2)')" bash -c "[[ '$(e status_moving2)' == 'mode moving'* ]]"
check "4b. SIGSEGV: logged ($(e crash_segv)), restarts $(e crash_restarts) in $(e crash_restart_s) s, then '$(e status_after_crash)'" \
  bash -c "[ '$(e crash_segv)' -ge 1 ] && r='$(e crash_restarts)' && [ \$((\${r#*->} - \${r%->*})) = 1 ]"
read -r -a act <<<"$(e actual_before_enable)"
nodes=$(awk '$1 == "E" && $2 == "enable_node" {print $3 ":" $4 ":" $5}' "$work/guest.log" | tr '\n' ' ')
echo "  actual before enable [counts] ${act[*]:-?}; per node node:first-enable-target:largest-step $nodes"
check "4b. re-enabled from the actual positions: |first target - actual| < 2000 counts, no step >= 20000" \
  bash -c "a=(${act[*]:-x x x}); ok=0; for c in $nodes; do IFS=: read -r n f s <<<\"\$c\"; [ \"\$f\" != none ] || exit 1; d=\$((f - a[n-1])); d=\${d#-}; echo \"  node \$n: jump \$d counts, largest step \$s\"; [ \$d -lt 2000 ] && [ \$s -lt 20000 ] || exit 1; ok=\$((ok + 1)); done; [ \$ok = 3 ]"
check "4c. SIGKILL: logged ($(e kill_logged)), restarts $(e kill_restarts) in $(e kill_restart_s) s" \
  bash -c "[ '$(e kill_logged)' -ge 1 ] && r='$(e kill_restarts)' && [ \$((\${r#*->} - \${r%->*})) = 1 ]"
check "5. bad configuration: start fails ($(e bad_start_rc)), $(e bad_result), file:line in the journal ($(e bad_fileline) times)" \
  bash -c "[ '$(e bad_start_rc)' != 0 ] && [[ '$(e bad_result)' == failed/@(exit-code|start-limit-hit) ]] && [ '$(e bad_fileline)' -ge 1 ]"
check "5. StartLimitBurst=5 ends the loop: $(e bad_checks) failed --check runs, NRestarts $(e bad_restarts), 'repeated too quickly' $(e bad_limit) (the restarts', then an operator's start: exit $(e bad_manual_start_rc)), main process never started ($(e bad_main_started))" \
  bash -c "[ '$(e bad_checks)' = 5 ] && [ '$(e bad_restarts)' = 5 ] && [ '$(e bad_limit)' -ge 2 ] && [ '$(e bad_manual_start_rc)' != 0 ] && [ '$(e bad_main_started)' = 0 ]"

say "done"
if [ "$failures" -eq 0 ]; then echo "1 passed, 0 failed"; exit 0; fi
echo "0 passed, 1 failed ($failures checks)"; exit 1
