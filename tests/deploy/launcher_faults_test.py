#!/usr/bin/python3
"""launcher_faults_test: the launcher's fault injection (deploy/launcher/hil/faults.py) alone, with fake processes, a
fake recorder and fake `ip`, `nsenter`, `cansend`, `nft`, `tc` on PATH: which signal or command each fault
kind gives, the FaultCommand line for the recorder, a plant_sim fault sent ahead (its event at at_s), the
launcher's CAN faults inside a namespace and their undo after duration_s, command_loss by nftables and its
netem fallback with the dropped-packet counts, and the undo list (due actions, failures logged, the rest at
the end of the run).
"""
import os
import signal
import struct
import sys
import tempfile
import time
import types
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import faults  # noqa: E402
from hil.scenario import FaultSpec, ProcessSpec  # noqa: E402

# Each fake logs "NAMESPACE CMD ARGS" (and stdin for nft -f -); HIL_FAKE_FAIL names a command that fails.
FAKE = """#!/bin/sh
name=$(basename "$0")
echo "${HIL_FAKE_NS:-host} $name $*" >> "$HIL_FAKE_LOG"
[ "$name" = "$HIL_FAKE_FAIL" ] && { echo "$name: not supported"; exit 1; }
case "$name $*" in
  "nft -f -") cat >> "$HIL_FAKE_LOG" ;;
  "nft list table ip hil_loss") echo "table ip hil_loss { chain out { udp dport & 1 == 1 counter packets 17 bytes 900 drop } }" ;;
  "ip -o link show") printf '1: lo: <LOOPBACK>\\n5: hilTv0b@if6: <UP>\\n' ;;
  "tc -s qdisc show dev hilTv0b") echo "qdisc netem 30: parent 1:3 limit 1000 loss 10% Sent 4200 bytes 90 pkt (dropped 10, overlimits 0)" ;;
esac
exit 0
"""
FAKE_NSENTER = """#!/bin/sh
ns="${1#--net=/run/netns/}"
shift
HIL_FAKE_NS="$ns" exec "$@"
"""


class FakeProcess:
    def __init__(self, name, host="local"):
        self.spec = ProcessSpec(name=name, exe=name, args=[], host=host)
        self.signals = []
        self.stopped_until = None

    def signal(self, sig):
        self.signals.append(sig)

    def poll(self):
        return None  # running


class FakeRecorder:
    def __init__(self):
        self.lines = []

    def ask(self, line):
        self.lines.append(line)
        return {}


class Base(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        d = Path(self.tmp.name)
        for name in ("ip", "cansend", "nft", "tc", "cangen"):
            (d / name).write_text(FAKE)
            (d / name).chmod(0o755)
        (d / "nsenter").write_text(FAKE_NSENTER)
        (d / "nsenter").chmod(0o755)
        self.log = d / "log"
        self.saved = {k: os.environ.get(k) for k in ("PATH", "HIL_FAKE_LOG", "HIL_FAKE_FAIL")}
        os.environ.update(PATH=f"{d}:{os.environ['PATH']}", HIL_FAKE_LOG=str(self.log), HIL_FAKE_FAIL="")
        self.procs = {"mpc": FakeProcess("mpc", host="pc"), "estimator": FakeProcess("estimator")}
        self.recorder = FakeRecorder()
        sc = types.SimpleNamespace(name="t")
        self.ctx = faults.FaultContext(sc, {"local": "hilT-lan", "pc": "hilT-pc", "can:vcan0": "hilT-rig"}, d,
                                       time.monotonic())
        self.events = []

    def tearDown(self):
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        self.tmp.cleanup()

    def inject(self, **kw):
        f = FaultSpec(**dict({"at_s": 0.5, "name": "f"}, **kw))
        faults.inject(f, self.procs, self.recorder, self.events, 1.25, 0.52, self.ctx)
        return self.events[-1]

    def commands(self):
        return self.log.read_text().splitlines() if self.log.exists() else []


class ProcessFaults(Base):
    def test_kill_sigstop_restart(self):
        t0 = time.time()
        e = self.inject(kind="kill", target="estimator")
        self.assertEqual(self.procs["estimator"].signals, [signal.SIGKILL])
        self.assertEqual((e["fault"], e["kind"], e["target"], e["wall_s"], e["sim_s"], e["scheduled"]),
                         ("f", "kill", "estimator", 1.25, 0.52, False))
        self.assertGreaterEqual(e["epoch_s"], t0)
        e = self.inject(kind="sigstop", target="mpc", duration_s=0.2)
        self.assertEqual(self.procs["mpc"].signals, [signal.SIGSTOP])
        self.assertAlmostEqual(self.procs["mpc"].stopped_until, time.monotonic() + 0.2, delta=0.1)
        self.assertEqual(e["what"], "fault f: sigstop mpc for 0.2 s")
        self.inject(kind="restart", target="estimator")
        self.assertEqual(self.procs["estimator"].signals, [signal.SIGKILL, signal.SIGTERM])
        self.assertEqual(self.recorder.lines, [])


class FaultCommands(Base):
    def test_a_fault_command_goes_through_the_recorder(self):
        e = self.inject(kind="stuck", target="A05", duration_s=0.5, parameters=[1.0, 2.5])
        self.assertEqual(self.recorder.lines, ["fault A05 stuck 0.5 1.0 2.5"])
        self.assertEqual(e["sim_s"], 0.52)
        self.inject(kind="burst", target="go")
        self.assertEqual(self.recorder.lines[-1], "fault go burst 0.0")

    def test_a_plant_sim_fault_was_sent_ahead(self):
        e = self.inject(kind="sensor_spike", target="plant_sim:x", parameters=[1e-3, 0.05])
        self.assertEqual(self.recorder.lines, [])  # sent at the start, stamped at_s (run.py)
        self.assertEqual((e["sim_s"], e["scheduled"]), (0.5, True))
        self.assertIn("sent ahead, stamped t = 0.5 s", e["what"])


class CanFaults(Base):
    def test_can_down_in_a_namespace_and_up_again(self):
        e = self.inject(kind="can_down", target="vcan0", duration_s=0.05)
        self.assertEqual(self.commands(), ["hilT-rig ip link set vcan0 down"])
        self.assertEqual(e["what"], "fault f: can_down vcan0 for 0.05 s")
        self.ctx.poll(self.events, 2.0, 0.6)
        self.assertEqual(len(self.commands()), 1)  # not due yet
        time.sleep(0.06)
        self.ctx.poll(self.events, 2.0, 0.6)
        self.assertEqual(self.commands()[-1], "hilT-rig ip link set vcan0 up")
        self.assertEqual(self.events[-1], {"wall_s": 2.0, "sim_s": 0.6,
                                           "what": "end of fault f: ip link set vcan0 up"})

    def test_error_frames_in_a_namespace_are_cansend(self):
        e = self.inject(kind="can_error_frames", target="vcan0", parameters=[4, 3])
        self.assertEqual(self.commands(), ["hilT-rig cansend vcan0 20000004#0000000000000000"] * 3)
        self.assertIn("0x20000004", e["what"])

    def test_guest_interfaces_run_through_the_guest(self):
        self.ctx.guest_prefix["vcan1"] = ["nsenter", "--net=/run/netns/guest"]
        self.assertEqual(self.ctx.in_can_ns("vcan1"), ["nsenter", "--net=/run/netns/guest"])
        self.assertEqual(self.ctx.in_can_ns("vcan0"), ["nsenter", "--net=/run/netns/hilT-rig"])
        self.assertEqual(self.ctx.in_can_ns("vcan9"), [])

    def test_the_error_frame_layout(self):
        frame = faults._error_frame(0x20000040)
        self.assertEqual(len(frame), 16)  # struct can_frame
        self.assertEqual(struct.unpack("=IB3x8s", frame), (0x20000040, 8, bytes(8)))


class CommandLoss(Base):
    def test_nftables_and_its_count(self):
        e = self.inject(kind="command_loss", target="mpc", parameters=[10])
        log = self.log.read_text()
        self.assertIn("hilT-pc nft -f -", log)
        self.assertIn("udp dport & 1 == 1 numgen random mod 1000 < 100 counter drop", log)
        self.assertIn("10 % of its outgoing user data dropped (nftables", e["what"])
        self.ctx.undo_all(self.events, 3.0, 0.9)
        self.assertIn("hilT-pc nft delete table ip hil_loss", self.commands())
        self.assertEqual(self.events[-1]["what"], "end of fault f: packet loss of mpc removed (17 packets dropped)")

    def test_netem_where_nftables_refuses(self):
        os.environ["HIL_FAKE_FAIL"] = "nft"
        e = self.inject(kind="command_loss", target="mpc", parameters=[10], duration_s=5)
        self.assertIn("netem loss 10% on hilTv0b", e["what"])
        self.assertIn("hilT-pc tc qdisc add dev hilTv0b parent 1:3 handle 30: netem loss 10%", self.commands())
        self.ctx.undo_all(self.events, 3.0, 0.9)
        self.assertIn("hilT-pc tc qdisc del dev hilTv0b root", self.commands())
        self.assertTrue(self.events[-1]["what"].endswith("(netem: 10 of 100 user-data packets dropped)"))


class UndoList(Base):
    def test_due_failing_and_final_actions(self):
        done = []
        self.ctx.later(0.0, "at the end", lambda: done.append("end"))  # 0: only at the end of the run
        self.ctx.later(0.01, "soon", lambda: done.append("soon") or " (extra)")

        def fail():
            raise RuntimeError("it broke")
        self.ctx.later(0.01, "failing", fail)
        time.sleep(0.02)
        self.ctx.poll(self.events, 1.0, 0.1)
        self.assertEqual(done, ["soon"])
        self.assertEqual([e["what"] for e in self.events], ["soon (extra)", "failing FAILED: it broke"])
        self.ctx.undo_all(self.events, 2.0, 0.2)
        self.assertEqual(done, ["soon", "end"])
        self.assertEqual(self.ctx.undo, [])


if __name__ == "__main__":
    unittest.main(verbosity=2)
