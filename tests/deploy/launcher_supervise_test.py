#!/usr/bin/python3
"""launcher_supervise_test: the launcher's process supervision (deploy/launcher/hil/supervise.py) alone, with small
shell processes and a fake hil-recorder: a process's log (a header per start, restarts append), its exit
status, signals to its process group, stop (SIGCONT first, SIGTERM, SIGKILL after the grace time); the
recorder's line protocol and its end; the memory sampler; the shared-memory tracker blames only files of
this run's processes that nobody holds any more.
"""
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import supervise  # noqa: E402
from hil.scenario import ProcessSpec  # noqa: E402

FAKE_RECORDER = """#!/usr/bin/python3
import json, sys
print("fake recorder", sys.argv[1:], file=sys.stderr)
for line in sys.stdin:
    cmd = line.split()
    if cmd[0] == "status":
        print(json.dumps({"wall_s": 1.5, "sim_time_s": 0.25, "energy_J": 10.0, "matched": {"plant/truth": 1}}))
    elif cmd[0] == "crash":
        sys.exit(3)
    elif cmd[0] == "stop":
        print(json.dumps({"stopped": True}))
        sys.exit(0)
    else:
        print(json.dumps({"echo": line.strip()}))
    sys.stdout.flush()
"""


def close(rec):
    for pipe in (rec.proc.stdin, rec.proc.stdout):
        try:
            pipe.close()
        except OSError:  # "stop" still buffered for a recorder that is gone
            pass


def wait_for(cond, timeout=10.0):
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError("timed out")
        time.sleep(0.02)


class Processes(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = Path(self.tmp.name)
        self.procs = []

    def tearDown(self):
        for p in self.procs:
            p.stop(0.5)
        self.tmp.cleanup()

    def process(self, script: str, name="p") -> supervise.Supervised:
        spec = ProcessSpec(name=name, exe="/bin/sh", args=["-c", script])
        sp = supervise.Supervised(spec, ["/bin/sh", "-c", script], dict(os.environ, HIL_X="42"), self.dir, None)
        self.procs.append(sp)
        return sp

    def test_log_exit_status_and_restart(self):
        sp = self.process('echo "out $HIL_X"; echo err >&2; exit 3')
        self.assertIsNone(sp.poll())  # not started yet
        self.assertIsNone(sp.host_pid())
        sp.start()
        wait_for(lambda: sp.poll() is not None)
        self.assertEqual(sp.poll(), 3)
        sp.start()  # a restart appends to the same log
        wait_for(lambda: sp.poll() is not None)
        log = (self.dir / "p.log").read_text()
        self.assertEqual(log.count("--- start: /bin/sh -c "), 2)
        self.assertEqual(log.count("out 42\nerr\n"), 2)

    def test_signals_reach_the_process_group(self):
        sp = self.process("sleep 30 & wait")
        sp.start()
        time.sleep(0.2)
        sp.signal(signal.SIGKILL)
        wait_for(lambda: sp.poll() is not None)
        self.assertEqual(sp.poll(), -signal.SIGKILL)
        sp.signal(signal.SIGTERM)  # an ended process: nothing happens

    def test_stop_continues_terms_then_kills(self):
        sp = self.process("trap '' TERM; while :; do sleep 0.05; done")
        sp.start()
        time.sleep(0.2)
        t0 = time.monotonic()
        sp.stop(grace_s=0.5)
        self.assertGreaterEqual(time.monotonic() - t0, 0.45)
        self.assertEqual(sp.poll(), -signal.SIGKILL)
        stopped = self.process("sleep 30", name="q")
        stopped.start()
        stopped.signal(signal.SIGSTOP)
        stopped.stop(grace_s=3.0)  # SIGCONT first: a stopped process gets the SIGTERM
        self.assertEqual(stopped.poll(), -signal.SIGTERM)

    def test_memory_sampler(self):
        sp = self.process("sleep 5")
        sp.start()
        time.sleep(0.1)
        m = supervise.MemorySampler(period_s=0.0)
        m.sample({"p": sp}, 1.0)
        m.sample({"p": sp}, 2.0)
        self.assertEqual([w for w, _ in m.series["p"]], [1.0, 2.0])
        self.assertGreater(m.series["p"][0][1], 0)
        m.sample({"p": sp}, 3.0, {"hil-recorder": os.getpid()})  # a process that is not a scenario's (the recorder)
        self.assertEqual([w for w, _ in m.series["hil-recorder"]], [3.0])
        self.assertGreater(supervise.rss_kB(os.getpid()), 1000)
        self.assertIsNone(supervise.rss_kB(2 ** 22 + 12345))


class RecorderProtocol(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.bin = Path(self.tmp.name)
        (self.bin / "hil-recorder").write_text(FAKE_RECORDER)
        (self.bin / "hil-recorder").chmod(0o755)

    def tearDown(self):
        self.tmp.cleanup()

    def test_ask_and_stop(self):
        rec = supervise.Recorder(self.bin, self.bin / "record.h5", dict(os.environ), self.bin)
        self.assertEqual(rec.ask("status")["sim_time_s"], 0.25)
        self.assertEqual(rec.ask("fault plant_sim:* sensor_dropout 0.0 1.0"),
                         {"echo": "fault plant_sim:* sensor_dropout 0.0 1.0"})
        self.assertTrue(rec.stop())
        close(rec)
        self.assertIn("--out", (self.bin / "recorder.log").read_text())

    def test_a_recorder_that_ends_is_an_error(self):
        rec = supervise.Recorder(self.bin, self.bin / "record.h5", dict(os.environ), self.bin)
        with self.assertRaisesRegex(RuntimeError, "hil-recorder ended unexpectedly"):
            rec.ask("crash")
        self.assertFalse(rec.stop())
        close(rec)


class SharedMemory(unittest.TestCase):
    def test_only_this_runs_orphans_are_leftovers(self):
        if not Path("/dev/shm").is_dir():
            self.skipTest("no /dev/shm")
        tracker = supervise.ShmTracker()
        name = f"fastrtps_hiltest_{os.getpid()}"
        path = Path("/dev/shm") / name
        other = Path("/dev/shm") / f"fastrtps_hiltest_other_{os.getpid()}"
        other.write_text("another participant's")  # never used by this run's processes
        try:
            child = subprocess.Popen([sys.executable, "-c", f"f = open('{path}', 'w'); import time; time.sleep(30)"])
            wait_for(lambda: path.exists())
            time.sleep(0.1)
            tracker.sample([child.pid, None], force=True)
            self.assertIn(name, tracker.used)
            self.assertNotIn(name, tracker.leftovers())  # still held by a living process
            child.kill()
            child.wait()
            self.assertEqual([n for n in tracker.leftovers() if "hiltest" in n], [name])
        finally:
            path.unlink(missing_ok=True)
            other.unlink(missing_ok=True)


if __name__ == "__main__":
    unittest.main(verbosity=2)
