#!/usr/bin/env python3
"""Writes the binary seed inputs of the record-driven fuzz targets (master, fake_drive, command)
into tests/fuzz/corpus/<target>/. Each seed is a short scenario in the record format the
target's LLVMFuzzerTestOneInput reads (see the .cpp): it gets the fuzzer to the states that
matter (drives enabled and moving, a fault and its reset, a reboot, a segmented upload, a
move, a jog, a stream) instead of having to find them. Run it again after changing a record
format; the text seeds (config, geometry, measurements) and the table seed are plain files.
The table seed corpus/table/tau-ref-1-spacing-0.3 is the byte 0x01 (fix the checksum) followed by
`tau-calib table --out FILE --spacing 0.3 --threads 1` (the reference geometry, 17.8 kB).
"""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))


def u8(v): return struct.pack('<B', v & 0xFF)
def u16(v): return struct.pack('<H', v & 0xFFFF)
def i16(v): return struct.pack('<h', v)
def u32(v): return struct.pack('<I', v & 0xFFFFFFFF)
def u64(v): return struct.pack('<Q', v & 0xFFFFFFFFFFFFFFFF)


def write(target, name, data):
    d = os.path.join(HERE, 'corpus', target)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), 'wb') as f:
        f.write(data)


# ---- master (tests/fuzz/master_fuzz.cpp) -------------------------------------------------------
def m_frame(fn, node, data, flags=0):
    data = bytes(data)
    return u8(0) + u8(flags) + u8(fn) + u8(node) + u8(len(data)) + data.ljust(8, b'\0')


def m_raw(can_id, data, flags=1):
    data = bytes(data)
    return u8(0) + u8(flags) + u16(can_id) + u8(len(data)) + data.ljust(8, b'\0')


def m_error(bits, data):
    return u8(0) + u8(8 | 0) + u8(0) + u8(0) + u16(bits) + u8(8) + bytes(data).ljust(8, b'\0')


def m_tpdo1(node, status_pick, delta):  # status_pick < 192, even: position = actual + delta
    return u8(2) + u8(node - 1) + u8(status_pick & 0xFE) + i16(delta)


def m_cycles(n, deltas=None):
    if deltas is None:
        return u8(3) + u8(n - 1) + u8(0) + i16(0) * 3
    return u8(3) + u8(n - 1) + u8(2) + b''.join(i16(d) for d in deltas)


def m_request(drive, what):  # drive 3 = all; what 0 enable 1 disable 2 quick stop 3 fault reset
    return u8(4) + u8(drive) + u8(what)


def m_change(drive, knob, arg=None):
    return u8(5) + u8(drive) + u8(knob) + (u16(arg) if arg is not None else b'')


def m_time(ms):
    return u8(6) + u8(ms)


def master_seeds():
    write('master', 'move', m_cycles(8, [100, -200, 4000]) + m_cycles(8, [7000, -7000, 0]) + m_cycles(4))
    write('master', 'emcy_reset',
          m_frame(1, 2, [0x10, 0x23, 0x01, 0, 0, 0, 0, 0]) + m_cycles(4) + m_request(3, 3) + m_cycles(8)
          + m_request(3, 0) + m_cycles(8))
    write('master', 'reboot', m_frame(14, 1, [0x00]) + m_cycles(8) + m_cycles(8) + m_request(0, 3)
          + m_cycles(8) + m_cycles(8) + m_request(3, 0) + m_cycles(8))
    write('master', 'spoofed_tpdo',
          m_tpdo1(1, 8, 30000) + m_cycles(1) + m_tpdo1(2, 6, -5) + m_cycles(2) + m_tpdo1(3, 9, 0)
          + m_cycles(2) + m_raw(0x181, [0x37, 0x12, 0, 0]) + m_cycles(2))
    write('master', 'bus_off', m_error(0x0040, [0] * 8) + m_cycles(4) + m_error(0x0100, [0] * 8)
          + m_request(3, 3) + m_cycles(8))
    write('master', 'sdo_noise', m_frame(11, 3, [0x43, 0x00, 0x10, 0x00, 1, 2, 3, 4]) + m_frame(11, 3, [0x80, 0, 0, 0, 0, 0, 0, 0])
          + m_frame(11, 3, [0x00, 1, 2, 3, 4, 5, 6, 7]) + m_cycles(3))
    write('master', 'drive_fault', m_change(1, 1, 0x2310) + m_cycles(4) + m_request(3, 3) + m_cycles(8)
          + m_request(3, 0) + m_cycles(8))
    write('master', 'silence', m_change(0, 2) + m_cycles(6) + m_change(0, 2) + m_time(200) + m_cycles(2)
          + m_change(2, 4) + m_time(250) + m_cycles(3))
    write('master', 'heartbeat_states', m_frame(14, 2, [0x04]) + m_cycles(2) + m_frame(14, 2, [0x7F])
          + m_cycles(2) + m_frame(14, 2, [0x05]) + m_cycles(2) + m_frame(14, 3, [0x05, 0x00]) + m_cycles(2))
    write('master', 'tx_drops', m_change(0, 7) + m_cycles(5) + m_change(0, 7) + m_request(3, 3) + m_cycles(8))


# ---- fake drive (tests/fuzz/fake_drive_fuzz.cpp) ------------------------------------------------
F_INDICES = [0x1000, 0x1001, 0x1003, 0x1005, 0x1006, 0x1008, 0x1009, 0x100A, 0x1014, 0x1016,
             0x1017, 0x1018, 0x1019, 0x1029, 0x1400, 0x1600, 0x1800, 0x1801, 0x1A00, 0x1A01,
             0x603F, 0x6040, 0x6041, 0x605A, 0x6060, 0x6061, 0x6064, 0x6065, 0x6066, 0x606C,
             0x607A, 0x607D, 0x60C2, 0x60F4, 0x6502, 0x6007, 0x6077]
F_COMMANDS = [0x40, 0x2F, 0x2B, 0x27, 0x23, 0x22, 0x21, 0x20, 0x60, 0x70, 0x80, 0xA0, 0xC0]
F_CW = [0x0006, 0x0007, 0x000F, 0x0002, 0x0000, 0x0080, 0x001F, 0x010F]
F_NODES = [0, 3, 3, 1, 127]


def f_frame(fn, node_pick, data, flags=0):
    data = bytes(data)
    return u8(0) + u8(flags) + u8(fn) + u8(node_pick) + u8(len(data)) + data.ljust(8, b'\0')


def f_sdo(cs, index, sub, value):
    return (u8(2) + u8(F_COMMANDS.index(cs)) + u8(F_INDICES.index(index)) + u8(1) + u8(sub)
            + u32(value))


def f_sync(cw, delta=0):
    return u8(4) + u8(F_CW.index(cw)) + u8(0) + i16(delta) + u8(0)


def f_advance(ms):
    return u8(5) + u16(ms * 100)


def f_inject(kind, *args):
    return u8(6) + u8(kind) + b''.join(args)


NMT_START = f_frame(0, 0, [0x01, 0x03])


def fake_seeds():
    enable = (NMT_START + f_sdo(0x2F, 0x6060, 0, 8) + f_sync(0x0006) + f_sync(0x0007) + f_sync(0x000F)
              + f_sync(0x000F, 100) + f_sync(0x000F, 200))
    write('fake_drive', 'enable_move', enable + f_sync(0x000F, 2000) + f_advance(20))
    write('fake_drive', 'segmented_upload', f_sdo(0x40, 0x1008, 0, 0) + f_sdo(0x60, 0x1000, 0, 0)
          + f_sdo(0x70, 0x1000, 0, 0) + f_sdo(0x60, 0x1000, 0, 0) + f_sdo(0x70, 0x1000, 0, 0)
          + f_sdo(0x60, 0x1000, 0, 0) + f_sdo(0x80, 0x1008, 0, 0))
    write('fake_drive', 'heartbeat_consumer', f_sdo(0x23, 0x1016, 1, (127 << 16) | 100)
          + f_frame(14, 4, [0x05]) + f_advance(50) + f_frame(14, 4, [0x05]) + f_advance(300)
          + f_frame(14, 4, [0x05]) + f_advance(10))
    write('fake_drive', 'sync_timeout', f_sdo(0x23, 0x1006, 0, 1000) + enable + f_advance(30))
    write('fake_drive', 'fault_reset', enable + f_inject(0, u16(0x5530), u8(0)) + f_sync(0x000F)
          + f_sync(0x0000) + f_sync(0x0080) + f_sync(0x0006) + f_inject(7))
    write('fake_drive', 'pdo_mapping', f_sdo(0x2F, 0x1A00, 0, 0) + f_sdo(0x23, 0x1A00, 1, 0x60410010)
          + f_sdo(0x23, 0x1A00, 2, 0x60640020) + f_sdo(0x23, 0x1A00, 3, 0x60770010) + f_sdo(0x2F, 0x1A00, 0, 3)
          + f_sdo(0x2F, 0x1801, 2, 1) + f_sdo(0x40, 0x1A00, 3, 0) + enable)
    write('fake_drive', 'nmt', f_frame(0, 0, [0x80, 0x00]) + f_frame(0, 1, [0x02, 0x03])
          + f_sdo(0x40, 0x1000, 0, 0) + f_frame(0, 0, [0x81, 0x03]) + f_advance(5) + f_frame(0, 0, [0x82, 0x00])
          + f_advance(5))
    write('fake_drive', 'malformed', enable + f_inject(3) + f_sync(0x000F) + f_frame(1, 0, [1, 2, 3])
          + f_frame(4, 1, [0x0F, 0, 1, 2, 3, 4, 5]) + f_frame(12, 1, [0x22, 0x60, 0x60]))


# ---- command (tests/fuzz/command_fuzz.cpp) ------------------------------------------------------
def real(x, scale):  # selector 10: a value of scale * int16 / 32768
    return u8(10) + i16(max(-32768, min(32767, round(x / scale * 32768))))


ZERO = u8(3)


def c_command(client, kind, target=(0.0, 0.0, 0.0), speed=None, accel=None, timeout=0.0, fraction=0.0,
              ref_back=0, near_home=None):
    scale = 3.0 if kind == 5 else 0.3 if kind == 6 else 1.6
    b = u8(0) + u8(client - 1) + u8(1) + u8(kind)
    b += b''.join(real(t, scale) for t in target)
    if kind == 2:
        if near_home is None:
            b += u8(1)
        else:
            b += u8(0) + real(near_home[0], 0.1) + real(near_home[1], 0.1) + real(near_home[2], 0.1)
    b += (u8(0) if speed is None else u8(1) + real(speed, 5.0 if kind == 5 else 1.2))
    b += (u8(0) if accel is None else u8(1) + real(accel, 25.0 if kind == 5 else 6.0))
    b += real(timeout, 1.2) + real(fraction, 1.2)
    b += u8(1) + u8(ref_back)
    return b


def c_run(n):
    return u8(5) + u8(n - 1)


def c_setpoint(client, dt_ms, offset):
    return u8(4) + u8(client - 1) + u8(2 * dt_ms) + b''.join(real(o, 0.002) for o in offset)


def command_seeds():
    enable = c_command(1, 0) + c_run(30)
    write('command', 'move_to', enable + c_command(1, 2, near_home=(0.02, 0.01, -0.01)) + c_run(200)
          + c_command(1, 2, near_home=(-0.02, 0.0, 0.02), speed=0.1) + c_command(1, 3) + c_run(100))
    write('command', 'jog_override', enable + c_command(1, 6, target=(0.05, 0.0, 0.0), timeout=0.5)
          + c_run(100) + c_command(1, 9, fraction=0.5) + c_command(1, 3) + c_run(100))
    write('command', 'stream', enable + c_command(1, 7) + b''.join(c_setpoint(1, k, (0.0001 * k, 0, 0)) for k in range(12))
          + c_run(40) + c_command(1, 8) + c_run(60))
    write('command', 'fault_reset', enable + u8(6) + u8(0) + c_run(5) + u8(6) + u8(0) + c_command(1, 4)
          + c_run(20) + c_command(1, 0) + c_run(30))
    write('command', 'joints_cancel', enable + c_command(1, 5, target=(0.0, 0.0, 0.0)) + c_command(1, 2, near_home=(0.01, 0, 0))
          + c_command(1, 10, ref_back=1) + c_command(2, 2, near_home=(0.0, 0.0, 0.0)) + c_run(200))
    write('command', 'bad_values', enable + c_command(1, 2, near_home=(0.0, 0.0, 0.0), speed=-0.1)
          + u8(0) + u8(0) + u8(1) + u8(2) + u8(0) + u8(1) + u8(2) + u8(1) + u8(1) + u8(0) + u8(2) + u8(5) + u8(6) + u8(1) + u8(1)
          + c_command(1, 9, fraction=1.1) + c_command(2, 6, target=(0.3, 0.3, 0.0), timeout=0.1) + c_run(10)
          + u8(7) + u8(1) + u8(13) + ZERO * 7 + u64(0))


if __name__ == '__main__':
    master_seeds()
    fake_seeds()
    command_seeds()
