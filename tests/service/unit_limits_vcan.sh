#!/usr/bin/env bash
# The privilege model of tau-controller.service, without systemd: the real tau-controller, as an
# unprivileged user with no capabilities at all, gets SCHED_FIFO and locked memory from the
# unit's resource limits alone, and what it does stays inside the unit's sandbox lists.
#   unit_limits_vcan.sh UNIT_FILE TAU_CONTROLLER TAU_FAKE_DRIVE TAU_CELL [VCAN-RUN OPTIONS...]
# In the vcan guest (tools/vcan-run, as root): three fake drives (SCHED_FIFO 90: they stand in
# for hardware) on vcan0, and the controller as uid/gid 65534 with no capabilities under
#   prlimit --rtprio=<LimitRTPRIO> --memlock=<LimitMEMLOCK>
# at the shipped [rt] priority (systemd/controller.toml), with simulation timings:
#  1. with the unit's limits, in a user namespace of its own (unshare --user, as PrivateUsers=yes):
#     ready; one thread SCHED_FIFO at [rt] priority, VmLck > 0, CapPrm/CapEff/CapAmb 0; no
#     real-time set-up failure logged; enable, move, disable through tau-cell; SIGTERM -> exit 0;
#  2. without them (rtprio 0, memlock 64 KiB): the controller says SCHED_FIFO and mlockall were
#     refused and no thread is SCHED_FIFO (so 1. is the limits' doing, not a privilege's);
#  3. with the limits under strace -f (and the unit's ExecStartPre --check), [rt] cpu = 0 (the
#     loop thread pins itself), enable, move, disable, SIGTERM. Back on the host: every system
#     call made is allowed by the unit's SystemCallFilter= (unit_syscalls.sh), every socket
#     family is in RestrictAddressFamilies=, every IP destination is loopback or multicast
#     (IPAddressAllow=localhost multicast), no file is opened in /proc outside the process
#     directories (ProcSubset=pid; but Cyclone's /proc/net/wireless, see below), no device but
#     the pseudo ones (PrivateDevices=yes), no writable and executable mapping
#     (MemoryDenyWriteExecute=yes). The same for the fake drives (also traced in 3., with their
#     control socket) against tau-fake-drive@.service.
# What this cannot show: systemd applying the unit (seccomp, namespaces, the IP firewall, the
# user tau): there is no systemd as PID 1 here.
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
failures=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
start_s=$(date +%s)
say() { echo "unit-limits: [$(($(date +%s) - start_s)) s] $*"; }

# ================================ inside the guest ============================================
inside() {
  local out=$1 unit=$2 ctl=$3 fake=$4 cell_bin=$5
  [ "$(id -u)" = 0 ] || { echo "FAIL: needs root (to drop to an unprivileged user)"; exit 1; }
  unit_value() { sed -nE "s/^$1=(.*)$/\1/p" "$unit" | tail -n 1; }
  rtprio=$(unit_value LimitRTPRIO)
  memlock=$(unit_value LimitMEMLOCK)
  [ "$memlock" = infinity ] && memlock=unlimited
  priority=$(sed -n '/^\[rt\]/,/^\[/s/^priority *= *\([0-9]*\).*/\1/p' "$root/systemd/controller.toml")
  say "unit: LimitRTPRIO=$rtprio LimitMEMLOCK=$(unit_value LimitMEMLOCK); shipped [rt] priority = $priority"
  [ -n "$rtprio" ] && [ -n "$memlock" ] && [ -n "$priority" ] || { echo "FAIL: cannot read the limits"; exit 1; }

  # Files written while the guest runs go to its tmpfs; the traces are copied out at the end.
  work=$(mktemp -d /run/tau-unit-limits.XXXXXX)
  chmod 755 "$work"
  # The unprivileged user must reach what it runs and reads: a clone under a 0700 folder (root's
  # home on Debian, mktemp -d) hides the build tree from uid 65534. The controller (its project
  # libraries are static) and Cyclone's configuration are copied where it can, as an installed
  # tree would have them.
  cp "$ctl" "$work/tau-controller" && chmod 755 "$work/tau-controller" || { echo "FAIL: cannot copy $ctl"; exit 1; }
  ctl=$work/tau-controller
  if [ -n "${CYCLONEDDS_URI:-}" ] && [ -f "${CYCLONEDDS_URI#file://}" ]; then
    cp "${CYCLONEDDS_URI#file://}" "$work/cyclonedds.xml" && chmod 644 "$work/cyclonedds.xml"
    export CYCLONEDDS_URI=file://$work/cyclonedds.xml
  fi
  prefix="tau_limits_$$"
  # shellcheck source=../../tools/cell/common.sh
  . "$root/tools/cell/common.sh"
  cell_sim_config "$ctl" "$work/controller.toml" --priority "$priority" --topic-prefix "$prefix" ||
    { echo "FAIL: cannot write the simulation's configuration"; exit 1; }
  chmod 644 "$work/controller.toml"

  chrt -f 90 "$fake" -i vcan0 -n 1,2,3 --max-velocity 40000000 --max-accel 400000000 \
    >"$work/fake.log" 2>&1 &
  fake_pid=$!
  ctl_pid=
  trap '[ -n "$ctl_pid" ] && kill -KILL "$ctl_pid" 2>/dev/null; kill -TERM "$fake_pid" 2>/dev/null
        wait 2>/dev/null; rm -rf "$work"' EXIT

  # No process per poll: in a UML guest every fork costs a lot. nap SECONDS sleeps in read -t
  # on a FIFO that never gets data.
  mkfifo "$work/nap" && exec {nap_fd}<>"$work/nap"
  nap() { read -r -t "$1" -u "$nap_fd" _ || :; }
  unprivileged=(setpriv --reuid=65534 --regid=65534 --clear-groups --inh-caps=-all
                --bounding-set=-all --no-new-privs --)
  cell() { "$cell_bin" --prefix "$prefix" --timeout 120 "$@" >>"$work/cell.log" 2>&1; }
  # Waits (up to 120 s) for the controller's "ready" line in LOG while PID lives.
  wait_ready() {
    local log=$1 pid=$2 deadline=$((SECONDS + 120)) line
    while [ "$SECONDS" -lt "$deadline" ]; do
      if [ -f "$log" ]; then
        while IFS= read -r line; do
          [[ "$line" == 'tau-controller: ready'* ]] && return 0
        done <"$log"
      fi
      kill -0 "$pid" 2>/dev/null || return 1
      nap 0.2
    done
    return 1
  }
  # /proc/PID/status into the array st (st[VmLck]="123 kB", ...). Copied first with one read:
  # bash's read would read it piecemeal, and a running process changes it in between.
  declare -A st
  read_status() {
    local key value
    st=()
    cp "/proc/$1/status" "$work/status" || return
    while IFS=: read -r key value; do
      [ -n "$key" ] || continue
      read -r value <<<"$value"
      st["$key"]=$value
    done <"$work/status"
  }
  # "TID PRIORITY" of each SCHED_FIFO thread of PID (/proc/PID/task/*/stat, after the last ')':
  # rt_priority and policy are the 38th and 39th fields).
  fifo_threads() {
    local stat f
    cat /proc/"$1"/task/*/stat >"$work/stat" 2>/dev/null  # each file in one read (see below)
    while read -r stat; do
      read -r -a f <<<"${stat##*) }"
      [ "${f[38]:-0}" = 1 ] && echo "${stat%% *} ${f[37]}"
    done <"$work/stat"
  }
  # SIGTERM to the controller PID (a child of this shell); exit status in $stopped_rc, 124
  # when it did not end within SECONDS (then SIGKILL).
  stop_controller() {
    local pid=$1 deadline=$((SECONDS + $2))
    kill -TERM "$pid" 2>/dev/null
    while [ "$SECONDS" -lt "$deadline" ] && kill -0 "$pid" 2>/dev/null; do nap 0.2; done
    if kill -0 "$pid" 2>/dev/null; then
      kill -KILL "$pid"; wait "$pid" 2>/dev/null; stopped_rc=124
    else
      wait "$pid"; stopped_rc=$?
    fi
  }
  # The first child of PID (/proc/*/stat: after the last ')' the 2nd field is the parent).
  # child_of PID NAME: the child of PID whose command is NAME. strace forks short-lived probe
  # children of its own (its ptrace and seccomp checks) before the tracee: in a slow guest the
  # first child seen was one of those, gone at once ("did not become ready under strace").
  child_of() {
    local stat f
    for stat in /proc/[0-9]*/stat; do
      read -r stat <"$stat" 2>/dev/null || continue
      read -r -a f <<<"${stat##*) }"
      [ "${f[1]}" = "$1" ] && [[ "$stat" == *" ($2) "* ]] && { echo "${stat%% *}"; return; }
    done
  }

  # One pass over a trace (on tmpfs, here): S syscall, F socket family, D IP destination,
  # P path, W a writable and executable mapping.
  summarize() {
    sed -nE \
      -e 'h; s/^[0-9]+ +([a-z_0-9]+)\(.*/S \1/p' \
      -e 'g; s/^[0-9]+ +socket\((AF_[A-Z0-9]+).*/F \1/p' \
      -e 'g; /^[0-9]+ +(sendto|sendmsg|sendmmsg|connect)\(/ { s/.*inet_addr\("([0-9.]+)"\).*/D \1/p; g; s/.*inet_pton\(AF_INET6, "([0-9a-f:.]+)".*/D \1/p }' \
      -e 'g; s/^[0-9]+ +(openat|open|access|newfstatat|stat|lstat|readlink|statx)\((AT_FDCWD, )?"([^"]*)".*/P \3/p' \
      -e 'g; /^[0-9]+ +(mmap|mprotect|pkey_mprotect)\(.*(PROT_WRITE\|PROT_EXEC|PROT_EXEC\|PROT_WRITE)/ s/^[0-9]+ +(.*)/W \1/p' |
      sort -u
  }

  # ---- 1. the unit's limits ----------------------------------------------------------------
  # In a user namespace of its own, as PrivateUsers=yes runs it (unshare execs: same pid).
  userns=(unshare --user --)
  if ! "${unprivileged[@]}" "${userns[@]}" true 2>/dev/null; then
    say "(no unprivileged user namespaces here: step 1 runs without one)"; userns=()
  fi
  say "== 1. as uid 65534 without capabilities${userns:+, in its own user namespace}, prlimit --rtprio=$rtprio --memlock=$memlock"
  prlimit --rtprio="$rtprio:$rtprio" --memlock="$memlock:$memlock" -- "${unprivileged[@]}" \
    "${userns[@]}" "$ctl" -c "$work/controller.toml" >"$work/ctl1.log" 2>&1 &
  ctl_pid=$!
  if wait_ready "$work/ctl1.log" "$ctl_pid"; then
    nap 1  # the loop thread's set-up and its report
    fifo=$(fifo_threads "$ctl_pid")
    read_status "$ctl_pid"
    say "SCHED_FIFO threads (tid priority): ${fifo:-none}"
    say "VmLck ${st[VmLck]-?}, VmRSS ${st[VmRSS]-?}; Uid ${st[Uid]-?}; CapPrm ${st[CapPrm]-?} CapEff ${st[CapEff]-?} CapBnd ${st[CapBnd]-?} CapAmb ${st[CapAmb]-?}; NoNewPrivs ${st[NoNewPrivs]-?}"
    cp "/proc/$ctl_pid/limits" "$work/limits"
    while IFS= read -r line; do
      [[ "$line" == 'Max realtime priority'* || "$line" == 'Max locked memory'* ]] && echo "  $line"
    done <"$work/limits"
    [ -n "$fifo" ] && [[ "$fifo" != *$'\n'* ]] || fail "expected exactly one SCHED_FIFO thread"
    [ "${fifo#* }" = "$priority" ] || fail "the SCHED_FIFO thread is not at priority $priority"
    [ "${st[VmLck]-0}" != 0 ] && [ "${st[VmLck]%% *}" -gt 0 ] 2>/dev/null || fail "no memory locked (VmLck ${st[VmLck]-?})"
    # (In a user namespace CapBnd is that namespace's own: full there, nothing on the host.)
    caps=(CapPrm CapEff CapAmb)
    [ -n "${userns[*]}" ] || caps+=(CapBnd)
    for cap in "${caps[@]}"; do
      [ "${st[$cap]-?}" = 0000000000000000 ] || fail "$cap is not empty"
    done
    if [ -n "${userns[*]}" ]; then
      ns=$(readlink "/proc/$ctl_pid/ns/user"); own=$(readlink /proc/self/ns/user)
      say "user namespace $ns (this shell: $own)"
      [ "$ns" != "$own" ] || fail "the controller is not in a user namespace of its own"
    fi
    read -r _ euid _ <<<"${st[Uid]-?}"
    [ "$euid" = 65534 ] || fail "not running as uid 65534"
    if cell enable --wait && say "tau-cell enable --wait: ok" &&
       cell move 1.25 0.30 -0.15 --wait && say "tau-cell move --wait: ok" &&
       cell disable --wait && say "tau-cell disable --wait: ok"; then
      :
    else
      fail "tau-cell enable/move/disable failed"; sed 's/^/  cell: /' "$work/cell.log" | tail -n 15
    fi
  else
    fail "the controller did not become ready"
  fi
  stop_controller "$ctl_pid" 30; ctl_pid=
  [ "$stopped_rc" = 0 ] || fail "the controller exited $stopped_rc after SIGTERM (expected 0)"
  grep -q 'real-time:' "$work/ctl1.log" && fail "a real-time set-up step failed under the unit's limits"
  sed 's/^/  ctl: /' "$work/ctl1.log"

  # ---- 2. without the limits: the negative control -------------------------------------------
  say "== 2. as uid 65534 without capabilities, prlimit --rtprio=0 --memlock=65536 (not the unit's)"
  prlimit --rtprio=0:0 --memlock=65536:65536 -- "${unprivileged[@]}" \
    "$ctl" -c "$work/controller.toml" >"$work/ctl2.log" 2>&1 &
  ctl_pid=$!
  if wait_ready "$work/ctl2.log" "$ctl_pid"; then
    nap 2
    fifo=$(fifo_threads "$ctl_pid")
    read_status "$ctl_pid"
    say "SCHED_FIFO threads: ${fifo:-none}; VmLck ${st[VmLck]-?}"
    [ -z "$fifo" ] || fail "a thread is SCHED_FIFO without the limits: $fifo"
  else
    fail "the controller did not become ready without the limits"
  fi
  stop_controller "$ctl_pid" 30; ctl_pid=
  grep -q 'real-time: SCHED_FIFO priority .*Operation not permitted' "$work/ctl2.log" ||
    fail "without LimitRTPRIO the SCHED_FIFO refusal was not logged"
  grep -q 'real-time: mlockall:' "$work/ctl2.log" ||
    fail "without LimitMEMLOCK the mlockall refusal was not logged"
  grep 'real-time:' "$work/ctl2.log" | sed 's/^/  ctl: /'

  # ---- 3. under strace ---------------------------------------------------------------------
  say "== 3. the unit's limits again, under strace -f -u nobody (and the ExecStartPre --check)"
  # strace stops the controller at every system call: far more generous supervision times;
  # and the loop thread pins itself ([rt] cpu = 0: sched_setaffinity).
  cell_sim_config "$ctl" "$work/traced.toml" --priority "$priority" --topic-prefix "$prefix" \
    --link-timeout-ms 10000 --set can.tpdo_timeout_cycles=250 --set rt.cpu=0 \
    --set can.drive_consumer_timeout_ms=10000 --set can.sdo_timeout_ms=3000 \
    --set drives.feedback_max_missed_syncs=50 --set drives.heartbeat_timeout_ms=10000 \
    --set loop.following_window_rad=0.2 --set loop.feedback_loss_cycles=250 \
    --set loop.enable_timeout_s=60 ||
    { echo "FAIL: cannot write the traced run's configuration"; exit 1; }
  chmod 644 "$work/traced.toml"
  traced=(prlimit --rtprio="$rtprio:$rtprio" --memlock="$memlock:$memlock" --
           strace -f -qq -u nobody -o)
  "${traced[@]}" "$work/check.strace" -- "$ctl" -c "$work/traced.toml" --check \
    >"$work/ctl3c.log" 2>&1 || fail "--check failed under strace"
  : >"$work/cell.log"
  # The fake drives again, under strace too (with the control socket, as their unit has it).
  kill -TERM "$fake_pid"; wait "$fake_pid" 2>/dev/null
  chrt -f 90 strace -f -qq -o "$work/fake.strace" -- "$fake" -i vcan0 -n 1,2,3 \
    --max-velocity 40000000 --max-accel 400000000 --control "$work/fake.control" \
    >"$work/fake3.log" 2>&1 &
  fake_pid=$!  # chrt execs strace
  # prlimit execs strace: $! is strace, whose child is the controller.
  "${traced[@]}" "$work/run.strace" -- "$ctl" -c "$work/traced.toml" >"$work/ctl3.log" 2>&1 &
  strace_pid=$!
  deadline=$((SECONDS + 30))
  while ctl_pid=$(child_of "$strace_pid" tau-controller); [ -z "$ctl_pid" ] && [ "$SECONDS" -lt "$deadline" ]; do
    nap 0.2
  done
  if [ -n "$ctl_pid" ] && wait_ready "$work/ctl3.log" "$ctl_pid"; then
    nap 1
    if cell enable --wait && cell move 1.35 0.00 0.00 --wait && cell disable --wait; then
      say "tau-cell enable, move, disable: ok"
    else
      say "(under strace the cell sequence did not complete; the survey covers what ran)"
      sed 's/^/  cell: /' "$work/cell.log" | tail -n 12
    fi
  else
    fail "the controller did not become ready under strace (traced pid ${ctl_pid:-none})"
    ps -eo pid,ppid,stat,etime,comm | sed 's/^/  ps: /'
    tail -n 20 "$work/ctl3.log" | sed 's/^/  ctl: /'
    tail -n 5 "$work/run.strace" | sed 's/^/  strace: /'
  fi
  [ -n "$ctl_pid" ] && kill -TERM "$ctl_pid" 2>/dev/null
  deadline=$((SECONDS + 120))
  while kill -0 "$strace_pid" 2>/dev/null && [ "$SECONDS" -lt "$deadline" ]; do nap 0.5; done
  if kill -0 "$strace_pid" 2>/dev/null; then
    fail "the traced controller did not stop within 120 s"
    ps -eo pid,ppid,stat,etime,comm | sed 's/^/  ps: /'
    # strace too: a tracee it still holds would keep the wait below from ever returning
    kill -KILL "$ctl_pid" "$strace_pid" 2>/dev/null
  fi
  wait "$strace_pid" 2>/dev/null; ctl_pid=
  grep -q 'tau-controller: stopped after [1-9]' "$work/ctl3.log" || fail "the traced loop never ran"
  sed 's/^/  ctl: /' "$work/ctl3.log"
  fake_child=$(child_of "$fake_pid" tau-fake-drive)
  [ -n "$fake_child" ] && kill -TERM "$fake_child"
  deadline=$((SECONDS + 60))
  while kill -0 "$fake_pid" 2>/dev/null && [ "$SECONDS" -lt "$deadline" ]; do nap 0.5; done
  kill -KILL "$fake_pid" "$fake_child" 2>/dev/null; wait "$fake_pid" 2>/dev/null
  say "traces: controller $(cat "$work/check.strace" "$work/run.strace" | wc -l) lines, fake drives $(wc -l <"$work/fake.strace") lines"
  cat "$work/check.strace" "$work/run.strace" | summarize >"$out/tau-controller.summary"
  summarize <"$work/fake.strace" >"$out/tau-fake-drive.summary"
  echo "$failures" >"$out/guest-failures"
}
if [ "${1:-}" = --inside ]; then
  shift
  inside "$@"
  exit $?
fi

# ================================ on the host =================================================
unit=${1:?unit file}; ctl=${2:?tau-controller}; fake=${3:?tau-fake-drive}; cell_bin=${4:?tau-cell}
shift 4
# Shared with the guest through the host file system (a guest has its own /tmp and /run).
out=$(mktemp -d /var/tmp/tau-unit-limits.XXXXXX)
trap 'rm -rf "$out"' EXIT
export CYCLONEDDS_URI=${CYCLONEDDS_URI:-file://$root/tests/dds/cyclonedds-loopback.xml}
"$root/tools/vcan-run" -t 900 "$@" -- "$0" --inside "$out" "$unit" "$ctl" "$fake" "$cell_bin"
rc=$?
[ "$rc" = 0 ] || fail "the guest part ended with exit $rc"
# What a traced program did against its unit: check_trace SUMMARY UNIT_FILE NEEDED_CALLS...
check_trace() {
  local summary=$1 unit_file=$2 name; shift 2
  name=$(basename "$unit_file")
  value() { sed -nE "s/^$1=(.*)$/\1/p" "$unit_file" | tail -n 1; }
  tagged() { sed -n "s/^$1 //p" "$summary"; }
  say "---- $name"
  local allowed used denied families dests opened proc devices f a need
  allowed=$("$here/unit_syscalls.sh" "$unit_file") || { fail "$name has no allow-list filter"; allowed=; }
  used=$(tagged S)
  denied=$(comm -23 <(printf '%s\n' "$used") <(printf '%s\n' "$allowed"))
  say "$(printf '%s\n' "$used" | grep -c .) distinct system calls made: $(printf '%s\n' "$used" | tr '\n' ' ')"
  [ -z "$denied" ] || fail "$name: system calls outside its SystemCallFilter=: $(printf '%s\n' "$denied" | tr '\n' ' ')"
  for need in "$@"; do
    printf '%s\n' "$used" | grep -qx "$need" || fail "$name: $need was never called (the survey missed it)"
  done

  families=$(tagged F | tr '\n' ' ')
  say "socket families: $families(RestrictAddressFamilies=$(value RestrictAddressFamilies))"
  for f in $families; do
    [[ " $(value RestrictAddressFamilies) " == *" $f "* ]] || fail "$name: socket family $f is not in RestrictAddressFamilies="
  done

  dests=$(tagged D | tr '\n' ' ')
  say "IP destinations: ${dests:-none} (IPAddressDeny=$(value IPAddressDeny) IPAddressAllow=$(value IPAddressAllow))"
  for a in $dests; do
    case " $(value IPAddressAllow) /$a" in
      *" localhost "*/127.*|*" localhost "*/::1) ;;
      *" multicast "*/22[4-9].*|*" multicast "*/23[0-9].*|*" multicast "*/ff*) ;;
      *) fail "$name: IP destination $a is not in IPAddressAllow=" ;;
    esac
  done

  opened=$(tagged P)
  # /proc/net/wireless: Cyclone DDS's guess whether an interface is Wi-Fi; ProcSubset=pid hides
  # it, so every interface is "unknown" (harmless when cyclonedds.xml names the interface).
  # /proc/sys/vm/overcommit_memory: glibc's malloc reads it before it shrinks a thread's heap
  # (check_may_shrink_heap), only when such a heap shrinks (seen under QEMU/TCG beside a busy
  # core); hidden, glibc keeps the pages mapped, which is harmless.
  proc=$(printf '%s\n' "$opened" | grep '^/proc/' | grep -vE '^/proc/(self|thread-self|[0-9]+)(/|$)' |
         grep -vxE '/proc/net/wireless|/proc/sys/vm/overcommit_memory' || true)
  devices=$(printf '%s\n' "$opened" | grep '^/dev/' |
            grep -vxE '/dev/(null|zero|full|random|urandom|tty|ptmx|pts/.*|shm/.*|log|stdin|stdout|stderr|fd/.*)' || true)
  say "paths in /proc: $(printf '%s\n' "$opened" | grep '^/proc/' | tr '\n' ' ')"
  say "paths in /dev: $(printf '%s\n' "$opened" | grep '^/dev/' | tr '\n' ' ')"
  [ "$(value ProcSubset)" != pid ] || [ -z "$proc" ] ||
    fail "$name: opened in /proc outside the process directories (ProcSubset=pid hides them): $(echo $proc)"
  [ "$(value PrivateDevices)" != yes ] || [ -z "$devices" ] ||
    fail "$name: opened devices that PrivateDevices=yes hides: $(echo $devices)"
  [ "$(value MemoryDenyWriteExecute)" != yes ] || [ -z "$(tagged W)" ] ||
    fail "$name: writable and executable memory (MemoryDenyWriteExecute=yes): $(tagged W | head -n 3)"
}

if [ -s "$out/tau-controller.summary" ] && [ -s "$out/guest-failures" ]; then
  failures=$((failures + $(cat "$out/guest-failures")))
  check_trace "$out/tau-controller.summary" "$unit" \
    sched_setscheduler sched_setaffinity mlockall socket bind setsockopt
  check_trace "$out/tau-fake-drive.summary" "$root/systemd/tau-fake-drive@.service" socket bind
else
  fail "no traces came back from the guest"
fi

if [ "$failures" -eq 0 ]; then echo "1 passed, 0 failed"; exit 0; fi
echo "0 passed, 1 failed"; exit 1
