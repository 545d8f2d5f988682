# shellcheck shell=bash
# tools/vcan/choose.sh: which backends this machine offers (--probe, --backends), and the choice
# of one for a run: --mode, or in auto mode the first that works (host, uml, qemu), else a
# failure (125) with every backend's reason. Sourced by tools/vcan-run.

# show_backends: --probe ($action probe) probes every backend afresh and prints the verdicts,
# --backends prints the backends offered, one per line; exits 0.
show_backends() {
  fresh=""; [ "$action" = probe ] && fresh=fresh
  offered=()
  if host_can_vcan; then h="ok"; offered+=(host); else h="no: the host kernel cannot create vcan (no CAN support, or not root)"; fi
  u=$(uml_works $fresh) && offered+=(uml)
  qm=$(qemu_missing)
  if [ -n "$qm" ]; then
    k="no: $qm"; t="no: $qm"
  else
    k=$(kvm_works $fresh) && offered+=(qemu-kvm)
    t="ok (emulation, not real time)"; offered+=(qemu-tcg)
  fi
  if [ "$action" = probe ]; then
    printf 'host      %s\numl       %s\nqemu-kvm  %s\nqemu-tcg  %s\n' "$h" "$u" "$k" "$t"
    echo "cached in $verdicts"
  else
    printf '%s\n' "${offered[@]}"
  fi
  exit 0
}

# run_backend CMD...: runs CMD on the backend --mode names, or (auto) on the first that works;
# exits with the command's status.
run_backend() {
  case "$mode" in
    host)
      host_can_vcan || die "--mode host: this kernel cannot create vcan interfaces (or not root)"
      run_host "$@" ;;
    uml)
      why=$(uml_missing); [ -z "$why" ] || die "no vcan: $why"
      run_uml "$@"; exit $? ;;
    qemu)
      why=$(qemu_missing); [ -z "$why" ] || die "no vcan: $why"
      run_qemu "$(pick_accel)" "$@"; exit $? ;;
    auto)
      if [ -z "$root_dir" ] && host_can_vcan; then run_host "$@"; fi
      reasons=("host: the kernel cannot create vcan (no CAN support, or not root)")
      if u=$(uml_works); then run_uml "$@"; exit $?; fi
      reasons+=("uml: ${u#no: }")
      why=$(qemu_missing)
      if [ -z "$why" ]; then
        say "no host vcan; UML unusable here (${u#no: }): QEMU"
        run_qemu "$(pick_accel)" "$@"; exit $?; fi
      reasons+=("qemu: $why")
      die "no vcan on this machine: $(printf '%s; ' "${reasons[@]}")" ;;
  esac
}
