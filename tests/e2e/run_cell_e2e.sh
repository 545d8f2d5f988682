#!/usr/bin/env bash
# e2e: a shortened tools/run-cell (the newcomer's first command) from calibration to report,
# then the report's numbers against thresholds:
#   - at every standstill, the compensated real-TCP error is within the identified model's own
#     error there plus 1 um (table interpolation and whole drive counts cost no more);
#   - the nominal IK alone is at least 100x worse (RMS over the standstill poses);
#   - every injected fault is detected, named in the state and recovered by reset + enable;
#   - every command is answered, the unsafe ones refused; no event lost;
#   - the report is there: report.md, a self-contained report.html, the PNGs, the raw CSVs.
#   tests/e2e/run_cell_e2e.sh SOURCE_DIR BUILD_DIR REPORT_DIR
set -euo pipefail
root=$1 build=$2 report=$3
TAU_BUILD_DIR=$build "$root/tools/run-cell" --short --no-build --seed 7 --report "$report"
python3 - "$report" <<'EOF'
import json, os, sys
report = sys.argv[1]
s = json.load(open(os.path.join(report, "summary.json")))
failures = []
def check(ok, what):
    print(("ok   " if ok else "FAIL ") + what)
    if not ok:
        failures.append(what)
for name in ("report.md", "report.html", "tcp-path.png", "tcp-error.png", "joints.png",
             "loop-latency.png", "timeline.png", "path.csv", "standstill.csv", "faults.csv",
             "raw/state.csv", "raw/targets.csv", "raw/diagnostics.csv", "raw/events.jsonl"):
    p = os.path.join(report, name)
    check(os.path.isfile(p) and os.path.getsize(p) > 0, f"{name} written")
html = open(os.path.join(report, "report.html")).read()
check(html.count("data:image/png;base64,") == 5 and 'src="tcp' not in html,
      "report.html is self-contained (5 inlined PNGs)")
check(s["standstill_poses"] >= 5, f"{s['standstill_poses']} standstill poses measured (>= 5)")
check(s["standstill_excess_um"] <= 1.0,
      f"compensated standstill error within the identification's own + 1 um "
      f"(excess {s['standstill_excess_um']:.3f} um; max {s['standstill_error_um']['max']:.2f} um, "
      f"identification {s['identification_error_um']['max']:.2f} um)")
ratio = s["nominal_error_um"]["rms"] / max(s["standstill_error_um"]["rms"], 1e-9)
check(ratio >= 100, f"nominal IK {ratio:.0f}x worse than compensated (>= 100x; RMS "
      f"{s['nominal_error_um']['rms']:.0f} um vs {s['standstill_error_um']['rms']:.2f} um)")
check(len(s["faults"]) >= 1, f"{len(s['faults'])} fault(s) injected")
for f in s["faults"]:
    check(f["detected_ms"] is not None and f["detected_ms"] >= 0,
          f"'{f['injected']}' detected after {f['detected_ms']} ms")
    check("node" in f["fault"], f"'{f['injected']}' named in the state: {f['fault']}")
    check(f["recovered_s"] is not None, f"'{f['injected']}' recovered after {f['recovered_s']} s")
check(s["commands"] > 0 and s["commands_answered"] == s["commands"],
      f"{s['commands_answered']} of {s['commands']} commands answered")
check(s["commands_rejected"] >= 3, f"{s['commands_rejected']} unsafe commands refused (>= 3)")
check(s["events_lost"] == 0, f"{s['events']} events, {s['events_lost']} gaps")
check(s["samples_matched"] >= s["state_samples"] // 2,
      f"{s['samples_matched']} of {s['state_samples']} state samples matched to the drives' log")
sys.exit(1 if failures else 0)
EOF
