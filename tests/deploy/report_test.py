#!/usr/bin/python3
"""Unit tests of the launcher's report (deploy/launcher/report.py) without processes: how its timing
assertions read simulation times. Simulation times are multiples of the control period and their
differences carry rounding (stamps in ns: 150000000e-9 - 100000000e-9 = 0.05000000000000002): a reaction
exactly at its bound passes (a clean-machine run failed cylinder-silent with "813 after 50.0 ms; bound
50 ms"), one control period later does not."""
import sys
import types
import unittest
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "deploy" / "launcher"))
import report  # noqa: E402


def scenario(asserts):
    return types.SimpleNamespace(asserts=asserts, resolved_variables={}, references={})


def health_record(events):
    """system_health columns as the recorder writes them: (t_s, source, code) per event."""
    return {"system_health": {
        "t_s": np.array([t for t, _, _ in events]), "wall_s": np.array([10.0 + t for t, _, _ in events]),
        "severity": np.array([2] * len(events)), "code": np.array([c for _, _, c in events]),
        "source": [s for _, s, _ in events], "text": ["event"] * len(events)}}


NS = 1e-9  # the record's t_s is stamp_ns * 1e-9


def run(asserts, data, fault_sim_s=100_000_000 * NS):
    result = {"events": [{"fault": "silent", "sim_s": fault_sim_s, "wall_s": 10.0 + fault_sim_s}],
              "sim_s": 1.0, "recorder_wall_offset_s": 0.0}
    return report.evaluate(scenario(asserts), data, result, {})


class HealthEventAfterFault(unittest.TestCase):
    def check(self, event_t_s, within_s):
        a = {"kind": "health_event_after_fault", "name": "detected", "fault": "silent", "source": "plant_sim",
             "code": 5001, "within_s": within_s}
        return run([a], health_record([(event_t_s, "plant_sim", 5001)]))[0]

    def test_a_reaction_exactly_at_the_bound_passes(self):
        self.assertGreater(150_000_000 * NS - 100_000_000 * NS, 0.05)  # the rounding this is about
        c = self.check(150_000_000 * NS, 0.05)
        self.assertTrue(c["passed"], c["detail"])

    def test_one_period_later_fails(self):
        c = self.check(160_000_000 * NS, 0.05)
        self.assertFalse(c["passed"], c["detail"])
        self.assertIn("after 60.0 ms", c["detail"])

    def test_a_bound_from_a_scenario_variable(self):
        a = {"kind": "health_event_after_fault", "fault": "silent", "code": 5001, "within_s": "{bound}"}
        sc = scenario([a])
        sc.resolved_variables = {"bound": "0.05"}
        result = {"events": [{"fault": "silent", "sim_s": 100_000_000 * NS, "wall_s": 10.1}], "sim_s": 1.0}
        c = report.evaluate(sc, health_record([(150_000_000 * NS, "plant_sim", 5001)]), result, {})[0]
        self.assertTrue(c["passed"], c["detail"])


class ScheduledFault(unittest.TestCase):
    """A plant_sim fault sent ahead and stamped began at its at_s exactly: an event stamped before it is not
    its detection, even when the recorder received it after the launcher logged the fault."""

    def events(self, scheduled):
        fe = {"fault": "silent", "sim_s": 0.3, "wall_s": 10.45, "scheduled": scheduled}
        early = {"t_s": 0.29, "wall_s": 10.5, "source": "estimator", "severity": 1, "code": 6006, "text": ""}
        return fe, early

    def test_an_event_before_the_stamp_is_not_after_a_scheduled_fault(self):
        fe, early = self.events(True)
        self.assertFalse(report.after_fault(early, fe, 1.0))
        self.assertTrue(report.after_fault(dict(early, t_s=0.3), fe, 1.0))

    def test_an_unscheduled_fault_also_counts_what_was_received_after_it(self):
        fe, early = self.events(False)
        self.assertTrue(report.after_fault(early, fe, 1.0))


class RecordComplete(unittest.TestCase):
    def test_a_record_ending_at_the_duration_up_to_rounding_is_complete(self):
        t = np.arange(0, 31) * 10_000_000 * NS  # 0.3 s at 100 Hz, up to rounding
        data = {"plant_truth": {"t_s": t, "seq": np.arange(t.size)}}
        a = {"kind": "record_complete", "topic": "plant/truth", "until_s": 0.3 + 1e-12}
        c = run([a], data)[0]
        self.assertTrue(c["passed"], c["detail"])
        data["plant_truth"]["seq"] = np.delete(np.arange(t.size), 7)  # a gap
        data["plant_truth"]["t_s"] = np.delete(t, 7)
        self.assertFalse(run([a], data)[0]["passed"])


if __name__ == "__main__":
    unittest.main()
