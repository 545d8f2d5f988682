#!/usr/bin/env bash
# The system calls a unit's SystemCallFilter= lets through, one per line, sorted, with the
# groups expanded by this machine's systemd (systemd-analyze syscall-filter).
#   unit_syscalls.sh UNIT_FILE
# Only an allow-list filter (the first assignment without ~) is supported: later assignments
# add (NAME, @GROUP) or remove (~NAME, ~@GROUP) in order, as systemd does. Exit 2 when the unit
# has no filter or a deny-list one.
set -euo pipefail
unit=${1:?unit file}

# Prints the members of a group (or a single name), groups expanded recursively.
expand() {
  local item=$1 line
  case "$item" in
    @*) systemd-analyze syscall-filter --no-pager "$item" | tail -n +2 | while read -r line; do
          case "$line" in ''|'#'*) ;; *) expand "$line" ;; esac
        done ;;
    *) echo "$item" ;;
  esac
}

declare -A allowed=()
first=1
while IFS= read -r value; do
  negate=0
  [ "${value:0:1}" = "~" ] && { negate=1; value=${value:1}; }
  if [ "$first" = 1 ]; then
    [ "$negate" = 0 ] || { echo "unit_syscalls: $unit: a deny-list filter (first assignment ~...)" >&2; exit 2; }
    first=0
  fi
  for item in $value; do
    while read -r name; do
      if [ "$negate" = 1 ]; then unset "allowed[$name]"; else allowed[$name]=1; fi
    done < <(expand "$item")
  done
done < <(sed -nE 's/^SystemCallFilter=(.*)$/\1/p' "$unit")
[ "$first" = 0 ] || { echo "unit_syscalls: $unit: no SystemCallFilter=" >&2; exit 2; }
printf '%s\n' "${!allowed[@]}" | sort
