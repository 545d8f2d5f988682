#!/usr/bin/env bash
# tau-controller --set on the real binary, and the simulated cell's configuration:
#   controller_set_cli.sh TAU_CONTROLLER
#  1. tools/cell/sim-controller.toml passes --check;
#  2. --set replaces the file's value, --print-config shows it, the options (--interface) win
#     over it, and without a file it applies to the built-in defaults;
#  3. a malformed --set, an unknown key, a value of the wrong type: one line naming the argument,
#     exit 2 (usage); a value the whole configuration refuses: exit 1 (configuration);
#  4. tools/cell/common.sh cell_sim_config: the TOML's values, each option as its key, --set
#     passed on, and the file it writes loads (--check).
set -uo pipefail
ctl=$(realpath "$1")
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
sim=$root/tools/cell/sim-controller.toml
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
failures=0 checks=0
fail() { echo "FAIL: $*"; failures=$((failures + 1)); }
ok() { checks=$((checks + 1)); }
# expect NAME STATUS OUTPUT-SUBSTRING -- COMMAND...: the command's status and one of its lines.
expect() {
  local name=$1 status=$2 line=$3 out rc
  shift 4
  out=$("$@" 2>&1); rc=$?
  if [ "$rc" != "$status" ]; then fail "$name: exit $rc, not $status: $out"; return; fi
  if ! grep -qxF -- "$line" <<<"$out"; then fail "$name: no line '$line' in: $out"; return; fi
  ok
}
# is NAME FILE SECTION KEY EXPECTED: the key's value as TOML reads it (Python's repr) is EXPECTED.
# Each file is read once, by one python3 (this host may be loaded): name every file once.
declare -A values
is() {
  local name=$1 file=$2 k v
  if [ -z "${values["$file read"]:-}" ]; then
    values["$file read"]=1
    while IFS='=' read -r k v; do values["$file $k"]=$v; done < <(python3 -c '
import sys, tomllib
for s, t in tomllib.load(open(sys.argv[1], "rb")).items():
    for k, v in t.items():
        print(f"{s}.{k}={v!r}")' "$file")
  fi
  v=${values["$file $3.$4"]:-}
  [ "$v" = "$5" ] && ok || fail "$name: '$v', not '$5'"
}

# 1.
expect "sim TOML --check" 0 "tau-controller: configuration OK" -- "$ctl" --config "$sim" --check

# 2.
printf '[loop]\nrate_hz = 1000\n[can]\ninterface = "can7"\n' >"$work/c.toml"
"$ctl" -c "$work/c.toml" --set loop.rate_hz=500 --set 'dds.topic_prefix="cell_2"' \
  --set robot.table=/tmp/t.bin --print-config >"$work/p1.toml" || fail "--print-config with --set"
is "rate_hz" "$work/p1.toml" loop rate_hz "500.0"
is "interface kept" "$work/p1.toml" can interface "'can7'"
is "topic_prefix" "$work/p1.toml" dds topic_prefix "'cell_2'"
is "bare word" "$work/p1.toml" robot table "'/tmp/t.bin'"
"$ctl" -c "$work/c.toml" --set can.interface=vcan1 --interface vcan2 --print-config >"$work/p2.toml"
is "--interface wins" "$work/p2.toml" can interface "'vcan2'"
"$ctl" -c "$work/c.toml" --interface vcan2 --set can.interface=vcan1 --print-config >"$work/p3.toml"
is "--interface wins in any order" "$work/p3.toml" can interface "'vcan2'"
(cd "$work" && "$ctl" --set rt.priority=7 --print-config >"$work/p4.toml" 2>/dev/null)
if [ -f /etc/tau/controller.toml ]; then ok; else
  is "built-in defaults" "$work/p4.toml" rt priority "7"
fi

# 3.
expect "malformed" 2 "tau-controller: --set loop.rate_hz: expected SECTION.KEY=VALUE (e.g. loop.rate_hz=500) (see --help)" \
  -- "$ctl" -c "$work/c.toml" --set loop.rate_hz --print-config
expect "unknown key" 2 "tau-controller: --set loop.rate=500: unknown key 'rate' in [loop] (see --help)" \
  -- "$ctl" -c "$work/c.toml" --set loop.rate=500 --print-config
expect "unknown section" 2 "tau-controller: --set servo.gain=1: unknown section 'servo' (expected [can], [dds], [drives], [loop], [motion], [recorder], [robot], [rt], [stops]) (see --help)" \
  -- "$ctl" -c "$work/c.toml" --set servo.gain=1 --print-config
expect "wrong type" 2 "tau-controller: --set loop.rate_hz=fast: [loop] rate_hz must be a finite number (see --help)" \
  -- "$ctl" -c "$work/c.toml" --set loop.rate_hz=fast --print-config
expect "out of range" 2 "tau-controller: --set rt.priority=100: [rt] priority must be an integer 0 .. 99 (see --help)" \
  -- "$ctl" -c "$work/c.toml" --set rt.priority=100 --print-config
expect "refused by the checks" 1 "tau-controller: --set loop.rate_hz=2000: [loop] rate_hz must be 250 .. 1000" \
  -- "$ctl" -c "$work/c.toml" --set loop.rate_hz=2000 --print-config
printf '[loop]\nrate_hz = 2000\n' >"$work/bad.toml"
expect "the file's errors name the file" 1 "tau-controller: $work/bad.toml:2: [loop] rate_hz must be 250 .. 1000" \
  -- "$ctl" -c "$work/bad.toml" --set can.interface=vcan1 --print-config

# 4.
# shellcheck source=../../tools/cell/common.sh
. "$root/tools/cell/common.sh"
cell_sim_config "$ctl" "$work/d.toml" || fail "cell_sim_config with no options"
is "default rate" "$work/d.toml" loop rate_hz "250.0"
is "default interface" "$work/d.toml" can interface "'vcan0'"
is "default priority" "$work/d.toml" rt priority "20"
is "default link timeout" "$work/d.toml" dds link_timeout_ms "5000"
is "sim timing" "$work/d.toml" loop max_catch_up_periods "9.0"
is "no geometry" "$work/d.toml" robot geometry "''"
for kv in "can tpdo_timeout_cycles 50" "can drive_consumer_timeout_ms 3000" "can sdo_timeout_ms 1000" \
          "can drive_sync_supervision False" "drives feedback_max_missed_syncs 10" \
          "drives heartbeat_timeout_ms 2000" "drives following_error_window_counts 1000000" \
          "loop following_window_rad 0.1" "loop feedback_loss_cycles 50" "loop enable_timeout_s 20.0" \
          "motion stream_delay_s 1.0" "dds state_rate_hz 25.0"; do
  read -r section key expected <<<"$kv"
  is "sim timing $section.$key" "$work/d.toml" "$section" "$key" "$expected"
done
expect "cell_sim_config's file loads" 0 "tau-controller: configuration OK" -- "$ctl" -c "$work/d.toml" --check
cell_sim_config "$ctl" "$work/s.toml" --rate 500 --interface can0 --priority 30 --link-timeout-ms 10000 \
  --topic-prefix tau_x --geometry "$root/controller/data/tau-ref-1.toml" --table "" \
  --set can.tpdo_timeout_cycles=250 || fail "cell_sim_config with options"
is "--rate" "$work/s.toml" loop rate_hz "500.0"
is "--interface" "$work/s.toml" can interface "'can0'"
is "--priority" "$work/s.toml" rt priority "30"
is "--link-timeout-ms" "$work/s.toml" dds link_timeout_ms "10000"
is "--topic-prefix" "$work/s.toml" dds topic_prefix "'tau_x'"
is "--geometry" "$work/s.toml" robot geometry "'$root/controller/data/tau-ref-1.toml'"
is "--table empty" "$work/s.toml" robot table "''"
is "--set" "$work/s.toml" can tpdo_timeout_cycles "250"
expect "cell_sim_config's file with options loads" 0 "tau-controller: configuration OK" -- "$ctl" -c "$work/s.toml" --check
cell_sim_config "$ctl" "$work/x.toml" --speed 3 2>/dev/null && fail "cell_sim_config took an unknown option" || ok
cell_sim_config "$ctl" "$work/x.toml" --set loop.rate=3 2>/dev/null && fail "cell_sim_config wrote a bad --set" || ok

echo "$checks passed, $failures failed"
[ "$failures" = 0 ]
