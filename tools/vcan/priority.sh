# shellcheck shell=bash
# tools/vcan/priority.sh: the guest's host priority (--host-priority). Sourced by tools/vcan-run.

# The guest's CPU threads on the host. plan_priority BUSY_THREADS sets prio_cmd (the prefix the
# emulator is started with), vcpu_rr and vcpu_max (a SCHED_RR priority for the first vcpu_max
# of QEMU's vCPU threads, raised once they exist) and prio_desc (for the report line). auto
# keeps at least one host CPU out of the guest's real-time reach: UML (one busy host process
# at a time) only on 2 CPUs or more, QEMU for at most one vCPU thread fewer than the host's
# CPUs.
rt_throttled() {  # the kernel keeps part of every period from real-time tasks
  local rt period
  rt=$(cat /proc/sys/kernel/sched_rt_runtime_us 2>/dev/null) || return 1
  period=$(cat /proc/sys/kernel/sched_rt_period_us 2>/dev/null) || return 1
  [ "$rt" -ge 0 ] 2>/dev/null && [ "$rt" -lt "$period" ]
}
plan_priority() {  # plan_priority BUSY_THREADS (uml: 1, qemu: its vCPUs)
  local busy=$1 want=$host_priority rr="" nice=""
  prio_cmd=(); vcpu_rr=""; vcpu_max=$busy; prio_desc="host priority none"
  if [ "$want" = none ]; then prio_desc="host priority none (--host-priority none)"; return; fi
  if [ "$(id -u)" -ne 0 ]; then prio_desc="host priority none (not root)"; return; fi
  case "$want" in
    rr:*) rr=${want#rr:} ;;
    nice:*) nice=${want#nice:} ;;
    auto)
      if ! rt_throttled; then
        nice=-10; prio_desc="host priority nice -10 (real-time throttling off: no SCHED_RR)"
      elif [ "$(nproc)" -lt 2 ]; then
        nice=-10; prio_desc="host priority nice -10 (one host CPU: no SCHED_RR)"
      else
        rr=10
        [ "$busy" -lt "$(nproc)" ] || vcpu_max=$(( $(nproc) - 1 ))
      fi ;;
  esac
  if [ -n "$rr" ] && [ "$busy_kind" = vcpu ]; then
    # QEMU: SCHED_RR for (vcpu_max of) the vCPU threads only (raise_vcpus), nice -10 for the
    # rest of it.
    if chrt --rr "$rr" true 2>/dev/null; then
      prio_cmd=(nice -n -10); vcpu_rr=$rr; prio_desc="host priority SCHED_RR $rr (vCPU threads)"
      return
    fi
    nice=-10; prio_desc="host priority nice -10 (SCHED_RR refused here)"
  elif [ -n "$rr" ]; then
    if chrt --rr "$rr" true 2>/dev/null; then
      prio_cmd=(chrt --rr "$rr"); prio_desc="host priority SCHED_RR $rr"; return
    fi
    nice=-10; prio_desc="host priority nice -10 (SCHED_RR refused here)"
  fi
  if [ -n "$nice" ]; then
    if nice -n "$nice" true 2>/dev/null; then
      prio_cmd=(nice -n "$nice")
      [[ "$prio_desc" == *"nice $nice"* ]] || prio_desc="host priority nice $nice"
    else
      prio_desc="host priority none (nice $nice refused)"
    fi
  fi
}
# raise_vcpus PID PRIO MAX VCPUS: once QEMU (-name ...,debug-threads=on) has made its VCPUS
# vCPU threads ("CPU N/TCG", "CPU N/KVM"), SCHED_RR PRIO for the first MAX of them (by N);
# how many it raised goes to $rundir/vcpu-prio.
raise_vcpus() {
  local pid=$1 prio=$2 max=$3 vcpus=$4 i t c n=0 found=()
  for i in $(seq 100); do
    [ -d "/proc/$pid" ] || break
    found=()
    for t in /proc/"$pid"/task/*; do
      c=$(cat "$t/comm" 2>/dev/null)
      case "$c" in "CPU "*/TCG|"CPU "*/KVM) c=${c#CPU }; found+=("${c%%/*} ${t##*/}") ;; esac
    done
    [ "${#found[@]}" -ge "$vcpus" ] && break
    sleep 0.1
  done
  for t in $(printf '%s\n' "${found[@]}" | sort -n | head -n "$max" | awk '{print $2}'); do
    chrt --rr -p "$prio" "$t" 2>/dev/null && n=$((n + 1))
  done
  echo "$n" >"$rundir/vcpu-prio" 2>/dev/null
}
