#!/usr/bin/env python3
"""The cell program of tools/run-cell, run inside the vcan environment (tools/vcan-run).

Starts three fake CiA 402 drives and tau-controller on vcan0, then acts as the cell controller
over DDS (tau-cell): enable, a pick-and-place cycle at several speeds, a streamed figure eight,
a drive fault injected mid-move and its recovery, refused unsafe commands, a stop during a move,
home and disable. Everything the report needs lands in --out: the fake drives' target log (with
their actual positions), the recorded state and diagnostics, the events, the controller's log,
the commands with their answers and the program's timeline (CLOCK_MONOTONIC, the clock of the
controller's stamps).

Not a user entry point: tools/run-cell calls it. Exits non-zero on the first step that fails,
after stopping every process it started.
"""
import argparse
import csv
import json
import math
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import tomllib

EXIT_OK, EXIT_REJECTED, EXIT_TIMEOUT, EXIT_FAULT = 0, 3, 4, 5
ANSWERED = {EXIT_OK, EXIT_REJECTED, EXIT_FAULT}  # tau-cell got a reply (and, with --wait, an end)
REPLY_SEQ = re.compile(r"\bseq (\d+)")  # in a reply tau-cell prints: "move: accepted (seq N, ..."


class StepFailed(Exception):
    pass


PREFIX = "run-cell"  # the tool whose lines these are (tools/cell/campaign.py sets its own)


def log(msg):
    print(f"{PREFIX}: {msg}", flush=True)


class Cell:
    def __init__(self, args):
        self.args = args
        self.build = args.build
        self.work = tempfile.mkdtemp(prefix="tau-cell.", dir="/run" if os.path.isdir("/run") else None)
        self.procs = {}  # name -> Popen, stopped in reverse order by close()
        self.timeline = []  # {"t_ns", "what", ...}
        self.commands = []  # one per tau-cell command: argv, exit, answered, output
        self.step_no = 0
        self.cpu = {}  # name -> CPU seconds used, read just before it was stopped
        self.t_start = time.monotonic()

    # ---- files and processes ------------------------------------------------------------
    def path(self, name):
        return os.path.join(self.work, name)

    def exe(self, name):
        sub = {"tau-controller": "controller/service"}.get(name, f"tools/{name}")
        return os.path.join(self.build, sub, name)

    def start(self, name, argv, log_name, prio=None):
        if prio is not None:
            argv = ["chrt", "-f", str(prio)] + argv
        out = open(self.path(log_name), "w")
        self.procs[name] = subprocess.Popen(argv, stdout=out, stderr=subprocess.STDOUT,
                                            stdin=subprocess.DEVNULL)
        out.close()

    def cpu_seconds(self, p):
        """User + system CPU time of a child so far (the process and its threads) [s]."""
        try:
            with open(f"/proc/{p.pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, IndexError, ValueError):
            return None

    def recorded_events(self):
        """The events the event recorder has written so far (a last line cut short left out)."""
        events = []
        try:
            with open(self.path("events.jsonl"), errors="replace") as f:
                for line in f:
                    if line.startswith("{"):
                        try:
                            events.append(json.loads(line))
                        except ValueError:
                            pass  # the line being written
        except OSError:
            pass
        return events

    def events_until_disabled(self, timeout=300):
        """After `disable --wait`: waits until the event recorder wrote the controller's last
        event, its mode event 'disabled' (a reliable topic delivers in order, so every event
        before it is in too). The recorder is niced: beside a busy host its DDS delivery lags,
        and stopping it at once lost the last faults' events; beside clang-tidy on both cores
        (UML) it still lacked the last round's events after 20 s, and the checker then read
        the lost fault as one not detected. An error after `timeout` s or when the recorder
        ended, not a silent short record."""
        deadline = time.monotonic() + timeout
        while True:
            events = self.recorded_events()
            modes = [e for e in events if e.get("kind") == "mode"]
            if modes and modes[-1].get("mode") == "disabled":  # (a recording's event may follow)
                return
            rec = self.procs.get("events")
            if rec is not None and rec.poll() is not None:
                raise StepFailed(f"the event recorder ended (exit {rec.returncode}) before the "
                                 f"final 'disabled' event")
            if time.monotonic() > deadline:
                last = events[-1] if events else None
                raise StepFailed(f"the event recorder has not written the final 'disabled' "
                                 f"event after {timeout} s (its last: {last})")
            time.sleep(0.2)  # polling period of the condition

    def stop(self, name, sig=signal.SIGTERM, timeout=30):
        p = self.procs.pop(name, None)
        if p is None:
            return None
        self.cpu[name] = self.cpu_seconds(p)
        if p.poll() is None:
            p.send_signal(sig)
        try:
            return p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            raise StepFailed(f"{name} did not end within {timeout} s of signal {sig}: killed")

    def close(self):
        """After a failure: the recorders end as on Ctrl-C (their files complete), the shells
        at the end of their input, the controller and the drives on SIGTERM (a controlled
        stop); whatever is still there after 15 s is killed."""
        gentle = {"record": signal.SIGINT, "events": signal.SIGINT}
        for name in reversed(list(self.procs)):
            p = self.procs[name]
            if p.poll() is not None:
                continue
            if p.stdin is not None:
                p.stdin.close()
            else:
                p.send_signal(gentle.get(name, signal.SIGTERM))
        deadline = time.monotonic() + 15
        for name in reversed(list(self.procs)):
            p = self.procs.pop(name)
            try:
                p.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

    def start_recorders(self):
        """The state (with diagnostics) and event recorders; returns once the state recorder
        writes. They run until they are stopped (SIGINT), however long they take to find the
        controller; they only watch, so they yield the CPU to the cell and the controller
        (nice)."""
        self.start("record", ["nice", "-n", "10", self.exe("tau-cell"), "--timeout", "3600",
                              "record", self.path("state.csv"), "--diagnostics",
                              self.path("diagnostics.csv")], "record.log")
        self.start("events", ["nice", "-n", "10", self.exe("tau-cell"), "--timeout", "3600",
                              "events", "--json"], "events.jsonl")

        def recorded_rows():
            try:
                with open(self.path("state.csv")) as f:
                    return sum(1 for _ in f) - 1
            except OSError:
                return 0
        deadline = time.monotonic() + 120
        while recorded_rows() < 1:  # the recorder has found the controller and writes
            if time.monotonic() > deadline:
                raise StepFailed("the state recorder has no sample after 120 s (see record.log)")
            time.sleep(0.05)  # polling period of the condition
        self.mark("started")

    def mark(self, what, **extra):
        self.timeline.append({"t_ns": time.monotonic_ns(), "what": what, **extra})

    # ---- the cell controller --------------------------------------------------------------
    # Two long-lived `tau-cell shell` sessions (a DDS participant each, found once: starting
    # one per command costs seconds in an emulated guest): "cell" sends the program's commands,
    # "aside" waits and stops while a move of "cell" runs.
    def open_shells(self):
        for name in ("cell", "aside"):
            self.open_shell(name)

    def open_shell(self, name):
        self.procs[name] = subprocess.Popen([self.exe("tau-cell"), "--timeout", "90", "shell"],
                                            stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                            stderr=subprocess.STDOUT, text=True, bufsize=1)

    def cell(self, *argv, expect=(EXIT_OK,), timeout=60, background=False, shell="cell"):
        words = [str(a) for a in argv]
        shown = "tau-cell " + " ".join(words)
        p = self.procs[shell]
        log(f"  $ {shown}{' &' if background else ''}")
        t0 = time.monotonic_ns()
        try:
            p.stdin.write(" ".join(words + ["--timeout", str(timeout)]) + "\n")
            p.stdin.flush()
        except BrokenPipeError:
            raise StepFailed(f"tau-cell shell '{shell}' has ended (exit {p.wait()})")
        handle = (shell, shown, expect, t0)
        return handle if background else self.finish(handle)

    def finish(self, handle):
        shell, shown, expect, t0 = handle
        p = self.procs[shell]
        out = []
        for line in p.stdout:  # every command ends with '= STATUS' (or the shell ends)
            line = line.rstrip("\n")
            m = re.fullmatch(r"= (\d+)", line)
            if m:
                return self._done(shown, int(m.group(1)), "\n".join(out), expect, t0)
            out.append(line)
            if not line.startswith(" ") and not line.startswith("cycle "):
                log(f"    {line}")  # the answers, not the state tables of --wait
        raise StepFailed(f"tau-cell shell '{shell}' ended during '{shown}' (exit {p.wait()})")

    def _done(self, shown, rc, out, expect, t0):
        self.commands.append({"command": shown, "exit": rc, "answered": rc in ANSWERED,
                              "expected": list(expect), "t_ns": t0, "output": out.strip()})
        if rc not in expect:
            raise StepFailed(f"'{shown}' exited {rc}, expected {' or '.join(map(str, expect))}")
        return rc

    def control(self, command):
        """One datagram to the fake drives' control socket: (time sent, reply)."""
        s = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
        me = self.path("control-client.sock")
        if os.path.exists(me):
            os.unlink(me)
        s.bind(me)
        s.settimeout(10)
        t = time.monotonic_ns()
        try:
            s.sendto(command.encode(), self.path("drives.sock"))
            reply = s.recv(65536).decode().strip()
        except OSError as e:
            raise StepFailed(f"the fake drives' control socket: '{command}': {e}")
        finally:
            s.close()
        return t, reply

    def inject(self, command):
        """A fault injection; the drives must answer 'ok ...'."""
        t, reply = self.control(command)
        log(f"  fake drives <- '{command}': {reply}")
        if not reply.startswith("ok"):
            raise StepFailed(f"fault injection '{command}' refused: {reply}")
        self.mark("inject", command=command)
        self.timeline[-1]["t_ns"] = t  # when it was sent
        return t

    def wait_moving(self, shell="aside", timeout=60):
        """Waits until the controller runs a move this program has not seen run before: the
        state says moving and its active_seq is none of the seqs the replies so far named.
        (`tau-cell wait moving` alone returned once on a sample of the move before, when a
        busy host had the shell's reader lag: the cell was then killed before its new move
        had reached the controller.) Call it after sending a move in the background."""
        known = {int(m) for x in self.commands for m in REPLY_SEQ.findall(x["output"])}
        deadline = time.monotonic() + timeout
        while True:
            self.cell("wait", "moving", timeout=timeout, shell=shell)
            self.cell("state", "--json", timeout=timeout, shell=shell)
            last = [ln for ln in self.commands[-1]["output"].splitlines() if ln.startswith("{")]
            st = json.loads(last[-1]) if last else {}
            if st.get("mode") == "moving" and st.get("active_seq", 0) not in known | {0}:
                return st
            if time.monotonic() > deadline:
                raise StepFailed(f"no new move runs after {timeout} s (mode {st.get('mode')}, "
                                 f"active seq {st.get('active_seq')})")
            time.sleep(0.05)  # polling period of the condition

    def settle(self, stall=30):
        """Waits until every drive stands on its target (position actual = latched target,
        velocity 0): the robot has arrived, not only its path. Marks the moment: the report
        measures the real TCP there. Lasts while the drives come closer to their targets (a
        slow guest only takes longer) and fails after `stall` seconds without that, naming
        the drives that stopped short."""
        best = None
        since = time.monotonic()
        while True:
            _, reply = self.control("status")
            drives = [dict([("node", line.split()[1])] +
                           [kv.split("=", 1) for kv in line.split() if "=" in kv])
                      for line in reply.splitlines() if line.startswith("node ")]
            if drives and all(d.get("pos") == d.get("target") and d.get("vel") == "0"
                              for d in drives):
                self.mark("settled")
                return
            try:
                left = sum(abs(int(d["pos"]) - int(d["target"])) for d in drives)
            except (KeyError, ValueError):
                left = None
            if left is not None and (best is None or left < best):
                best, since = left, time.monotonic()
            if time.monotonic() - since > stall:
                short = [f"node {d.get('node', '?')}: pos {d.get('pos')} target {d.get('target')} "
                         f"vel {d.get('vel')}" for d in drives
                         if d.get("pos") != d.get("target") or d.get("vel") != "0"]
                raise StepFailed(f"the drives stopped settling on their targets: no count closer "
                                 f"for {stall} s ({'; '.join(short) or reply})")
            time.sleep(0.02)  # polling period of the condition

    def step(self, text):
        self.step_no += 1
        log(f"[cell {self.step_no}/{self.total_steps}] {text}")
        self.mark("step", text=text)


def workspace_poses(geometry_file):
    """Pick, place and home from the geometry's workspace box and its home (theta = 0)."""
    with open(geometry_file, "rb") as f:
        g = tomllib.load(f)
    ws = g["workspace"]
    r0, r1 = ws["radius_m"]
    z0, z1 = ws["z_m"]
    a0, a1 = (math.radians(v) for v in ws["azimuth_deg"])
    return {"r": (r0, r1), "z": (z0, z1), "azimuth": (a0, a1)}


def cyl(r, az, z):
    return (round(r * math.cos(az), 6), round(r * math.sin(az), 6), round(z, 6))


def figure_eight(home, size, period, rate, path):
    """A figure eight (lemniscate of Gerono) about `home` in the horizontal plane, played once
    in `period` seconds at `rate` points a second, starting and ending at rest (the phase
    follows a smooth ramp), written as a tau-cell stream file."""
    n = int(round(period * rate))
    with open(path, "w") as f:
        f.write("t,x,y,z\n")
        for i in range(n + 1):
            t = i / rate
            s = t / period
            phase = 2 * math.pi * (s - math.sin(2 * math.pi * s) / (2 * math.pi))
            x = home[0] + size * 0.5 * math.sin(2 * phase)
            y = home[1] + size * math.sin(phase)
            f.write(f"{t:.4f},{x:.7f},{y:.7f},{home[2]:.7f}\n")
    return n + 1


def loop_realtime():
    """Whether the controller's loop gets its configured SCHED_FIFO priority. The fake drives
    stand in for hardware and run SCHED_FIFO 30 everywhere. In an emulated guest (UML, QEMU)
    one CPU runs the drives, the controller and the cell controller, which are separate
    machines in a real cell, and a system call costs so much that the drives and the loop take
    most of it: a real-time loop there starves the DDS side (the controller's and the cell's)
    whenever the host is busy, and the guest is not real time anyway. So there the loop runs
    SCHED_OTHER: a late cycle is an overrun, and the motion makes up at most
    [loop] max_catch_up_periods of it (README "Time base"). On a host network namespace the
    loop runs as configured."""
    backend = os.environ.get("TAU_VCAN_BACKEND", "host")
    if backend == "host":
        return True
    log(f"{backend} guest: one CPU for the drives, the controller and the cell: the loop runs "
        "SCHED_OTHER (tau-controller --rt-priority 0), the drives SCHED_FIFO 30")
    return False


def json_lines(output):
    """The JSON objects tau-cell printed (--json), one a line; its other lines are skipped."""
    objects = []
    for line in output.splitlines():
        try:
            value = json.loads(line)
        except ValueError:
            continue
        if isinstance(value, dict):
            objects.append(value)
    return objects


def stream_figure_eight(c, stream, delay_s, spacing_s, attempts=3):
    """Streams the figure eight. A point the controller gets later than the stream delay after
    its time starves the stream (or, when the late points then come at once, overflows its
    buffer); the controller brakes and holds, as it must. In an emulated guest the host can
    stall the guest for longer than that (seen in CI: a point sent 1.03 s late, delay 1 s).
    tau-cell measures how late it sent its points: a stream that ended so while this cell was
    late by the delay less one point spacing or more is the guest's stall, not the
    controller's, and it is streamed again, at most `attempts` times in all. A stream that
    ends early with its points sent in time fails the step (the controller's or the DDS
    path's fault), and on a host namespace nothing is streamed again."""
    emulated = os.environ.get("TAU_VCAN_BACKEND", "host") != "host"
    for attempt in range(1, attempts + 1):
        rc = c.cell("stream", stream, "--from-here", "--json", timeout=60,
                    expect=(EXIT_OK, EXIT_REJECTED) if emulated else (EXIT_OK,))
        if rc == EXIT_OK:
            return
        answers = json_lines(c.commands[-1]["output"])
        late_s = next((a["latest_s"] for a in answers if "latest_s" in a), 0.0)
        ended = [a["text"] for a in answers if a.get("kind") == "stream_ended"]
        # Late by the delay, the stream starves (the loop runs before the late points come)
        # or overflows (they come at once, on top of the delay's worth buffered).
        doomed = any("stream starved" in t or "more setpoints than it buffers" in t for t in ended)
        cell_late = doomed and late_s >= delay_s - spacing_s
        if not cell_late or attempt == attempts:
            raise StepFailed(f"the stream ended early (attempt {attempt} of {attempts}); this "
                             f"cell sent its latest point {late_s:.3f} s after its time, the "
                             f"stream delay is {delay_s:g} s")
        log(f"  the guest held this cell {late_s:.3f} s behind its points (stream delay "
            f"{delay_s:g} s): the stream ended and the robot braked and holds, as it must; "
            f"streaming again ({attempt + 1} of {attempts})")
        c.mark("stream-starved-by-guest", late_s=late_s)
        c.settle()


def run(args):
    c = Cell(args)
    try:
        return program(c, args)
    finally:
        c.close()
        if args.out:
            os.makedirs(args.out, exist_ok=True)
            with open(os.path.join(c.work, "timeline.json"), "w") as f:
                json.dump({"timeline": c.timeline, "commands": c.commands,
                           "backend": os.environ.get("TAU_VCAN_BACKEND", "unknown"),
                           "guest_cpus": os.cpu_count(), "cpu_s": c.cpu,
                           "wall_s": time.monotonic() - c.t_start}, f, indent=1)
            for name in os.listdir(c.work):
                if not name.endswith(".sock"):
                    shutil.copy(os.path.join(c.work, name), args.out)
        shutil.rmtree(c.work, ignore_errors=True)


def program(c, args):
    cfg = c.path("controller.toml")
    with open(args.config) as src, open(cfg, "w") as dst:
        dst.write(src.read())
    with open(cfg, "rb") as f:
        interface = tomllib.load(f)["can"]["interface"]
    eff = subprocess.run([c.exe("tau-controller"), "-c", cfg, "--print-config"], check=True,
                         stdout=subprocess.PIPE, text=True).stdout
    eff = tomllib.loads(eff)
    nodes = eff["drives"]["nodes"]
    stream_delay_s = eff["motion"]["stream_delay_s"]
    geometry = args.nominal_geometry
    ws = workspace_poses(geometry)
    home = tuple(round(v, 7) for v in json.loads(subprocess.run(
        [c.exe("tau-kin"), "fk", "0", "0", "0", "--geometry", geometry, "--json"], check=True,
        stdout=subprocess.PIPE, text=True).stdout)["tcp"])
    (r0, r1), (z0, z1), (a0, a1) = ws["r"], ws["z"], ws["azimuth"]
    # The pick-and-place cycle inside the workspace box: two stations either side of home.
    r_mid, dz = (r0 + r1) / 2, z1 - z0
    above_pick = cyl(r0 + 0.25 * (r1 - r0), a0 * 0.15, z0 + 0.75 * dz)
    pick = cyl(r0 + 0.25 * (r1 - r0), a0 * 0.15, z0 + 0.2 * dz)
    above_place = cyl(r0 + 0.75 * (r1 - r0), a1 * 0.15, z0 + 0.75 * dz)
    place = cyl(r0 + 0.75 * (r1 - r0), a1 * 0.15, z0 + 0.3 * dz)
    outside = cyl(r1 + 0.3, 0.0, 0.0)  # beyond the workspace radius
    # A goal on the far side: the straight line from home would leave the workspace toward
    # the column.
    far_side = cyl(r_mid, math.pi * 0.75 if a1 > math.pi * 0.75 else a1, 0.0)
    c.total_steps = 10
    log(f"home {home} m; workspace radius {r0}..{r1} m, z {z0}..{z1} m, azimuth "
        f"{math.degrees(a0):.0f}..{math.degrees(a1):.0f} deg (from {os.path.basename(geometry)})")

    c.step(f"three fake CiA 402 drives on {interface} (nodes {nodes}), tau-controller at "
           f"{args.rate_hz:g} Hz")
    node_list = ",".join(str(n) for n in nodes)
    rt = loop_realtime()
    c.start("drives", [c.exe("tau-fake-drive"), "-i", interface, "-n", node_list,
                       "--control", c.path("drives.sock"), "--target-log", c.path("targets.csv"),
                       "--max-velocity", "40000000", "--max-accel", "400000000"],
            "drives.log", prio=30)
    summary = os.path.join(os.path.abspath(args.out), "controller-summary.json")
    c.start("controller", [c.exe("tau-controller"), "-c", cfg, "--summary", summary] +
            ([] if rt else ["--rt-priority", "0"]), "controller.log")
    c.open_shells()
    c.cell("state", timeout=90)  # the controller is up and publishing
    c.cell("state", timeout=90, shell="aside")
    c.start_recorders()

    c.step("enable the drives; the robot holds where it stands")
    c.cell("enable", "--wait")
    c.cell("move", *home, "--speed", 0.1, "--wait")

    speeds = [0.1, 0.25, 0.5] if not args.short else [0.25]
    c.step(f"pick-and-place cycle, straight lines at {', '.join(f'{v:g}' for v in speeds)} m/s")
    for v in speeds:
        for p in (above_pick, pick, above_pick, above_place, place, above_place, home):
            c.cell("move", *p, "--speed", v, "--wait")
            c.settle()

    points_per_s = 50
    c.step(f"a figure eight streamed at the cell's own rate ({points_per_s} points/s)")
    stream = c.path("figure-eight.csv")
    n = figure_eight(home, 0.05, 10.0, points_per_s, stream)
    log(f"  {n} points, 0.05 m wide, 10 s, about home")
    stream_figure_eight(c, stream, stream_delay_s, 1.0 / points_per_s)
    c.settle()

    c.step("a drive fault injected mid-move (node 2, EMCY 0x2310 over-current), then recovery")
    bg = c.cell("move", *place, "--speed", 0.1, "--wait", expect=(EXIT_FAULT,), background=True)
    c.wait_moving()
    c.inject(f"fault {nodes[1]} 0x2310")
    c.finish(bg)
    c.cell("wait", "fault")
    c.mark("fault-seen")
    c.inject(f"clear {nodes[1]}")
    c.cell("reset", "--wait")
    c.cell("enable", "--wait")
    c.mark("recovered")
    c.cell("move", *place, "--speed", 0.25, "--wait")
    c.cell("move", *home, "--speed", 0.25, "--wait")
    c.settle()

    c.step("a silent drive (node 3 stops answering SYNC): lost feedback, then recovery "
           "with one FAULT_RESET")
    bg = c.cell("move", *above_pick, "--speed", 0.1, "--wait", expect=(EXIT_FAULT,),
                background=True)
    c.wait_moving()
    c.inject(f"silence {nodes[2]}")
    c.finish(bg)
    c.inject(f"clear {nodes[2]}")
    c.cell("reset", "--wait")
    c.cell("enable", "--wait")
    c.mark("recovered")
    c.cell("move", *home, "--speed", 0.25, "--wait")
    c.settle()

    c.step("unsafe commands are refused with the reason (tau-cell exit 3): outside the "
           "workspace, a straight path toward the column, too fast")
    # --json: the report takes each reason from the reply's data (report.py rejection()).
    c.cell("move", *outside, "--json", expect=(EXIT_REJECTED,))
    c.cell("move", *far_side, "--json", expect=(EXIT_REJECTED,))
    c.cell("move", *home, "--speed", 5.0, "--json", expect=(EXIT_REJECTED,))

    c.step("stop during a move: a controlled stop on the path")
    bg = c.cell("move", *above_place, "--speed", 0.05, "--wait", expect=(EXIT_REJECTED,),
                background=True)
    c.wait_moving()
    c.cell("stop", "--wait", shell="aside")
    c.finish(bg)
    c.cell("move", *home, "--speed", 0.25, "--wait")
    c.settle()

    c.step("disable; the controller and the drives stop")
    c.cell("disable", "--wait")
    for name in ("cell", "aside"):
        p = c.procs.pop(name)
        c.cpu[name] = c.cpu_seconds(p)
        p.stdin.close()  # end of input: the shell ends
        try:
            rc = p.wait(timeout=30)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            raise StepFailed(f"tau-cell shell '{name}' did not end at the end of its input")
        if rc != 0:
            raise StepFailed(f"tau-cell shell '{name}' exited {rc}")
    c.events_until_disabled()
    c.stop("record", signal.SIGINT)
    c.stop("events", signal.SIGINT)
    rc = c.stop("controller")
    if rc != 0:
        raise StepFailed(f"tau-controller exited {rc} after SIGTERM (see controller.log)")
    c.stop("drives")
    c.mark("stopped")

    c.step("the cell ran as programmed")
    unanswered = [x["command"] for x in c.commands if not x["answered"]]
    if unanswered:
        raise StepFailed(f"commands without an answer: {unanswered}")
    log(f"  {len(c.commands)} tau-cell commands, every one answered")
    return 0


def starvation(diagnostics_csv, rate_hz):
    """When the controller's own diagnostics show that the machine starved the guest (a loop
    running at less than half its rate, or one cycle late by a second or more), the sentence
    that says so with the measured figures; otherwise None."""
    try:
        with open(diagnostics_csv) as f:
            rows = [r for r in csv.DictReader(f)]
    except OSError:
        return None
    if len(rows) < 2:
        return None
    rates, gaps = [], []
    for a, b in zip(rows, rows[1:]):
        dt = (int(b["stamp_ns"]) - int(a["stamp_ns"])) * 1e-9
        if dt > 0:
            rates.append((int(b["cycles"]) - int(a["cycles"])) / dt)
            gaps.append(dt)
    if not rates:
        return None
    late_s = max(int(r["latency_max_ns"]) for r in rows) * 1e-9
    longest_s = max(int(r["compute_max_ns"]) for r in rows) * 1e-9
    slowest = min(rates)
    mean = sum(rates) / len(rates)
    if slowest >= 0.5 * rate_hz and late_s < 1.0 and max(gaps) < 2.0:
        return None
    return (f"the machine did not give the guest the CPU it needs: the loop ran {mean:.0f} of its "
            f"{rate_hz:.0f} cycles a second on average and {slowest:.0f} in its slowest second, "
            f"woke up to {late_s:.3f} s late, one cycle took up to {longest_s:.3f} s, and the "
            f"diagnostics (1 a second) paused up to {max(gaps):.1f} s; supervision times "
            f"(heartbeats, SYNC counts) expire when the guest stops that long. Run it again with "
            f"less beside it (load average now {os.getloadavg()[0]:.1f})")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", required=True, help="build folder (build/dev)")
    ap.add_argument("--config", required=True, help="the controller's configuration")
    ap.add_argument("--nominal-geometry", required=True, help="the design's geometry TOML")
    ap.add_argument("--rate-hz", type=float, required=True)
    ap.add_argument("--out", required=True, help="where the raw files go")
    ap.add_argument("--short", action="store_true", help="pick and place at one speed only")
    args = ap.parse_args()
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    signal.signal(signal.SIGHUP, lambda *_: sys.exit(129))
    try:
        return run(args)
    except StepFailed as e:
        log(f"FAILED: {e}")
        why = starvation(os.path.join(args.out, "diagnostics.csv"), args.rate_hz)
        if why:
            log(why)
        return 1
    except KeyboardInterrupt:
        log("interrupted")
        return 130


if __name__ == "__main__":
    sys.exit(main())
