# shellcheck shell=bash
# tools/vcan/guest.sh: a guest run (uml or qemu), on the host: the run directory it gets its
# command from and hands the results back through, the wait for it (under a deadline, its
# output streamed), its exit status, and the report line. Sourced by tools/vcan-run.

# The run directory: what the guest needs, 0700, on the host file system under the cache (the
# guest's /tmp, /run, /proc, /sys and /dev are its own).
make_run_dir() {
  # The guest re-creates the caller's working directory by its path: a deleted one (or one
  # replaced since) has none. (A --root guest takes the path in DIR, if DIR has it.)
  [ -n "$root_dir" ] || pwd -P >/dev/null 2>&1 || die "the working directory $PWD was deleted: a guest cannot run the command there; cd to one that exists"
  mkdir -p "$cache/runs" || die "cannot create $cache/runs"
  # Run directories of runs that were killed outright (SIGKILL) are gone after a day.
  find "$cache/runs" -mindepth 1 -maxdepth 1 -name 'run.*' -mmin +1440 -exec rm -rf {} + 2>/dev/null
  rundir=$(mktemp -d "$cache/runs/run.XXXXXX") || die "cannot create a run directory in $cache/runs"
  case "$rundir" in /run/*|/proc/*|/sys/*|/dev/*|/tmp/*) rm -rf "$rundir"; die "run directory $rundir would be hidden inside the guest; set TAU_VCAN_CACHE" ;; esac
  chmod 700 "$rundir"
  local n
  {
    for n in $(compgen -e); do
      case "$n" in
        PATH|HOME|USER|LOGNAME|SHELL|TERM|LANG|LC_*|TZ|TMPDIR|CI|TAU_*|GTEST_*|CYCLONEDDS_*|ASAN_*|UBSAN_*|LSAN_*|TSAN_*|CTEST_*)
          printf 'export %s=%q\n' "$n" "${!n}" ;;
      esac
    done
    for n in "${extra_env[@]}"; do
      [ -n "${!n+x}" ] && printf 'export %s=%q\n' "$n" "${!n}"
    done
  } >"$rundir/env"
  printf '%s\0' "$PWD" >"$rundir/cwd"
  {  # what the guest's private /tmp must still show of the host's (NUL-separated paths)
    keep_path "$PWD"; keep_path "${self%/*}"
    keep_path "$(command_file "$1")"
    for arg in "$@"; do keep_path "$arg"; done  # the files or folders the command is given
  } >"$rundir/keep"
  printf '%s\0' "$@" >"$rundir/cmd"
  echo "$interfaces" >"$rundir/interfaces"
  echo "$timeout_s" >"$rundir/timeout"
  : >"$rundir/stdout"; : >"$rundir/stderr"
}

# command_file NAME: the file the guest's exec of NAME runs (timeout execs it: a shell builtin
# such as true runs from PATH too), or nothing if there is none (the command then fails inside
# as it would outside, 127).
command_file() {
  case "$1" in */*) [ -e "$1" ] && printf '%s\n' "$1" ;; *) type -P -- "$1" ;; esac
  return 0
}

# keep_path PATH: for the run's keep list, PATH (relative: to the working directory) and the
# file it resolves to, if it exists; nothing else (a name is not a path).
keep_path() {
  [ -n "$1" ] && [ -e "$1" ] || return 0
  case "$1" in /*) printf '%s\0' "$1" ;; *) printf '%s\0' "${PWD%/}/$1" ;; esac
  printf '%s\0' "$(readlink -f -- "$1")"
}

guest_pid=""
cleanup_guest() {
  [ -n "$guest_pid" ] && kill -KILL -- -"$guest_pid" 2>/dev/null
  [ -n "${virtiofsd_pid:-}" ] && kill -KILL "$virtiofsd_pid" 2>/dev/null
  [ -n "${rundir:-}" ] && rm -rf "$rundir"
}

# wait_guest NAME T0: stream the command's output while the guest runs, report where it ran,
# then exit with the command's status (or 125 with the console's tail).
wait_guest() {
  local name=$1 t0=$2
  # (-s 0.1: tail looks for the guest's end every 0.1 s, not every 1 s.)
  tail -n +1 -q -f -s 0.1 --pid="$guest_pid" "$rundir/stdout" &
  local tail_out=$!
  tail -n +1 -q -f -s 0.1 --pid="$guest_pid" "$rundir/stderr" >&2 &
  local tail_err=$!
  local hard=${hard_s:-$((timeout_s + 120))} deadline reported=0 boot=""
  deadline=$(( $(date +%s) + hard ))
  while kill -0 "$guest_pid" 2>/dev/null; do
    if [ "$reported" = 0 ] && [ -s "$rundir/info" ]; then
      boot=$(secs_since "$t0"); report_guest "$name" "$boot"; reported=1
    fi
    sleep 0.2
    if [ "$(date +%s)" -gt "$deadline" ]; then
      echo "vcan-run: the $name guest did not finish within ${hard} s; killing it" >&2
      kill -KILL -- -"$guest_pid" 2>/dev/null
      break
    fi
  done
  wait "$guest_pid" 2>/dev/null
  guest_pid=""
  wait "$tail_out" "$tail_err" 2>/dev/null
  [ "$reported" = 1 ] || [ ! -s "$rundir/info" ] || report_guest "$name" ""
  if [ ! -f "$rundir/rc" ]; then
    echo "vcan-run: the command's exit status never came out of the $name guest (kernel did not boot or crashed); console:" >&2
    tail -n 20 "$rundir/console" >&2
    return 125
  fi
  return "$(cat "$rundir/rc")"
}

report_guest() {  # report_guest NAME BOOT_SECONDS
  local k
  if [ -n "${vcpu_rr:-}" ]; then
    k=$(cat "$rundir/vcpu-prio" 2>/dev/null)
    if [ -n "$k" ] && [ "$k" != 0 ]; then
      prio_desc="host priority SCHED_RR $vcpu_rr ($k of $n_vcpus vCPU threads; nice -10 for the rest)"
    else
      prio_desc="host priority nice -10 (no vCPU thread raised to SCHED_RR yet)"
    fi
  fi
  say "$(awk -F= -v name="$1" -v boot="$2" '
    /^kernel=/ {k = $2} /^rt=/ {rt = " (" $2 ")"} /^cpus=/ {c = $2} /^link=/ {l = l " " $2}
    END {printf "backend %s, kernel %s%s, %s CPU(s), interfaces%s", name, k, rt, c, l
         if (boot != "") printf ", booted in %s s", boot}' "$rundir/info"), $prio_desc"
}
