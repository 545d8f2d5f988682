#!/usr/bin/env python3
"""tools/cell/campaign_check.py against synthetic runs: a clean one passes, and each invariant
fails on the run that breaks it (a target jump on the bus, a target outside the joint limits,
an enabled target far from the actual position, a fault never reported, a late drive judged
by the SYNCs it left unanswered, a lost command, a lost event, a growing memory)."""
import copy
import json
import os
import subprocess
import sys
import tempfile
import unittest

CHECK = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "tools", "cell",
                     "campaign_check.py")
CPR = 10680707.430881744
RATE = 250.0
STEP = 1.5 * 4.0 / RATE * CPR  # the loop's joint step limit [counts a cycle]


def frame(t, can_id, data):
    return f"({t:.6f}) vcan0 {can_id:03X}#{data.hex().upper()}"


def pdo(word, value):
    return word.to_bytes(2, "little") + value.to_bytes(4, "little", signed=True)


def capture(targets, late=None, period_s=1 / RATE):
    """SYNC, three TPDO1 (the drive at the last target), three RPDO1 enabled, per cycle; `late`
    (node, first cycle, cycles): that node's TPDO1 missing in those cycles. Stamped 100 s on,
    as candump's CLOCK_REALTIME (CLOCK_OFFSET_NS puts cycle 0 at CLOCK_MONOTONIC 0)."""
    lines, pos = [], [0, 0, 0]
    for k, triple in enumerate(targets):
        t = 100.0 + k * period_s
        lines.append(frame(t, 0x080, b""))
        for n in range(3):
            if late and late[0] == n + 1 and late[1] <= k < late[1] + late[2]:
                continue
            lines.append(frame(t + 1e-4, 0x181 + n, pdo(0x1237, pos[n])))
        for n in range(3):
            lines.append(frame(t + 2e-4, 0x201 + n, pdo(0x000F, triple[n])))
        pos = list(triple)
    return "\n".join(lines) + "\n"


BASE = {
    "seed": 0, "soak": False, "minutes": 0, "backend": "test", "wall_s": 1.0,
    "nodes": [1, 2, 3], "counts_per_rad": CPR, "zero_offset_counts": [0, 0, 0], "rate_hz": RATE,
    "theta_limits_deg": [-170.0, 170.0], "relative_limits_deg": [-25.0, 25.0],
    "max_joint_speed_rad_s": 4.0, "slack_ms": 20.0,
    "bounds_ms": {"cycle": 8.0, "tpdo": 200.0, "heartbeat": 2000.0, "link": 5000.0},
    "violations": [], "timeline": [],
    "commands": [{"command": "tau-cell enable --wait", "answered": True, "exit": 0}],
    "memory": [{"t_ns": i * 2_000_000_000, "pid": 7, "rss_kb": 80000, "fds": 9}
               for i in range(20)],
    "rounds": [],
}
SMOOTH = [(1000 * k, 1000 * k, 1000 * k) for k in range(50)]
CLOCK_OFFSET_NS = 100_000_000_000
# The events of a run that enables and holds (numbered as the controller numbers them).
ENABLED = [{"number": 1, "kind": "mode", "stamp_ns": 1000, "mode": "enabling"},
           {"number": 2, "kind": "mode", "stamp_ns": 2000, "mode": "holding"}]


class CampaignCheck(unittest.TestCase):
    def run_check(self, run, targets=SMOOTH, events=ENABLED, late=None, period_s=1 / RATE):
        with tempfile.TemporaryDirectory() as d:
            with open(os.path.join(d, "campaign-run.json"), "w") as f:
                json.dump(run, f)
            with open(os.path.join(d, "capture.log"), "w") as f:
                f.write(capture(targets, late, period_s))
            with open(os.path.join(d, "events.jsonl"), "w") as f:
                f.writelines(json.dumps(e) + "\n" for e in events)
            with open(os.path.join(d, "state.csv"), "w") as f:
                f.write("stamp_ns,cycle,mode,fault_code\n1,1,holding,0x0\n2,2,holding,0x0\n")
            r = subprocess.run([sys.executable, CHECK, d], stdout=subprocess.PIPE,
                               stderr=subprocess.STDOUT, text=True)
            return r.returncode, r.stdout

    def test_a_clean_run_passes(self):
        rc, out = self.run_check(BASE)
        self.assertEqual(rc, 0, out)
        self.assertIn("every invariant held", out)

    def test_a_target_jump_fails(self):
        jump = SMOOTH[:20] + [(SMOOTH[19][0] + int(2 * STEP), SMOOTH[19][1], SMOOTH[19][2])]
        rc, out = self.run_check(BASE, jump)
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL no enabled target step above the joint speed limit", out)

    def test_a_target_outside_the_joint_limits_fails(self):
        far = int(3.0 * CPR)  # 172 deg, reached in small steps
        ramp = [(far * k // 400, far * k // 400, far * k // 400) for k in range(401)]
        rc, out = self.run_check(BASE, ramp)
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL no target outside the joint limits", out)

    def test_an_undetected_fault_and_an_unanswered_command_fail(self):
        run = copy.deepcopy(BASE)
        run["rounds"] = [{"round": 1, "kinds": ["emcy"], "t_start_ns": 0, "t_end_ns": 10**10,
                          "injections": [{"kind": "emcy", "node": 2, "t_ns": 10**9}],
                          "bound_ms": 8.0, "recovery_attempts": 1, "recovery_s": 1.0}]
        run["commands"].append({"command": "tau-cell reset --wait", "answered": False})
        rc, out = self.run_check(run)
        self.assertEqual(rc, 1, out)
        self.assertIn("round 1 emcy: fault not detected", out)
        self.assertIn("FAIL every command answered", out)
        # Reported, named and in time: passes.
        run["commands"].pop()
        run["rounds"][0]["state_after"] = {"mode": "fault", "fault_code": 0x02012310,
                                           "fault_text": "node 2: drive sent an emergency"}
        event = {"number": 3, "kind": "fault", "stamp_ns": 10**9 + 4_000_000, "code": 0x02012310,
                 "text": "node 2: drive sent an emergency (EMCY)"}
        rc, out = self.run_check(run, events=ENABLED + [event])
        self.assertEqual(rc, 0, out)
        self.assertIn("detected after 4.0 ms", out)

    def test_a_fault_stamped_before_its_injection_counts_within_the_loop_latency(self):
        # The event's stamp is its cycle's deadline: 150 ms before the injection was sent.
        run = copy.deepcopy(BASE)
        run["rounds"] = [{"round": 1, "kinds": ["emcy"], "t_start_ns": 0, "t_end_ns": 10**10,
                          "injections": [{"kind": "emcy", "node": 2, "t_ns": 10**9}],
                          "bound_ms": 8.0, "recovery_attempts": 1, "recovery_s": 1.0,
                          "state_after": {"mode": "fault", "fault_code": 0x02012310,
                                          "fault_text": "node 2: drive sent an emergency",
                                          "max_latency_ns": 20_000_000}}]
        event = {"number": 3, "kind": "fault", "stamp_ns": 10**9 - 150_000_000,
                 "code": 0x02012310, "text": "node 2: drive sent an emergency (EMCY)"}
        rc, out = self.run_check(run, events=ENABLED + [event])
        self.assertEqual(rc, 1, out)
        self.assertIn("round 1 emcy: fault not detected", out)
        # A loop that woke 60 ms late once: 100 + 60 ms early is still this injection's.
        run["rounds"][0]["state_after"]["max_latency_ns"] = 60_000_000
        rc, out = self.run_check(run, events=ENABLED + [event])
        self.assertEqual(rc, 0, out)
        self.assertIn("detected after 0.0 ms", out)

    def test_a_late_drive_is_a_fault_only_by_the_supervision_rule(self):
        # tpdo_timeout_cycles 10; node 2 answers no SYNC from cycle 10 on for a while.
        run = copy.deepcopy(BASE)
        run.update(tpdo_timeout_cycles=10, clock_offset_ns=CLOCK_OFFSET_NS)
        run["rounds"] = [{"round": 1, "kinds": ["delay-long"], "t_start_ns": 0,
                          "t_end_ns": 49 * 4_000_000, "bound_ms": 200.0, "move_exit": 0,
                          "mode_after": "holding",
                          "state_after": {"mode": "holding", "fault_code": 0, "fault_text": ""},
                          "injections": [{"kind": "delay-long", "node": 2, "t_ns": 9 * 4_000_000,
                                          "delay_ms": 700}]}]
        # The campaign's 'wait fault' timed out (exit 4, which it expects): a watch, no command.
        run["commands"].append({"command": "tau-cell wait fault --timeout 6.2", "answered": False,
                                "exit": 4, "expected": [0, 4]})
        # 9 SYNCs unanswered (cycles 10..18), the rule needs 10: no fault, and the move went on.
        rc, out = self.run_check(run, late=(2, 10, 9))
        self.assertEqual(rc, 0, out)
        self.assertIn("every command answered (1 tau-cell commands, 1 waits and killed apart)", out)
        self.assertIn("no fault, and none by the configured supervision (10 SYNCs without "
                      "TPDO1): the loop sent too few SYNCs while the drive was late (node 2: "
                      "9 in a row", out)
        self.assertIn("| delay-long | 1 | 0 / 1 detected, 1 too few SYNCs late |", out)
        # The same, but the move did not reach its goal: fails.
        stopped = copy.deepcopy(run)
        stopped["rounds"][0]["move_exit"] = 5
        rc, out = self.run_check(stopped, late=(2, 10, 9))
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL round 1 delay-long: no fault, and none", out)
        # 10 SYNCs unanswered and no fault: a detection missed by the controller.
        rc, out = self.run_check(run, late=(2, 10, 10))
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL round 1 delay-long: fault not detected; node 2: 10 SYNCs in a row "
                      "without its TPDO1", out)
        # Without the clock offset the capture cannot be placed: no fault is a violation.
        del run["clock_offset_ns"]
        rc, out = self.run_check(run, late=(2, 10, 9))
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL round 1 delay-long: fault not detected", out)

    def test_a_silence_bound_counts_the_syncs_of_a_slow_loop(self):
        # tpdo_timeout_cycles 10: 40 ms at 250 Hz; this loop sends a SYNC every 20 ms.
        run = copy.deepcopy(BASE)
        run.update(tpdo_timeout_cycles=10, clock_offset_ns=CLOCK_OFFSET_NS,
                   bounds_ms={"cycle": 8.0, "tpdo": 40.0, "heartbeat": 2000.0, "link": 5000.0})
        run["rounds"] = [{"round": 1, "kinds": ["silent"], "t_start_ns": 0,
                          "t_end_ns": 49 * 20_000_000, "bound_ms": 40.0,
                          "recovery_attempts": 1, "recovery_s": 1.0,
                          "state_after": {"mode": "fault", "fault_code": 0x02030000,
                                          "fault_text": "node 2: drive silent"},
                          "injections": [{"kind": "silent", "node": 2,
                                          "t_ns": 9 * 20_000_000 + 1_000_000}]}]

        def detected_at(cycle):
            return ENABLED + [{"number": 3, "kind": "fault", "stamp_ns": cycle * 20_000_000,
                               "code": 0x02030000,
                               "text": "node 2: drive silent (no TPDO after SYNC)"}]
        # Injected after cycle 9's frames, silent from cycle 10: the 10th unanswered SYNC is
        # cycle 19's (counted at 20), the fault at 21: 239 ms after the injection, 6x the
        # nominal bound, at the SYNC count + 2.
        rc, out = self.run_check(run, events=detected_at(21), late=(2, 10, 40), period_s=0.02)
        self.assertEqual(rc, 0, out)
        self.assertIn("round 1 silent: detected after 239.0 ms (bound 239 + 20 ms)", out)
        # Ten SYNCs later than the rule: a late detection.
        rc, out = self.run_check(run, events=detected_at(31), late=(2, 10, 40), period_s=0.02)
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL round 1 silent: detected after 439.0 ms (bound 239 + 20 ms)", out)
        # Without the capture's clock the bound is the nominal one.
        del run["clock_offset_ns"]
        rc, out = self.run_check(run, events=detected_at(21), late=(2, 10, 40), period_s=0.02)
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL round 1 silent: detected after 239.0 ms (bound 40 + 20 ms)", out)

    def test_a_lost_event_fails(self):
        # A gap in one controller's numbers, and a restarted controller seen from #3 on.
        late = [dict(ENABLED[1], number=4)]
        restarted = [dict(e, stamp_ns=e["stamp_ns"] + 10**9) for e in ENABLED]
        run = copy.deepcopy(BASE)
        run["rounds"] = [{"round": 1, "kinds": ["controller-killed"], "t_end_ns": 2 * 10**9,
                          "injections": [{"kind": "controller-killed", "node": None,
                                          "t_ns": 10**9}],
                          "recovery_attempts": 1, "recovery_s": 1.0, "mode_after": "fault"}]
        rc, out = self.run_check(run, events=ENABLED + restarted)
        self.assertEqual(rc, 0, out)
        self.assertIn("ok   every event recorded (4 events of 2 controller run(s), 1 restart(s))",
                      out)
        rc, out = self.run_check(run, events=ENABLED[:1] + late + restarted[1:])
        self.assertEqual(rc, 1, out)
        self.assertIn("missing controller 1: #2..#3, controller 2: #1..#1", out)
        # A restart the campaign did not make: the events say two controllers ran.
        rc, out = self.run_check(BASE, events=ENABLED + restarted)
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL every event recorded (4 events of 2 controller run(s), 0 restart(s))",
                      out)

    def test_memory_is_judged_after_the_first_round_of_each_kind(self):
        # 2 MB more in the first round of a kind (a once-only allocation, warm-up): passes. The
        # same step in the second round of that kind, after the warm-up: a growth.
        def rounds(*ends_s):
            return [{"round": n + 1, "kinds": ["foreign"], "t_start_ns": 0,
                     "t_end_ns": int(e * 1e9), "injections": [{"kind": "foreign", "node": None,
                                                               "t_ns": int((e - 1) * 1e9)}],
                     "move_exit": 0} for n, e in enumerate(ends_s)]
        run = copy.deepcopy(BASE)
        run["rounds"] = rounds(21.0)
        for s in run["memory"]:
            s["rss_kb"] += 2100 if s["t_ns"] >= 20 * 10**9 else 0
        rc, out = self.run_check(run)
        self.assertEqual(rc, 0, out)
        self.assertIn("ok   controller pid 7: memory flat", out)
        run["rounds"] = rounds(5.0, 21.0)
        rc, out = self.run_check(run)
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL controller pid 7: memory flat", out)
        self.assertIn("growth 2100 kB", out)
        # Too few samples after the warm-up: not judged, and a run with none judged fails.
        run["rounds"] = rounds(33.0)
        rc, out = self.run_check(run)
        self.assertEqual(rc, 1, out)
        self.assertIn("memory not judged, 3 samples after its warm-up", out)
        self.assertIn("FAIL the controller's memory was judged", out)

    def test_growing_memory_fails(self):
        run = copy.deepcopy(BASE)
        for i, s in enumerate(run["memory"]):
            s["rss_kb"] = 80000 + 1000 * i
        rc, out = self.run_check(run)
        self.assertEqual(rc, 1, out)
        self.assertIn("FAIL controller pid 7: memory flat", out)


if __name__ == "__main__":
    unittest.main()
