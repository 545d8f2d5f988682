#!/usr/bin/env bash
# e2e: a short seeded tools/fault-campaign (every fault kind alone once, then three overlapping
# rounds) on the simulated cell; its own invariants decide (exit 0: every one held), and this
# script checks that the run covered what it claims: every kind injected and, where a fault is
# expected, detected and recovered; the capture, the events and the state were recorded.
#   tests/e2e/fault_campaign_e2e.sh SOURCE_DIR BUILD_DIR OUT_DIR
set -euo pipefail
root=$1 build=$2 out=$3
TAU_BUILD_DIR=$build "$root/tools/fault-campaign" --seed 5 --minutes 0 --overlaps 3 --no-build \
  --out "$out"
python3 - "$out" "$root/tools/cell" <<'PY'
import json, os, sys
out = sys.argv[1]
sys.path.insert(0, sys.argv[2])
from campaign import KINDS
s = json.load(open(os.path.join(out, "campaign.json")))
failures = []
def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)
check(not s["violations"], f"no violation ({len(s['violations'])})")
for kind, row in s["table"].items():
    check(row["alone"] >= 1, f"{kind}: injected alone ({row['alone']})")
    if KINDS[kind]["causes"]:
        # A late drive is a fault only once tpdo_timeout_cycles SYNCs went unanswered; a loop
        # the guest slows sends fewer (counted on the capture, campaign_check.py): tolerated.
        below = row["below_rule"]
        check(row["detected"] + below == row["alone"] and row["recovered"] + below == row["alone"],
              f"{kind}: detected and recovered ({row['detected']}/{row['recovered']} of "
              f"{row['alone']}{f', {below} late by too few SYNCs to be a fault' if below else ''})")
check(set(s["table"]) == set(KINDS), "the table has every kind")
overlapping = [r for r in s["rounds"] if len(r["kinds"]) > 1]
check(len(overlapping) >= 3 and all(r["ok"] for r in overlapping),
      f"{len(overlapping)} overlapping rounds, all ok")
bus = s["bus"]["counts"]
check(bus["enables"] >= 10, f"{bus['enables']} (re-)enables seen on the bus")
check(bus["error_frames"] >= 1, f"{bus['error_frames']} error frames captured (busoff)")
for name in ("capture.log", "events.jsonl", "state.csv", "diagnostics.csv", "campaign.md"):
    p = os.path.join(out, name)
    check(os.path.isfile(p) and os.path.getsize(p) > 0, f"{name} written")
sys.exit(1 if failures else 0)
PY
