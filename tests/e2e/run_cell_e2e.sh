#!/usr/bin/env bash
# e2e: a shortened tools/run-cell (the newcomer's first command) from calibration to report,
# then the report's numbers against thresholds:
#   - at every standstill, the compensated real-TCP error is within the identified model's own
#     error there plus 1 um (table interpolation and whole drive counts cost no more);
#   - the nominal IK alone is at least 100x worse (RMS over the standstill poses);
#   - every injected fault is detected, named in the state and recovered by reset + enable;
#   - every command is answered, the unsafe ones refused; no event lost;
#   - the report is there: report.md, a self-contained report.html, the PNGs, the raw CSVs;
#   - its loop figures are the controller's run summary (raw/controller-summary.json), real
#     percentiles in order; the per-second diagnostics plot and the host's load and steal time
#     at the start and the end are in it.
#   tests/e2e/run_cell_e2e.sh SOURCE_DIR BUILD_DIR REPORT_DIR
set -euo pipefail
root=$1 build=$2 report=$3
# One host core kept busy for the whole run (issue 24): the main job must hold beside other
# work, as on a shared CI machine or a desktop with a build running.
( exec nice -n 0 sh -c 'while :; do :; done' ) &
spinner=$!
trap 'kill "$spinner" 2>/dev/null' EXIT
echo "run_cell_report: one host core kept busy by a spinning process (pid $spinner)"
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
             "loop-latency.png", "run-diagnostics.png", "timeline.png", "path.csv",
             "standstill.csv", "faults.csv", "raw/state.csv", "raw/targets.csv",
             "raw/diagnostics.csv", "raw/events.jsonl", "raw/controller-summary.json",
             "raw/host-load-start.txt", "raw/host-load-end.txt"):
    p = os.path.join(report, name)
    check(os.path.isfile(p) and os.path.getsize(p) > 0, f"{name} written")
html = open(os.path.join(report, "report.html")).read()
md = open(os.path.join(report, "report.md")).read()
# Six plots of the run and one per injected fault from its flight recording.
pngs = 6 + len(s["faults"])
check(html.count("data:image/png;base64,") == pngs and 'src="tcp' not in html,
      f"report.html is self-contained ({pngs} inlined PNGs)")
ctl = json.load(open(os.path.join(report, "raw/controller-summary.json")))
check(ctl["format"] == "tau-controller summary 1" and ctl["exit_status"] == 0,
      f"the controller's run summary: {ctl['format']}, exit {ctl['exit_status']}")
check(s["figures_from"] == "raw/controller-summary.json" and s["cycles"] == ctl["cycles"] > 0
      and s["overruns"] == ctl["overruns"],
      f"the report's loop figures are the summary's ({s['cycles']} cycles, {s['overruns']} "
      f"overruns)")
for name, key in (("wake_up_latency", "latency_us"), ("compute_time", "compute_us")):
    h, r = ctl[name], s[key]
    p = [h["percentiles"][k] for k in ("p50", "p99", "p99.9")]
    check(h["samples"] > 0 and not any(x["at_least"] for x in p)
          and p[0]["ns"] <= p[1]["ns"] <= p[2]["ns"] <= h["max_ns"]
          and sum(b[2] for b in h["buckets"]) == h["samples"],
          f"{name}: real percentiles in order, buckets summing to the samples "
          f"({[x['ns'] for x in p]} ns, max {h['max_ns']} ns)")
    check(r["p50_us"] == p[0]["ns"] / 1000 and r["p99_us"] == p[1]["ns"] / 1000
          and r["at_least"] == [], f"{name} in the report as in the summary")
check(ctl["loop_time_ns"] > 0 and s["mean_cycles_per_s"] is not None,
      f"the loop's mean rate: {s['mean_cycles_per_s']:.1f} cycles/s")
rate = s["loop_rate_per_second"]
check(rate is not None and rate["seconds"] >= 10,
      f"cycles per second over {rate and rate['seconds']} seconds of diagnostics "
      f"({rate and rate['below_90_percent']} below 90 %)")
check("## Did the machine slow the run?" in md and "run-diagnostics.png" in md,
      "report.md says whether the machine slowed the run, with the per-second plot")
host = s["host"]
ok = host is not None and host["cpus"] >= 1
for when in ("start", "end", "run"):
    ok = ok and host[when]["steal_percent"] is not None and host[when]["busy_percent"] is not None
for when in ("start", "end"):
    ok = ok and len(host[when]["loadavg_1_5_15"]) == 3
check(ok and "| at the start |" in md and "| at the end |" in md and "CPU steal" in md,
      f"the host's load and steal at the start and the end: {host}")
check(s["standstill_poses"] >= 5, f"{s['standstill_poses']} standstill poses measured (>= 5)")
check(s["standstill_excess_um"] <= 1.0,
      f"compensated standstill error within the identification's own + 1 um "
      f"(excess {s['standstill_excess_um']:.3f} um; max {s['standstill_error_um']['max']:.2f} um, "
      f"identification {s['identification_error_um']['max']:.2f} um)")
ratio = s["nominal_error_um"]["rms"] / max(s["standstill_error_um"]["rms"], 1e-9)
check(ratio >= 100, f"nominal IK {ratio:.0f}x worse than compensated (>= 100x; RMS "
      f"{s['nominal_error_um']['rms']:.0f} um vs {s['standstill_error_um']['rms']:.2f} um)")
check(len(s["faults"]) >= 2, f"{len(s['faults'])} faults injected (>= 2: a drive's EMCY, a silent drive)")
for f in s["faults"]:
    check(f["detected_ms"] is not None and f["detected_ms"] >= 0,
          f"'{f['injected']}' detected after {f['detected_ms']} ms")
    check("node" in f["fault"], f"'{f['injected']}' named in the state: {f['fault']}")
    check(f["recovered_s"] is not None, f"'{f['injected']}' recovered after {f['recovered_s']} s")
    rec = f.get("flight_file") or ""
    check(rec.startswith("flight-") and os.path.isfile(os.path.join(report, "raw/flight", rec)),
          f"'{f['injected']}' has its flight recording: '{rec}'")
check(s["commands"] > 0 and s["commands_answered"] == s["commands"],
      f"{s['commands_answered']} of {s['commands']} commands answered")
check(s["commands_rejected"] >= 3, f"{s['commands_rejected']} unsafe commands refused (>= 3)")
check(s["events_lost"] == 0, f"{s['events']} events, {s['events_lost']} gaps")
check(s["samples_matched"] >= s["state_samples"] // 2,
      f"{s['samples_matched']} of {s['state_samples']} state samples matched to the drives' log")
sys.exit(1 if failures else 0)
EOF
