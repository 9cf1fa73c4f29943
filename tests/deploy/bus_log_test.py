#!/usr/bin/python3
"""bus_log_test OUT BUILDING: the bus log of a CAN run (OUT/can/*.log, candump's log format, written by the
launcher's can_log: deploy/launcher/hil/buslog.py) decoded with Debian's CAN libraries against the run's record.

python3-can reads the log (can.CanutilsLogReader), python3-canmatrix decodes every frame with the project's DBC
(actuator_gw/hil_cylinders.dbc). Checked:
  - every frame of the log is one the DBC knows, with its DLC (or an error frame);
  - the log has the whole conversation: NMT start, SYNCs, each cylinder's boot-up heartbeat, RPDO1 and TPDO1;
  - actuators/state in the record (read with the report's loader, deploy/launcher/hil/report.py) is what the
    TPDO1s said: for every recorded sample, in order, the cylinders' last TPDO1 before a SYNC (or at the end)
    carries exactly its forces (N), strokes (um on the wire, m in the record) and device states (status word
    bits 0..2; the gateway's own flags above them are masked);
  - the log's timestamps increase and lie within the run (run.json).
The cylinders' node ids and interfaces come from BUILDING ([[actuator]] can_interface, can_node_id).
Needs a run's OUT: ctest runs it after the scenario test that writes it (tests/deploy/CMakeLists.txt).
"""
import contextlib
import io
import json
import logging
import sys
import tomllib
import unittest
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import report  # noqa: E402

import can  # noqa: E402  python3-can
logging.getLogger("canmatrix").setLevel(logging.ERROR)
with contextlib.redirect_stdout(io.StringIO()):  # canmatrix names the formats it lacks (xls, ...) on stdout
    import canmatrix  # noqa: E402  python3-canmatrix
    import canmatrix.formats  # noqa: E402

DBC = ROOT / "actuator_gw" / "hil_cylinders.dbc"
CAN_ERR_FLAG = 0x20000000
GATEWAY_FLAGS = 0xF8  # actuators/state status: bits above the device state are the gateway's (no feedback, ...)
OUT: Path = Path()
BUILDING: Path = Path()


def load_dbc():
    with contextlib.redirect_stdout(io.StringIO()):
        return canmatrix.formats.loadp_flat(str(DBC))


def read_log(path: Path) -> list[tuple]:
    """(timestamp, id, data, is_error_frame, channel) of every line of a candump log. python3-can 4.1 marks an
    error frame as one only with the bus-error class bit (CAN_ERR_BUSERROR), and reads the others as extended
    frames: lines whose identifier carries CAN_ERR_FLAG (0x20000000) are taken as error frames here."""
    text = path.read_text().splitlines(keepends=True)
    errors = [ln for ln in text if len(ln.split()) == 3 and len(ln.split()[2].split("#")[0]) == 8
              and int(ln.split()[2].split("#")[0], 16) & CAN_ERR_FLAG]
    data = [ln for ln in text if ln not in errors]
    frames = [(m.timestamp, m.arbitration_id, bytes(m.data), m.is_error_frame, m.channel)
              for m in can.CanutilsLogReader(io.StringIO("".join(data)))]
    frames += [(float(ln.split()[0].strip("()")), int(ln.split()[2].split("#")[0], 16), b"", True, ln.split()[1])
               for ln in errors]
    return sorted(frames, key=lambda f: f[0])


def record_path(out: Path) -> Path:
    for name in ("record.h5", "record.mat"):
        if (out / name).exists():
            return out / name
    raise FileNotFoundError(f"{out}: no record (record.h5 or record.mat)")


class BusLogTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.run_json = json.loads((OUT / "run.json").read_text())
        with open(BUILDING, "rb") as f:
            cls.actuators = tomllib.load(f)["actuator"]
        cls.ifaces = sorted({a["can_interface"] for a in cls.actuators})
        cls.db = load_dbc()
        cls.frames = {}  # iface -> [(t, id, data, is_error)]
        for iface in cls.ifaces:
            path = OUT / "can" / f"{iface}.log"
            cls.frames[iface] = read_log(path)
        cls.data = report._load(record_path(OUT))

    def decode(self, fid: int, data: bytes) -> dict:
        frame = self.db.frame_by_id(canmatrix.ArbitrationId(fid))
        self.assertIsNotNone(frame, f"frame 0x{fid:03X} is not in {DBC.name}")
        return {k: v.raw_value for k, v in frame.decode(data).items()}

    def test_run_json_names_the_logs(self):
        for iface in self.ifaces:
            s = self.run_json["bus_logs"][iface]
            self.assertEqual(s["file"], f"can/{iface}.log")
            self.assertEqual(s["frames"], len(self.frames[iface]))
            self.assertEqual(s["exit"], 0, f"the bus logger ({s['logger']}) did not end cleanly on SIGTERM")
            if s["logger"] == "can_log":  # its own count, and no frame dropped by the kernel
                self.assertEqual(s["logged"], s["frames"])
                self.assertEqual(s["dropped"], 0)

    def test_every_frame_is_in_the_dbc_with_its_dlc(self):
        for iface, frames in self.frames.items():
            self.assertGreater(len(frames), 0, f"{iface}: empty bus log")
            for t, fid, data, err, channel in frames:
                self.assertEqual(channel, iface)
                if err:
                    continue
                frame = self.db.frame_by_id(canmatrix.ArbitrationId(fid))
                self.assertIsNotNone(frame, f"{iface}: frame 0x{fid:03X} at {t} is not in {DBC.name}")
                if fid != 0x080 or data:  # SYNC without counter (DLC 0) is allowed
                    self.assertEqual(len(data), frame.size, f"{iface}: {frame.name} at {t}: DLC {len(data)}")

    def test_the_whole_conversation_is_there(self):
        for iface in self.ifaces:
            nodes = [a["can_node_id"] for a in self.actuators if a["can_interface"] == iface]
            ids = [fid for _, fid, _, err, _ in self.frames[iface] if not err]
            starts = [self.decode(0, d) for _, fid, d, err, _ in self.frames[iface] if fid == 0 and not err]
            self.assertIn(1, [s["Command"] for s in starts], f"{iface}: no NMT start")
            self.assertGreater(ids.count(0x080), 0, f"{iface}: no SYNC")
            boot = {fid - 0x700 for _, fid, d, err, _ in self.frames[iface]
                    if 0x700 < fid < 0x780 and not err and self.decode(fid, d)["NmtState"] == 0}
            self.assertEqual(boot, set(nodes), f"{iface}: boot-up heartbeats")
            for n in nodes:
                self.assertIn(0x200 + n, ids, f"{iface}: no RPDO1 to node {n}")
                self.assertIn(0x180 + n, ids, f"{iface}: no TPDO1 from node {n}")

    def test_timestamps_increase_within_the_run(self):
        t0 = self.run_json["epoch_offset_s"]
        t1 = t0 + self.run_json["wall_s"]
        for iface, frames in self.frames.items():
            ts = np.array([f[0] for f in frames])
            self.assertTrue(np.all(np.diff(ts) >= 0), f"{iface}: timestamps go back")
            self.assertGreaterEqual(ts[0], t0 - 1.0, f"{iface}: a frame before the run")
            self.assertLessEqual(ts[-1], t1 + 1.0, f"{iface}: a frame after the run")

    def snapshots(self):
        """The cylinders' last TPDO1 values after each TPDO1 of the log, in bus order: (force, stroke_um, state).
        The gateway publishes what it had read when its period ended (lockstep: when the last TPDO1 came in;
        real time: before its next SYNC, and a TPDO1 may be on the bus but not yet read), so every sample it
        published is one of these states, and the samples come in the log's order."""
        index = {(a["can_interface"], a["can_node_id"]): i for i, a in enumerate(self.actuators)}
        n = len(self.actuators)
        force, stroke, state = np.full(n, np.nan), np.full(n, np.nan), np.full(n, -1)
        events = sorted((t, iface, fid, d) for iface, fr in self.frames.items() for t, fid, d, err, _ in fr if not err)
        shots = []
        for t, iface, fid, d in events:
            if 0x180 < fid < 0x200 and (iface, fid - 0x180) in index:
                i = index[(iface, fid - 0x180)]
                s = self.decode(fid, d)
                force[i], stroke[i], state[i] = float(s["Force"]), float(s["Stroke"]), int(s["State"])
                if not np.isnan(force).any():
                    shots.append((force.copy(), stroke.copy(), state.copy()))
        return shots

    def test_actuators_state_is_what_the_tpdos_said(self):
        st = self.data["actuators_state"]
        seq = report._col(st, "seq")
        order = np.argsort(seq, kind="stable")
        forces = np.asarray(st["force_N"])[order]
        strokes = np.asarray(st["stroke_m"])[order]
        status = np.asarray(st["status"])[order].astype(int)
        self.assertEqual(forces.shape[1], len(self.actuators))
        self.assertGreater(len(forces), 10)
        shots = self.snapshots()
        j = 0
        for k in range(len(forces)):
            while j < len(shots) and not (np.array_equal(shots[j][0], forces[k])
                                          and np.array_equal(np.rint(strokes[k] * 1e6), shots[j][1])
                                          and np.array_equal(status[k] & ~GATEWAY_FLAGS, shots[j][2])):
                j += 1
            if j == len(shots):
                self.fail(f"actuators/state seq {int(seq[order][k])} (sample {k} of {len(forces)}): no state of "
                          f"the bus log (after sample {k - 1}'s) has its forces {forces[k][:4]}..., strokes and "
                          f"states")
            # the next sample may repeat this one (no TPDO1 in between): j stays
        self.assertTrue(np.any(forces != 0), "every force zero: nothing to compare")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        print(__doc__, file=sys.stderr)
        sys.exit(2)
    OUT, BUILDING = Path(sys.argv[1]), Path(sys.argv[2])
    unittest.main(argv=sys.argv[:1] + sys.argv[3:])
