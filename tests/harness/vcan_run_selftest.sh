#!/usr/bin/env bash
# Self-test of tools/vcan-run, on every backend this machine offers (host namespace, UML, QEMU
# with KVM, QEMU with TCG): the exit status and output come out, vcan is up inside, a failing
# test inside fails outside, a timeout gives 124, no vcan gives 125 with the reason, a guest
# sees only the passed environment in a private run directory, any working directory and
# command work (under /tmp, /tmp itself, spaces; a deleted one refused), and the probe's
# verdicts do not depend on where it runs. Prints one line per check and
# "N passed, N failed". Guest boots: four runs per guest backend (below), the probes' UML
# boots (three) and the hanging KVM stand-in (5 s: TAU_VCAN_KVM_PROBE_S at its minimum).
set -u
run=$(readlink -f "${1:?usage: vcan_run_selftest.sh PATH/TO/vcan-run}")
pass=0 fail=0
check() {  # check NAME CONDITION-RESULT(0/1) DETAIL
  if [ "$2" = 0 ]; then echo "ok   $1"; pass=$((pass + 1)); else echo "FAIL $1: $3"; fail=$((fail + 1)); fi
}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp" /tmp/selftest-private-tmp' EXIT

mapfile -t backends < <("$run" --backends)
check "the machine offers at least one backend" $([ ${#backends[@]} -gt 0 ]; echo $?) "vcan-run --backends printed nothing"
echo "backends offered here: ${backends[*]}"

# Each backend in four runs of vcan-run that boot a guest (they were nine): each run checks all
# it can, and the guest's host priority is looked at while a run's command is running anyway.
#   A  the exit status, stdout and stderr, a second interface, the report line, the environment,
#      the run directory, the private /tmp, a working directory under the host's /tmp, a frame
#      across vcan0 with cansend/candump, a failing test inside; auto host priority (root)
#   B  from /tmp itself, true (a shell builtin) exits 0
#   C  from /tmp, a command on no PATH fails as itself (127)
#   D  a working directory with spaces, --host-priority none (root), the timeout (124); for the
#      QEMU backend auto mode picks, run in auto mode with a UML that cannot boot (the fallback)
# (A deleted working directory is refused before any boot.)

# wait_report FILE PID: until vcan-run's report line is in FILE (the command has started), at
# most 90 s, or until vcan-run PID has ended; prints the line.
wait_report() {
  local _
  for _ in $(seq 900); do
    grep -q '^vcan-run: backend' "$1" && break
    kill -0 "$2" 2>/dev/null || break
    sleep 0.1
  done
  grep -m 1 '^vcan-run: backend' "$1"
}
# guest_threads VCAN-RUN-PID: the emulator's threads (sid cls rtprio ni comm): those of the
# session its guest was started in (setsid), a child of that vcan-run.
guest_threads() {
  local c guest_sid=""
  for c in $(ps -o pid= --ppid "$1"); do
    [ "$(ps -o sid= -p "$c" | tr -d ' ')" = "$c" ] && guest_sid=$c
  done
  [ -n "$guest_sid" ] || return 0
  ps -eLo sid=,cls=,rtprio=,ni=,comm= | awk -v s="$guest_sid" '$1 == s'
}
# The host priority auto must give by the rule (with real-time throttling on and 2 CPUs or
# more: SCHED_RR 10 for UML, and for QEMU's vCPU threads, at most one fewer than the host's
# CPUs, the rest of QEMU nice -10; else nice -10).
want_priority() {  # want_priority BACKEND
  local rt period vcpus raised want="host priority nice -10"
  rt=$(cat /proc/sys/kernel/sched_rt_runtime_us) period=$(cat /proc/sys/kernel/sched_rt_period_us)
  vcpus=$(( $(nproc) < 2 ? $(nproc) : 2 ))
  raised=$(( vcpus < $(nproc) - 1 ? vcpus : $(nproc) - 1 ))
  if [ "$rt" -ge 0 ] && [ "$rt" -lt "$period" ] && [ "$(nproc)" -ge 2 ]; then
    want="host priority SCHED_RR 10"
    [ "$1" = uml ] || want="host priority SCHED_RR 10 ($raised of $vcpus vCPU threads"
  fi
  echo "$want"
}
# check_auto_priority BACKEND LINE THREADS / check_none_priority BACKEND LINE THREADS
check_auto_priority() {
  local b=$1 line=$2 threads=$3 want k ok
  want=$(want_priority "$b")
  check "[$b] auto host priority by the rule: '$want'" $([[ "$line" == *"$want"* ]]; echo $?) "report line: $line"
  case "$line" in
    *"SCHED_RR 10 ("*"vCPU threads"*)  # QEMU: so many vCPU threads SCHED_RR 10, the rest nice -10
      k=$(echo "$line" | sed -E 's/.*SCHED_RR 10 \(([0-9]+) of.*/\1/')
      ok=$(echo "$threads" | awk -v k="$k" '$5 ~ /^CPU/ && $2 == "RR" && $3 == 10 {rr++; next}
                                  {if ($2 != "TS" || $4 != -10) bad++} END {exit !(rr == k && k > 0 && bad == 0)}'; echo $?) ;;
    *"SCHED_RR 10"*)
      ok=$(echo "$threads" | awk '{n++; if ($2 != "RR" || $3 != 10) bad++} END {exit !(n > 0 && bad == 0)}'; echo $?) ;;
    *"nice -10"*)
      ok=$(echo "$threads" | awk '{n++; if ($2 != "TS" || $4 != -10) bad++} END {exit !(n > 0 && bad == 0)}'; echo $?) ;;
    *) ok=1 ;;
  esac
  check "[$b] the emulator's threads have the priority the report line names" "$ok" "line: $line; threads (sid cls rtprio ni comm): $(echo "$threads" | sort | uniq -c | head -n 8 | tr '\n' ';')"
}
check_none_priority() {
  local b=$1 line=$2 threads=$3 ok
  ok=$(echo "$threads" | awk '{n++; if ($2 != "TS" || $4 != 0) bad++} END {exit !(n > 0 && bad == 0)}'; echo $?)
  check "[$b] --host-priority none: said, and the threads keep the caller's" $([ "$ok" = 0 ] && [[ "$line" == *"host priority none"* ]]; echo $?) "line: $line; threads: $(echo "$threads" | sort | uniq -c | head -n 8 | tr '\n' ';')"
}

# The QEMU backend auto mode picks when UML cannot boot (KVM if offered, else TCG), where the
# host has no vcan: its run D checks the fallback too.
fallback=""
if [[ " ${backends[*]} " != *" host "* ]]; then
  if [[ " ${backends[*]} " == *" qemu-kvm "* ]]; then fallback=qemu-kvm
  elif [[ " ${backends[*]} " == *" qemu-tcg "* ]]; then fallback=qemu-tcg; fi
fi
is_root=0; [ "$(id -u)" = 0 ] && is_root=1

for b in "${backends[@]}"; do
  case "$b" in
    host) args=(-m host) ;;
    uml) args=(-m uml) ;;
    qemu-kvm) args=(-m qemu --accel kvm) ;;
    qemu-tcg) args=(-m qemu --accel tcg) ;;
    *) check "known backend name" 1 "'$b'"; continue ;;
  esac
  guest=1; [ "$b" = host ] && guest=0
  rm -f /tmp/selftest-private-tmp "$tmp/inspected"

  # A. From a working directory under the host's /tmp (a project cloned there), which the guest
  # must still show despite its private /tmp: status, stdout, stderr, a second interface, the
  # report line, the environment passed, the run directory, the guest's own /tmp; candump and
  # cansend exchange a frame across vcan0; a gtest-like failure with output (exit 7). The
  # command then waits (at most 120 s) for the host to have looked at the emulator's threads
  # ($tmp/inspected; in a guest the dentry cache is dropped while it waits: QEMU's 9p with
  # cache=loose would keep "no such file" for good).
  echo "cwd-marker" >"$tmp/marker"
  ( cd "$tmp" && exec env TAU_SELFTEST_PASSED=yes SELFTEST_PRIVATE=leaked "$run" "${args[@]}" -i vcan0,vcan7 -- sh -c '
      ip -o link show vcan7 >/dev/null && echo marker-out
      echo "backend=$TAU_VCAN_BACKEND passed=${TAU_SELFTEST_PASSED:-unset} private=${SELFTEST_PRIVATE:-unset}"
      [ -z "${TAU_VCAN_RUN_DIR:-}" ] || echo "rundir=$(stat -c %a "$TAU_VCAN_RUN_DIR")"
      : >/tmp/selftest-private-tmp
      cat marker
      candump -n 1 -T 20000 vcan0 > "${TMPDIR:-/tmp}/cd.$$" & p=$!
      for i in $(seq 200); do grep -q vcan0 /proc/net/can/rcvlist_all 2>/dev/null && break; sleep 0.1; done
      cansend vcan0 1A5#DEADBEEF; wait $p; echo "candump-exit=$?"; cat "${TMPDIR:-/tmp}/cd.$$"; rm -f "${TMPDIR:-/tmp}/cd.$$"
      cansend vcan0 123#11 && echo "[  FAILED  ] demo"
      echo marker-err >&2
      for i in $(seq 1200); do
        [ -e inspected ] && break
        [ "$TAU_VCAN_BACKEND" = host ] || echo 2 >/proc/sys/vm/drop_caches 2>/dev/null
        sleep 0.1
      done
      exit 7' ) >"$tmp/a.out" 2>"$tmp/a.err" &
  v=$!
  line=$(wait_report "$tmp/a.err" "$v")
  threads=""; [ "$guest" = 1 ] && [ "$is_root" = 1 ] && threads=$(guest_threads "$v")
  : >"$tmp/inspected"
  wait "$v"
  rc=$?
  out=$(cat "$tmp/a.out")
  check "[$b] exit status of the command comes out (7)" $([ $rc = 7 ]; echo $?) "got $rc; stderr: $(tail -n 5 "$tmp/a.err")"
  check "[$b] stdout comes out, vcan7 is up inside" $([[ "$out" == *marker-out* ]]; echo $?) "stdout was '$out'"
  check "[$b] stderr comes out" $(grep -q marker-err "$tmp/a.err"; echo $?) "stderr: $(cat "$tmp/a.err")"
  check "[$b] the report line names the backend" $([ -n "$line" ]; echo $?) "stderr: $(cat "$tmp/a.err")"
  check "[$b] the command knows its backend" $([[ "$out" == *"backend=${b%%-*}"* ]]; echo $?) "stdout was '$out'"
  check "[$b] TAU_* variables are passed" $([[ "$out" == *passed=yes* ]]; echo $?) "stdout was '$out'"
  if [ "$guest" = 1 ]; then
    check "[$b] other variables stay outside the guest" $([[ "$out" == *private=unset* ]]; echo $?) "stdout was '$out'"
    check "[$b] the run directory is private (0700)" $([[ "$out" == *"rundir=700"* ]]; echo $?) "stdout was '$out'"
    check "[$b] the guest's /tmp is its own" $([ ! -e /tmp/selftest-private-tmp ]; echo $?) "a file the guest made in /tmp is on the host"
  fi
  check "[$b] cansend/candump exchange a frame, candump exits 0" $([[ "$out" == *candump-exit=0*1A5*"DE AD BE EF"* ]]; echo $?) "rc=$rc out=$out"
  check "[$b] a working directory under the host's /tmp is there inside" $([[ "$out" == *cwd-marker* ]]; echo $?) "rc=$rc out=$out"
  check "[$b] a failing test inside fails outside" $([ $rc = 7 ] && [[ "$out" == *FAILED*demo* ]]; echo $?) "rc=$rc out=$out"
  [ "$guest" = 1 ] && [ "$is_root" = 1 ] && check_auto_priority "$b" "$line" "$threads"

  # B, C. Whatever the working directory and the command: from /tmp itself, a shell builtin
  # (true) runs from PATH and success is 0; a command on no PATH fails as itself (127), not
  # the guest's setup.
  out=$(cd /tmp && "$run" -q "${args[@]}" -- true 2>&1)
  rc=$?
  check "[$b] from /tmp itself, true (a shell builtin) runs and exits 0, success is 0" $([ $rc = 0 ]; echo $?) "rc=$rc out=$out"
  out=$(cd /tmp && "$run" -q "${args[@]}" -- vcan-run-selftest-no-such-command 2>&1)
  rc=$?
  check "[$b] from /tmp, a command on no PATH fails as the command (127)" $([ $rc = 127 ] && [[ "$out" != *"setup"* ]]; echo $?) "rc=$rc out=$out"
  if [ "$guest" = 1 ]; then
    mkdir -p "$tmp/gone"
    out=$(cd "$tmp/gone" && rmdir "$tmp/gone" && "$run" -q "${args[@]}" -- true 2>&1)
    rc=$?
    check "[$b] a deleted working directory is refused (125), saying so" $([ $rc = 125 ] && [[ "$out" == *"$tmp/gone was deleted"* ]]; echo $?) "rc=$rc out=$out"
  fi

  # D. A path with spaces is there inside; the command then outlives its timeout (-t 6): 124,
  # its output still out, and the guest gone soon after. Meanwhile, as root, with
  # --host-priority none, the emulator's threads keep the caller's priority (the 6 s are the
  # window to look at them). The QEMU backend auto mode would pick gets there in auto mode
  # (-m auto, whatever TAU_VCAN_MODE says) with a UML that cannot boot (TAU_UML=/bin/false):
  # the fallback.
  mkdir -p "$tmp/a dir/with spaces"
  echo "space-marker" >"$tmp/a dir/with spaces/marker"
  dargs=("${args[@]}"); denv=()
  [ "$b" = "$fallback" ] && dargs=(-m auto --accel auto) denv=(TAU_UML=/bin/false)
  [ "$guest" = 1 ] && [ "$is_root" = 1 ] && dargs+=(--host-priority none)
  start=$(date +%s)
  ( cd "$tmp/a dir/with spaces" && exec env "${denv[@]}" "$run" "${dargs[@]}" -t 6 -- sh -c 'pwd; cat marker; echo "ran on $TAU_VCAN_BACKEND"; exec sleep 300' ) \
    >"$tmp/d.out" 2>"$tmp/d.err" &
  v=$!
  line=$(wait_report "$tmp/d.err" "$v")
  started=$(date +%s)
  threads=""; [ "$guest" = 1 ] && [ "$is_root" = 1 ] && threads=$(guest_threads "$v")
  wait "$v"
  rc=$?
  elapsed=$(( $(date +%s) - started ))
  out=$(cat "$tmp/d.out")
  check "[$b] a working directory with spaces is there inside" $([[ "$out" == *"$tmp/a dir/with spaces"*space-marker* ]]; echo $?) "rc=$rc out=$out $(tail -n 3 "$tmp/d.err")"
  check "[$b] timeout gives 124 and stops" $([ $rc = 124 ] && [ -n "$line" ] && [ $elapsed -lt 70 ]; echo $?) "rc=$rc after ${elapsed}s from the report line ($(( $(date +%s) - start )) s in all); $(tail -n 3 "$tmp/d.err")"
  [ "$guest" = 1 ] && [ "$is_root" = 1 ] && check_none_priority "$b" "$line" "$threads"
  if [ "$b" = "$fallback" ]; then
    check "[$b] with a UML that cannot boot (TAU_UML=/bin/false), auto mode falls back to QEMU" $([[ "$out" == *"ran on $b"* ]]; echo $?) "rc=$rc out=$out $(tail -n 3 "$tmp/d.err")"
  fi
done

# No vcan: each way of getting it, made impossible, fails loudly with the reason (125).
out=$(TAU_UML=/nonexistent/linux.uml "$run" -m uml -- true 2>&1)
rc=$?
check "no UML kernel: 125 with the reason" $([ $rc = 125 ] && [[ "$out" == *"no vcan"*"/nonexistent/linux.uml"* ]]; echo $?) "rc=$rc out=$out"
out=$(TAU_QEMU=/nonexistent/qemu "$run" -m qemu -- true 2>&1)
rc=$?
check "no QEMU: 125 with the reason" $([ $rc = 125 ] && [[ "$out" == *"no vcan"*"/nonexistent/qemu"* ]]; echo $?) "rc=$rc out=$out"
if [[ " ${backends[*]} " != *" host "* ]]; then
  out=$("$run" -m host -- true 2>&1)
  rc=$?
  check "no vcan in the host kernel: --mode host gives 125 with the reason" $([ $rc = 125 ] && [[ "$out" == *"cannot create vcan"* ]]; echo $?) "rc=$rc out=$out"
fi

# A UML kernel that cannot run a command (as on hosts where it panics) is probed, found out,
# left out of the offered backends, and auto mode goes on to the next backend (checked in
# run D of the QEMU backend auto mode picks, above).
out=$(TAU_UML=/bin/false "$run" --probe 2>&1)
check "a UML that cannot boot is probed as unusable" $([[ "$out" == *"uml       no:"* ]]; echo $?) "out=$out"
out=$(TAU_UML=/bin/false "$run" --backends 2>&1)
check "... and is not offered" $([[ "$out" != *uml* ]]; echo $?) "out=$out"

# The probe's verdicts are about the backends, never about where it runs from: probed from /,
# from /tmp itself and from a deleted directory, every backend gets the same verdict, and the
# one from / agrees with the backends offered. (Verdicts of their own: the UML kernel's path
# spelled with /./ is another machine key, so a wrong verdict here cannot stick to real runs.)
uml_path=$(command -v "${TAU_UML:-linux.uml}")
if [ -n "$uml_path" ]; then
  probe_from() {  # probe_from DIR [rmdir]: each backend's verdict, ok or no:, one per line
    (cd "$1" && { [ -z "${2:-}" ] || rmdir "$1"; } &&
      TAU_UML="${uml_path%/*}/./${uml_path##*/}" "$run" --probe 2>&1) |
      awk '/^(host|uml|qemu-kvm|qemu-tcg) / {print $1, $2}'
  }
  ref=$(probe_from /)
  from_tmp=$(probe_from /tmp)
  mkdir -p "$tmp/gone"
  from_gone=$(probe_from "$tmp/gone" rmdir)
  offered_ref=$(echo "$ref" | awk '$2 == "ok" && $1 != "host" {print $1}' | sort | tr '\n' ' ')
  offered=$(printf '%s\n' "${backends[@]}" | grep -v '^host$' | sort | tr '\n' ' ')
  check "the probe from / agrees with the backends offered" $([ "$offered_ref" = "$offered" ]; echo $?) "probe: $(echo "$ref" | tr '\n' ';') offered: ${backends[*]}"
  check "the probe's verdicts do not depend on the working directory (/tmp)" $([ -n "$ref" ] && [ "$from_tmp" = "$ref" ]; echo $?) "from /: $(echo "$ref" | tr '\n' ';') from /tmp: $(echo "$from_tmp" | tr '\n' ';')"
  check "... nor on a deleted one" $([ -n "$ref" ] && [ "$from_gone" = "$ref" ]; echo $?) "from /: $(echo "$ref" | tr '\n' ';') from a deleted directory: $(echo "$from_gone" | tr '\n' ';')"
fi

# /dev/kvm that exists but whose guest hangs (nested virtualisation off) is found out by the
# probe within its limit, and not offered. Stand-ins: a character device that is no KVM, and
# a QEMU that hangs when asked for KVM. (With a UML that cannot boot, /bin/false: the probe
# boots no UML guest, which the probes above and below are about.)
if [[ " ${backends[*]} " == *" qemu-"* ]]; then
  real_qemu=$(command -v qemu-system-x86_64)
  printf '#!/bin/sh\ncase " $* " in *" -accel kvm "*) echo $$ >>%s/hung.pids; exec sleep 600 ;; esac\nexec %s "$@"\n' "$tmp" "$real_qemu" >"$tmp/qemu-kvm-hangs"
  chmod +x "$tmp/qemu-kvm-hangs"
  start=$(date +%s)
  # (The probe's limit at its minimum, 5 s, instead of the default 20.)
  export TAU_VCAN_KVM_PROBE_S=5
  out=$(TAU_UML=/bin/false TAU_VCAN_KVM_DEV=/dev/null TAU_QEMU="$tmp/qemu-kvm-hangs" "$run" --probe 2>&1)
  elapsed=$(( $(date +%s) - start ))
  check "a KVM whose guest hangs is probed as unusable, quickly" $([[ "$out" == *"qemu-kvm  no: a KVM probe boot did not finish within 5 s"* ]] && [ $elapsed -lt 75 ]; echo $?) "after ${elapsed}s: $out"
  left=""
  for p in $(cat "$tmp/hung.pids" 2>/dev/null); do kill -0 "$p" 2>/dev/null && left="$left $p"; done
  check "... and the hanging guest is not left running" $([ -s "$tmp/hung.pids" ] && [ -z "$left" ]; echo $?) "still running:$left (pids: $(cat "$tmp/hung.pids" 2>/dev/null))"
  for p in $left; do kill -KILL "$p" 2>/dev/null; done
  out=$(TAU_UML=/bin/false TAU_VCAN_KVM_DEV=/dev/null TAU_QEMU="$tmp/qemu-kvm-hangs" "$run" --backends 2>&1)
  check "... and is not offered, TCG is" $([[ "$out" != *qemu-kvm* ]] && [[ "$out" == *qemu-tcg* ]]; echo $?) "out=$out"
  unset TAU_VCAN_KVM_PROBE_S
fi

out=$(TAU_VCAN_KVM_PROBE_S=2 "$run" -- true 2>&1); rc=$?
check "a KVM probe limit out of range is refused (125)" $([ $rc = 125 ] && [[ "$out" == *"TAU_VCAN_KVM_PROBE_S is a number of seconds from 5 to 600, not '2'"* ]]; echo $?) "rc=$rc out=$out"

"$run" --bogus -- true 2>/dev/null
rc=$?
check "bad option is refused (125)" $([ $rc = 125 ]; echo $?) "rc=$rc"
out=$("$run" -m nowhere -- true 2>&1)
rc=$?
check "bad mode is refused with the choices (125)" $([ $rc = 125 ] && [[ "$out" == *"auto, host, uml or qemu"* ]]; echo $?) "rc=$rc out=$out"

out=$("$run" --host-priority rr:100 -- true 2>&1)
rc=$?
check "a bad host priority is refused with the choices (125)" $([ $rc = 125 ] && [[ "$out" == *"rr:N takes N in 1..99"* ]]; echo $?) "rc=$rc out=$out"
out=$("$run" --host-priority fast -- true 2>&1)
rc=$?
check "... and an unknown one" $([ $rc = 125 ] && [[ "$out" == *"auto, none, rr:N or nice:N"* ]]; echo $?) "rc=$rc out=$out"

echo "$pass passed, $fail failed"
[ "$fail" = 0 ]
