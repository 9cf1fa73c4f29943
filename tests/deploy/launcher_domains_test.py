#!/usr/bin/python3
"""launcher_domains_test: the run's DDS domain (deploy/launcher/hil/domains.py). A domain held by one process
is not handed out again while its lock file is open, by this process or another (the C++ tests'
unique_domain_id takes the same locks); a closed one is free again; the range is 20..232 and wraps."""
import subprocess
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import domains  # noqa: E402


class Domains(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = Path(self.tmp.name) / "locks"

    def tearDown(self):
        self.tmp.cleanup()

    def test_a_held_domain_is_skipped_and_a_released_one_reused(self):
        d1, f1 = domains.claim_domain(0, self.dir)
        d2, f2 = domains.claim_domain(0, self.dir)
        self.assertEqual((d1, d2), (20, 21))
        f1.close()
        d3, f3 = domains.claim_domain(0, self.dir)
        self.assertEqual(d3, 20)
        f2.close()
        f3.close()

    def test_another_process_holding_it_counts(self):
        holder = subprocess.Popen([sys.executable, "-c", (
            "import sys; sys.path.insert(0, sys.argv[1]); from hil import domains; from pathlib import Path; "
            "d, f = domains.claim_domain(5, Path(sys.argv[2])); print(d, flush=True); sys.stdin.read()"),
            str(ROOT / "deploy" / "launcher"), str(self.dir)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        try:
            held = int(holder.stdout.readline())
            self.assertEqual(held, 25)
            d, f = domains.claim_domain(5, self.dir)
            self.assertEqual(d, 26)
            f.close()
        finally:
            holder.stdin.close()
            holder.wait(10)
        d, f = domains.claim_domain(5, self.dir)  # the holder has ended: its lock is gone with it
        self.assertEqual(d, 25)
        f.close()

    def test_the_range_wraps_and_ends_at_232(self):
        span = domains.LAST - domains.FIRST + 1
        d, f = domains.claim_domain(span - 1, self.dir)
        self.assertEqual(d, 232)
        d2, f2 = domains.claim_domain(span - 1, self.dir)
        self.assertEqual(d2, 20)
        f.close()
        f2.close()

    def test_no_lock_directory_falls_back_to_the_pid_choice(self):
        blocker = Path(self.tmp.name) / "file"
        blocker.write_text("")
        d, f = domains.claim_domain(3, blocker / "locks")
        self.assertEqual((d, f), (23, None))


if __name__ == "__main__":
    unittest.main(verbosity=2)
