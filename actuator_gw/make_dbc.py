#!/usr/bin/python3
"""make_dbc.py [OUT.dbc]: writes the DBC file of the testbench's CAN protocol (default: hil_cylinders.dbc beside
this script), so that common CAN tools (cantools, canmatrix, SavvyCAN, Vector CANdb++, Wireshark with a DBC
plug-in) decode the bus log of a run (OUT/can/IFACE.log, candump's log format).

The protocol is docs/can-protocol.md, "The protocol"; the codec actuator_gw/can_codec.hpp. DBC has one
message per identifier, so every node id 1..127 gets its EMCY, TPDO1, RPDO1 and heartbeat message (names end in
the node id: TPDO1_5 is node 5's). Little-endian (Intel) signals throughout; force in N (1 N per bit), stroke in
m (1 um per bit). The file is generated: change this script, run it, commit both (tests/deploy/dbc_test.py
fails when they differ or when an identifier, DLC or value here differs from can_codec.hpp).
"""
from __future__ import annotations

import sys
from pathlib import Path

NODE_IDS = range(1, 128)
COB = {"NMT": 0x000, "SYNC": 0x080, "EMCY": 0x080, "TPDO1": 0x180, "RPDO1": 0x200, "HB": 0x700}
DLC = {"NMT": 2, "SYNC": 1, "EMCY": 8, "TPDO1": 8, "RPDO1": 6, "HB": 1}
INT24_MIN, INT24_MAX = -(1 << 23), (1 << 23) - 1

NMT_COMMANDS = {0x01: "start", 0x02: "stop", 0x80: "enter_pre_operational", 0x81: "reset_node",
                0x82: "reset_communication"}
NMT_STATES = {0x00: "boot_up", 0x04: "stopped", 0x05: "operational", 0x7F: "pre_operational"}
DEVICE_STATES = {0: "NOT_READY", 1: "ACTIVE", 2: "HOLD", 3: "FAULT_HOLD", 4: "FAULT_DISABLED"}
EMCY_CODES = {0x0000: "error_reset", 0x8130: "rpdo_timeout", 0x8210: "rpdo_length_or_reserved_bits",
              0xFF01: "pressure_loss", 0xFF02: "stuck", 0xFF03: "setpoint_beyond_force_max",
              0xFF04: "disable_requested"}

# (name, start bit, length, signed, factor, minimum, maximum, unit, comment)
SIGNALS = {
    "NMT": [("Command", 0, 8, False, 1, 0, 255, "", "NMT command specifier"),
            ("NodeId", 8, 8, False, 1, 0, 127, "", "addressed node, 0 = all")],
    "SYNC": [("Counter", 0, 8, False, 1, 1, 240, "", "SYNC counter (DLC 0: none)")],
    "EMCY": [("ErrorCode", 0, 16, False, 1, 0, 65535, "", "EMCY error code"),
             ("ErrorRegister", 16, 8, False, 1, 0, 255, "", "0x01 generic, 0x10 communication, 0x80 device"),
             ("DeviceState", 24, 8, False, 1, 0, 4, "", "device state when the error occurred"),
             ("Detail", 32, 8, False, 1, 0, 255, "", "device specific, e.g. the rejected DLC")],
    "TPDO1": [("State", 0, 3, False, 1, 0, 4, "", "status word bits 0..2: device state"),
              ("Limited", 3, 1, False, 1, 0, 1, "", "saturation or rate limit active"),
              ("FaultPresent", 4, 1, False, 1, 0, 1, "", "a fault cause is active"),
              ("PressureLow", 5, 1, False, 1, 0, 1, "", "supply pressure lost"),
              ("Stuck", 6, 1, False, 1, 0, 1, "", "force does not follow the setpoint"),
              ("RpdoRejected", 7, 1, False, 1, 0, 1, "", "the last RPDO1 was rejected"),
              ("CounterEcho", 8, 8, False, 1, 0, 255, "", "counter of the last accepted control word"),
              ("Force", 16, 24, True, 1, INT24_MIN, INT24_MAX, "N", "measured force"),
              ("Stroke", 40, 24, True, 1e-6, INT24_MIN * 1e-6, INT24_MAX * 1e-6, "m", "stroke (1 um per bit)")],
    "RPDO1": [("Enable", 0, 1, False, 1, 0, 1, "", "control word bit 0: track the setpoint"),
              ("Hold", 1, 1, False, 1, 0, 1, "", "bit 1: hold the present force"),
              ("FaultReset", 2, 1, False, 1, 0, 1, "", "bit 2: leave a fault state"),
              ("Disable", 3, 1, False, 1, 0, 1, "", "bit 3: request the fail-safe"),
              ("Reserved", 4, 4, False, 1, 0, 0, "", "bits 4..7, must be 0"),
              ("CommandCounter", 8, 8, False, 1, 0, 255, "", "the gateway's command counter"),
              ("ForceSetpoint", 16, 32, True, 1, -INT24_MAX, INT24_MAX, "N", "force setpoint")],
    "HB": [("NmtState", 0, 8, False, 1, 0, 127, "", "NMT state of the node")],
}
VALUES = {("NMT", "Command"): NMT_COMMANDS, ("HB", "NmtState"): NMT_STATES, ("TPDO1", "State"): DEVICE_STATES,
          ("EMCY", "DeviceState"): DEVICE_STATES, ("EMCY", "ErrorCode"): EMCY_CODES}
COMMENTS = {"NMT": "NMT command (gateway to all nodes)", "SYNC": "SYNC (gateway): every node answers TPDO1",
            "EMCY": "emergency of node {n}", "TPDO1": "status, measured force and stroke of node {n}",
            "RPDO1": "control word and force setpoint for node {n}", "HB": "heartbeat of node {n}"}


def num(x: float) -> str:
    return repr(x) if isinstance(x, float) and x != int(x) else str(int(x))


def messages():
    """(frame id, kind, name, transmitter, node id or None) in identifier order."""
    out = [(COB["NMT"], "NMT", "NMT", "Gateway", None), (COB["SYNC"], "SYNC", "SYNC", "Gateway", None)]
    for n in NODE_IDS:
        out += [(COB["EMCY"] + n, "EMCY", f"EMCY_{n}", f"Node{n}", n),
                (COB["TPDO1"] + n, "TPDO1", f"TPDO1_{n}", f"Node{n}", n),
                (COB["RPDO1"] + n, "RPDO1", f"RPDO1_{n}", "Gateway", n),
                (COB["HB"] + n, "HB", f"HB_{n}", f"Node{n}", n)]
    return sorted(out)


def dbc() -> str:
    nodes = ["Gateway"] + [f"Node{n}" for n in NODE_IDS]
    lines = ['VERSION "hil-testbench CAN protocol (docs/can-protocol.md); generated by actuator_gw/make_dbc.py"',
             "", "NS_ :", "\tCM_", "\tBA_DEF_", "\tBA_", "\tVAL_", "\tBA_DEF_DEF_", "", "BS_:", "",
             "BU_: " + " ".join(nodes), ""]
    cms, vals = [], []
    for fid, kind, name, tx, n in messages():
        lines.append(f"BO_ {fid} {name}: {DLC[kind]} {tx}")
        rx = "Gateway" if tx != "Gateway" else (f"Node{n}" if n else ",".join(nodes[1:]))
        for sname, start, length, signed, factor, lo, hi, unit, comment in SIGNALS[kind]:
            lines.append(f" SG_ {sname} : {start}|{length}@1{'-' if signed else '+'} ({num(factor)},0) "
                         f"[{num(lo)}|{num(hi)}] \"{unit}\" {rx}")
            if n in (None, 1):  # one comment per kind of signal is enough for a reader; the first node's
                cms.append(f'CM_ SG_ {fid} {sname} "{comment}";')
            table = VALUES.get((kind, sname))
            if table:
                vals.append(f"VAL_ {fid} {sname} " + " ".join(f'{v} "{t}"' for v, t in sorted(table.items())) + " ;")
        lines.append("")
        cms.append(f'CM_ BO_ {fid} "{COMMENTS[kind].format(n=n)}";')
    lines += ['CM_ "The CAN protocol of the hil-testbench (actuator_gw, cylinder_sim): docs/can-protocol.md. '
              '11-bit identifiers, classic CAN, little-endian.";'] + cms + [""] + vals + [""]
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else Path(__file__).resolve().parent / "hil_cylinders.dbc"
    out.write_text(dbc())
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
