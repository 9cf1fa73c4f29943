#!/usr/bin/python3
"""dbc_test: actuator_gw/hil_cylinders.dbc, the DBC file of the CAN protocol (docs/can-protocol.md), and the
launcher's bus log placement (deploy/launcher/hil/buslog.py), without a bus.

  - the committed DBC is what actuator_gw/make_dbc.py writes (the file is generated);
  - the identifiers, DLCs and ranges of the generator are those of actuator_gw/can_codec.hpp;
  - python3-canmatrix (a Debian package) loads it, and decodes frames laid out by hand after the protocol's
    table to the values the table says (signed int24 force, stroke in um, status and control word bits, value
    tables for the NMT and device states);
  - the bus logs start where each interface is: inside the guest host that has it, in the namespace it was
    moved to, or in the launcher's own.
The frames that the real codec writes are decoded against the record by bus_log_test.py (a CAN scenario's log).
"""
import contextlib
import importlib.util
import io
import logging
import os
import re
import sys
import tempfile
import unittest
import unittest.mock
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
DBC = ROOT / "actuator_gw" / "hil_cylinders.dbc"
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import buslog  # noqa: E402

logging.getLogger("canmatrix").setLevel(logging.ERROR)
with contextlib.redirect_stdout(io.StringIO()):  # canmatrix names the formats it lacks (xls, ...) on stdout
    import canmatrix  # noqa: E402  python3-canmatrix
    import canmatrix.formats  # noqa: E402

spec = importlib.util.spec_from_file_location("make_dbc", ROOT / "actuator_gw" / "make_dbc.py")
make_dbc = importlib.util.module_from_spec(spec)
spec.loader.exec_module(make_dbc)


def codec_constants() -> dict[str, int]:
    text = (ROOT / "actuator_gw" / "can_codec.hpp").read_text()
    return {m.group(1): int(m.group(2), 0)
            for m in re.finditer(r"inline constexpr u?int\d+_t (k\w+) = (0x[0-9A-Fa-f]+|\d+);", text)}


class DbcTest(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        with contextlib.redirect_stdout(io.StringIO()):
            cls.db = canmatrix.formats.loadp_flat(str(DBC))

    def decode(self, fid: int, data: bytes) -> dict:
        frame = self.db.frame_by_id(canmatrix.ArbitrationId(fid))
        self.assertIsNotNone(frame, f"0x{fid:03X}")
        return {k: (v.raw_value, v.named_value) for k, v in frame.decode(data).items()}

    def test_committed_file_is_the_generators_output(self):
        self.assertEqual(DBC.read_text(), make_dbc.dbc(),
                         "actuator_gw/hil_cylinders.dbc differs from make_dbc.py's output: run "
                         "actuator_gw/make_dbc.py and commit both")

    def test_identifiers_and_dlcs_are_the_codecs(self):
        c = codec_constants()
        self.assertEqual(make_dbc.COB["NMT"], c["kCobNmt"])
        self.assertEqual(make_dbc.COB["SYNC"], c["kCobSync"])
        self.assertEqual(make_dbc.COB["EMCY"], c["kCobEmcyBase"])
        self.assertEqual(make_dbc.COB["TPDO1"], c["kCobTpdo1Base"])
        self.assertEqual(make_dbc.COB["RPDO1"], c["kCobRpdo1Base"])
        self.assertEqual(make_dbc.COB["HB"], c["kCobHeartbeatBase"])
        for kind, name in (("NMT", "kDlcNmt"), ("EMCY", "kDlcEmcy"), ("TPDO1", "kDlcTpdo1"),
                           ("RPDO1", "kDlcRpdo1"), ("HB", "kDlcHeartbeat")):
            self.assertEqual(make_dbc.DLC[kind], c[name], kind)
        self.assertEqual(list(make_dbc.NODE_IDS), list(range(c["kMinNodeId"], c["kMaxNodeId"] + 1)))
        self.assertEqual(max(make_dbc.DEVICE_STATES), c["kMaxDeviceStateCode"])
        self.assertEqual(max(make_dbc.SIGNALS["SYNC"][0][5:7]), c["kMaxSyncCounter"])
        self.assertEqual(len(self.db.frames), 2 + 4 * 127)

    def test_tpdo1_decodes_as_the_table_says(self):
        # node 5: status word 0x0743 (FAULT_HOLD, stuck, counter 7), force -1000 N, stroke 1.000000 m
        d = self.decode(0x185, bytes([0x43, 0x07, 0x18, 0xFC, 0xFF, 0x40, 0x42, 0x0F]))
        self.assertEqual(d["State"], (3, "FAULT_HOLD"))
        self.assertEqual(d["Stuck"][0], 1)
        self.assertEqual(d["Limited"][0], 0)
        self.assertEqual(d["CounterEcho"][0], 7)
        self.assertEqual(d["Force"][0], -1000)
        self.assertEqual(d["Stroke"][0], 1000000)
        frame = self.db.frame_by_id(canmatrix.ArbitrationId(0x185))
        stroke = next(s for s in frame.signals if s.name == "Stroke")
        self.assertEqual((float(stroke.factor), stroke.unit), (1e-6, "m"))
        d = self.decode(0x185, bytes([0x01, 0x00, 0xFF, 0xFF, 0x7F, 0x00, 0x00, 0x80]))  # int24 extremes
        self.assertEqual(d["Force"][0], 8388607)
        self.assertEqual(d["Stroke"][0], -8388608)

    def test_rpdo1_emcy_heartbeat_nmt_sync(self):
        d = self.decode(0x21C, bytes([0x01, 0x2A, 0x60, 0x79, 0xFE, 0xFF]))  # node 28: enable, counter 42, -100000 N
        self.assertEqual((d["Enable"][0], d["Hold"][0], d["CommandCounter"][0], d["ForceSetpoint"][0]),
                         (1, 0, 42, -100000))
        d = self.decode(0x081, bytes([0x02, 0xFF, 0x80, 0x03, 0x00, 0, 0, 0]))
        self.assertEqual(d["ErrorCode"], (0xFF02, "stuck"))
        self.assertEqual(d["DeviceState"], (3, "FAULT_HOLD"))
        self.assertEqual(self.decode(0x77F, bytes([0x05]))["NmtState"], (5, "operational"))
        self.assertEqual(self.decode(0x000, bytes([0x01, 0x00]))["Command"], (1, "start"))
        self.assertEqual(self.decode(0x080, bytes([17]))["Counter"][0], 17)


class FakeGuest:
    def __init__(self, name, ifaces, ctrl):
        self.name, self.can_interfaces, self.ctrl, self.env = name, ifaces, ctrl, {}


class BusLogPlacementTest(unittest.TestCase):
    def test_each_interface_is_logged_where_it_is(self):
        started = []
        with tempfile.TemporaryDirectory() as d, unittest.mock.patch.object(
                buslog.BusLog, "start", lambda self: started.append((self.iface, self.netns, self.guest))):
            out = Path(d)
            (out / "can").mkdir()
            (out / "can" / "vcan9.log").write_text("an earlier run's\n")
            g = FakeGuest("rig", ["vcan0"], out / ".guest-rig")
            logs = buslog.start_bus_logs(["vcan0", "vcan1", "vcan2"], {"local": "hilT-lan", "can:vcan1": "hilT-pc"},
                                         {"rig": g}, out, out)
            self.assertEqual(started, [("vcan0", None, g), ("vcan1", "hilT-pc", None), ("vcan2", None, None)])
            self.assertEqual(logs["vcan1"].path, out / "can" / "vcan1.log")
            self.assertEqual(logs["vcan1"].log_path, out / f"{logs['vcan1'].tool}-vcan1.log")
            self.assertFalse((out / "can" / "vcan9.log").exists())

    def test_candump_records_data_and_error_frames_in_log_format_at_low_priority(self):
        argv = buslog.candump_argv("vcan0")
        self.assertEqual(argv[:3], ["nice", "-n", "19"])
        self.assertIn("-L", argv)
        self.assertIn("-D", argv)
        self.assertEqual(argv[-1], "vcan0,0:0,#FFFFFFFF")

    def test_can_log_records_the_same_frames_at_low_priority_and_counts_them(self):
        argv = buslog.can_log_argv(Path("/b/can_log"), "vcan0", Path("/o/logs/can_log-vcan0.json"))
        self.assertEqual(argv[:4], ["nice", "-n", "19", "/b/can_log"])
        self.assertEqual(argv[4], "vcan0")
        self.assertEqual(argv[argv.index("--rcvbuf") + 1], str(buslog.RCVBUF_BYTES))
        self.assertEqual(argv[argv.index("--stats") + 1], "/o/logs/can_log-vcan0.json")

    def test_can_log_is_the_logger_where_it_is_built_candump_the_fallback(self):
        with tempfile.TemporaryDirectory() as d:
            d = Path(d)
            with unittest.mock.patch.dict(os.environ, {"HIL_BUS_LOGGER": ""}):
                self.assertEqual(buslog.choose_logger(d), ("candump", None))  # not built
                (d / "can_log").write_text("#!/bin/sh\n")
                (d / "can_log").chmod(0o755)
                self.assertEqual(buslog.choose_logger(d), ("can_log", d / "can_log"))
                b = buslog.BusLog("vcan0", d, d / "logs", bin_dir=d)
                self.assertEqual((b.tool, b.log_path.name, b.stats_path.name),
                                 ("can_log", "can_log-vcan0.log", "can_log-vcan0.json"))
                self.assertEqual(b.stats(), {})
                b.stats_path.parent.mkdir()
                b.stats_path.write_text('{"frames": 3, "dropped": 0}')
                self.assertEqual(b.stats(), {"frames": 3, "dropped": 0})
            with unittest.mock.patch.dict(os.environ, {"HIL_BUS_LOGGER": "candump"}):
                self.assertEqual(buslog.choose_logger(d), ("candump", None))  # on request

    def test_a_missing_interface_is_a_clear_error(self):
        with tempfile.TemporaryDirectory() as d:
            b = buslog.BusLog("hilnosuch0", Path(d), Path(d))
            with self.assertRaisesRegex(RuntimeError, f"bus log of hilnosuch0: {b.tool} exited"):
                b.start(timeout_s=5)


if __name__ == "__main__":
    unittest.main()
