#!/usr/bin/env python3
"""The invariants of a tools/fault-campaign run, from what it recorded: the bus capture
(candump -L), the state and event topics (tau-cell record / events), the diagnostics, the
controller's memory samples and the campaign's own log of rounds and commands.

    campaign_check.py DIR

Writes DIR/campaign.md and DIR/campaign.json and prints the table per fault kind and every
violation. Exit status 0 when every invariant held, 1 otherwise.
"""
import bisect
import csv
import json
import math
import os
import re
import statistics
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from campaign import KINDS, NOT_ONE_NODE, decode_cause  # noqa: E402

# An event is stamped with its cycle's deadline, and a cycle that woke late (or was preempted
# mid-cycle, as a busy host does to a guest) stamps a fault with a time before the injection
# that caused it: it counts for that injection if it is at most this much older, plus the
# loop's worst wake-up latency so far (max_latency_ns of the state after the round; 181 ms
# once in UML beside two spinning cores, where a fault came 126 ms "before" its error frame).
EARLY_STAMP_NS = 100_000_000
# The controller's memory after the warm-up may move by allocator noise, not grow.
RSS_GROWTH_LIMIT_KB = 2048
FD_GROWTH_LIMIT = 0


class Check:
    def __init__(self):
        self.violations, self.lines = [], []

    def ok(self, cond, text):
        self.lines.append(("ok  " if cond else "FAIL") + " " + text)
        if not cond:
            self.violations.append(text)
        return cond


def read_capture(path):
    """Frames as (t_s, can_id, data bytes or None for RTR); and the frames candump lost."""
    frames, lost, other = [], 0, []
    line_re = re.compile(r"\((\d+\.\d+)\) \S+ ([0-9A-Fa-f]+)#(R?)([0-9A-Fa-f]*)")
    with open(path, errors="replace") as f:
        for line in f:
            m = line_re.match(line)
            if m:
                can_id = int(m.group(2), 16)
                if len(m.group(2)) == 8 and not (can_id & 0x20000000):
                    can_id |= 0x80000000  # 29-bit
                data = None if m.group(3) else bytes.fromhex(m.group(4))
                frames.append((float(m.group(1)), can_id, data))
                continue
            d = re.search(r"DROPCOUNT.*?dropped (\d+)", line)
            if d:
                lost += int(d.group(1))
            elif line.strip():
                other.append(line.strip())
    return frames, lost, other


def bus_invariants(run, frames, chk, out):
    nodes = run["nodes"]
    cpr, zero = run["counts_per_rad"], run["zero_offset_counts"]
    rate = run["rate_hz"]
    lo_deg, hi_deg = run["theta_limits_deg"]
    rlo_deg, rhi_deg = run["relative_limits_deg"]
    step = 1.5 * run["max_joint_speed_rad_s"] / rate * cpr + 2  # the loop's own step limit
    idx = {n: i for i, n in enumerate(nodes)}
    limits = [(zero[i] + math.radians(lo_deg) * cpr - 1, zero[i] + math.radians(hi_deg) * cpr + 1)
              for i in range(len(nodes))]
    last_pos = [None] * len(nodes)  # (position, sync number at its arrival)
    last_target = [None] * len(nodes)  # (target, t_s, sync number) of the last enabled RPDO
    enabled_before = [False] * len(nodes)
    syncs = 0
    group = {}  # node index -> target, of the RPDOs after the current SYNC
    worst = {"outside_limits": 0, "relative_outside": 0, "step_counts": 0.0,
             "from_actual_counts": 0.0, "at_enable_counts": 0.0}
    bad = {"limits": [], "relative": [], "step": [], "actual": [], "enable": []}
    counts = {"rpdo1": 0, "enabled_rpdo1": 0, "tpdo1": 0, "sync": 0, "error_frames": 0,
              "other": 0, "enables": 0}

    def close_group(t):
        if len(group) == len(nodes) == 3:
            th = [(group[i] - zero[i]) / cpr for i in range(3)]
            for rel in (th[1] - th[0], th[2] - th[0]):
                if not (math.radians(rlo_deg) - 1e-6 <= rel <= math.radians(rhi_deg) + 1e-6):
                    worst["relative_outside"] += 1
                    bad["relative"].append(f"t={t:.6f}: relative angle {math.degrees(rel):.3f} deg")
        group.clear()

    for t, can_id, data in frames:
        if can_id & 0x20000000:
            counts["error_frames"] += 1
            continue
        if can_id == 0x080:
            close_group(t)
            syncs += 1
            counts["sync"] += 1
            continue
        fn, node = can_id & 0x780, can_id & 0x7F
        if can_id & 0xC0000000 or node not in idx or data is None or len(data) != 6 or \
                fn not in (0x180, 0x200):
            counts["other"] += 1
            continue
        i = idx[node]
        word = int.from_bytes(data[0:2], "little")
        value = int.from_bytes(data[2:6], "little", signed=True)
        if fn == 0x180:
            counts["tpdo1"] += 1
            last_pos[i] = (value, syncs)
            continue
        counts["rpdo1"] += 1
        group[i] = value
        if not (limits[i][0] <= value <= limits[i][1]):
            worst["outside_limits"] += 1
            bad["limits"].append(f"t={t:.6f} node {node}: target {value} outside "
                                 f"{limits[i][0]:.0f}..{limits[i][1]:.0f}")
        enabled = (word & 0x008F) == 0x000F  # Enable operation, no fault reset
        if enabled:
            counts["enabled_rpdo1"] += 1
            if last_target[i] is not None:
                v0, t0, s0 = last_target[i]
                gap = max(syncs - s0, round((t - t0) * rate), 1)
                d = abs(value - v0)
                worst["step_counts"] = max(worst["step_counts"], d / gap)
                if d > step * gap:
                    bad["step"].append(f"t={t:.6f} node {node}: target step {d} counts over "
                                       f"{gap} cycle(s) (limit {step:.0f} a cycle)")
            if last_pos[i] is None:
                bad["actual"].append(f"t={t:.6f} node {node}: an enabled target before any "
                                     f"position from the drive")
            else:
                pos, s_pos = last_pos[i]
                age = syncs - s_pos
                d = abs(value - pos)
                worst["from_actual_counts"] = max(worst["from_actual_counts"], d / (age + 2))
                if d > step * (age + 2):
                    bad["actual"].append(f"t={t:.6f} node {node}: target {value} is {d} counts "
                                         f"from the actual {pos} of {age} SYNC(s) before")
                if not enabled_before[i]:
                    counts["enables"] += 1
                    worst["at_enable_counts"] = max(worst["at_enable_counts"], d)
                    if d > step:
                        bad["enable"].append(f"t={t:.6f} node {node}: first enabled target {d} "
                                             f"counts from the actual position")
            last_target[i] = (value, t, syncs)
        enabled_before[i] = enabled

    chk.ok(counts["rpdo1"] > 0 and counts["tpdo1"] > 0,
           f"the capture has the cyclic traffic ({counts['sync']} SYNC, {counts['rpdo1']} RPDO1 "
           f"of which {counts['enabled_rpdo1']} enabled, {counts['tpdo1']} TPDO1, "
           f"{counts['error_frames']} error frames, {counts['other']} other frames)")
    chk.ok(not bad["limits"], f"no target outside the joint limits {lo_deg:g}..{hi_deg:g} deg "
           f"({worst['outside_limits']} outside)" + "; ".join([""] + bad["limits"][:3]))
    chk.ok(not bad["relative"], f"no target triple outside the relative limits {rlo_deg:g}.."
           f"{rhi_deg:g} deg" + "; ".join([""] + bad["relative"][:3]))
    chk.ok(not bad["step"], f"no enabled target step above the joint speed limit (worst "
           f"{worst['step_counts']:.0f} counts a cycle, limit {step:.0f})"
           + "; ".join([""] + bad["step"][:3]))
    chk.ok(not bad["actual"], f"every enabled target within the joint speed limit of the "
           f"drive's last actual position (worst {worst['from_actual_counts']:.0f} counts a "
           f"cycle of age, limit {step:.0f})" + "; ".join([""] + bad["actual"][:3]))
    chk.ok(not bad["enable"] and counts["enables"] > 0,
           f"every (re-)enable starts from the actual position: {counts['enables']} enables, "
           f"first target at most {worst['at_enable_counts']:.0f} counts "
           f"({worst['at_enable_counts'] / cpr * 1e6:.1f} urad) from it"
           + "; ".join([""] + bad["enable"][:3]))
    out["bus"] = {"counts": counts, "worst": worst, "step_limit_counts": step}


def read_events(path):
    events = []
    with open(path, errors="replace") as f:
        for line in f:
            if line.startswith("{"):
                try:
                    events.append(json.loads(line))
                except json.JSONDecodeError:
                    pass  # a last line cut short when the recorder was stopped
    return events


def read_csv(path):
    try:
        with open(path, newline="") as f:
            return list(csv.DictReader(f))
    except OSError:
        return []


class SyncRuns:
    """The master's TPDO1 supervision counts SYNCs without a node's TPDO1 (tpdo_timeout_cycles);
    this counts the same on the capture. A drive that answers late is a fault by that rule only
    when enough SYNCs go out unanswered: a loop that runs slow (an emulated guest starved by its
    host) sends fewer of them in the same time."""

    def __init__(self, frames, offset_ns):
        self.frames = frames
        self.t_ns = [t * 1e9 - offset_ns for t, _, _ in frames]  # on CLOCK_MONOTONIC

    def longest(self, node, t_from_ns, t_to_ns):
        """The most SYNCs in a row that `node` left unanswered (no 6-byte TPDO1 before the next
        SYNC), and the SYNCs in all, from t_from_ns to t_to_ns [CLOCK_MONOTONIC ns]."""
        run = worst = syncs = 0
        pending = False  # a SYNC out, not answered yet
        for i in range(bisect.bisect_left(self.t_ns, t_from_ns), len(self.frames)):
            if self.t_ns[i] > t_to_ns:
                break
            _, can_id, data = self.frames[i]
            if can_id == 0x080:
                syncs += 1
                if pending:
                    run += 1
                    worst = max(worst, run)
                pending = True
            elif can_id == 0x180 + node and data is not None and len(data) == 6:
                pending = False
                run = 0
        return worst, syncs

    def nth_sync_ns(self, t_from_ns, n):
        """When the n-th SYNC after t_from_ns went out [CLOCK_MONOTONIC ns], None if fewer did."""
        seen = 0
        for i in range(bisect.bisect_left(self.t_ns, t_from_ns), len(self.frames)):
            if self.frames[i][1] == 0x080:
                seen += 1
                if seen == n:
                    return self.t_ns[i]
        return None


# A supervision counted in SYNCs fires at the check after the last one it counts: its stamp is
# that cycle's deadline, at most this many SYNCs later.
RULE_MARGIN_SYNCS = 2


def detection_bound_ms(rnd, bounds, sync_runs, cycles):
    """The round's detection bound from its first injection [ms]: the earliest of its
    injections' offsets plus their kinds' bounds. A bound of TPDO1 silence ("tpdo") is
    tpdo_timeout_cycles SYNCs, at the nominal rate bounds["tpdo"] ms; a loop that runs slow
    (an emulated guest) sends them later, so with the capture it is the time of the SYNC that
    completes the count (RULE_MARGIN_SYNCS more), if that is later. Only for one drive's
    silence: a fault of the whole bus (ifdown, txfull) keeps SYNCs off the bus, and the
    master must see it as a bus fault in its nominal time."""
    inj = rnd["injections"]
    t0 = inj[0]["t_ns"]
    best = math.inf
    for i in inj:
        kind = KINDS[i["kind"]]
        if not kind["causes"]:
            continue
        b = bounds[kind["bound"]]
        if kind["bound"] == "tpdo" and i["kind"] not in NOT_ONE_NODE and sync_runs and cycles:
            t_rule = sync_runs.nth_sync_ns(i["t_ns"], cycles + RULE_MARGIN_SYNCS)
            if t_rule is not None:
                b = max(b, (t_rule - i["t_ns"]) / 1e6)
        best = min(best, (i["t_ns"] - t0) / 1e6 + b)
    return best


def round_invariants(run, events, chk, out, sync_runs=None):
    slack = run["slack_ms"]
    bounds = run["bounds_ms"]
    cycles = run.get("tpdo_timeout_cycles")
    faults = [e for e in events if e.get("kind") == "fault"]
    links = [e for e in events if e.get("kind") == "link_lost"]
    table = {k: {"injected": 0, "alone": 0, "detected": 0, "worst_ms": None, "recovered": 0,
                 "tolerated": 0, "below_rule": 0, "overlapping": 0, "overlap_ok": 0}
             for k in KINDS}
    results = []
    for rnd in run["rounds"]:
        kinds = rnd["kinds"]
        alone = len(kinds) == 1
        inj = rnd["injections"]
        res = {"round": rnd["round"], "kinds": kinds}
        results.append(res)
        for k in kinds:
            table[k]["injected"] += 1
            table[k]["alone" if alone else "overlapping"] += 1
        if "t_end_ns" not in rnd or len(inj) != len(kinds):
            chk.ok(False, f"round {rnd['round']} ({'+'.join(kinds)}) did not run to its end")
            continue
        t0, t_end = inj[0]["t_ns"], rnd["t_end_ns"]
        # ip/tc: the fault starts somewhere during the command; detection counts from its end.
        t_early = min(inj[0].get("t_cmd_ns", t0), t0) - EARLY_STAMP_NS
        expected = set()
        injected_nodes = {i["node"] for i in inj if i.get("node") is not None}
        for k in kinds:
            expected |= KINDS[k]["causes"] or set()
        ok = True
        detection = None
        below_rule = False  # a late drive, not late by enough SYNCs to be a fault by the rule
        if kinds == ["controller-killed"]:
            # Detected by the drives (their consumer time of the master's heartbeat) and
            # reported by the new controller at its start; what counts is the recovery.
            ok = "recovery_attempts" in rnd
            res["restart_mode"] = rnd.get("mode_after")
        elif kinds == ["cell-killed"]:
            hit = [e for e in links if t0 - EARLY_STAMP_NS <= e["stamp_ns"] <= t_end]
            if hit:
                detection = max(0.0, (hit[0]["stamp_ns"] - t0) / 1e6)
                ok = chk.ok(detection <= bounds["link"] + slack,
                            f"round {rnd['round']} cell-killed: link lost after {detection:.0f} ms "
                            f"(bound {bounds['link']:.0f} + {slack:.0f} ms)")
            else:
                ok = chk.ok(False, f"round {rnd['round']} cell-killed: no link_lost event")
            ok = chk.ok(rnd.get("mode_after") == "holding",
                        f"round {rnd['round']} cell-killed: the robot stopped and holds "
                        f"(mode {rnd.get('mode_after')})") and ok
            stray = [e for e in faults if t0 <= e["stamp_ns"] <= t_end]
            ok = chk.ok(not stray, f"round {rnd['round']} cell-killed: no fault"
                        + "".join(f"; {e['text']}" for e in stray[:2])) and ok
        elif expected:
            late_ns = int(rnd.get("state_after", {}).get("max_latency_ns", 0))
            hit = [e for e in faults if t_early - late_ns <= e["stamp_ns"] <= t_end]
            # A late drive's unanswered SYNCs, by the capture (what the supervision counts).
            late = [i for i in inj if KINDS[i["kind"]]["causes"]]
            runs = {}
            if sync_runs and cycles and all(i["kind"] == "delay-long" for i in late):
                runs = {i["node"]: sync_runs.longest(i["node"], i["t_ns"], t_end) for i in late}
            if not hit and runs and max(r for r, _ in runs.values()) < cycles:
                below_rule = True
                seen = ", ".join(f"node {n}: {r} in a row ({a} SYNCs in {(t_end - t0) / 1e9:.1f} s)"
                                 for n, (r, a) in runs.items())
                ok = chk.ok(rnd.get("move_exit") == 0 and rnd.get("mode_after") == "holding",
                            f"round {rnd['round']} {'+'.join(kinds)}: no fault, and none by the "
                            f"configured supervision ({cycles} SYNCs without TPDO1): the loop "
                            f"sent too few SYNCs while the drive was late ({seen}); the move "
                            f"reached its goal (tau-cell exit {rnd.get('move_exit')}, mode "
                            f"{rnd.get('mode_after')})")
            elif not hit:
                seen = "".join(f"; node {n}: {r} SYNCs in a row without its TPDO1"
                               for n, (r, _) in runs.items())
                ok = chk.ok(False, f"round {rnd['round']} {'+'.join(kinds)}: fault not detected"
                            + seen)
            else:
                e = hit[0]
                node, cause = decode_cause(e["code"])
                detection = max(0.0, (e["stamp_ns"] - t0) / 1e6)
                bound = detection_bound_ms(rnd, bounds, sync_runs, cycles)
                res.update(detected_ms=round(detection, 1), cause=cause, node=node, text=e["text"])
                node_ok = node is None or not injected_nodes or node in injected_nodes or \
                    cause == "bus"
                ok = chk.ok(cause in expected and node_ok,
                            f"round {rnd['round']} {'+'.join(kinds)}: named '{e['text']}' "
                            f"(cause {cause}, expected one of {sorted(expected)}"
                            f"{', node ' + str(sorted(injected_nodes)) if injected_nodes else ''})")
                ok = chk.ok(detection <= bound + slack,
                            f"round {rnd['round']} {'+'.join(kinds)}: detected after "
                            f"{detection:.1f} ms (bound {bound:.0f} + {slack:.0f} ms)") and ok
                # The state the cell controller read after the fault (before its reset).
                st = rnd.get("state_after", {})
                st_cause = decode_cause(st.get("fault_code", 0))[1] if st else None
                ok = chk.ok(st.get("mode") == "fault" and st.get("fault_text") and
                            st_cause in expected,
                            f"round {rnd['round']}: the state names the fault (mode "
                            f"{st.get('mode')}, 0x{st.get('fault_code', 0):08X} "
                            f"'{st.get('fault_text')}')") and ok
        else:
            stray = [e for e in faults if t_early <= e["stamp_ns"] <= t_end]
            ok = chk.ok(not stray and rnd.get("move_exit") == 0,
                        f"round {rnd['round']} {'+'.join(kinds)}: tolerated, the move reached "
                        f"its goal (tau-cell exit {rnd.get('move_exit')})"
                        + "".join(f"; fault: {e['text']}" for e in stray[:2]))
            for i in inj:
                for key in ("override_flood", "move_flood"):
                    if key in i:
                        f = i[key]
                        ok = chk.ok(f["unanswered"] == 0 and f["answered_twice"] == 0,
                                    f"round {rnd['round']} flood: {f['sent']} {f['command']} "
                                    f"commands, {f['accepted']} accepted, {f['rejected']} "
                                    f"rejected, {f['busy']} busy, {f['unanswered']} unanswered, "
                                    f"answered in {f['all_s']:.2f} s") and ok
        recovered = "recovery_attempts" in rnd or (not expected and kinds != ["controller-killed"])
        res["below_rule"] = below_rule
        if (expected and not below_rule) or kinds == ["controller-killed"]:
            ok = chk.ok("recovery_attempts" in rnd,
                        f"round {rnd['round']} {'+'.join(kinds)}: recovered by reset + enable "
                        f"({rnd.get('recovery_attempts', 0)} attempt(s), "
                        f"{rnd.get('recovery_s', 0):.1f} s)") and ok
        res["ok"] = ok
        for k in kinds:
            row = table[k]
            if alone:
                if detection is not None and ok:
                    row["detected"] += 1
                    row["worst_ms"] = max(row["worst_ms"] or 0.0, detection)
                if ok and not expected and k != "controller-killed" and k != "cell-killed":
                    row["tolerated"] += 1
                if ok and below_rule:
                    row["below_rule"] += 1
                if recovered and ok:
                    row["recovered"] += 1
            elif ok:
                row["overlap_ok"] += 1
    out["rounds"] = results
    out["table"] = table
    return table


def event_invariants(run, events, chk):
    """Nothing lost on the event topic: each controller numbers its events from 1 (a number
    going back is the next controller), and the recorder has every one of them."""
    runs, gaps = [], []
    for e in events:
        n = int(e["number"])
        if not runs or n <= runs[-1][-1]:
            runs.append([n])
            if n != 1:
                gaps.append(f"controller {len(runs)}: #1..#{n - 1}")
        else:
            if n != runs[-1][-1] + 1:
                gaps.append(f"controller {len(runs)}: #{runs[-1][-1] + 1}..#{n - 1}")
            runs[-1].append(n)
    restarts = sum(1 for r in run["rounds"] if r["kinds"] == ["controller-killed"])
    chk.ok(events and not gaps and len(runs) == restarts + 1,
           f"every event recorded ({len(events)} events of {len(runs)} controller run(s), "
           f"{restarts} restart(s)" + (f"; missing {', '.join(gaps[:3])}" if gaps else "") + ")")


def process_invariants(run, states, diags, chk, out):
    # `tau-cell wait` sends no command: it watches the state until a mode or its timeout, and
    # its outcome is judged where it is used ('wait fault' timing out when no fault came: the
    # round's check; an exit it did not expect stops the campaign).
    def watch(c):
        return c["command"].startswith("tau-cell wait ") and c["exit"] in c.get("expected", [])
    answered = [c for c in run["commands"] if not c.get("killed") and not watch(c)]
    unanswered = [c["command"] for c in answered if not c["answered"]]
    chk.ok(not unanswered, f"every command answered ({len(answered)} tau-cell commands, "
           f"{len(run['commands']) - len(answered)} waits and killed apart"
           + (f"; unanswered: {unanswered[:3]}" if unanswered else "") + ")")
    stamps = [int(r["stamp_ns"]) for r in states]
    cycles = [int(r["cycle"]) for r in states]
    backwards = sum(1 for a, b in zip(stamps, stamps[1:]) if b <= a)
    restarts = sum(1 for r in run["rounds"] if r["kinds"] == ["controller-killed"])
    cycle_back = sum(1 for a, b in zip(cycles, cycles[1:]) if b <= a)
    chk.ok(len(states) > 0 and backwards == 0 and cycle_back <= restarts,
           f"state samples in order ({len(states)} samples; stamps going back {backwards}; "
           f"cycle numbers going back {cycle_back}, at the {restarts} controller restart(s))")
    # Memory: per controller process, after its warm-up: the first quarter of its samples, and
    # every round up to the last one that brought it a fault kind for the first time (a first
    # fault writes the first flight recording, a first reboot configures a drive again...:
    # once-only allocations outside the loop). Judged on 8 or more samples after that.
    mem = {}
    for s in run["memory"]:
        if s["fds"] > 0:  # 0: the sample of a process being killed (its table already gone)
            mem.setdefault(s["pid"], []).append(s)
    figures = []
    for pid, samples in mem.items():
        q = len(samples) // 4
        warm_ns = samples[q]["t_ns"]
        met = set()
        for rnd in run["rounds"]:
            end = rnd.get("t_end_ns")
            if end is None or not samples[0]["t_ns"] <= end <= samples[-1]["t_ns"]:
                continue
            if not set(rnd["kinds"]) <= met:
                warm_ns = max(warm_ns, end)
                met |= set(rnd["kinds"])
        after = [s for s in samples if s["t_ns"] >= warm_ns]
        if len(after) < 8:
            figures.append({"pid": pid, "samples": len(samples), "after_warmup": len(after)})
            print(f"campaign_check: controller pid {pid}: memory not judged, {len(after)} "
                  f"samples after its warm-up (of {len(samples)}; 8 needed)")
            continue
        k = len(after) // 4
        early, late = after[:k], after[-k:]
        growth = max(s["rss_kb"] for s in late) - max(s["rss_kb"] for s in early)
        fd_growth = max(s["fds"] for s in late) - max(s["fds"] for s in early)
        ts = [(s["t_ns"] - after[0]["t_ns"]) / 60e9 for s in after]
        rs = [s["rss_kb"] for s in after]
        slope = 0.0
        if len(ts) > 2 and max(ts) > 0:
            mt, mr = statistics.fmean(ts), statistics.fmean(rs)
            den = sum((t - mt) ** 2 for t in ts)
            slope = sum((t - mt) * (r - mr) for t, r in zip(ts, rs)) / den if den else 0.0
        f = {"pid": pid, "samples": len(samples), "after_warmup": len(after),
             "minutes": round((after[-1]["t_ns"] - after[0]["t_ns"]) / 60e9, 2),
             "rss_first_kb": samples[0]["rss_kb"], "rss_after_warmup_kb": after[0]["rss_kb"],
             "rss_last_kb": samples[-1]["rss_kb"], "rss_max_kb": max(rs),
             "rss_growth_kb": growth, "rss_slope_kb_per_min": round(slope, 2),
             "fds_first": samples[0]["fds"], "fds_last": samples[-1]["fds"],
             "fds_max": max(s["fds"] for s in samples), "fd_growth": fd_growth}
        figures.append(f)
        chk.ok(growth <= RSS_GROWTH_LIMIT_KB and fd_growth <= FD_GROWTH_LIMIT,
               f"controller pid {pid}: memory flat over {f['minutes']} min after its warm-up "
               f"(RSS {f['rss_after_warmup_kb']} -> {f['rss_last_kb']} kB, growth {growth} kB, "
               f"slope {slope:.1f} kB/min; descriptors {f['fds_first']} -> {f['fds_last']})")
    chk.ok(any(f.get("after_warmup", 0) >= 8 for f in figures),
           "the controller's memory was judged (8 or more samples of one process after its "
           "warm-up)")
    out["memory"] = figures
    if diags:
        first, last = diags[0], diags[-1]
        keys = ("overruns", "can_tx_dropped", "can_rx_kernel_drops", "can_error_frames",
                "can_malformed", "commands", "commands_rejected")
        out["diagnostics"] = {k: {"first": int(first[k]), "last": int(last[k])} for k in keys
                              if k in first}
        if run["soak"]:
            n = len(diags)
            half = n // 2
            mins = (int(last["stamp_ns"]) - int(first["stamp_ns"])) / 60e9

            def per_min(a, b):
                dt = (int(b["stamp_ns"]) - int(a["stamp_ns"])) / 60e9
                return (int(b["overruns"]) - int(a["overruns"])) / dt if dt > 0 else 0.0
            first_half = per_min(diags[0], diags[half]) if half > 0 else 0.0
            second_half = per_min(diags[half], diags[-1]) if half > 0 else 0.0
            out["soak"] = {"minutes": round(mins, 2), "overruns_per_min_first_half":
                           round(first_half, 1), "overruns_per_min_second_half":
                           round(second_half, 1), "samples": n}
            chk.ok(second_half <= 1.5 * first_half + 60,
                   f"overruns not growing with time ({first_half:.1f} a minute in the first half, "
                   f"{second_half:.1f} in the second; emulated guests overrun, see the note)")
            for k in ("can_tx_dropped", "can_rx_kernel_drops", "can_error_frames",
                      "can_malformed"):
                if k in first:
                    chk.ok(int(last[k]) == int(first[k]),
                           f"CAN counter {k} not growing ({first[k]} -> {last[k]})")


def write_md(run, out, chk, path):
    lines = [f"# Fault campaign{' (soak)' if run['soak'] else ''}: seed {run['seed']}, "
             f"{run['minutes']:g} min, {run['backend']} backend", ""]
    lines.append(f"Wall time {run['wall_s']:.0f} s; {len(run['rounds'])} rounds; "
                 f"detection bounds {json.dumps(run['bounds_ms'])} ms plus {run['slack_ms']:g} ms "
                 "slack; the TPDO1-silence bound is tpdo_timeout_cycles SYNCs, so a round's "
                 "bound is at least until its SYNCs went out on the capture (an emulated guest "
                 "is not real time: no figure here is a real-time one).")
    lines.append("")
    if not run["soak"]:
        lines += ["| fault kind | injected | alone: detected / tolerated | worst detection [ms] | "
                  "recovered | overlapping: ok / rounds |", "|---|---|---|---|---|---|"]
        for k, r in out["table"].items():
            worst = f"{r['worst_ms']:.1f}" if r["worst_ms"] is not None else "-"
            below = f", {r['below_rule']} too few SYNCs late" if r["below_rule"] else ""
            alone = (f"{r['detected']} / {r['alone']} detected{below}" if KINDS[k]["causes"] or
                     k == "cell-killed" else
                     (f"{r['tolerated']} / {r['alone']} tolerated" if k != "controller-killed"
                      else f"{r['recovered']} / {r['alone']} restarted"))
            lines.append(f"| {k} | {r['injected']} | {alone} | {worst} | {r['recovered']} | "
                         f"{r['overlap_ok']} / {r['overlapping']} |")
        lines.append("")
    lines.append("## Invariants")
    lines += [f"- {ln}" for ln in chk.lines]
    lines.append("")
    lines.append("## Memory (controller processes)")
    for f in out.get("memory", []):
        lines.append(f"- {json.dumps(f)}")
    if "soak" in out:
        lines += ["", "## Soak", f"- {json.dumps(out['soak'])}"]
    if "diagnostics" in out:
        lines += ["", "## Diagnostics, first and last sample", f"- {json.dumps(out['diagnostics'])}"]
    with open(path, "w") as f:
        f.write("\n".join(lines) + "\n")
    return lines


def main():
    if len(sys.argv) != 2 or sys.argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        return 0 if len(sys.argv) == 2 else 2
    d = sys.argv[1]
    try:
        with open(os.path.join(d, "campaign-run.json")) as f:
            run = json.load(f)
    except (OSError, json.JSONDecodeError) as e:
        print(f"campaign_check: {d}: no campaign record: {e}", file=sys.stderr)
        return 1
    chk, out = Check(), {}
    for v in run["violations"]:
        chk.ok(False, v)
    sync_runs = None
    if run.get("nodes"):
        frames, lost, other = read_capture(os.path.join(d, "capture.log"))
        chk.ok(lost == 0, f"the bus capture is complete ({len(frames)} frames, {lost} lost)")
        out["capture_notes"] = other[:10]
        bus_invariants(run, frames, chk, out)
        if run.get("clock_offset_ns") is not None:
            sync_runs = SyncRuns(frames, run["clock_offset_ns"])
    events = read_events(os.path.join(d, "events.jsonl"))
    states = read_csv(os.path.join(d, "state.csv"))
    diags = read_csv(os.path.join(d, "diagnostics.csv"))
    if not run["soak"]:
        round_invariants(run, events, chk, out, sync_runs)
    event_invariants(run, events, chk)
    process_invariants(run, states, diags, chk, out)
    lines = write_md(run, out, chk, os.path.join(d, "campaign.md"))
    out["violations"] = chk.violations
    with open(os.path.join(d, "campaign.json"), "w") as f:
        json.dump(out, f, indent=1)
    print("\n".join(lines))
    if chk.violations:
        print(f"\nfault-campaign: {len(chk.violations)} VIOLATION(S):")
        for v in chk.violations:
            print(f"  - {v}")
        return 1
    print("\nfault-campaign: every invariant held")
    return 0


if __name__ == "__main__":
    sys.exit(main())
