#!/usr/bin/env python3
"""The report of tools/run-cell: what the simulated cell did, measured as a user would.

Reads the raw files of tools/cell/program.py (the fake drives' target log with their actual
positions, the recorded state and diagnostics, the events, the program's timeline), the
controller's own run summary (controller-summary.json, `tau-controller --summary`: never its
log's prose), the host's load at the start and the end of the cell (host-load-start.txt,
host-load-end.txt, written by tools/run-cell) and the calibration (the real robot's true
geometry, the identified one), and writes report.md, a self-contained report.html, PNG plots
(gnuplot) and CSVs, plus summary.json with the headline numbers (tests check them).

The real TCP is the true robot's full model (tau-kin fk-full --geometry truth.toml) at the
drives' actual positions (with a tracker-frame calibration truth.toml is the real robot in the
base frame the calibration defines, tau-calib reframe; truth-base.toml in its own); "nominal" is what the design's closed-form IK alone would have
commanded (tau-kin ik) put through the same true model. Counts per radian, zero offsets and
node-IDs come from the controller's effective configuration (tau-controller --print-config).
"""
import argparse
import base64
import bisect
import csv
import html
import io
import json
import math
import os
import platform
import re
import statistics
import subprocess
import sys
import tomllib


class ReportError(Exception):
    pass


# ---- inputs -------------------------------------------------------------------------------------

def read_csv(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def tau_kin(build, command, points, geometry=None):
    """tau-kin COMMAND --batch over `points` (3-tuples); rows of 3 floats in order."""
    argv = [os.path.join(build, "tools/tau-kin/tau-kin"), command, "--batch", "-"]
    if geometry:
        argv += ["--geometry", geometry]
    text = "\n".join(f"{p[0]!r},{p[1]!r},{p[2]!r}" for p in points) + "\n"
    r = subprocess.run(argv, input=text, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise ReportError(f"tau-kin {command} --batch: {r.stderr.strip()}")
    rows = r.stdout.strip().splitlines()[1:]
    return [tuple(float(v) for v in row.split(",")) for row in rows]


def norm(a, b):
    return math.sqrt(sum((x - y) ** 2 for x, y in zip(a, b)))


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def read_controller_summary(path):
    """The controller's run summary (tau-controller --summary FILE, format 1; the README's "The
    run summary"): cycles, overruns, the loop's time, both histograms, the CAN totals."""
    try:
        with open(path) as f:
            d = json.load(f)
    except FileNotFoundError:
        raise ReportError(f"{path} is missing: the controller wrote no run summary (it is "
                          f"started with --summary; did it exit "
                          f"cleanly? see controller.log)")
    except json.JSONDecodeError as e:
        raise ReportError(f"{path}: not JSON ({e})")
    if d.get("format") != "tau-controller summary 1":
        raise ReportError(f"{path}: format {d.get('format')!r}, this report reads "
                          f"'tau-controller summary 1'")
    return d


def histogram_of(h):
    """A histogram of the summary in microseconds: samples, max, percentiles (value, at_least)
    and the non-empty buckets (lower [us], upper [us] or None for the overflow, count)."""
    pct = {k: (v["ns"] / 1000, bool(v["at_least"])) for k, v in h["percentiles"].items()}
    return {"samples": h["samples"], "max_us": h["max_ns"] / 1000, "pct": pct,
            "overflow_from_us": h["overflow_from_ns"] / 1000,
            "buckets": [(lo / 1000, None if hi is None else hi / 1000, n)
                        for lo, hi, n in h["buckets"]]}


def us_text(value_us, at_least=False):
    """A duration as the report shows it: 51 us, 10.4 ms, 1.2 s; '>= ...' when only a lower
    bound is known."""
    if value_us < 1000:
        text = f"{value_us:.0f} us"
    elif value_us < 1e6:
        text = f"{value_us / 1e3:.1f} ms"
    else:
        text = f"{value_us / 1e6:.3g} s"
    return (">= " if at_least else "") + text


def read_host_load(path):
    """tools/run-cell's snapshot of the host (cell_host_load): its load averages, CPUs, and the
    aggregate CPU times of /proc/stat twice 1 s apart. None if run-cell did not write it."""
    try:
        with open(path) as f:
            lines = [line.split() for line in f if line.strip()]
    except FileNotFoundError:
        return None
    d = {"stat": []}
    for w in lines:
        if w[0] == "time":
            d["time"] = float(w[1])
        elif w[0] == "loadavg":
            d["loadavg"] = [float(v) for v in w[1:4]]
        elif w[0] == "cpus":
            d["cpus"] = int(w[1])
        elif w[0] == "stat":
            d["stat"].append([int(v) for v in w[1:]])
    if "loadavg" not in d or len(d["stat"]) != 2:
        raise ReportError(f"{path}: expected a loadavg line and two stat lines")
    return d


def cpu_shares(a, b):
    """Between two /proc/stat 'cpu' lines: the share of all CPU time that was stolen by the
    hypervisor (the 8th column, steal) and that was busy (not idle or iowait) [%]."""
    delta = [y - x for x, y in zip(a, b)]
    total = sum(delta[:8])  # user nice system idle iowait irq softirq steal (guest is in user)
    if total <= 0:
        return {"steal_percent": None, "busy_percent": None}
    steal = delta[7] if len(delta) > 7 else 0
    return {"steal_percent": 100.0 * steal / total,
            "busy_percent": 100.0 * (total - delta[3] - delta[4]) / total}


def host_load(raw):
    """The host's load at the start and the end of the cell, and its steal time over the run."""
    start = read_host_load(os.path.join(raw, "host-load-start.txt"))
    end = read_host_load(os.path.join(raw, "host-load-end.txt"))
    if start is None or end is None:
        return None
    out = {"cpus": start.get("cpus")}
    for name, d in (("start", start), ("end", end)):
        out[name] = {"loadavg_1_5_15": d["loadavg"], **cpu_shares(d["stat"][0], d["stat"][1])}
    out["run"] = cpu_shares(start["stat"][1], end["stat"][0])
    out["run"]["seconds"] = end.get("time", 0) - start.get("time", 0)
    return out


FLIGHT_FORMAT = "# tau-controller flight recording 1"
FLIGHT_BEFORE_S = 2.0  # the report plots this much of a fault's recording before the fault


def read_flight(raw, text):
    """The controller's flight recording that an EVENT_RECORDING names (its path, or its name in
    raw/flight when the path did not fit the event): the rows from FLIGHT_BEFORE_S before the
    trigger on, as dicts of the CSV's columns."""
    path = text if os.path.isabs(text) else os.path.join(raw, "flight", text)
    if not os.path.exists(path):
        path = os.path.join(raw, "flight", os.path.basename(text))
    with open(path) as f:
        first = f.readline().rstrip("\n")
        if first != FLIGHT_FORMAT:
            raise ReportError(f"{path}: not a flight recording (first line '{first}')")
        rows = list(csv.DictReader(line for line in f if not line.startswith("#")))
    return os.path.basename(path), [r for r in rows if float(r["t_s"]) >= -FLIGHT_BEFORE_S]


TRIGGER = re.compile(r"^# trigger: fault 0x([0-9A-F]{8}) at cycle \d+ \(t_s = 0, time_ns (-?\d+)\)")


def fault_triggers(raw):
    """The fault-triggered flight recordings in raw/flight: (trigger time_ns, fault code, file
    name) each, from the file's trigger line."""
    folder = os.path.join(raw, "flight")
    out = []
    for name in sorted(os.listdir(folder)) if os.path.isdir(folder) else []:
        with open(os.path.join(folder, name)) as f:
            if f.readline().rstrip("\n") != FLIGHT_FORMAT:
                continue
            m = TRIGGER.match(f.readline())
        if m:
            out.append((int(m.group(2)), int(m.group(1), 16), name))
    return out


def fault_recording(raw, events, det):
    """The flight recording of the fault event `det`: the EVENT_RECORDING after it with its code
    names the file; a recorder that missed that event (the guest starves the cell's niced
    recorders) finds it in raw/flight by the trigger line (its code and its cycle's time, the
    fault event's stamp)."""
    rec = None if det["number"] is None else next(
        (e for e in events if e["kind"] == "recording" and e["number"] > det["number"]
         and e["client_id"] == 0 and e["code"] == det["code"]), None)
    if rec is not None:
        if rec["text"].startswith("not written"):
            raise ReportError(f"the flight recording of '{det['text']}' was {rec['text']}")
        return read_flight(raw, rec["text"])
    for stamp, code, name in fault_triggers(raw):
        if code == det["code"] and abs(stamp - det["stamp_ns"]) <= 100_000_000:
            return read_flight(raw, name)
    raise ReportError(f"no flight recording of the fault '{det['text']}' (event #{det['number']})")


def fault_from_recording(raw, t_inj, tl):
    """A fault that the cell's niced event recorder missed (a guest starved beside a busy host
    can end it before DDS delivered the event) still left the controller's flight recording:
    the first one triggered by a fault between the timeline's mark before t_inj (at most 1 s
    before: a starved guest's late cycle stamps its deadline well before it ran) and the next
    injection (or 10 s) stands in for the event, its trigger's time as the stamp; None if none."""
    before = [m["t_ns"] for m in tl["timeline"] if m["t_ns"] < t_inj]
    later = [m["t_ns"] for m in tl["timeline"] if m["what"] == "inject" and m["t_ns"] > t_inj]
    start = max([t_inj - 1_000_000_000] + before[-1:])
    end = min(later) if later else t_inj + 10_000_000_000
    found = [(stamp, code) for stamp, code, _ in fault_triggers(raw) if start <= stamp < end]
    if not found:
        return None
    stamp, code = min(found)
    return {"kind": "fault", "number": None, "stamp_ns": stamp, "code": code,
            "text": f"fault 0x{code:08X} (from its flight recording: the event recorder "
                    "missed the event)"}


def diagnostics_series(diag, t0):
    """The per-second diagnostics as series over the run: time [s], cycles per second, wake-up
    latency p99 and compute time p99 [ms], bus load [%]."""
    rows = []
    for prev, cur in zip(diag, diag[1:]):
        dt = (int(cur["stamp_ns"]) - int(prev["stamp_ns"])) * 1e-9
        if dt <= 0:
            continue
        rows.append(((int(cur["stamp_ns"]) - t0) * 1e-9,
                     (int(cur["cycles"]) - int(prev["cycles"])) / dt,
                     int(cur["latency_p99_ns"]) * 1e-6, int(cur["compute_p99_ns"]) * 1e-6,
                     float(cur["bus_load_percent"])))
    return rows


def slow_seconds(series, rate):
    """How the loop kept its rate: the seconds below 90 % of it, and the slowest second."""
    if not series:
        return None
    slow = [r for r in series if r[1] < 0.9 * rate]
    worst = min(series, key=lambda r: r[1])
    return {"seconds": len(series), "below_90_percent": len(slow),
            "slowest_cycles_per_s": worst[1], "slowest_at_s": worst[0],
            "mean_cycles_per_s": statistics.mean(r[1] for r in series)}


# ---- plots ----------------------------------------------------------------------------------------

def gnuplot(script, out_png, data_files, size=(1100, 620)):
    """Runs a gnuplot script (pngcairo) writing out_png; data_files are {name: rows}."""
    out_png = os.path.abspath(out_png)
    base = os.path.dirname(out_png)
    for name, rows in data_files.items():
        with open(os.path.join(base, name), "w") as f:
            for row in rows:
                f.write(" ".join(repr(v) if isinstance(v, float) else str(v) for v in row) + "\n")
    head = (f"set terminal pngcairo size {size[0]},{size[1]} font 'DejaVu Sans,11' noenhanced\n"
            f"set output '{os.path.basename(out_png)}'\nset grid\n"
            f"set key outside below center horizontal\n")
    r = subprocess.run(["gnuplot"], input=(head + script).encode(), cwd=base,
                       stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    for name in data_files:
        os.remove(os.path.join(base, name))
    if r.returncode != 0 or not os.path.exists(out_png):
        raise ReportError(f"gnuplot for {os.path.basename(out_png)}: "
                          f"{r.stderr.decode(errors='replace').strip()}")


# ---- the analysis ---------------------------------------------------------------------------------

def analyse(args):
    raw = args.raw
    eff = subprocess.run([os.path.join(args.build, "controller/service/tau-controller"), "-c",
                          os.path.join(raw, "controller.toml"), "--print-config"], check=True,
                         stdout=subprocess.PIPE, text=True).stdout
    config = tomllib.loads(eff)
    cpr = config["drives"]["counts_per_rad"]
    zero = config["drives"]["zero_offset_counts"]
    nodes = config["drives"]["nodes"]
    rate = config["loop"]["rate_hz"]
    truth = os.path.join(raw, "truth.toml")
    calibrated = None if args.nominal else os.path.join(raw, "calibrated.toml")

    state = read_csv(os.path.join(raw, "state.csv"))
    if not state:
        raise ReportError("state.csv has no samples")
    t0 = int(state[0]["stamp_ns"])
    drive_rows = read_csv(os.path.join(raw, "targets.csv"))
    by_node = {n: {} for n in nodes}
    for r in drive_rows:
        n = int(r["node"])
        if n in by_node and r["superseded"] == "0":
            by_node[n][int(r["sync_count"])] = (int(r["target_counts"]), int(r["actual_counts"]))

    def counts(i, rad):
        return round(rad * cpr + zero[i])

    # The controller's cycle k sends its setpoints before SYNC k + d: find d from the moves,
    # where every target is different.
    n1 = nodes[0]
    target_syncs = {}
    for s, (tgt, _) in by_node[n1].items():
        target_syncs.setdefault(tgt, []).append(s)
    votes = {}
    for row in state:
        if row["mode"] not in ("moving", "streaming"):
            continue
        want = counts(0, float(row["joint_command_1"]))
        for tgt in (want - 1, want, want + 1):
            for s in target_syncs.get(tgt, []):
                votes[s - int(row["cycle"])] = votes.get(s - int(row["cycle"]), 0) + 1
    if not votes:
        raise ReportError("cannot match the state samples to the drives' target log (no move?)")
    offset = max(votes, key=votes.get)

    samples = []  # state rows with the drives' own record of the same SYNC
    for row in state:
        s = int(row["cycle"]) + offset
        recs = [by_node[n].get(s) for n in nodes]
        if any(r is None for r in recs):
            continue
        samples.append({
            "t": (int(row["stamp_ns"]) - t0) * 1e-9, "mode": row["mode"],
            "tcp_cmd": tuple(float(row[f"tcp_command_{a}"]) for a in "xyz"),
            "jc": tuple(float(row[f"joint_command_{i}"]) for i in (1, 2, 3)),
            "ja_ctl": tuple(float(row[f"joint_actual_{i}"]) for i in (1, 2, 3)),
            "target": tuple(r[0] for r in recs), "actual": tuple(r[1] for r in recs)})
    if len(samples) < len(state) // 2:
        raise ReportError(f"only {len(samples)} of {len(state)} state samples found in the drives' "
                          f"log (SYNC offset {offset})")
    for s in samples:
        s["ja"] = tuple((s["actual"][i] - zero[i]) / cpr for i in range(3))
        s["jt"] = tuple((s["target"][i] - zero[i]) / cpr for i in range(3))

    enabled = [s for s in samples if s["mode"] in ("holding", "moving", "streaming", "stopping")]
    real = tau_kin(args.build, "fk-full", [s["ja"] for s in enabled], truth)
    told = tau_kin(args.build, "fk-full", [s["jt"] for s in enabled], truth)
    nominal_q = tau_kin(args.build, "ik", [s["tcp_cmd"] for s in enabled], args.design)
    nominal = tau_kin(args.build, "fk-full", nominal_q, truth)
    believed = tau_kin(args.build, "fk-full", [s["ja"] for s in enabled],
                       calibrated or args.design)
    for s, r, t, n, b in zip(enabled, real, told, nominal, believed):
        s["real"], s["err_real"] = r, norm(r, s["tcp_cmd"])
        s["err_told"] = norm(t, s["tcp_cmd"])
        s["err_nominal"] = norm(n, s["tcp_cmd"])
        s["err_model"] = norm(r, b)  # the identified model against the truth, same joints
        s["track"] = max(abs(s["jc"][i] - s["ja"][i]) for i in range(3))

    # Standstill: where the program saw every drive stand on its target (the robot arrived).
    # The drives' records of the SYNCs around that moment (their actual position is taken at
    # the SYNC, and the program sends the next move right after it has looked) that show every
    # drive on its target, that target being the command of the state sample before: the one
    # nearest in time.
    with open(os.path.join(raw, "timeline.json")) as f:
        tl = json.load(f)
    by_sync = {n: {} for n in nodes}
    for r in drive_rows:
        n = int(r["node"])
        if n in by_sync and r["superseded"] == "0":
            by_sync[n][int(r["sync_count"])] = (int(r["rx_time_ns"]), int(r["target_counts"]),
                                                int(r["actual_counts"]))
    syncs = sorted(by_sync[n1])
    sync_rx = [by_sync[n1][s][0] for s in syncs]
    stamps = [int(r["stamp_ns"]) for r in state]
    standstill = []

    def state_at_pose(pose, t):
        """The state sample nearest t (within 5 s, any mode) whose joint command is `pose`
        [counts]: the recorder (niced, KEEP_LAST 1) may miss a starved guest's samples, so
        the one before the mark can be of the previous standstill."""
        lo, hi = bisect.bisect_left(stamps, t - 5_000_000_000), bisect.bisect_right(stamps, t + 5_000_000_000)
        for j in sorted(range(lo, hi), key=lambda j: abs(stamps[j] - t)):
            cmd = [counts(i, float(state[j][f"joint_command_{i + 1}"])) for i in range(3)]
            if all(abs(c - p) <= 1 for c, p in zip(cmd, pose)):
                return j
        return None

    for mark in tl["timeline"]:
        if mark["what"] != "settled":
            continue
        t = mark["t_ns"]
        i0 = bisect.bisect_right(sync_rx, t)
        # The drives' own records: the SYNC nearest the mark that shows every drive standing on
        # its target; else (a starved guest can leave no SYNC between the drives settling and
        # the next move's first target) the first SYNC after the mark, whose actual positions
        # are where the drives stood when the program saw them settled.
        best, pose = None, None
        for s in syncs[max(0, i0 - 20):i0 + 20]:
            recs = [by_sync[n].get(s) for n in nodes]
            if any(r is None or r[1] != r[2] for r in recs):
                continue
            if best is None or abs(recs[0][0] - t) < abs(best[0][0] - t):
                best, pose = recs, [r[1] for r in recs]
        if best is None and i0 < len(syncs):
            recs = [by_sync[n].get(syncs[i0]) for n in nodes]
            if all(r is not None for r in recs):
                best, pose = recs, [r[2] for r in recs]
        if best is None:
            raise ReportError(f"at the settled mark {(t - t0) * 1e-9:.2f} s no SYNC nearby "
                              f"shows the drives standing on their targets")
        k = state_at_pose(pose, t)
        if k is None:  # the recorder missed every sample of this standstill: not measured
            continue
        standstill.append({
            "t": (t - t0) * 1e-9,
            "tcp_cmd": tuple(float(state[k][f"tcp_command_{a}"]) for a in "xyz"),
            "ja": tuple((best[i][2] - zero[i]) / cpr for i in range(3))})
    if standstill:
        st_real = tau_kin(args.build, "fk-full", [s["ja"] for s in standstill], truth)
        st_nom = tau_kin(args.build, "fk-full", tau_kin(
            args.build, "ik", [s["tcp_cmd"] for s in standstill], args.design), truth)
        st_model = tau_kin(args.build, "fk-full", [s["ja"] for s in standstill],
                           calibrated or args.design)
        for s, r, n, b in zip(standstill, st_real, st_nom, st_model):
            s["real"], s["err_real"] = r, norm(r, s["tcp_cmd"])
            s["err_nominal"] = norm(n, s["tcp_cmd"])
            s["err_model"] = norm(r, b)

    # Faults: each injection against the first fault event after it, and the recovery.
    events = []
    with open(os.path.join(raw, "events.jsonl")) as f:
        for line in f:
            line = line.strip()
            if line.startswith("{"):
                events.append(json.loads(line))
    faults = []
    for mark in tl["timeline"]:
        if mark["what"] != "inject" or mark["command"].startswith("clear"):
            continue
        t_inj = mark["t_ns"]
        # An event carries its cycle's deadline, which a late cycle puts before the moment it
        # ran: a fault stamped up to 100 ms before the injection (the robot was moving, with no
        # fault, then) is this one, detected within that cycle (0 ms).
        det = next((e for e in events
                    if e["kind"] == "fault" and e["stamp_ns"] >= t_inj - 100_000_000), None)
        if det is None:
            det = fault_from_recording(raw, t_inj, tl)
        rec = next((m for m in tl["timeline"] if m["what"] == "recovered" and m["t_ns"] > t_inj),
                   None)
        flight = fault_recording(raw, events, det) if det else (None, [])
        faults.append({
            "injected": mark["command"], "t_s": (t_inj - t0) * 1e-9,
            "detected_ms": max(0.0, (det["stamp_ns"] - t_inj) * 1e-6) if det else None,
            "fault": det["text"] if det else "not detected",
            "recovered_s": (rec["t_ns"] - t_inj) * 1e-9 if rec else None,
            "flight_file": flight[0], "flight": flight[1]})

    diag = read_csv(os.path.join(raw, "diagnostics.csv"))
    run = read_controller_summary(os.path.join(raw, "controller-summary.json"))
    latency = histogram_of(run["wake_up_latency"])
    compute = histogram_of(run["compute_time"])
    cycles, overruns = run["cycles"], run["overruns"]
    can = {"tx": run["can"]["tx_frames"], "tx_dropped": run["can"]["tx_dropped"],
           "rx": run["can"]["rx_frames"]}
    series = diagnostics_series(diag, t0)
    loads = [float(d["bus_load_percent"]) for d in diag if float(d["bus_load_percent"]) > 0]
    can["bus_load_mean_percent"] = statistics.mean(loads) if loads else None
    can["bus_load_max_percent"] = max(loads) if loads else None

    commands = tl["commands"]
    ident = None
    if calibrated and os.path.exists(os.path.join(raw, "identify.json")):
        with open(os.path.join(raw, "identify.json")) as f:
            ident = json.load(f)
        # The chosen poses and the held-out check (tau-calib poses / verify --measurements).
        for key, name in (("pose_selection", "poses.json"), ("heldout", "heldout.json")):
            path = os.path.join(raw, name)
            if os.path.exists(path):
                with open(path) as f:
                    ident[key] = json.load(f)
    return {"config": config, "rate": rate, "nodes": nodes, "cpr": cpr, "offset": offset,
            "state": state, "samples": samples, "enabled": enabled, "standstill": standstill,
            "faults": faults, "events": events, "diag": diag, "latency": latency,
            "compute": compute, "cycles": cycles, "overruns": overruns, "can": can,
            "loop_time_s": run["loop_time_ns"] * 1e-9, "series": series,
            "host": host_load(raw),
            "commands": commands, "ident": ident, "t0": t0, "timeline": tl["timeline"],
            "backend": f"{tl.get('backend', 'unknown')} backend, {tl.get('guest_cpus')} guest CPU(s)"}


def rejection(command):
    """The controller's reason when it refused the command (tau-cell exit 3 and, from --json,
    a reply with accepted false), else None."""
    if command["exit"] != 3:
        return None
    for line in command["output"].splitlines():
        try:
            reply = json.loads(line)
        except ValueError:
            continue
        if isinstance(reply, dict) and "command" in reply and reply.get("accepted") is False:
            return reply.get("reason", "")
    return None


def quantiles(values):
    """p50, p99 and max of a list, or None."""
    if not values:
        return None
    v = sorted(values)
    return {"p50": v[len(v) // 2], "p99": v[min(len(v) - 1, int(0.99 * len(v)))], "max": v[-1]}


def loop_figures(h):
    """A histogram's percentiles for summary.json [us]; 'at_least' names those in the overflow
    (their value is then only the overflow's lower bound)."""
    names = {"p50": "p50_us", "p99": "p99_us", "p99.9": "p999_us"}
    out = {names[k]: v for k, (v, _) in h["pct"].items() if k in names}
    out["max_us"] = h["max_us"]
    out["at_least"] = [names[k] for k, (_, least) in h["pct"].items() if least and k in names]
    out["samples"] = h["samples"]
    return out


def summary_of(a, args):
    st = a["standstill"]
    if not st:
        raise ReportError("no standstill of the robot found in the run")
    moving = [s for s in a["enabled"] if s["mode"] in ("moving", "streaming")]
    rms = lambda v: math.sqrt(sum(x * x for x in v) / len(v))
    comp = [s["err_real"] for s in st]
    nomi = [s["err_nominal"] for s in st]
    model = [s["err_model"] for s in st]
    return {
        "seed": args.seed, "nominal_run": bool(args.nominal), "rate_hz": a["rate"],
        "standstill_poses": len(st),
        "standstill_error_um": {"max": max(comp) * 1e6, "rms": rms(comp) * 1e6},
        "identification_error_um": {"max": max(model) * 1e6, "rms": rms(model) * 1e6},
        "nominal_error_um": {"min": min(nomi) * 1e6, "max": max(nomi) * 1e6,
                             "rms": rms(nomi) * 1e6},
        "standstill_excess_um": max((s["err_real"] - s["err_model"]) * 1e6 for s in st),
        "path_error_um": {"commanded_max": max(s["err_told"] for s in moving) * 1e6 if moving else None,
                          "nominal_max": max(s["err_nominal"] for s in moving) * 1e6 if moving else None},
        "tracking_urad": quantiles([s["track"] * 1e6 for s in moving]),
        "tracking_tcp_um": quantiles([s["err_real"] * 1e6 for s in moving]),
        "faults": [{k: v for k, v in f.items() if k != "flight"} for f in a["faults"]],
        "commands": len(a["commands"]),
        "commands_answered": sum(1 for c in a["commands"] if c["answered"]),
        "commands_rejected": sum(1 for c in a["commands"] if rejection(c)),
        "cycles": a["cycles"], "overruns": a["overruns"],
        "streams_starved_by_guest": [m["late_s"] for m in a["timeline"]
                                     if m["what"] == "stream-starved-by-guest"],
        "loop_time_s": a["loop_time_s"],
        "mean_cycles_per_s": a["cycles"] / a["loop_time_s"] if a["loop_time_s"] > 0 else None,
        "loop_rate_per_second": slow_seconds(a["series"], a["rate"]),
        "latency_us": loop_figures(a["latency"]),
        "compute_us": loop_figures(a["compute"]),
        "figures_from": "raw/controller-summary.json",
        "host": a["host"],
        "can": a["can"], "events": len(a["events"]),
        "events_lost": sum(1 for i in range(1, len(a["events"]))
                           if a["events"][i]["number"] != a["events"][i - 1]["number"] + 1),
        "state_samples": len(a["state"]), "samples_matched": len(a["samples"]),
    }


MODES = ["disabled", "enabling", "holding", "moving", "stopping", "fault", "jogging", "streaming"]


def plots(a, out):
    files = {}
    en = a["enabled"]
    # 1. the TCP path, top view and side view: commanded against the real robot.
    path = [(s["tcp_cmd"][0], s["tcp_cmd"][1], s["tcp_cmd"][2], s["real"][0], s["real"][1],
             s["real"][2]) for s in en]
    gnuplot("""set multiplot layout 2,1 title "TCP path: commanded, and the real robot's (its true model at the drives' actual positions)"
set size ratio -1
set xlabel 'y [m]'; set ylabel 'x [m]'; set title 'top view (the column is at x = y = 0)'
plot 'p.dat' u 2:1 w l lw 2 lc rgb '#1f77b4' t 'commanded', '' u 5:4 w l lw 1 dt 2 lc rgb '#d62728' t 'real TCP'
set size noratio
set xlabel 'y [m]'; set ylabel 'z [m]'; set title 'side view (seen from the column)'
plot 'p.dat' u 2:3 w l lw 2 lc rgb '#1f77b4' t 'commanded', '' u 5:6 w l lw 1 dt 2 lc rgb '#d62728' t 'real TCP'
unset multiplot
""", os.path.join(out, "tcp-path.png"), {"p.dat": path}, size=(1100, 900))
    files["tcp-path.png"] = "The TCP path, commanded (blue) and the real robot's (red, dashed)"

    # 2. TCP error along the run, log scale.
    err = [(s["t"], max(s["err_told"], 1e-9) * 1e6, max(s["err_nominal"], 1e-9) * 1e6,
            max(s["err_real"], 1e-9) * 1e6) for s in en]
    still = [(s["t"], max(s["err_real"], 1e-9) * 1e6) for s in a["standstill"]] or [(0.0, 1.0)]
    gnuplot("""set title 'TCP error of the real robot against the commanded TCP'
set xlabel 'time [s]'; set ylabel 'TCP error [um] (log scale)'; set logscale y
set format y '%g'
plot 'e.dat' u 1:3 w l lw 2 lc rgb '#ff7f0e' t 'nominal IK alone (at its targets)', \\
     '' u 1:4 w l lw 1 lc rgb '#b0b0b0' t "real TCP while moving (includes the drives' lag)", \\
     '' u 1:2 w l lw 2 lc rgb '#2ca02c' t 'compensated (calibration + table, at its targets)', \\
     's.dat' u 1:2 w p pt 7 ps 1.2 lc rgb '#000000' t 'real TCP at standstill'
""", os.path.join(out, "tcp-error.png"), {"e.dat": err, "s.dat": still})
    files["tcp-error.png"] = ("TCP error along the run, log scale: the nominal IK alone, the "
                              "compensated targets, and the real TCP with the tracking lag")

    # 3. joint targets and actuals.
    j = [(s["t"],) + tuple(math.degrees(v) for v in s["jt"]) +
         tuple(math.degrees(v) for v in s["ja"]) for s in a["samples"]]
    gnuplot("""set multiplot layout 3,1 title "Joint targets and actual positions (the drives' own log)"
set ylabel 'joint [deg]'; set key outside right top
do for [i=1:3] {
  if (i == 3) { set xlabel 'time [s]' } else { unset xlabel }
  plot 'j.dat' u 1:(column(i+1)) w l lw 2 lc rgb '#1f77b4' t sprintf('arm %d target', i), \\
       '' u 1:(column(i+4)) w l lw 1 dt 2 lc rgb '#d62728' t sprintf('arm %d actual', i)
}
unset multiplot
""", os.path.join(out, "joints.png"), {"j.dat": j})
    files["joints.png"] = "Joint targets and actual positions per arm"

    # 4. loop latency histogram.
    if a["latency"]:
        period_us = 1e6 / a["rate"]

        def log_bins(buckets):
            """The controller's buckets (1 us, then 1/64 of an octave) summed into 10 bins a
            decade by their lower edge: (lower edge [us], cycles)."""
            bins = {}
            for lo, _, n in buckets:
                k = math.floor(10 * math.log10(max(lo, 1)))
                bins[k] = bins.get(k, 0) + n
            return [(10 ** (k / 10), n) for k, n in sorted(bins.items())] or [(1, 0)]
        h = log_bins(a["latency"]["buckets"])
        c = log_bins(a["compute"]["buckets"])
        top = max([a["latency"]["max_us"], a["compute"]["max_us"], 2 * period_us])
        over = sum(n for hist in (a["latency"], a["compute"]) for lo, hi, n in hist["buckets"]
                   if hi is None)
        note = (f" ({over} past {us_text(a['latency']['overflow_from_us'])}, in the last bin)"
                if over else "")
        gnuplot(f"""set title 'Control loop, {a["rate"]:g} Hz: wake-up latency and compute time of every cycle{note}'
set xlabel 'time [us] (log scale, 10 bins a decade)'; set ylabel 'cycles (log scale)'
set logscale y; set logscale x; set xrange [10:{top * 2:.0f}]; set yrange [0.8:*]
set arrow 1 from {period_us},0.8 to {period_us},graph 1 nohead dt 2 lw 2 lc rgb '#d62728'
set label 1 'cycle period {period_us:g} us' at {period_us},graph 0.95 left offset 0.5,0 tc rgb '#d62728'
plot 'h.dat' u 1:2 w histeps lw 2 lc rgb '#1f77b4' t 'wake-up latency', \\
     'c.dat' u 1:2 w histeps lw 2 lc rgb '#2ca02c' t 'compute time'
""", os.path.join(out, "loop-latency.png"), {"h.dat": h, "c.dat": c})
        files["loop-latency.png"] = "Histogram of the loop's wake-up latency and compute time"

    # 5. the per-second diagnostics over the run: did the machine keep the loop's rate?
    if a["series"]:
        rate = a["rate"]
        gnuplot(f"""set multiplot layout 4,1 title "The loop second by second (diagnostics topic): where the machine slowed the run"
set lmargin 12; set key inside right top; set autoscale xfix
set ylabel 'cycles / s'; set yrange [0:{rate * 1.15:g}]
plot 'd.dat' u 1:2 w steps lw 2 lc rgb '#1f77b4' t 'cycles in the second', \\
     {rate:g} w l dt 2 lw 1 lc rgb '#d62728' t '{rate:g} Hz configured', \\
     {0.9 * rate:g} w l dt 3 lw 1 lc rgb '#ff7f0e' t '90 %'
set ylabel 'wake-up p99 [ms]'; set logscale y; set yrange [*:*]; set format y '%g'
plot 'd.dat' u 1:($3 > 0.001 ? $3 : 0.001) w steps lw 2 lc rgb '#9467bd' t 'wake-up latency p99', \\
     {1e3 / rate:g} w l dt 2 lw 1 lc rgb '#d62728' t 'cycle period'
set ylabel 'compute p99 [ms]'
plot 'd.dat' u 1:($4 > 0.001 ? $4 : 0.001) w steps lw 2 lc rgb '#2ca02c' t 'compute time p99', \\
     {1e3 / rate:g} w l dt 2 lw 1 lc rgb '#d62728' t 'cycle period'
unset logscale y; set yrange [0:*]
set ylabel 'bus load [%]'; set xlabel 'time [s]'
plot 'd.dat' u 1:5 w steps lw 2 lc rgb '#8c564b' t 'CAN bus load (1 Mbit/s)'
unset multiplot
""", os.path.join(out, "run-diagnostics.png"), {"d.dat": a["series"]}, size=(1100, 1000))
        files["run-diagnostics.png"] = ("The loop second by second: cycles per second, wake-up "
                                        "latency p99, compute time p99, CAN bus load")

    # 6. fault timeline: the mode over time, with the injections.
    modes = [((int(r["stamp_ns"]) - a["t0"]) * 1e-9, MODES.index(r["mode"]))
             for r in a["state"] if r["mode"] in MODES]
    arrows = ""
    for k, f in enumerate(a["faults"]):
        arrows += (f"set arrow {k + 1} from {f['t_s']},-0.5 to {f['t_s']},7.5 nohead lw 2 "
                   f"lc rgb '#d62728'\nset label {k + 1} '{f['injected']}' at {f['t_s']},7.2 "
                   f"left offset 0.5,0 tc rgb '#d62728'\n")
    ytics = ", ".join(f"'{m}' {i}" for i, m in enumerate(MODES))
    gnuplot(f"""set title 'Robot mode over the run; red lines: faults injected'
set xlabel 'time [s]'; set ylabel 'mode'; set yrange [-0.5:7.5]; set ytics ({ytics})
{arrows}
plot 'm.dat' u 1:2 w steps lw 2 lc rgb '#1f77b4' t 'mode (state topic)'
""", os.path.join(out, "timeline.png"), {"m.dat": modes})
    files["timeline.png"] = "The robot's mode over the run with the injected faults"
    for k, f in enumerate(a["faults"]):
        if f["flight"]:
            name = f"flight-{k + 1}.png"
            flight_plot(f, os.path.join(out, name))
            files[name] = (f"Fault {k + 1} (`{f['injected']}`) from the controller's flight "
                           f"recorder ({f['flight_file']}): every cycle of the last "
                           f"{FLIGHT_BEFORE_S:.0f} s before the fault and of the stop after it")
    return files


def flight_plot(f, out_png):
    """One fault from its flight recording: joints commanded and actual, the controlwords sent,
    the statuswords' state bits, the cycle's timing; t = 0 at the fault's cycle."""
    rows = []
    for r in f["flight"]:
        deg = lambda v: math.degrees(float(v)) if v != "nan" else float("nan")
        rows.append((float(r["t_s"]), *(deg(r[f"joint_cmd_{i}_rad"]) for i in (1, 2, 3)),
                     *(deg(r[f"joint_act_{i}_rad"]) for i in (1, 2, 3)),
                     *(int(r[f"controlword_{i}"], 16) for i in (1, 2, 3)),
                     *(int(r[f"statusword_{i}"], 16) & 0x6F for i in (1, 2, 3)),
                     float(r["latency_us"]), float(r["compute_us"])))
    colors = ["#1f77b4", "#ff7f0e", "#2ca02c"]
    joints = ", ".join(
        f"'f.dat' u 1:{2 + i} w l lw 2 lc rgb '{c}' t 'arm {i + 1} command', "
        f"'' u 1:{5 + i} w l lw 1 dt 2 lc rgb '{c}' t 'arm {i + 1} actual'"
        for i, c in enumerate(colors))
    words = lambda first, what: ", ".join(
        f"'f.dat' u 1:{first + i} w steps lw {3 - i} lc rgb '{c}' t 'drive {i + 1} {what}'"
        for i, c in enumerate(colors))
    gnuplot(f"""set multiplot layout 4,1 title "{f['injected']}: {f['fault']}"
set xlabel 'time from the fault [s]'; set xrange [{-FLIGHT_BEFORE_S}:*]
set arrow 1 from 0, graph 0 to 0, graph 1 nohead lw 2 lc rgb '#d62728'
set ylabel 'joint [deg]'; set title 'joints: commanded and actual'
plot {joints}
set ylabel 'controlword'; set title 'controlword sent (0x0F enable operation, 0x07 disable operation, 0x00 disable voltage)'
set yrange [-1:16]; set ytics ('0x00' 0, '0x06' 6, '0x07' 7, '0x0F' 15)
plot {words(8, 'controlword')}
set ylabel 'statusword & 0x6F'; set title 'statusword state bits (0x27 operation enabled, 0x23 switched on, 0x21 ready to switch on, 0x40 switch on disabled, 0x08 fault)'
set yrange [-4:72]; set ytics ('0x00' 0, '0x08' 8, '0x27' 39, '0x40' 64)
plot {words(11, 'statusword')}
set yrange [*:*]; set ytics autofreq
set ylabel '[us]'; set title 'the cycle: wake-up latency and compute time'
plot 'f.dat' u 1:14 w l lc rgb '#9467bd' t 'wake-up latency', '' u 1:15 w l lc rgb '#8c564b' t 'compute time'
unset multiplot
""", out_png, {"f.dat": rows}, size=(1100, 1300))


def write_table(path, header, rows):
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        w.writerows(rows)


def write_csvs(a, out):
    um = lambda v: f"{v * 1e6:.3f}"
    m = lambda v: f"{v:.9f}"
    write_table(os.path.join(out, "path.csv"),
                ["t_s", "mode", "tcp_cmd_x", "tcp_cmd_y", "tcp_cmd_z", "real_x", "real_y", "real_z",
                 "err_compensated_um", "err_nominal_um", "err_real_um", "tracking_urad"],
                [[f"{s['t']:.4f}", s["mode"], *map(m, s["tcp_cmd"]), *map(m, s["real"]),
                  um(s["err_told"]), um(s["err_nominal"]), um(s["err_real"]),
                  f"{s['track'] * 1e6:.2f}"] for s in a["enabled"]])
    write_table(os.path.join(out, "standstill.csv"),
                ["t_s", "x", "y", "z", "err_compensated_um", "err_identification_um",
                 "err_nominal_um"],
                [[f"{s['t']:.3f}", *map(m, s["tcp_cmd"]), um(s["err_real"]), um(s["err_model"]),
                  um(s["err_nominal"])] for s in a["standstill"]])
    write_table(os.path.join(out, "faults.csv"),
                ["t_s", "injected", "detected_ms", "fault", "recovered_s", "flight_recording"],
                [[f"{x['t_s']:.3f}", x["injected"], x["detected_ms"], x["fault"], x["recovered_s"],
                  x["flight_file"] or ""] for x in a["faults"]])


def fmt(v, unit="", digits=1):
    if v is None:
        return "n/a"
    return f"{v:.{digits}f}{(' ' + unit) if unit else ''}"


def markdown(a, s, figures, args):
    backend = args.backend or a["backend"]
    L = []
    L.append(f"# TAU cell run, seed {s['seed']}")
    L.append("")
    L.append(f"{'Nominal (uncalibrated) controller' if s['nominal_run'] else 'Calibrated controller with its compensation table'}"
             f", loop {s['rate_hz']:g} Hz, three simulated CiA 402 drives on vcan ({backend}); "
             f"CPU: {cpu_model()}. An emulated guest is not a real-time host: the timing figures "
             f"below are this machine's, not a controller's.")
    L.append("")
    L.append("## Accuracy of the real robot")
    L.append("")
    L.append("The simulated real robot has all 63 geometric parameters in error (0.2 mm / 0.2 mrad, "
             f"seed {s['seed']}). Its TCP is its true model at the drives' actual positions.")
    if a["ident"]:
        i = a["ident"]
        tracker = i.get("frame") == "tracker"
        L.append(f"Calibration: {i['poses']} simulated laser-tracker poses (10 um noise"
                 f"{', in the tracker' + chr(39) + 's own frame' if tracker else ''}), "
                 f"{len(i['estimates'])} identifiable parameters"
                 f"{' and the tracker pose' if tracker else ''}, residual RMS per coordinate "
                 f"{i['rms_before_m'] * 1e6:.1f} -> {i['rms_after_m'] * 1e6:.2f} um.")
        if "pose_selection" in i:
            ps = i["pose_selection"]
            c, r = ps["chosen"], ps["spread"]
            L.append(f"The poses were chosen for observability (`tau-calib poses`, index "
                     f"{ps['index'].upper()}, {ps['candidates']} candidates): "
                     f"O1 {c['o1']:.4g} against {r['o1']:.4g} for as many spread poses, O3 {c['o3']:.3g} "
                     f"({r['o3']:.3g}), condition {c['condition']:.3g} ({r['condition']:.3g}); the noise "
                     f"alone predicts {c['predicted_rms_m'] * 1e6:.1f} um RMS TCP error over the workspace "
                     f"({r['predicted_rms_m'] * 1e6:.1f} um with spread poses).")
        if tracker:
            tp = i["tracker_pose"]
            L.append(f"Tracker pose estimated at ({tp[0]:.4f}, {tp[1]:.4f}, {tp[2]:.4f}) m, "
                     f"({math.degrees(tp[3]):.3f}, {math.degrees(tp[4]):.3f}, {math.degrees(tp[5]):.3f}) deg; "
                     f"the frame absorbs {', '.join(i['absorbed_by_frame'])} (held at the design), so the "
                     f"cell's frame is the one the calibration defines and the real robot is judged in it "
                     f"(`raw/truth.toml`; `raw/truth-base.toml` is the same robot in its own base frame).")
        if "heldout" in i:
            h = i["heldout"]
            noise = math.sqrt(3) * 10.0
            model = math.sqrt(max((h["rms_m"] * 1e6) ** 2 - noise ** 2, 0.0))
            L.append(f"Held-out check (`tau-calib verify --measurements`, {h['poses']} poses the "
                     f"identification did not use): residual RMS {h['rms_m'] * 1e6:.1f} um, max "
                     f"{h['max_m'] * 1e6:.1f} um; the tracker noise alone gives {noise:.1f} um RMS, which "
                     f"leaves about {model:.1f} um RMS for the model (`raw/heldout-histogram.csv`).")
    L.append("")
    L.append("| at standstill | poses | max | RMS |")
    L.append("|---|---|---|---|")
    L.append(f"| real TCP error, this controller | {s['standstill_poses']} | "
             f"{fmt(s['standstill_error_um']['max'], 'um', 2)} | {fmt(s['standstill_error_um']['rms'], 'um', 2)} |")
    model = "the design model's" if s["nominal_run"] else "the identified model's"
    L.append(f"| {model} own error there | | "
             f"{fmt(s['identification_error_um']['max'], 'um', 2)} | {fmt(s['identification_error_um']['rms'], 'um', 2)} |")
    L.append(f"| nominal IK alone (no calibration) | | "
             f"{fmt(s['nominal_error_um']['max'], 'um', 1)} | {fmt(s['nominal_error_um']['rms'], 'um', 1)} |")
    L.append("")
    ratio = (s['nominal_error_um']['rms'] / s['standstill_error_um']['rms']
             if s['standstill_error_um']['rms'] > 0 else float('inf'))
    if s["nominal_run"]:
        L.append("This run's controller is uncalibrated (`--nominal`): the design geometry, no "
                 "table, so it stands where the nominal IK puts the real robot. Run without "
                 "`--nominal` to see what calibration and compensation do.")
    else:
        L.append(f"The compensated robot stands {ratio:.0f}x closer to where it was sent than the "
                 f"uncalibrated one. Beyond the identified model's own error it loses at most "
                 f"{s['standstill_excess_um']:.2f} um (table interpolation, whole drive counts).")
    L.append("")
    L.append(f"While moving, the compensated targets stay within "
             f"{fmt(s['path_error_um']['commanded_max'], 'um', 2)} of the path (the nominal IK's: "
             f"{fmt(s['path_error_um']['nominal_max'], 'um')}).")
    tr, tt = s["tracking_urad"], s["tracking_tcp_um"]
    if tr:
        L.append("")
        L.append("| tracking while moving (the drives' lag behind the path) | p50 | p99 | max |")
        L.append("|---|---|---|---|")
        L.append(f"| largest joint error, command - actual | {tr['p50']:.0f} urad | {tr['p99']:.0f} urad | {tr['max']:.0f} urad |")
        L.append(f"| real TCP - commanded TCP | {tt['p50']:.0f} um | {tt['p99']:.0f} um | {tt['max']:.0f} um |")
    L.append("")
    L.append("## Faults")
    L.append("")
    L.append("| injected at | fault | detected after | named in the state | recovered (reset + enable) after |")
    L.append("|---|---|---|---|---|")
    for f in s["faults"]:
        L.append(f"| {f['t_s']:.1f} s | `{f['injected']}` | {fmt(f['detected_ms'], 'ms')} | "
                 f"{f['fault']} | {fmt(f['recovered_s'], 's')} |")
    L.append("")
    L.append("Every fault's flight recording (the controller's own record of every cycle, README "
             "\"Flight recorder\") is in `raw/flight/`; the plots below show its last "
             f"{FLIGHT_BEFORE_S:.0f} s before each fault and the stop after it.")
    L.append("")
    L.append("Detected after: from the injection to the fault event's stamp, which is its cycle's "
             "deadline; a late cycle stamps before the injection (shown as 0 ms).")
    L.append("")
    L.append("## Commands")
    L.append("")
    L.append(f"{s['commands']} commands from the cell, {s['commands_answered']} answered, "
             f"{s['commands_rejected']} of them refused as they should be:")
    L.append("")
    for c in a["commands"]:
        if rejection(c):
            L.append(f"- `{c['command']}`: {rejection(c)}")
    L.append("")
    L.append(f"Events: {s['events']} received, {s['events_lost']} gaps.")
    L.append("")
    L.append("## Loop and bus")
    L.append("")
    L.append(f"| per cycle (the controller's run summary) | p50 | p99 | p99.9 | max |")
    L.append("|---|---|---|---|---|")
    for name, h in (("wake-up latency", a["latency"]), ("compute time", a["compute"])):
        cells = " | ".join(us_text(*h["pct"][k]) for k in ("p50", "p99", "p99.9"))
        L.append(f"| {name} | {cells} | {us_text(h['max_us'])} |")
    L.append("")
    L.append(f"Percentiles are read off the controller's histogram (1 us buckets to 1 ms, then "
             f"at most 1.6 % wide, to {us_text(a['latency']['overflow_from_us'])}), as the upper "
             f"bound of the bucket holding it; one shown with '>=' lies beyond that range, where "
             f"only its lower bound is known.")
    L.append("")
    mean = s["mean_cycles_per_s"]
    L.append(f"{s['cycles']} cycles in {s['loop_time_s']:.1f} s ({fmt(mean, 'a second')} on "
             f"average, {s['rate_hz']:g} configured), {s['overruns']} overruns (deadline missed; "
             f"the motion makes up at most [loop] max_catch_up_periods of each, the rest delays it). CAN: {s['can'].get('tx')} frames sent "
             f"({s['can'].get('tx_dropped')} dropped), {s['can'].get('rx')} received; bus load "
             f"{fmt(s['can'].get('bus_load_mean_percent'), '%')} mean, "
             f"{fmt(s['can'].get('bus_load_max_percent'), '%')} max of 1 Mbit/s.")
    L.append("")
    L.append("## Did the machine slow the run?")
    L.append("")
    r = s["loop_rate_per_second"]
    if r:
        verdict = ("yes" if r["below_90_percent"] else "no")
        L.append(f"{verdict.capitalize()}: in {r['below_90_percent']} of {r['seconds']} seconds the "
                 f"loop ran below 90 % of its {s['rate_hz']:g} cycles a second (slowest "
                 f"{r['slowest_cycles_per_s']:.0f} at {r['slowest_at_s']:.0f} s; see the plot "
                 f"'The loop second by second').")
    else:
        L.append("The diagnostics recorded no two seconds: no rate can be given.")
    host = s["host"]
    if host:
        L.append("")
        L.append(f"The host ({host['cpus']} CPUs, {cpu_model()}), measured by run-cell around the "
                 f"cell (over 1 s at either end; steal: CPU time the hypervisor gave elsewhere):")
        L.append("")
        L.append("| host | load average 1 / 5 / 15 min | CPU busy | CPU steal |")
        L.append("|---|---|---|---|")
        for name in ("start", "end"):
            h = host[name]
            la = " / ".join(f"{v:.2f}" for v in h["loadavg_1_5_15"])
            L.append(f"| at the {name} | {la} | {fmt(h['busy_percent'], '%')} | "
                     f"{fmt(h['steal_percent'], '%', 2)} |")
        L.append(f"| over the run ({host['run']['seconds']:.0f} s) | | "
                 f"{fmt(host['run']['busy_percent'], '%')} | "
                 f"{fmt(host['run']['steal_percent'], '%', 2)} |")
    else:
        L.append("")
        L.append("The host's load was not recorded (raw/host-load-start.txt, host-load-end.txt "
                 "missing: not a run of tools/run-cell).")
    if s["streams_starved_by_guest"]:
        late = ", ".join(f"{v:.3f} s" for v in s["streams_starved_by_guest"])
        L.append("")
        L.append(f"The figure eight was streamed {len(s['streams_starved_by_guest']) + 1} times: "
                 f"the guest held the cell's process behind its points by more than the stream "
                 f"delay ({late}), the stream ended (starved, or overflowed when the late "
                 f"points came at once) and the robot braked to a hold, as it must.")
    L.append("")
    L.append("## Plots")
    L.append("")
    for name, caption in figures.items():
        L.append(f"![{caption}]({name})")
        L.append("")
    L.append("Raw data: `raw/` (the drives' target log, state, diagnostics, events, the "
             "controller's log and run summary, the host's load, calibration); derived: `path.csv`, `standstill.csv`, `faults.csv`, `summary.json`.")
    return "\n".join(L) + "\n"


def to_html(md, out):
    """A small Markdown subset (headings, tables, lists, images, code) to one HTML file with
    the images inlined."""
    body = []
    lines = md.splitlines()
    i = 0

    def inline(t):
        t = html.escape(t)
        return re.sub(r"`([^`]+)`", r"<code>\1</code>", t)
    while i < len(lines):
        line = lines[i]
        if line.startswith("# "):
            body.append(f"<h1>{inline(line[2:])}</h1>")
        elif line.startswith("## "):
            body.append(f"<h2>{inline(line[3:])}</h2>")
        elif line.startswith("|"):
            rows = []
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([c.strip() for c in lines[i].strip("|").split("|")])
                i += 1
            body.append("<table><tr>" + "".join(f"<th>{inline(c)}</th>" for c in rows[0]) + "</tr>")
            for r in rows[2:]:
                body.append("<tr>" + "".join(f"<td>{inline(c)}</td>" for c in r) + "</tr>")
            body.append("</table>")
            continue
        elif line.startswith("- "):
            body.append("<ul>")
            while i < len(lines) and lines[i].startswith("- "):
                body.append(f"<li>{inline(lines[i][2:])}</li>")
                i += 1
            body.append("</ul>")
            continue
        elif line.startswith("!["):
            m = re.match(r"!\[(.*)\]\((.*)\)", line)
            with open(os.path.join(out, m.group(2)), "rb") as f:
                data = base64.b64encode(f.read()).decode()
            body.append(f"<figure><img alt=\"{html.escape(m.group(1))}\" src=\"data:image/png;base64,"
                        f"{data}\"><figcaption>{inline(m.group(1))}</figcaption></figure>")
        elif line.strip():
            body.append(f"<p>{inline(line)}</p>")
        i += 1
    style = ("body{font-family:sans-serif;max-width:1150px;margin:2em auto;line-height:1.45;"
             "color:#222}table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;"
             "padding:4px 10px;text-align:left}th{background:#eee}img{max-width:100%;"
             "border:1px solid #ddd}figcaption{color:#555;font-size:90%}code{background:#f3f3f3}")
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>TAU cell run"
            f"</title><style>{style}</style></head><body>\n" + "\n".join(body) + "\n</body></html>\n")


def main():
    ap = argparse.ArgumentParser(description="the report of tools/run-cell")
    ap.add_argument("--raw", required=True)
    ap.add_argument("--build", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--design", required=True, help="the design's geometry TOML (nominal IK)")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--nominal", action="store_true")
    ap.add_argument("--backend", default=None)
    args = ap.parse_args()
    try:
        a = analyse(args)
        s = summary_of(a, args)
        figures = plots(a, args.out)
        write_csvs(a, args.out)
        with open(os.path.join(args.out, "summary.json"), "w") as f:
            json.dump(s, f, indent=1)
        md = markdown(a, s, figures, args)
        with open(os.path.join(args.out, "report.md"), "w") as f:
            f.write(md)
        with open(os.path.join(args.out, "report.html"), "w") as f:
            f.write(to_html(md, args.out))
    except (ReportError, OSError, KeyError, ValueError, subprocess.CalledProcessError) as e:
        print(f"run-cell: report: {e}", file=sys.stderr)
        return 1
    print(md, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
