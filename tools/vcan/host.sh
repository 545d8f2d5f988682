# shellcheck shell=bash
# tools/vcan/host.sh: the host backend, a network namespace of the host kernel. Sourced by
# tools/vcan-run.

host_can_vcan() {
  [ "$(id -u)" -eq 0 ] || return 1
  command -v unshare >/dev/null && command -v ip >/dev/null || return 1
  modprobe -q vcan 2>/dev/null || true
  unshare --net ip link add dev tauprobe0 type vcan >/dev/null 2>&1
}

run_host() {
  say "backend host, kernel $(uname -r)$(rt_tag_host), network namespace, interfaces ${interfaces} up"
  local setup="ip link set lo up"
  local i
  for i in "${iflist[@]}"; do setup+=" && ip link add dev $i type vcan && ip link set up $i"; done
  export TAU_VCAN_BACKEND=host
  exec unshare --net -- bash -c "$setup || exit 125; exec timeout --kill-after=5 $timeout_s \"\$@\"" \
    vcan-run "$@"
}
rt_tag_host() { [ "$(cat /sys/kernel/realtime 2>/dev/null)" = 1 ] && echo " (PREEMPT_RT)"; }
