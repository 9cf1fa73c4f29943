#!/usr/bin/python3
"""can_log_vcan_test: the bus logger can_log (actuator_gw/can_log.cpp) on a real vcan, beside candump.

Run through deploy/vcan-run (native vcan or the user-mode guest; ctest holds the resource lock uml_vcan).
can_log and `candump -L` listen on vcan0 at the same time (candump with the filters the launcher gave it:
every data frame, every error frame); the test sends known frames with cansend (standard, extended, remote
with and without DLC, DLC 0..8, error frames) and then a burst with can_flood (about 3000 frames in batches),
stops both with SIGTERM and checks:
  - can_log's log is candump's, line by line (the same kernel stamps: both sockets get the one skb's);
  - the known frames are there, in order, as candump's format has them;
  - the number of lines is can_flood's frames sent plus the known ones, and can_log's --stats says the same,
    with no frame dropped by the kernel (SO_RXQ_OVFL);
  - SIGTERM writes everything (nothing is lost at the end) and the exit status is 0.
No wall-clock bound: it waits until the logs stop growing (60 s at most, a failure).
"""
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("HIL_BIN_DIR", ROOT / "build" / "bin"))
IFACE = "vcan0"
KNOWN = ["123#R", "123#R4", "123#R8", "12345678#R", "12345678#R3", "000#", "7FF#11", "1FFFFFFF#0102",
         "00000001#AABBCCDDEEFF0011", "181#0123456789ABCDEF", "080#", "2A5#00", "2A5#0001", "2A5#000102",
         "2A5#00010203", "2A5#0001020304", "2A5#000102030405", "2A5#00010203040506", "2A5#0001020304050607",
         "20000004#0004000000000000", "20000040#0000000000000000"]


def wait_quiet(paths, quiet_s=1.0, max_s=60.0):
    """Until no file in `paths` has grown for quiet_s."""
    sizes, since, t0 = None, time.monotonic(), time.monotonic()
    while time.monotonic() - t0 < max_s:
        now = [p.stat().st_size if p.exists() else -1 for p in paths]
        if now != sizes:
            sizes, since = now, time.monotonic()
        elif time.monotonic() - since >= quiet_s:
            return
        time.sleep(0.1)
    raise AssertionError(f"the logs still grow after {max_s:g} s")


class CanLogOnVcan(unittest.TestCase):
    def test_can_log_writes_what_candump_writes_and_counts_every_frame(self):
        with tempfile.TemporaryDirectory(prefix="can_log_test_") as d:
            d = Path(d)
            ref, log, stats = d / "candump.log", d / "can_log.log", d / "stats.json"
            with open(ref, "wb") as r, open(log, "wb") as lg, open(d / "candump.err", "wb") as e1, \
                    open(d / "can_log.err", "wb") as e2:
                cd = subprocess.Popen(["candump", "-L", "-D", "-r", str(64 << 20), f"{IFACE},0:0,#FFFFFFFF"],
                                      stdout=r, stderr=e1)
                cl = subprocess.Popen([str(BIN / "can_log"), IFACE, "--stats", str(stats)], stdout=lg, stderr=e2)
            try:
                time.sleep(1.0)  # both have their sockets (a process start in the guest takes 0.1-0.3 s)
                self.assertIsNone(cl.poll(), (d / "can_log.err").read_text())
                self.assertIsNone(cd.poll(), (d / "candump.err").read_text())
                for f in KNOWN:
                    subprocess.run(["cansend", IFACE, f], check=True)
                flood = subprocess.run([str(BIN / "can_flood"), IFACE, "--frames-per-s", "3000", "--duration-s",
                                        "1", "--batch-ms", "10"], check=True, capture_output=True, text=True)
                sent = int(flood.stdout.split(":")[1].split()[0])
                self.assertGreater(sent, 0, flood.stdout)
                wait_quiet([ref])  # candump's log is complete (can_log's is held in its buffer, partly)
            finally:
                for p in (cl, cd):
                    p.send_signal(signal.SIGTERM)
                rc_log, rc_ref = cl.wait(60), cd.wait(60)
            err = (d / "can_log.err").read_text()
            self.assertEqual(rc_log, 0, err)
            self.assertEqual(rc_ref, 0)
            lines, ref_lines = log.read_text().splitlines(), ref.read_text().splitlines()
            self.assertEqual(len(ref_lines), len(KNOWN) + sent, "candump's count (the reference) is off")
            for i, (a, b) in enumerate(zip(lines, ref_lines)):
                self.assertEqual(a, b, f"line {i + 1}: can_log against candump")
            self.assertEqual(len(lines), len(ref_lines), "can_log's frame count against candump's")
            self.assertEqual([ln.split()[2] for ln in lines[:len(KNOWN)]], KNOWN)
            self.assertTrue(all(ln.split()[1] == IFACE for ln in lines))
            s = json.loads(stats.read_text())
            self.assertEqual(s["frames"], len(lines), s)
            self.assertEqual(s["dropped"], 0, s)
            self.assertGreaterEqual(s["rcvbuf_bytes"], 0, s)
            self.assertIn(f"{len(lines)} frames logged, 0 dropped", err)

    def test_frames_the_kernel_drops_are_counted(self):
        """A receive buffer of a few frames and a logger that sleeps a second after a read: the burst overflows
        the socket, and every frame is either in the log or in the drop count (SO_RXQ_OVFL / SO_MEMINFO)."""
        with tempfile.TemporaryDirectory(prefix="can_log_test_") as d:
            d = Path(d)
            log, stats = d / "can_log.log", d / "stats.json"
            with open(log, "wb") as lg, open(d / "can_log.err", "wb") as e:
                cl = subprocess.Popen([str(BIN / "can_log"), IFACE, "--rcvbuf", "1", "--read-ms", "1000",
                                       "--stats", str(stats)], stdout=lg, stderr=e)
            try:
                time.sleep(1.0)
                self.assertIsNone(cl.poll(), (d / "can_log.err").read_text())
                subprocess.run(["cansend", IFACE, "080#"], check=True)  # wakes it: it then sleeps a second
                flood = subprocess.run([str(BIN / "can_flood"), IFACE, "--frames-per-s", "3000", "--duration-s",
                                        "1", "--batch-ms", "10"], check=True, capture_output=True, text=True)
                sent = int(flood.stdout.split(":")[1].split()[0])
            finally:
                cl.send_signal(signal.SIGTERM)
                rc = cl.wait(60)
            err = (d / "can_log.err").read_text()
            self.assertEqual(rc, 0, err)
            s = json.loads(stats.read_text())
            lines = log.read_text().splitlines()
            self.assertEqual(s["frames"], len(lines), s)
            self.assertGreater(s["dropped"], 0, s)
            self.assertEqual(len(lines) + s["dropped"], 1 + sent, s)
            self.assertIn(f"{s['dropped']} dropped by the kernel", err)


if __name__ == "__main__":
    unittest.main()
