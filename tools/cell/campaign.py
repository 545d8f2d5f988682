#!/usr/bin/env python3
"""The fault campaign and the soak of tools/fault-campaign, run inside the vcan environment.

Starts three fake CiA 402 drives, tau-controller, a bus capture (candump) and the state and
event recorders on vcan0, then runs a pick-and-place program as the cell controller (two
`tau-cell shell` sessions) while a seeded schedule injects faults, alone and overlapping, and
after each one resets and re-enables as a cell controller would. Afterwards it checks the
invariants from the bus capture, the state and the event topics and the controller's memory,
prints a table per fault kind and writes campaign.json. --soak: the same cell without faults
for --minutes, and the figures of a long run (memory, descriptors, overruns, CAN counters).

Not a user entry point: tools/fault-campaign calls it. Exit status 0 when every invariant
held, 1 on a violation (each one printed), 2 when the campaign itself could not run.
"""
import argparse
import errno
import json
import math
import os
import random
import re
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
import tomllib

import contract
import program
from program import (ANSWERED, EXIT_FAULT, EXIT_OK, EXIT_REJECTED, EXIT_TIMEOUT, Cell,
                     StepFailed, cyl, log, loop_realtime, workspace_poses)

program.PREFIX = "fault-campaign"

# ---- the fault kinds ------------------------------------------------------------------------
# causes: the fault causes the controller may name first (decoded from the event's code: the
# names are the IDL's FAULT_CAUSE_* and FAULT_LOOP_*, see contract.py);
# bound: which configured supervision time applies ("cycle": within a cycle or two).
KINDS = {
    "emcy": dict(what="drive fault with EMCY (0x2310 over-current, 0x4310 temperature...)",
                 causes={"emcy", "drive"}, bound="cycle"),
    "heartbeat": dict(what="a drive's heartbeat stops (everything else goes on)",
                      causes={"heartbeat"}, bound="heartbeat"),
    "silent": dict(what="a silent drive (no TPDO, RPDOs dropped)",
                   causes={"silent", "feedback-lost"}, bound="tpdo"),
    # Supervision counts cycles: 50 cycles of a loop that overruns in an emulated guest can
    # take 300 ms and more, so a long delay is longer than that.
    "delay-long": dict(what="a drive answers 600..1000 ms late (every frame)",
                       causes={"silent", "feedback-lost", "heartbeat"}, bound="tpdo"),
    "delay-short": dict(what="a drive answers 1..3 ms late (inside the cycle): tolerated",
                        causes=None),
    "malformed": dict(what="malformed frames from a drive (short TPDOs and heartbeats, 29-bit "
                           "and RTR frames on its COB-ID)",
                      causes={"silent", "feedback-lost"}, bound="tpdo"),
    "foreign": dict(what="foreign frames (other nodes' COB-IDs, 29-bit, RTR, unknown IDs): "
                         "ignored", causes=None),
    "reboot": dict(what="a drive reboots (off the bus 0.3..1 s, back in Pre-operational)",
                   causes={"silent", "feedback-lost", "heartbeat", "remote-reset"}, bound="tpdo"),
    "ifdown": dict(what="the CAN interface down for 1..2 s, then up",
                   causes={"silent", "feedback-lost", "bus", "heartbeat"}, bound="tpdo"),
    "busoff": dict(what="an error frame: bus-off, restarted 0.3..1 s later",
                   causes={"bus"}, bound="cycle"),
    "txfull": dict(what="the TX queue full for 1..2 s (a qdisc that lets out less than a frame "
                        "a second)",
                   causes={"bus", "silent", "feedback-lost"}, bound="tpdo"),
    "flood": dict(what="a command flood (300 overrides, 50 moves back to back) from a second "
                       "client: every one answered", causes=None),
    "cell-killed": dict(what="the cell controller killed (SIGKILL) mid-move: the link timeout "
                             "stops the robot", causes=None, bound="link"),
    "controller-killed": dict(what="tau-controller killed (SIGKILL) mid-move and started again",
                              causes=None),
}
# Kinds that change the processes (not overlapped with others) or the whole bus.
ALONE_ONLY = {"cell-killed", "controller-killed", "ifdown"}
# Kinds that hit the bus or a process, not one drive (their drawn node is not used).
NOT_ONE_NODE = {"foreign", "ifdown", "busoff", "txfull", "flood", "cell-killed",
                "controller-killed"}

CAN_ERR_FLAG, CAN_ERR_BUSOFF, CAN_ERR_RESTARTED = 0x20000000, 0x00000040, 0x00000100
CAN_EFF_FLAG, CAN_RTR_FLAG = 0x80000000, 0x40000000


decode_cause = contract.decode_fault


def can_send(interface, frames, patience_s=10.0):
    """Raw frames onto the bus from a socket of its own (a foreign node). A full TX queue (an
    overlapping txfull) is waited out, up to `patience_s`."""
    s = socket.socket(socket.PF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    deadline = time.monotonic() + patience_s
    try:
        s.bind((interface,))
        for can_id, data in frames:
            frame = struct.pack("=IB3x8s", can_id, len(data), bytes(data).ljust(8, b"\0"))
            while True:
                try:
                    s.send(frame)
                    break
                except OSError as e:
                    if e.errno != errno.ENOBUFS or time.monotonic() > deadline:
                        raise
                    time.sleep(0.01)  # polling period of the queue
    finally:
        s.close()


def sh(*argv):
    r = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        raise StepFailed(f"'{' '.join(argv)}' failed: {r.stdout.strip()}")


class Memory(threading.Thread):
    """Samples the controller's resident memory and open descriptors every `period` s."""

    def __init__(self, cell, period):
        super().__init__(daemon=True)
        self.cell, self.period, self.samples, self.stopped = cell, period, [], threading.Event()

    def run(self):
        while not self.stopped.wait(self.period):
            p = self.cell.procs.get("controller")
            if p is None or p.poll() is not None:
                continue
            try:
                with open(f"/proc/{p.pid}/status") as f:
                    rss = int(re.search(r"VmRSS:\s+(\d+)", f.read()).group(1))
                fds = len(os.listdir(f"/proc/{p.pid}/fd"))
            except (OSError, AttributeError):
                continue
            try:
                with open("/proc/meminfo") as f:
                    avail = int(re.search(r"MemAvailable:\s+(\d+)", f.read()).group(1))
            except (OSError, AttributeError):
                avail = None
            self.samples.append({"t_ns": time.monotonic_ns(), "pid": p.pid, "rss_kb": rss,
                                 "fds": fds, "guest_available_kb": avail})


class Campaign:
    def __init__(self, c, args):
        self.c, self.args = c, args
        self.rng = random.Random(args.seed)
        self.rounds = []  # one per round: its injections and outcomes
        self.violations = []
        self.slack_ms = args.slack_ms
        self.timer_errors = []

    # ---- setup ---------------------------------------------------------------------------
    def setup(self):
        c, args = self.c, self.args
        cfg = c.path("controller.toml")
        with open(args.config) as src, open(cfg, "w") as dst:
            dst.write(src.read())
        eff = tomllib.loads(subprocess.run([c.exe("tau-controller"), "-c", cfg, "--print-config"],
                                           check=True, stdout=subprocess.PIPE, text=True).stdout)
        self.eff = eff
        self.interface = eff["can"]["interface"]
        self.nodes = eff["drives"]["nodes"]
        self.rate = eff["loop"]["rate_hz"]
        geometry = eff["robot"]["geometry"] or args.nominal_geometry
        with open(geometry, "rb") as f:
            g = tomllib.load(f)
        self.theta_limits = g["limits"]["theta_deg"]
        self.relative_limits = g["limits"]["relative_deg"]
        home = tuple(round(v, 7) for v in json.loads(subprocess.run(
            [c.exe("tau-kin"), "fk", "0", "0", "0", "--geometry", geometry, "--json"], check=True,
            stdout=subprocess.PIPE, text=True).stdout)["tcp"])
        ws = workspace_poses(geometry)
        (r0, r1), (z0, z1), (a0, a1) = ws["r"], ws["z"], ws["azimuth"]
        dz = z1 - z0
        above_pick = cyl(r0 + 0.25 * (r1 - r0), a0 * 0.15, z0 + 0.75 * dz)
        pick = cyl(r0 + 0.25 * (r1 - r0), a0 * 0.15, z0 + 0.2 * dz)
        above_place = cyl(r0 + 0.75 * (r1 - r0), a1 * 0.15, z0 + 0.75 * dz)
        place = cyl(r0 + 0.75 * (r1 - r0), a1 * 0.15, z0 + 0.3 * dz)
        self.home = home
        self.stations = [above_pick, pick, above_pick, above_place, place, above_place, home]
        self.station = 0
        self.bounds_ms = {
            "cycle": 2000.0 / self.rate,
            "tpdo": 1000.0 * eff["can"]["tpdo_timeout_cycles"] / self.rate,
            "heartbeat": float(eff["drives"]["heartbeat_timeout_ms"]),
            "link": float(eff["dds"]["link_timeout_ms"]),
        }

        rt = loop_realtime()
        self.controller_argv = [c.exe("tau-controller"), "-c", cfg] + \
            ([] if rt else ["--rt-priority", "0"])
        # The capture first: it sees every frame from the drives' boot-up on.
        # Every data frame and every error frame (#mask), timestamps, drops counted (-d). Into
        # the guest's tmpfs (copied out at the end): written over QEMU's 9p it lost frames. At
        # the drives' priority: it must keep up with them.
        c.start("capture", ["candump", "-L", "-D", "-d", "-r", "8388608",
                            f"{self.interface},0:0,#1FFFFFFF"], "capture.log", prio=30)
        # candump stamps frames with CLOCK_REALTIME, the campaign with CLOCK_MONOTONIC: the
        # offset between them puts the capture on the rounds' time line (the checker counts
        # SYNCs in a round from it).
        self.clock_offset_ns = time.time_ns() - time.monotonic_ns()
        c.start("drives", [c.exe("tau-fake-drive"), "-i", self.interface,
                           "-n", ",".join(map(str, self.nodes)), "--control", c.path("drives.sock"),
                           "--target-log", c.path("targets.csv"), "--max-velocity", "40000000",
                           "--max-accel", "400000000"], "drives.log", prio=30)
        self.controllers = 1
        c.start("controller", self.controller_argv, "controller.log")
        self.memory = Memory(c, 0.5)
        self.memory.start()
        c.open_shells()
        c.cell("state", timeout=90)
        c.cell("state", timeout=90, shell="aside")
        c.start_recorders()
        c.cell("enable", "--wait", timeout=60)
        c.cell("move", *home, "--speed", 0.1, "--wait")
        c.settle()

    # ---- the cell controller's side -------------------------------------------------------
    def state(self, shell="aside"):
        """The next state sample as the cell controller sees it (tau-cell state --json)."""
        self.c.cell("state", "--json", timeout=60, shell=shell)
        out = self.c.commands[-1]["output"].splitlines()
        for line in reversed(out):
            if line.startswith("{"):
                return json.loads(line)
        raise StepFailed(f"no state in the output of 'state --json': {out}")

    def mode(self, shell="aside"):
        return self.state(shell)["mode"]

    def next_goal(self):
        self.station = (self.station + 1) % len(self.stations)
        return self.stations[self.station]

    def drives_online(self, timeout=30):
        deadline = time.monotonic() + timeout
        while True:
            _, reply = self.c.control("status")
            lines = [ln for ln in reply.splitlines() if ln.startswith("node ")]
            if lines and all(ln.split()[2] == "online" for ln in lines):
                return
            if time.monotonic() > deadline:
                raise StepFailed(f"the drives are not all back on the bus after {timeout} s: {reply}")
            time.sleep(0.05)  # polling period of the condition

    def recover(self, goal):
        """As a cell controller: reset when in fault, enable, then on to the interrupted goal.
        Returns the attempts it took; a violation after 5."""
        c = self.c
        t0 = time.monotonic_ns()
        for attempt in range(1, 7):
            if attempt > 1:
                # A cell controller's retry policy, backing off: a drive that rebooted is
                # configured again after the reset, and until then the reset is refused.
                time.sleep(attempt - 1)
            mode = self.mode()
            if mode == "fault":
                c.cell("reset", "--wait", timeout=30, expect=ANSWERED | {EXIT_TIMEOUT})
            rc = c.cell("enable", "--wait", timeout=40, expect=ANSWERED | {EXIT_TIMEOUT})
            if rc == EXIT_OK:
                # Recovered when the robot moves on to its goal, not only when it enables: a
                # cause that comes back (a drive still booting) faults the move.
                rc = c.cell("move", *goal, "--speed", 0.25, "--wait", timeout=60,
                            expect=ANSWERED | {EXIT_TIMEOUT})
            if rc == EXIT_OK:
                c.settle()
                c.mark("recovered")
                return attempt, (time.monotonic_ns() - t0) / 1e9
            self.drives_online()
        st = self.state()
        raise StepFailed(f"not recovered after 6 reset + enable attempts in "
                         f"{(time.monotonic_ns() - t0) / 1e9:.0f} s (mode {st['mode']}, "
                         f"'{st['fault_text']}')")

    # ---- injections ------------------------------------------------------------------------
    def inject(self, kind, node, timers):
        """Starts one fault; returns its record. What ends by itself is ended by `timers`
        (threads that do not touch the drives' control socket); the rest by clear()."""
        c, rng = self.c, self.rng
        rec = {"kind": kind, "node": node}
        t = time.monotonic_ns()
        if kind == "emcy":
            code = rng.choice([0x2310, 0x4310, 0x3210, 0x7121, 0xFF01])
            rec["emcy"] = f"0x{code:04X}"
            t = c.inject(f"fault {node} 0x{code:04X}")
        elif kind == "heartbeat":
            t = c.inject(f"no-heartbeat {node}")
        elif kind == "silent":
            t = c.inject(f"silence {node}")
        elif kind in ("delay-long", "delay-short"):
            ms = rng.randint(600, 1000) if kind == "delay-long" else rng.randint(1, 3)
            rec["delay_ms"] = ms
            t = c.inject(f"delay {node} {ms}")
        elif kind == "malformed":
            t = c.inject(f"malformed {node}")
        elif kind == "reboot":
            ms = rng.randint(300, 1000)
            rec["off_ms"] = ms
            t = c.inject(f"dropout {node} {ms}")
        elif kind == "foreign":
            others = [n for n in range(4, 127) if n not in self.nodes]
            frames = []
            for _ in range(40):
                f = rng.choice(others)
                frames.append(rng.choice([
                    (0x180 + f, rng.randbytes(6)), (0x280 + f, rng.randbytes(8)),
                    (0x700 + f, b"\x05"), (0x080 + f, rng.randbytes(8)),
                    (0x580 + f, rng.randbytes(8)), (0x600 + f, rng.randbytes(8)),
                    (0x7E4, rng.randbytes(8)), (rng.randrange(0x001, 0x07F), b""),
                    (CAN_EFF_FLAG | rng.randrange(0x800, 1 << 29), rng.randbytes(8)),
                    (CAN_RTR_FLAG | (0x180 + f), b""),
                ]))
            rec["frames"] = len(frames)
            t = time.monotonic_ns()
            can_send(self.interface, frames)
            c.mark("inject", command=f"{len(frames)} foreign frames")
        elif kind == "ifdown":
            hold = rng.uniform(1.0, 2.0)
            rec["down_s"] = round(hold, 3)
            rec["t_cmd_ns"] = time.monotonic_ns()
            sh("ip", "link", "set", self.interface, "down")
            t = time.monotonic_ns()  # the interface is down by the end of the command
            c.mark("inject", command=f"ip link set {self.interface} down")
            self.later(hold, lambda: (
                sh("ip", "link", "set", self.interface, "up"),
                c.mark("restore", command=f"ip link set {self.interface} up")), timers)
        elif kind == "busoff":
            hold = rng.uniform(0.3, 1.0)
            rec["restart_s"] = round(hold, 3)
            t = time.monotonic_ns()
            can_send(self.interface, [(CAN_ERR_FLAG | CAN_ERR_BUSOFF, bytes(8))])
            c.mark("inject", command="error frame: bus-off")
            self.later(hold, lambda: (
                can_send(self.interface, [(CAN_ERR_FLAG | CAN_ERR_RESTARTED, bytes(8))]),
                c.mark("restore", command="error frame: controller restarted")), timers)
        elif kind == "txfull":
            hold = rng.uniform(1.0, 2.0)
            rec["full_s"] = round(hold, 3)
            rec["t_cmd_ns"] = time.monotonic_ns()
            # A token bucket that lets out less than a frame a second: the queue is full at
            # once and every send fails with ENOBUFS, as on a bus nobody acknowledges.
            sh("tc", "qdisc", "add", "dev", self.interface, "root", "tbf", "rate", "100bit",
               "burst", "32", "limit", "32")
            t = time.monotonic_ns()  # the qdisc is there by the end of the command
            c.mark("inject", command="tc qdisc add ... tbf rate 100bit")
            self.later(hold, lambda: (
                sh("tc", "qdisc", "del", "dev", self.interface, "root"),
                c.mark("restore", command="tc qdisc del")), timers)
        elif kind == "flood":
            t = time.monotonic_ns()
            c.mark("inject", command="command flood")
            c.cell("override", "1", "--repeat", 300, "--json", timeout=120, shell="aside")
            rec["override_flood"] = json.loads(c.commands[-1]["output"].splitlines()[-1])
            c.cell("move", *self.home, "--repeat", 50, "--json", timeout=120, shell="aside")
            rec["move_flood"] = json.loads(c.commands[-1]["output"].splitlines()[-1])
        else:
            raise StepFailed(f"unknown fault kind {kind}")
        rec["t_ns"] = t
        return rec

    def later(self, seconds, action, timers):
        """`action` after `seconds` in a thread of its own (the end of a timed fault)."""
        def run():
            try:
                action()
            except Exception as e:  # reported as a campaign error after the round
                self.timer_errors.append(str(e))
        timer = threading.Timer(seconds, run)
        timer.start()
        timers.append(timer)

    def clear(self):
        _, reply = self.c.control("clear all")
        if not reply.startswith("ok"):
            raise StepFailed(f"'clear all' refused: {reply}")

    # ---- one round --------------------------------------------------------------------------
    def round(self, kinds):
        c, rng = self.c, self.rng
        number = len(self.rounds) + 1
        nodes = rng.sample(self.nodes, len(kinds))
        goal = self.next_goal()
        text = " + ".join(k if k in NOT_ONE_NODE else f"{k} (node {n})"
                          for k, n in zip(kinds, nodes))
        log(f"[round {number}] {text}")
        c.mark("step", text=f"round {number}: {text}")
        rnd = {"round": number, "kinds": kinds, "injections": [], "t_start_ns": time.monotonic_ns()}
        self.rounds.append(rnd)
        if kinds == ["cell-killed"]:
            return self.cell_killed(rnd, goal)
        if kinds == ["controller-killed"]:
            return self.controller_killed(rnd, goal)
        bg = c.cell("move", *goal, "--speed", 0.1, "--wait", expect=ANSWERED, background=True,
                    timeout=90)
        c.wait_moving()
        time.sleep(rng.uniform(0.0, 0.3))  # the schedule: where on the path the fault hits
        timers = []
        for i, (kind, node) in enumerate(zip(kinds, nodes)):
            if i > 0:
                gap = rng.uniform(0.0, 0.3)
                rnd["injections"][-1]["next_after_s"] = round(gap, 3)
                time.sleep(gap)  # the schedule: the overlap
            rnd["injections"].append(self.inject(kind, node, timers))
        expect_fault = any(KINDS[k]["causes"] for k in kinds)
        if expect_fault:
            t0 = rnd["injections"][0]["t_ns"]
            bound = min(KINDS[inj["kind"]]["causes"] and
                        (inj["t_ns"] - t0) / 1e6 + self.bounds_ms[KINDS[inj["kind"]]["bound"]]
                        or math.inf for inj in rnd["injections"])
            rnd["bound_ms"] = bound
            rc = c.cell("wait", "fault", timeout=max(5.0, (bound + self.slack_ms) / 1000 + 5),
                        shell="aside", expect=(EXIT_OK, EXIT_TIMEOUT))
            rnd["fault_seen"] = rc == EXIT_OK
            rnd["move_exit"] = c.finish(bg)
        else:
            rc = c.finish(bg)
            rnd["move_exit"] = rc
            if rc != EXIT_OK:
                self.violation(rnd, f"the move did not end at its goal under '{'+'.join(kinds)}' "
                                    f"(tau-cell exit {rc})")
        for timer in timers:
            timer.join()
        if self.timer_errors:
            raise StepFailed(f"ending a timed fault failed: {self.timer_errors}")
        for inj in rnd["injections"]:
            if inj.get("move_flood", {}).get("accepted"):
                # The cell's move ended before the flood did (a host that slows the guest): the
                # flood's moves were accepted and run, on the second client's command. The
                # round goes on once they are done, as a cell would wait for another client's
                # motion.
                self.flood_done(inj)
        self.clear()
        st = self.state()
        rnd["mode_after"] = st["mode"]
        rnd["state_after"] = {k: st[k] for k in ("mode", "fault_code", "fault_text",
                                                 "max_latency_ns")}
        if not expect_fault and rnd["mode_after"] == "fault":
            self.violation(rnd, f"a fault under '{'+'.join(kinds)}', which should be tolerated")
        if rnd["mode_after"] == "fault" or rnd["mode_after"] == "disabled":
            rnd["recovery_attempts"], rnd["recovery_s"] = self.recover(goal)
        else:
            c.cell("move", *goal, "--speed", 0.25, "--wait", timeout=60)
            c.settle()
        rnd["t_end_ns"] = time.monotonic_ns()
        self.recorders_alive()

    def flood_done(self, inj):
        """Until the last of the flood's accepted moves (`inj`) ended, by its event: queued
        behind each other, they all did then. Not 'tau-cell wait holding': a state sample
        published before the loop took the flood's moves shows holding too, and it returned on
        one (stop 39's CI and 1 of 2 idle runs here, round 12: the flood's 13 queued moves
        still to run, the cell's next move rejected)."""
        client, seq = inj["move_flood"]["client_id"], inj["move_flood"]["last_accepted_seq"]
        self.events_recorder_has(
            lambda e: e.get("kind") in ("move_done", "move_cancelled") and
            e.get("client_id") == client and e.get("seq") == seq,
            f"the end of the flood's last accepted move (seq {seq})")

    def kill_mid_move(self, rnd, name, what):
        """SIGKILL of process `name` once the robot moves (at a seeded point of the path)."""
        c = self.c
        c.wait_moving()
        time.sleep(self.rng.uniform(0.0, 0.3))  # the schedule
        p = c.procs.pop(name)
        t = time.monotonic_ns()
        p.kill()
        p.wait()
        c.mark("inject", command=f"SIGKILL {what}")
        rnd["injections"].append({"kind": rnd["kinds"][0], "node": None, "t_ns": t})
        return t

    def cell_killed(self, rnd, goal):
        c = self.c
        # A move long enough to outlast the link timeout (0.02 m/s).
        c.cell("move", *goal, "--speed", 0.02, "--wait", expect=ANSWERED, background=True,
               timeout=300)
        t = self.kill_mid_move(rnd, "cell", "tau-cell (the cell controller)")
        c.commands.append({"command": "(the cell killed during its move)", "exit": None,
                           "answered": True, "killed": True, "expected": [], "t_ns": t,
                           "output": ""})
        rnd["bound_ms"] = self.bounds_ms["link"]
        # The robot stops on the link timeout and holds.
        c.cell("wait", "stopping", timeout=(self.bounds_ms["link"] + self.slack_ms) / 1000 + 5,
               shell="aside", expect=(EXIT_OK, EXIT_TIMEOUT))
        rc = c.cell("wait", "holding", timeout=60, shell="aside", expect=(EXIT_OK, EXIT_TIMEOUT))
        rnd["mode_after"] = self.mode()
        if rc != EXIT_OK:
            self.violation(rnd, f"the robot did not hold after the cell was killed "
                                f"(mode {rnd['mode_after']})")
        c.open_shell("cell")
        c.cell("state", timeout=90)
        if rnd["mode_after"] != "holding":
            rnd["recovery_attempts"], rnd["recovery_s"] = self.recover(goal)
        else:
            c.cell("move", *goal, "--speed", 0.25, "--wait", timeout=60)
            c.settle()
        rnd["t_end_ns"] = time.monotonic_ns()

    def controller_killed(self, rnd, goal):
        c = self.c
        # What the controller published before it is killed must have reached the recorder:
        # up to the end of the move that ended the last round.
        done = self.last_move_seq()
        if done is not None:
            self.events_recorder_has(lambda e: e.get("kind") == "move_done" and
                                     e.get("seq") == done, f"the move_done of seq {done}")
        bg = c.cell("move", *goal, "--speed", 0.1, "--wait", expect=ANSWERED | {EXIT_TIMEOUT},
                    background=True, timeout=30)
        t = self.kill_mid_move(rnd, "controller", "tau-controller")
        self.controllers += 1
        c.start("controller", self.controller_argv, f"controller-{self.controllers}.log")
        c.mark("restart", command="tau-controller started again")
        c.finish(bg)
        # The move was answered ('accepted') before the kill; its --wait then ends with the
        # killed controller's state stopping, or with the new one's fault: both are its end.
        move = c.commands[-1]
        if re.search(r"^move: (accepted|rejected)", move["output"], re.M):
            move["answered"] = True
        # The new controller is up when it publishes again.
        deadline = time.monotonic() + 120
        while True:
            c.cell("state", "--json", timeout=30, shell="aside", expect=(EXIT_OK, EXIT_TIMEOUT))
            last = c.commands[-1]["output"].splitlines()
            if last and last[-1].startswith("{") and \
                    json.loads(last[-1])["stamp_ns"] > t:
                break
            if time.monotonic() > deadline:
                raise StepFailed("the restarted controller publishes no state after 120 s")
        rnd["mode_after"] = self.mode()
        rnd["recovery_attempts"], rnd["recovery_s"] = self.recover(goal)
        # Before the next rounds: the recovery's events at least (enabling, holding).
        self.events_recorder_has(lambda e: int(e.get("stamp_ns", 0)) > t,
                                 "an event of the restarted controller")
        rnd["t_end_ns"] = time.monotonic_ns()

    def events_recorder_has(self, wanted, what, timeout=300):
        """Waits until the event recorder has written an event for which `wanted(event)` holds.
        Niced in a guest a busy host starves, it lags: it found a restarted controller 100 s
        after the cell's shells did (UML beside two spinning cores), and events it had not yet
        received when the controller was killed died with it. A reliable topic delivers in
        order, so once it has `wanted`, it has every event before."""
        deadline = time.monotonic() + timeout
        while True:
            events = self.c.recorded_events()
            if any(wanted(e) for e in events if isinstance(e, dict)):
                break
            self.recorders_alive()
            if time.monotonic() > deadline:
                raise StepFailed(f"the event recorder has not written {what} after {timeout} s")
            time.sleep(0.1)  # polling period of the condition
        self.c.mark("recorders", command=f"the event recorder has {what}")

    def last_move_seq(self):
        """The seq of the last move that reached its goal (tau-cell move --wait, exit 0)."""
        for x in reversed(self.c.commands):
            m = program.REPLY_SEQ.search(x["output"])
            if x["command"].startswith("tau-cell move ") and x["exit"] == EXIT_OK and m:
                return int(m.group(1))
        return None

    def violation(self, rnd, text):
        where = f"round {rnd['round']}: " if rnd else ""
        log(f"  VIOLATION: {where}{text}")
        self.violations.append(where + text)

    # ---- the schedule -----------------------------------------------------------------------
    def run(self):
        args, rng = self.args, self.rng
        self.setup()
        t_end = time.monotonic() + 60 * args.minutes
        if args.soak:
            return self.soak(t_end)
        first = list(KINDS)
        rng.shuffle(first)
        log(f"first pass: every fault kind alone ({len(first)}), then overlapping ones until "
            f"{args.minutes:g} min (at least {args.overlaps})")
        for kind in first:
            self.round([kind])
        overlapping = 0
        pool = [k for k in KINDS if k not in ALONE_ONLY]
        while overlapping < args.overlaps or time.monotonic() < t_end:
            if rng.random() < 0.6 or overlapping < args.overlaps:
                kinds = rng.sample(pool, 2)
                overlapping += 1
            else:
                kinds = [rng.choice(list(KINDS))]
            self.round(kinds)

    def soak(self, t_end):
        c = self.c
        log(f"soak: the pick-and-place cycle without faults for {self.args.minutes:g} min")
        cycles = 0
        while time.monotonic() < t_end:
            for speed in (0.25, 0.5):
                for goal in self.stations:
                    c.cell("move", *goal, "--speed", speed, "--wait", timeout=60)
                c.settle()
            cycles += 1
            if cycles % 5 == 0:
                log(f"  {cycles} cycles, {(t_end - time.monotonic()) / 60:.1f} min to go")
        self.soak_cycles = cycles

    def recorders_alive(self):
        """The recorders must see the whole run: one that ended early is a campaign error."""
        for name in ("record", "events", "capture", "drives"):
            p = self.c.procs.get(name)
            if p is not None and p.poll() is not None:
                raise StepFailed(f"{name} ended during the campaign (exit {p.returncode}; "
                                 f"guest-dmesg.log may say why)")

    def stop_all(self):
        c = self.c
        self.recorders_alive()
        self.memory.stopped.set()
        c.cell("disable", "--wait", timeout=60)
        for name in ("cell", "aside"):
            p = c.procs.pop(name)
            p.stdin.close()
            p.wait(timeout=30)
        c.events_until_disabled()
        c.stop("record", signal.SIGINT)
        c.stop("events", signal.SIGINT)
        rc = c.stop("controller")
        if rc != 0:
            self.violation(None, f"tau-controller exited {rc} after SIGTERM")
        c.stop("drives")
        c.stop("capture", signal.SIGINT)
        c.mark("stopped")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", required=True)
    ap.add_argument("--config", required=True)
    ap.add_argument("--nominal-geometry", required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--minutes", type=float, required=True)
    ap.add_argument("--overlaps", type=int, default=3)
    ap.add_argument("--soak", action="store_true")
    ap.add_argument("--slack-ms", type=float, default=None,
                    help="allowance over each detection bound (default: 20 ms on a host "
                         "namespace, 1000 ms in an emulated guest)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    if args.slack_ms is None:
        args.slack_ms = 20.0 if os.environ.get("TAU_VCAN_BACKEND", "host") == "host" else 1000.0
    os.makedirs(args.out, exist_ok=True)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    signal.signal(signal.SIGHUP, lambda *_: sys.exit(129))
    c = Cell(args)
    c.total_steps = 0
    camp = Campaign(c, args)
    status = 0
    try:
        camp.run()
        camp.stop_all()
    except StepFailed as e:
        log(f"FAILED: {e}")
        status = 2
    except KeyboardInterrupt:
        log("interrupted")
        status = 130
    finally:
        c.close()
        camp.memory.stopped.set()
        with open(os.path.join(args.out, "guest-dmesg.log"), "w") as f:
            subprocess.run(["dmesg"], stdout=f, stderr=subprocess.STDOUT)
        os.makedirs(args.out, exist_ok=True)
        with open(os.path.join(args.out, "campaign-run.json"), "w") as f:
            json.dump({"seed": args.seed, "soak": args.soak, "minutes": args.minutes,
                       "rounds": camp.rounds, "violations": camp.violations,
                       "commands": c.commands, "timeline": c.timeline,
                       "memory": camp.memory.samples, "bounds_ms": getattr(camp, "bounds_ms", {}),
                       "slack_ms": args.slack_ms, "rate_hz": getattr(camp, "rate", None),
                       "nodes": getattr(camp, "nodes", []),
                       "counts_per_rad": camp.eff["drives"]["counts_per_rad"]
                       if hasattr(camp, "eff") else None,
                       "zero_offset_counts": camp.eff["drives"]["zero_offset_counts"]
                       if hasattr(camp, "eff") else None,
                       "max_joint_speed_rad_s": camp.eff["motion"]["max_joint_speed_rad_s"]
                       if hasattr(camp, "eff") else None,
                       "theta_limits_deg": getattr(camp, "theta_limits", None),
                       "relative_limits_deg": getattr(camp, "relative_limits", None),
                       "soak_cycles": getattr(camp, "soak_cycles", None),
                       "tpdo_timeout_cycles": camp.eff["can"]["tpdo_timeout_cycles"]
                       if hasattr(camp, "eff") else None,
                       "clock_offset_ns": getattr(camp, "clock_offset_ns", None),
                       "backend": os.environ.get("TAU_VCAN_BACKEND", "unknown"),
                       "wall_s": time.monotonic() - c.t_start}, f, indent=1)
        import shutil
        for name in os.listdir(c.work):
            if not name.endswith(".sock"):
                shutil.copy(os.path.join(c.work, name), args.out)
        shutil.rmtree(c.work, ignore_errors=True)
    return status


if __name__ == "__main__":
    sys.exit(main())
