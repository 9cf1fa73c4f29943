#!/usr/bin/python3
"""launcher_signal_test: hil-launch stopped by a signal mid-run leaves nothing behind (docs/launcher.md).

A real run (deploy/hil-launch with the testbench's processes) gets SIGTERM (then, in a second case, SIGHUP)
while its loop runs. The launcher must exit with 1, write run.json and the report with the interruption on
record, and stop everything it started: no process that was below it before the signal is left (hil-recorder,
plant_sim, the mpc, ...; deploy/vcan-run's guest for a CAN scenario), and no network namespace of the run stays.
The runs are lengthened (--set duration_s=300; lockstep runs faster than real time) so that the signal lands
while the loop runs. With `--can` the same is done with can-truth.toml, whose rig boots as a user-mode
guest host (tap, bridge, namespaces).
"""
import json
import os
import signal
import subprocess
import sys
import threading
import time
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("HIL_BIN_DIR", ROOT / "build/bin"))
OUT_BASE = Path(os.environ.get("HIL_TEST_OUT", "/var/tmp/hil-launcher-signal-test"))
CAN = "--can" in sys.argv


def descendants(pid: int) -> dict[int, str]:
    """Every process below pid (children, grandchildren, ...): pid -> its start time (field 22 of
    /proc/PID/stat), which tells a process from a later one that reuses its pid."""
    children: dict[int, list[int]] = {}
    start: dict[int, str] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        children.setdefault(int(fields[1]), []).append(int(d.name))
        start[int(d.name)] = fields[19]
    found, todo = {}, [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            found[c] = start[c]
            todo.append(c)
    return found


def still_running(procs: dict[int, str]) -> list[str]:
    left = []
    for pid, started in procs.items():
        try:
            stat = Path(f"/proc/{pid}/stat").read_text()
            if stat[stat.rindex(")") + 2:].split()[19] == started and stat[stat.rindex(")") + 2] != "Z":
                left.append(f"{pid}: {Path(f'/proc/{pid}/cmdline').read_bytes().replace(bytes(1), b' ').decode()}")
        except OSError:
            continue
    return left


def run_namespaces(launcher_pid: int) -> list[str]:
    prefix = f"hil{launcher_pid % 10000}"
    r = subprocess.run(["ip", "netns", "list"], stdout=subprocess.PIPE, text=True)
    return [l.split()[0] for l in r.stdout.splitlines() if l.split() and l.split()[0].startswith(prefix + "-")]


class LauncherSignal(unittest.TestCase):
    def stop_mid_run(self, scenario: str, sig: signal.Signals):
        out = OUT_BASE / f"{Path(scenario).stem}-{sig.name}-{os.getpid()}"
        p = subprocess.Popen([str(ROOT / "deploy/hil-launch"), str(ROOT / "deploy/scenarios" / scenario),
                              "--out", str(out), "--bin", str(BIN), "--set", "duration_s=300"],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        # Wait until the loop runs: the launcher's first progress line ("sim t = ...").
        lines: list[str] = []
        reader = threading.Thread(target=lambda: lines.extend(iter(p.stdout.readline, "")), daemon=True)
        reader.start()
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and p.poll() is None and not any("sim t =" in l for l in lines):
            time.sleep(0.2)
        self.assertIsNone(p.poll(), "the run ended before the signal:\n" + "".join(lines))
        self.assertTrue(any("sim t =" in l for l in lines), "no progress within 240 s:\n" + "".join(lines))
        started = descendants(p.pid)
        self.assertGreaterEqual(len(started), 3, f"the run's processes were not found below the launcher {p.pid}:\n"
                                + "".join(lines))
        namespaces_before = run_namespaces(p.pid)
        p.send_signal(sig)
        try:
            p.wait(timeout=120)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
            self.fail(f"hil-launch did not stop within 120 s of {sig.name}:\n" + "".join(lines))
        reader.join(10)
        p.stdout.close()
        output = "".join(lines)
        self.assertEqual(p.returncode, 1, output)
        self.assertIn(f"interrupted ({sig.name})", output)
        time.sleep(0.5)
        self.assertEqual(still_running(started), [], f"left running after {sig.name}:\n{output}")
        self.assertEqual(run_namespaces(p.pid), [], f"namespaces left (had {namespaces_before}):\n{output}")
        run_json = json.loads((out / "run.json").read_text())
        self.assertTrue(run_json["interrupted"])
        self.assertTrue(any(e["what"] == f"interrupted ({sig.name})" for e in run_json["events"]))
        self.assertTrue((out / "report.md").exists())
        return namespaces_before

    @unittest.skipIf(CAN, "the CAN case only")
    def test_sigterm_during_a_lockstep_run_stops_everything(self):
        self.stop_mid_run("ideal-estimator.toml", signal.SIGTERM)

    @unittest.skipIf(CAN, "the CAN case only")
    def test_sighup_does_the_same(self):
        self.stop_mid_run("ideal-truth.toml", signal.SIGHUP)

    @unittest.skipUnless(CAN, "needs a user-mode guest (--can)")
    def test_sigterm_during_a_guest_host_run_stops_the_guest_and_removes_the_network(self):
        namespaces = self.stop_mid_run("can-truth.toml", signal.SIGTERM)
        self.assertTrue(namespaces, "can-truth's launcher namespace was not seen before the signal")


if __name__ == "__main__":
    unittest.main(argv=[a for a in sys.argv if a != "--can"])
