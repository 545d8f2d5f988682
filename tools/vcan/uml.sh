# shellcheck shell=bash
# tools/vcan/uml.sh: the uml backend. Sourced by tools/vcan-run.

# uml: User-Mode Linux on hostfs.
uml_bin() { echo "${TAU_UML:-linux.uml}"; }
uml_missing() {  # prints why UML cannot be used at all, or nothing
  command -v "$(uml_bin)" >/dev/null 2>&1 || { echo "the UML kernel '$(uml_bin)' is not installed (apt-get install user-mode-linux, or run tools/deps)"; return; }
  [ -d /usr/lib/uml/modules ] || echo "UML modules missing under /usr/lib/uml/modules (package user-mode-linux)"
}

run_uml() {  # run_uml CMD... ; returns the command's status
  local m
  m=${mem:-768M}
  make_run_dir "$@"
  echo /usr/lib/uml/modules >"$rundir/modules"
  printf '#!/bin/bash\nexec %q --inside-guest %q uml\n' "$self" "$rundir" >"$rundir/init"
  chmod +x "$rundir/init"
  busy_kind=process; plan_priority 1
  local t0
  t0=$(now_ns)
  # Two built-in initcalls took 1.6 of the kernel's 1.9 s to init (initcall_debug, this
  # 2-core AMD EPYC VM): the 256 legacy BSD ptys (pty_init, 0.74 s; the guests use /dev/pts)
  # and the RAID-6 algorithm benchmark (raid6_select_algo, 0.85 s; no guest has md or btrfs
  # RAID). Both are left out.
  local fast=(pty.legacy_count=0 initcall_blacklist=raid6_select_algo)
  # UML keeps its memory in a file under TMPDIR; it must be a real directory on the host.
  if [ -n "$root_dir" ]; then
    # systemd as PID 1 on the root DIR (an overlay of it as an ext4 image: see with_root).
    local mods
    mods=$(ls -d /usr/lib/uml/modules/*/ | sort -V | tail -n 1)
    setsid unshare -m --propagation private -- "$self" --with-root "$rundir" "$root_dir" uml \
      "${mods%/}" "${prio_cmd[@]}" "$(uml_bin)" mem="$m" ubd0="$rundir/root.img" root=/dev/ubda rw \
      "${fast[@]}" init=/lib/systemd/systemd systemd.unit=multi-user.target quiet \
      con=null con0=null,fd:1 </dev/null >"$rundir/console" 2>&1 &
  else
    setsid "${prio_cmd[@]}" "$(uml_bin)" mem="$m" rootfstype=hostfs rootflags=/ rw "${fast[@]}" \
      init="$rundir/init" quiet \
      con=null con0=null,fd:1 </dev/null >"$rundir/console" 2>&1 &
  fi
  guest_pid=$!
  local rc
  wait_guest "User-Mode Linux" "$t0"
  rc=$?
  rm -rf "$rundir"; rundir=""
  return "$rc"
}

# UML boots on some hosts and panics at its first exec on others (large XSAVE state): ask once.
uml_works() {
  local v
  v=$(verdict_get uml)
  if [ -z "$v" ] || [ "${1:-}" = fresh ]; then
    if [ -n "$(uml_missing)" ]; then echo "no: $(uml_missing)"; return 1; fi
    local t0 rc
    t0=$(now_ns)
    # From /, with a plain program: the verdict is about the backend, never about the
    # caller's working directory or command.
    ( cd / && root_dir="" quiet=1 timeout_s=20 run_uml /bin/true ) >/dev/null 2>&1
    rc=$?
    if [ "$rc" = 0 ]; then v="ok (probe $(secs_since "$t0") s)"; else v="no: the probe boot did not run a command (exit $rc; the kernel panics or hangs on this host)"; fi
    verdict_set uml "$v"
  fi
  echo "$v"
  [[ "$v" == ok* ]]
}
