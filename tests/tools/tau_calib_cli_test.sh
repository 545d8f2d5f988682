#!/usr/bin/env bash
# End-to-end checks of the tau-calib command line: every command, --json, --help, and a clear
# one-line error with a non-zero exit status for bad input.
#   tau_calib_cli_test.sh PATH/TO/tau-calib
set -uo pipefail
CALIB="$1"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
failures=0

fail() { echo "FAIL: $*" >&2; failures=$((failures + 1)); }

# expect STATUS PATTERN -- ARGS...: run, check the exit status and that stdout+stderr match.
expect() {
  local status="$1" pattern="$2"
  shift 3
  local out rc
  out="$("$CALIB" "$@" 2>&1)"
  rc=$?
  [ "$rc" = "$status" ] || fail "tau-calib $*: exit $rc, expected $status; output: $out"
  grep -Eq -- "$pattern" <<<"$out" || fail "tau-calib $*: output does not match /$pattern/: $out"
  if [ "$status" != 0 ]; then
    local lines
    lines="$("$CALIB" "$@" 2>&1 >/dev/null | wc -l)"
    [ "$lines" = 1 ] || fail "tau-calib $*: expected one line on stderr, got $lines"
  fi
}

expect 0 'usage: tau-calib COMMAND' -- --help
expect 0 'identify --measurements' -- identify --help
expect 2 'missing command' --
expect 2 "unknown command 'frobnicate'" -- frobnicate
expect 2 "unknown option '--bogus'" -- analyze --bogus 1
expect 2 "--poses: 'many' is not an integer" -- analyze --poses many
expect 2 '--accuracy is required' -- budget
expect 2 "--accuracy: 'x' is not a number" -- budget --accuracy x
expect 2 '--accuracy: must be > 0' -- budget --accuracy -1
expect 2 "--add: unknown parameter 'link9.L'" -- analyze --add link9.L=0.001
expect 2 '--add: expected NAME=DELTA' -- analyze --add link1.L
expect 2 '--measure: expected position or pose' -- analyze --measure angle
expect 2 '--poses: missing value' -- analyze --poses
expect 1 'cannot open|tau-calib: .*no-such.toml' -- analyze --geometry "$WORK/no-such.toml"

# analyze: rank 39 and 24 redundant parameters, found by the SVD.
expect 0 '"rank":39' -- analyze --json
json="$("$CALIB" analyze --json)"
redundant="$(printf '%s' "$json" | sed 's/.*"redundant":\[\([^]]*\)\].*/\1/' | tr ',' '\n' | grep -c '"')"
[ "$redundant" = 24 ] || fail "analyze: $redundant redundant parameters, expected 24"
expect 0 'rank 39 of 63' -- analyze --poses 60 --seed 4

# budget: D for dependent parameters, micrometres and arcseconds.
expect 0 'arm1\.off +D' -- budget --accuracy 10e-6
expect 0 'arm1\.brx +[0-9.]+ arcsec' -- budget --accuracy 10e-6
expect 0 '"tolerance":' -- budget --accuracy 10e-6 --json

# simulate + identify.
expect 0 'wrote 50 poses' -- simulate --poses 50 --noise 10e-6 --seed 7 --random-errors 0.0005 --error-seed 2 --out "$WORK/m.csv"
head -1 "$WORK/m.csv" | grep -qx 'theta1,theta2,theta3,x,y,z' || fail "simulate: bad CSV header"
[ "$(wc -l < "$WORK/m.csv")" = 51 ] || fail "simulate: expected 51 lines"
expect 0 'residual RMS per coordinate' -- identify --measurements "$WORK/m.csv" --out "$WORK/cal.toml"
expect 0 'link1\.L +-?[0-9.]+ (um|mm) +\+- ' -- identify --measurements "$WORK/m.csv" --out "$WORK/cal.toml"
expect 0 '"rms_after_m":' -- identify --measurements "$WORK/m.csv" --out "$WORK/cal.toml" --json
grep -q '^\[errors' "$WORK/cal.toml" || fail "identify: no [errors] in the calibrated geometry"
expect 0 'rank 39' -- analyze --geometry "$WORK/cal.toml"
expect 2 '--measurements is required' -- identify --out "$WORK/x.toml"
head -20 "$WORK/m.csv" > "$WORK/few.csv"
expect 1 'few.csv: 19 poses are too few' -- identify --measurements "$WORK/few.csv" --out "$WORK/x.toml"
{ head -5 "$WORK/m.csv"; echo '0.1,0.2,zz,1,2,3'; } > "$WORK/bad.csv"
expect 1 'bad.csv:6: column theta3' -- identify --measurements "$WORK/bad.csv" --out "$WORK/x.toml"
{ head -3 "$WORK/m.csv"; echo '0.0,2.5,-2.5,1.3,0,0'; tail -n +4 "$WORK/m.csv"; } > "$WORK/far.csv"
expect 1 'far.csv:4: the design cannot reach' -- identify --measurements "$WORK/far.csv" --out "$WORK/x.toml"
expect 1 'm.csv:0: cannot open' -- identify --measurements "$WORK/none/m.csv" --out "$WORK/x.toml"

# table + verify (coarse grid: the accuracy goal is checked by comp_test).
expect 0 'built the compensation table' -- table --geometry "$WORK/cal.toml" --spacing 0.1 --out "$WORK/t.bin"
expect 0 '"nodes":' -- table --random-errors 0.0005 --error-seed 2 --spacing 0.1 --out "$WORK/t2.bin" --json
expect 0 '\(c\) table' -- verify --geometry "$WORK/cal.toml" --table "$WORK/t.bin" --points 200
expect 0 '"table_compensation":\{"max_m"' -- verify --random-errors 0.0005 --error-seed 2 --table "$WORK/t2.bin" --points 200 --json
expect 0 'wrote .*plot.png' -- verify --geometry "$WORK/cal.toml" --table "$WORK/t.bin" --points 200 --plot "$WORK/plot.png"
head -c 4 "$WORK/plot.png" | od -c | grep -q 'P   N   G' || fail "verify --plot: not a PNG"
expect 1 'built for geometry' -- verify --table "$WORK/t.bin" --points 10
expect 1 'built for geometry' -- verify --geometry "$WORK/cal.toml" --add tcp.z=1e-6 --table "$WORK/t.bin" --points 10
head -c 1000 "$WORK/t.bin" > "$WORK/short.bin"
expect 1 'truncated' -- verify --geometry "$WORK/cal.toml" --table "$WORK/short.bin"
cp "$WORK/t.bin" "$WORK/bad.bin"
printf 'X' | dd of="$WORK/bad.bin" bs=1 seek=5000 conv=notrunc status=none
expect 1 'checksum mismatch' -- verify --geometry "$WORK/cal.toml" --table "$WORK/bad.bin"
expect 1 'bad magic' -- verify --table "$WORK/m.csv"
expect 2 '--spacing: must be > 0' -- table --spacing 0 --out "$WORK/t0.bin"


# poses: chosen for observability, then measured there (issue 29).
expect 0 'chose 40 poses of tau-ref-1 among' -- poses --count 40 --candidates 400 --out "$WORK/p.csv"
head -1 "$WORK/p.csv" | grep -qx 'theta1,theta2,theta3' || fail "poses: bad CSV header"
[ "$(wc -l < "$WORK/p.csv")" = 41 ] || fail "poses: expected 41 lines"
expect 0 'spread \(random\)' -- poses --count 40 --candidates 400 --out "$WORK/p.csv"
expect 0 '"chosen":\{"o1":' -- poses --count 40 --candidates 400 --index o1 --out "$WORK/p.csv" --json
expect 2 '5 poses cannot identify 39 parameters' -- poses --count 5 --out "$WORK/p5.csv"
[ -e "$WORK/p5.csv" ] && fail "poses: wrote a file for a refused count"
expect 2 "--index: expected o1, o3, o4 or pv, got 'o2'" -- poses --count 40 --index o2 --out "$WORK/p2.csv"
expect 2 'either --poses N or --poses-file' -- simulate --noise 1e-5 --seed 1 --out "$WORK/x.csv"
expect 0 'wrote 40 poses .*base frame' -- simulate --poses-file "$WORK/p.csv" --noise 10e-6 --seed 3 --random-errors 0.0002 --error-seed 3 --out "$WORK/mp.csv"
expect 0 'identified 39 parameters' -- identify --measurements "$WORK/mp.csv" --out "$WORK/calp.toml"

# The tracker's frame: 2.5 m away, turned 30 degrees about each axis.
TP=2.0,1.5,0.0,0.5235987755982988,0.5235987755982988,0.5235987755982988
expect 0 'absorbed by the tracker frame' -- analyze --frame tracker
expect 0 'rank 39 of 69' -- analyze --frame tracker
expect 0 'tracker frame\) to' -- simulate --poses-file "$WORK/p.csv" --noise 10e-6 --seed 3 --random-errors 0.0002 --error-seed 3 --tracker-pose "$TP" --out "$WORK/mt.csv"
expect 0 'tracker pose in the base frame' -- identify --measurements "$WORK/mt.csv" --frame tracker --out "$WORK/calt.toml" --tracker-out "$WORK/tr.csv"
head -1 "$WORK/tr.csv" | grep -qx 'x,y,z,rx,ry,rz' || fail "identify --tracker-out: bad header"
expect 0 '"absorbed_by_frame":\[' -- identify --measurements "$WORK/mt.csv" --frame tracker --out "$WORK/calt.toml" --json
expect 1 'mt.csv:[0-9]+: the measured TCP is .* need --frame tracker' -- identify --measurements "$WORK/mt.csv" --out "$WORK/wrong.toml"
[ -e "$WORK/wrong.toml" ] && fail "identify: wrote a geometry for refused data"
expect 2 "--tracker-pose: expected 6 values" -- simulate --poses 30 --noise 0 --seed 1 --tracker-pose 1,2,3 --out "$WORK/x.csv"
expect 0 'tracker frame' -- simulate --poses 30 --noise 10e-6 --seed 1 --tracker-pose 300,400,0,0,0,0 --out "$WORK/distant.csv"
expect 1 'distant.csv: the measurements put the tracker 500 m from the robot.s base .*too far to converge' -- identify --measurements "$WORK/distant.csv" --frame tracker --out "$WORK/distant.toml"
[ -e "$WORK/distant.toml" ] && fail "identify: wrote a geometry for a tracker too far"

# verify --measurements: the held-out check, in the base and in the tracker frame.
expect 0 'wrote 30 poses' -- simulate --poses 30 --noise 10e-6 --seed 77 --random-errors 0.0002 --error-seed 3 --out "$WORK/held.csv"
expect 0 'held-out check .* residual \|model - measured\| RMS [0-9.]+ um' -- verify --measurements "$WORK/held.csv" --geometry "$WORK/calp.toml" --plot "$WORK/hist.png" --histogram-out "$WORK/hist.csv"
head -c 4 "$WORK/hist.png" | od -c | grep -q 'P   N   G' || fail "verify --plot: not a PNG"
head -1 "$WORK/hist.csv" | grep -qx 'bin_low_um,bin_high_um,poses' || fail "verify --histogram-out: bad header"
expect 0 '"rms_m":' -- verify --measurements "$WORK/held.csv" --geometry "$WORK/calp.toml" --json
expect 0 'built the compensation table' -- table --geometry "$WORK/calp.toml" --spacing 0.1 --out "$WORK/tp.bin"
expect 0 'with the table: where it sends the robot for each measured TCP, RMS [0-9.]+ um' -- verify --measurements "$WORK/held.csv" --geometry "$WORK/calp.toml" --table "$WORK/tp.bin"
expect 1 'built for geometry' -- verify --measurements "$WORK/held.csv" --geometry "$WORK/cal.toml" --table "$WORK/tp.bin"
expect 0 'tracker frame' -- simulate --poses 30 --noise 10e-6 --seed 77 --random-errors 0.0002 --error-seed 3 --tracker-pose "$TP" --out "$WORK/heldt.csv"
expect 0 'held-out check .*tracker frame' -- verify --measurements "$WORK/heldt.csv" --geometry "$WORK/calt.toml" --tracker "$WORK/tr.csv"
# reframe: the real robot seen from the base frame the tracker calibration defines.
printf 'x,y,z,rx,ry,rz\n%s\n' "$TP" > "$WORK/tr-true.csv"
expect 0 'wrote 40 poses' -- simulate --poses-file "$WORK/p.csv" --noise 0 --seed 1 --random-errors 0.0002 --error-seed 3 --out "$WORK/unused.csv" --truth-out "$WORK/truth.toml"
expect 0 'moved tau-ref-1 by (0|[0-9.]+e-[0-9]+) um and 0 arcsec' -- reframe --geometry "$WORK/truth.toml" --from "$WORK/tr-true.csv" --to "$WORK/tr-true.csv" --out "$WORK/same.toml"
expect 0 'moved tau-ref-1 by [0-9.]+ um' -- reframe --geometry "$WORK/truth.toml" --from "$WORK/tr-true.csv" --to "$WORK/tr.csv" --out "$WORK/truth-cal.toml"
expect 2 'reframe: --geometry is required' -- reframe --from "$WORK/tr.csv" --to "$WORK/tr.csv" --out "$WORK/r.toml"
expect 1 'm.csv:1: expected the header .x,y,z,rx,ry,rz.' -- reframe --geometry "$WORK/truth.toml" --from "$WORK/m.csv" --to "$WORK/tr.csv" --out "$WORK/r.toml"
[ -e "$WORK/r.toml" ] && fail "reframe: wrote a geometry for a bad tracker file"
expect 2 'is required' -- verify --measurements "$WORK/held.csv"
expect 2 '--tracker is for the held-out check' -- verify --table "$WORK/t.bin" --tracker "$WORK/tr.csv"

# Bad measurement and poses files: one line naming file, line and reason; nothing written.
{ head -3 "$WORK/m.csv"; echo '0.1,0.2,0.3,nan,0,0'; tail -n +5 "$WORK/m.csv"; } > "$WORK/nan.csv"
expect 1 'nan.csv:4: column x: value is not finite' -- identify --measurements "$WORK/nan.csv" --out "$WORK/y.toml"
{ cat "$WORK/m.csv"; sed -n 3p "$WORK/m.csv"; } > "$WORK/dup.csv"
expect 1 'dup.csv:52: duplicate pose: the same joint angles as line 3' -- identify --measurements "$WORK/dup.csv" --out "$WORK/y.toml"
{ head -3 "$WORK/m.csv"; echo '0.1,0.2,0.3,1,2'; } > "$WORK/cols.csv"
expect 1 'cols.csv:4: expected 6 columns' -- identify --measurements "$WORK/cols.csv" --out "$WORK/y.toml"
[ -e "$WORK/y.toml" ] && fail "identify: wrote a geometry for a bad file"
{ head -3 "$WORK/p.csv"; echo '0.1,inf,0'; } > "$WORK/pnan.csv"
expect 1 'pnan.csv:4: column theta2: value is not finite' -- simulate --poses-file "$WORK/pnan.csv" --noise 0 --seed 1 --out "$WORK/z.csv"
{ head -3 "$WORK/p.csv"; echo '0.0,0.9,0.0'; } > "$WORK/plim.csv"
expect 1 'plim.csv:4: the pose is outside the joint limits' -- simulate --poses-file "$WORK/plim.csv" --noise 0 --seed 1 --out "$WORK/z.csv"
{ head -3 "$WORK/p.csv"; sed -n 2p "$WORK/p.csv"; } > "$WORK/pdup.csv"
expect 1 'pdup.csv:4: duplicate pose: the same joint angles as line 2' -- simulate --poses-file "$WORK/pdup.csv" --noise 0 --seed 1 --out "$WORK/z.csv"
[ -e "$WORK/z.csv" ] && fail "simulate: wrote measurements for a bad poses file"

if [ "$failures" != 0 ]; then
  echo "$failures check(s) failed" >&2
  exit 1
fi
echo "all tau-calib CLI checks passed"
