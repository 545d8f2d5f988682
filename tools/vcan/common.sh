# shellcheck shell=bash
# tools/vcan/common.sh: messages, time, and the verdicts cached per machine (in $verdicts,
# set by tools/vcan-run under $cache). Sourced by tools/vcan-run.

die() { echo "vcan-run: $*" >&2; exit 125; }
say() { [ "$quiet" = 1 ] || echo "vcan-run: $*" >&2; }
now_ns() { date +%s%N; }
secs_since() { awk -v a="$1" -v b="$(now_ns)" 'BEGIN{printf "%.1f", (b-a)/1e9}'; }

# The machine's identity for cached verdicts: kernel, CPU, the emulators (versions, overrides),
# /dev/kvm.
machine_key() {
  {
    uname -r
    grep -m1 '^model name' /proc/cpuinfo
    grep -m1 '^flags' /proc/cpuinfo
    dpkg-query -W -f='${Version}\n' user-mode-linux qemu-system-x86 2>/dev/null
    ls -l /dev/kvm 2>/dev/null
    echo "${TAU_UML:-} ${TAU_QEMU:-} ${TAU_VCAN_KVM_DEV:-} ${TAU_VCAN_KVM_PROBE_S:-}"
    cat /etc/machine-id 2>/dev/null
  } | sha256sum | cut -c1-16
}
verdict_get() { [ -f "$verdicts" ] && awk -F'\t' -v k="$1" '$1 == k {v = $2} END {if (v != "") print v}' "$verdicts"; }
verdict_set() {  # verdict_set KEY VALUE (atomic; concurrent runs may race, last one wins)
  local tmp
  tmp=$(mktemp "$cache/.verdicts.XXXXXX") || return
  { [ -f "$verdicts" ] && awk -F'\t' -v k="$1" '$1 != k' "$verdicts"; printf '%s\t%s\n' "$1" "$2"; } >"$tmp"
  mv -f "$tmp" "$verdicts"
}
