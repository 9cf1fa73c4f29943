#!/usr/bin/python3
"""guest_agent_test: the protocol between the launcher and deploy/launcher/hil/guest_agent.py, without a guest.

The agent only reads and writes files of its control directory, so it runs here on the host as it would in
the user-mode guest: jobs start with their environment and log, signals reach their process group, exit
statuses come back (a signal as -N), `exec` passes output and status on, `stop` ends every job, and an agent
whose launcher stopped touching `alive` ends by itself.
"""
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

LAUNCHER = Path(__file__).resolve().parents[2] / "deploy" / "launcher"
sys.path.insert(0, str(LAUNCHER))
from hil import guest_agent  # noqa: E402
from hil.guest_agent import GuestJob  # noqa: E402

AGENT = LAUNCHER / "hil" / "guest_agent.py"


class AgentTest(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.ctrl = Path(self.tmp.name) / "ctrl"
        (self.ctrl / "jobs").mkdir(parents=True)
        (self.ctrl / "alive").touch()
        self.agent = subprocess.Popen([sys.executable, str(AGENT), "serve", str(self.ctrl)],
                                      stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 10
        while not (self.ctrl / "ready").exists():
            self.assertLess(time.monotonic(), deadline, "the agent never wrote ready")
            time.sleep(0.02)

    def tearDown(self):
        (self.ctrl / "stop").touch()
        try:
            self.agent.wait(10)
        except subprocess.TimeoutExpired:
            self.agent.kill()
            self.agent.wait()
        self.agent.stderr.close()
        self.tmp.cleanup()

    def job(self, name, script, env=None):
        log = Path(self.tmp.name) / f"{name}.log"
        return GuestJob(self.ctrl, name, ["/bin/sh", "-c", script], env or {"PATH": "/usr/bin:/bin"},
                        self.tmp.name, log), log

    def test_job_runs_with_its_environment_and_log_and_reports_its_status(self):
        job, log = self.job("echo", 'echo "x=$HIL_X"; exit 3', {"PATH": "/usr/bin:/bin", "HIL_X": "42"})
        self.assertEqual(job.wait(10), 3)
        self.assertEqual(log.read_text().strip(), "x=42")
        self.assertIsNotNone(job.pid())

    def test_job_with_its_own_stdout_file_keeps_stderr_in_the_log(self):
        # A bus log's candump: its frames (stdout) in one file, its messages (stderr) in the log.
        out, log = Path(self.tmp.name) / "frames.out", Path(self.tmp.name) / "err.log"
        job = GuestJob(self.ctrl, "dump", ["/bin/sh", "-c", "echo frame; echo oops >&2"], {"PATH": "/usr/bin:/bin"},
                       self.tmp.name, log, stdout=out)
        self.assertEqual(job.wait(10), 0)
        self.assertEqual(out.read_text(), "frame\n")
        self.assertEqual(log.read_text(), "oops\n")

    def test_signal_reaches_the_job_and_its_status_says_which(self):
        job, _ = self.job("sleeper", "exec sleep 30")
        deadline = time.monotonic() + 10
        while job.pid() is None:
            self.assertLess(time.monotonic(), deadline)
            time.sleep(0.02)
        self.assertIsNone(job.poll())
        job.signal(signal.SIGTERM)
        self.assertEqual(job.wait(10), -signal.SIGTERM)

    def test_stop_ends_every_job_and_the_agent(self):
        job, _ = self.job("long", "exec sleep 30")
        while job.pid() is None:
            time.sleep(0.02)
        (self.ctrl / "stop").touch()
        self.assertEqual(self.agent.wait(10), 0)
        self.assertEqual(job.poll(), -signal.SIGTERM)
        # At the end the guest's network counters, the receive backlog's drops among them (this host's here).
        err = self.agent.stderr.read()
        self.assertRegex(err, r"guest_agent: backlog: processed \d+, dropped \d+, time squeezed \d+")

    def test_exec_passes_output_and_exit_status_on(self):
        r = subprocess.run([sys.executable, str(AGENT), "exec", str(self.ctrl), "--", "/bin/sh", "-c",
                            "echo hello from the guest; exit 5"], stdout=subprocess.PIPE, text=True, timeout=20)
        self.assertEqual(r.returncode, 5)
        self.assertEqual(r.stdout.strip(), "hello from the guest")

    def test_exec_forwards_sigterm_to_the_job(self):
        p = subprocess.Popen([sys.executable, str(AGENT), "exec", str(self.ctrl), "--", "sleep", "30"])
        deadline = time.monotonic() + 10
        while not any(n.endswith(".pid") for n in os.listdir(self.ctrl / "jobs")):
            self.assertLess(time.monotonic(), deadline)
            time.sleep(0.02)
        p.terminate()
        self.assertEqual(p.wait(10), 128 + signal.SIGTERM)

    def test_a_bad_start_file_is_refused_not_fatal(self):
        (self.ctrl / "jobs" / "bad.start").write_text("{not json")
        job, _ = self.job("after", "exit 0")
        self.assertEqual(job.wait(10), 0)
        self.assertEqual((self.ctrl / "jobs" / "bad.exit").read_text(), "126")


class KillSessionTest(unittest.TestCase):
    """guest_host.kill_session: a guest's vcan-run whose `timeout` made a process group of its own (so the
    guest's kernel was not in vcan-run's group) is ended with every group below it."""

    def test_a_descendant_in_a_group_of_its_own_is_killed_too(self):
        from hil.guest_host import kill_session
        with tempfile.TemporaryDirectory() as tmp:
            pidfile = Path(tmp) / "pid"
            # bash (session leader) -> timeout (its own process group) -> sh -> sleep
            p = subprocess.Popen(["bash", "-c", f"timeout 60 sh -c 'echo $$ > {pidfile}; sleep 60'; sleep 60"],
                                 start_new_session=True)
            deadline = time.monotonic() + 10
            while not (pidfile.exists() and pidfile.read_text().strip()) and time.monotonic() < deadline:
                time.sleep(0.05)
            inner = int(pidfile.read_text())
            self.assertNotEqual(os.getpgid(inner), os.getpgid(p.pid))  # the case a killpg of p's group misses
            kill_session(p.pid)
            p.wait(5)
            deadline = time.monotonic() + 5
            while Path(f"/proc/{inner}").exists() and time.monotonic() < deadline:
                try:
                    if open(f"/proc/{inner}/stat").read().split(")")[1].split()[0] == "Z":
                        break  # a zombie until init reaps it: ended
                except OSError:
                    break
                time.sleep(0.05)
            alive = Path(f"/proc/{inner}").exists() and open(f"/proc/{inner}/stat").read().split(")")[1].split()[0] != "Z"
            self.assertFalse(alive, "the process in timeout's group survived")


class AliveTest(unittest.TestCase):
    def test_agent_ends_its_jobs_when_the_launcher_is_gone(self):
        with tempfile.TemporaryDirectory() as tmp:
            ctrl = Path(tmp)
            (ctrl / "jobs").mkdir()
            (ctrl / "alive").touch()
            saved = guest_agent.ALIVE_TIMEOUT_S
            guest_agent.ALIVE_TIMEOUT_S = 0.5
            try:
                agent = guest_agent.Agent(ctrl)
                job = GuestJob(ctrl, "orphan", ["sleep", "30"], {"PATH": "/usr/bin:/bin"}, tmp, ctrl / "o.log")
                t0 = time.monotonic()
                self.assertEqual(agent.serve(), 0)  # nobody touches alive: serve() ends by itself
                self.assertLess(time.monotonic() - t0, 10)
                self.assertEqual(job.poll(), -signal.SIGTERM)
            finally:
                guest_agent.ALIVE_TIMEOUT_S = saved


if __name__ == "__main__":
    unittest.main(verbosity=2)
