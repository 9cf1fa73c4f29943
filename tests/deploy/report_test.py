#!/usr/bin/python3
"""Unit tests of the launcher's report (deploy/launcher/hil/report.py) without processes: how its timing
assertions read simulation times. Simulation times are multiples of the control period and their
differences carry rounding (stamps in ns: 150000000e-9 - 100000000e-9 = 0.05000000000000002): a reaction
exactly at its bound passes (a clean-machine run failed cylinder-silent with "813 after 50.0 ms; bound
50 ms"), one control period later does not. Also the assertions of a real-time CAN run (tpdo_missing_at_most,
deadline_misses_within_floor, health_events_at_most, end_to_end_latency_below_ms) and the end-to-end latency
loader (OUT/rpdo.csv and plant_sim's final summary), each on small synthetic data; and the health codes the
report interprets (bus load, acknowledgements of an injected fault), taken from the registry by name; and the
merge of several gateways' partial actuators/state rows that the report's cylinder readers use."""
import dataclasses
import importlib.util
import json
import math
import sys
import tempfile
import types
import unittest
import unittest.mock
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "deploy" / "launcher"))
from hil import report  # noqa: E402
from hil.registry import Registry, RegistryError  # noqa: E402

# The report takes the codes it interprets from the registry by name; the fixture has the registry's schema.
REGISTRY = Registry.load(Path(__file__).resolve().parent / "registry_fixture.json")


def scenario(asserts):
    return types.SimpleNamespace(asserts=asserts, resolved_variables={}, references={}, registry=REGISTRY)


def health_record(events):
    """system_health columns as the recorder writes them: (t_s, source, code) per event."""
    return {"system_health": {
        "t_s": np.array([t for t, _, _ in events]), "wall_s": np.array([10.0 + t for t, _, _ in events]),
        "severity": np.array([2] * len(events)), "code": np.array([c for _, _, c in events]),
        "source": [s for _, s, _ in events], "text": ["event"] * len(events)}}


NS = 1e-9  # the record's t_s is stamp_ns * 1e-9


def run(asserts, data, fault_sim_s=100_000_000 * NS, **result_extra):
    result = {"events": [{"fault": "silent", "sim_s": fault_sim_s, "wall_s": 10.0 + fault_sim_s}],
              "sim_s": 1.0, "recorder_wall_offset_s": 0.0, **result_extra}
    return report.evaluate(scenario(asserts), data, result, {}, out=result_extra.get("out"))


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


def renumbered(name: str, code: int) -> Registry:
    """The fixture with health code `name` moved to number `code`: what the report counts follows the registry."""
    return Registry([dataclasses.replace(h, code=code) if h.name == name else h for h in REGISTRY.health_codes],
                    REGISTRY.exit_codes, REGISTRY.fault_kinds)


class CodesFromTheRegistry(unittest.TestCase):
    """The codes the report interprets (the bus load, the acknowledgements of an injected fault) are the
    registry's, by name: renumber one in the registry and the report follows."""

    def events(self):
        rows = [(0.1, "actuator_gw", 800, 0, "bus_load vcan0 12.5 % (window 1 s)"),
                (0.2, "actuator_gw", 900, 0, "bus_load vcan0 40.0 % (window 1 s)"),
                (0.31, "cylinder_sim", 820, 1, "fault stuck injected on A05"),
                (0.35, "actuator_gw", 814, 2, "A05 reports FAULT_HOLD")]
        return {"system_health": {
            "t_s": np.array([r[0] for r in rows]), "wall_s": np.array([10.0 + r[0] for r in rows]),
            "severity": np.array([r[3] for r in rows]), "code": np.array([r[2] for r in rows]),
            "source": [r[1] for r in rows], "text": [r[4] for r in rows]}}

    def test_bus_load(self):
        a = {"kind": "bus_load_percent", "at_most": 50}
        result = {"events": [], "sim_s": 1.0, "recorder_wall_offset_s": 0.0}
        c = report.evaluate(scenario([a]), self.events(), result, {})[0]
        self.assertIn("peak bus load 12.50 %", c["detail"])
        sc = scenario([a])
        sc.registry = renumbered("actuator_gw.bus_load", 900)
        self.assertIn("peak bus load 40.00 %", report.evaluate(sc, self.events(), result, {})[0]["detail"])
        self.assertEqual(report.bus_load_series(self.events(), 900), {"vcan0": ([10.2], [40.0])})

    def test_an_acknowledgement_is_no_detection(self):
        result = {"events": [{"fault": "stuck", "kind": "stuck", "target": "A05", "sim_s": 0.3, "wall_s": 10.3}],
                  "sim_s": 1.0, "recorder_wall_offset_s": 0.0}
        md = "\n".join(report.fault_reactions(scenario([]), self.events(), result))
        self.assertIn("actuator_gw #814: A05 reports FAULT_HOLD", md)
        sc = scenario([])
        sc.registry = renumbered("cylinder_sim.fault_injected", 829)
        md = "\n".join(report.fault_reactions(sc, self.events(), result))
        self.assertIn("cylinder_sim #820: fault stuck injected", md)

    def test_a_registry_without_them_is_refused(self):
        reg = Registry([h for h in REGISTRY.health_codes if h.name != "cylinder_sim.fault_cleared"],
                       REGISTRY.exit_codes, REGISTRY.fault_kinds)
        with self.assertRaisesRegex(RegistryError, "no health code named 'cylinder_sim.fault_cleared'"):
            report.check_registry(reg)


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
        c = run([a], data)[0]
        self.assertFalse(c["passed"])
        self.assertIn("1 missing", c["detail"])

    def test_a_duplicate_fails_unless_allowed_and_a_gap_fails_always(self):
        t = np.arange(0, 31) * 0.01
        seq = np.insert(np.arange(t.size), 12, 12)  # tick 12 twice (a restarted estimator's first estimate)
        data = {"estimator_state": {"t_s": np.insert(t, 12, t[12]), "seq": seq}}
        a = {"kind": "record_complete", "topic": "estimator/state", "until_s": 0.3}
        c = run([a], data)[0]
        self.assertFalse(c["passed"], c["detail"])
        self.assertIn("1 duplicates", c["detail"])
        c = run([{**a, "duplicates": True}], data)[0]
        self.assertTrue(c["passed"], c["detail"])
        data["estimator_state"]["seq"] = np.delete(seq, 20)
        data["estimator_state"]["t_s"] = np.delete(data["estimator_state"]["t_s"], 20)
        self.assertFalse(run([{**a, "duplicates": True}], data)[0]["passed"])

    def test_what_dds_lost_is_in_the_detail(self):
        t = np.arange(0, 31) * 0.01
        data = {"plant_truth": {"t_s": np.delete(t, 5), "seq": np.delete(np.arange(t.size), 5)}}
        a = {"kind": "record_complete", "topic": "plant/truth", "until_s": 0.3}
        c = run([a], data, dds_lost={"plant/truth": {"lost": 1, "rejected": 0}})[0]
        self.assertFalse(c["passed"])
        self.assertIn("DDS never delivered 1", c["detail"])


class TpdoMissingAtMost(unittest.TestCase):
    """actuators/state status bit 0x80 (no_feedback): no TPDO answered that SYNC."""

    def data(self):
        t = np.arange(20) * 0.01
        st = np.full((20, 4), 1)  # ACTIVE
        st[0:5, :] |= report.STATUS_FLAGS["no_feedback"]  # start-up: before after_s = 0.05
        st[10, 2] |= report.STATUS_FLAGS["no_feedback"]
        st[12, 2] |= report.STATUS_FLAGS["no_feedback"]
        st[15, 1] |= report.STATUS_FLAGS["no_feedback"] | report.STATUS_FLAGS["node_lost"]
        return {"actuators_state": {"t_s": t, "status": st.astype(float)}}

    def test_within_the_fraction_after_start_up_passes(self):
        c = run([{"kind": "tpdo_missing_at_most", "fraction": 0.05, "after_s": 0.05}], self.data())[0]
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("3 of 60 cylinder-periods without TPDO (5.00 %), worst cylinder #2 2", c["detail"])

    def test_start_up_counted_fails(self):
        c = run([{"kind": "tpdo_missing_at_most", "fraction": 0.05}], self.data())[0]
        self.assertFalse(c["passed"], c["detail"])
        self.assertIn("23 of 80", c["detail"])

    def test_a_count_bound_and_after_s_from_a_variable(self):
        sc = scenario([{"kind": "tpdo_missing_at_most", "count": 2, "after_s": "{t}"}])
        sc.resolved_variables = {"t": "0.05"}
        result = {"events": [], "sim_s": 1.0}
        c = report.evaluate(sc, self.data(), result, {})[0]
        self.assertFalse(c["passed"], c["detail"])  # 3 > 2
        sc.asserts[0]["count"] = 3
        self.assertTrue(report.evaluate(sc, self.data(), result, {})[0]["passed"])

    def test_until_s_ends_the_window_at_the_run_s_end(self):
        # The misses at 0.12 s and 0.15 s lie after until_s = 0.11 s (the gateway sends on after the plant ends).
        c = run([{"kind": "tpdo_missing_at_most", "count": 1, "after_s": 0.05, "until_s": 0.11}], self.data())[0]
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("1 of 28 cylinder-periods without TPDO", c["detail"])
        self.assertIn("0.05 s <= t <= 0.11 s, 7 samples", c["detail"])
        c = run([{"kind": "tpdo_missing_at_most", "count": 1, "after_s": 0.05, "until_s": 0.15}], self.data())[0]
        self.assertFalse(c["passed"], c["detail"])

    def test_no_bound_given_fails(self):
        c = run([{"kind": "tpdo_missing_at_most"}], self.data())[0]
        self.assertFalse(c["passed"])
        self.assertIn("fraction", c["detail"])


class MergedActuatorState(unittest.TestCase):
    """Several gateways (actuator_gw --interface): each row of the record carries its gateway's cylinders, the
    others NOT_CARRIED; the report's cylinder readers (tpdo_missing_at_most, device_state_within, the fault
    reactions, the cylinder force plot) see one merged row of the building per stamp."""
    NC, ACTIVE, NF = report.NOT_CARRIED, 1, report.STATUS_FLAGS["no_feedback"]

    def rows(self):
        """Three cylinders: gateway 0 carries #0 and #1, gateway 1 carries #2; ticks 0, 0.01, 0.02 s (gateway
        1's part of tick 0.01 s comes first; gateway 1 stopped before tick 0.02 s)."""
        nc, on = self.NC, self.ACTIVE
        t = [0.0, 0.0, 0.01, 0.01, 0.02]
        seq = [0, 0, 1, 1, 2]
        st = [[on, on, nc], [nc, nc, on], [nc, nc, on | self.NF], [on, on, nc], [on, on, nc]]
        f = [[1.0, 2.0, 0.0], [0.0, 0.0, 3.0], [0.0, 0.0, 6.0], [4.0, 5.0, 0.0], [7.0, 8.0, 0.0]]
        return {"actuators_state": {"t_s": np.array(t), "seq": np.array(seq, dtype=float),
                                    "wall_s": np.array([1.0, 1.2, 2.3, 2.1, 3.0]),
                                    "status": np.array(st, dtype=float), "force_N": np.array(f),
                                    "stroke_m": np.zeros((5, 3))}}

    def test_one_row_per_stamp_with_every_gateways_cylinders(self):
        m = report.merged_actuator_state(self.rows())
        np.testing.assert_array_equal(m["t_s"], [0.0, 0.01, 0.02])
        np.testing.assert_array_equal(m["force_N"], [[1, 2, 3], [4, 5, 6], [7, 8, 0]])
        np.testing.assert_array_equal(m["status"], [[1, 1, 1], [1, 1, 1 | self.NF], [1, 1, self.NC]])
        np.testing.assert_array_equal(m["seq"], [0, 1, 2])
        np.testing.assert_array_equal(m["wall_s"], [1.2, 2.3, 3.0])  # when the last part arrived
        self.assertEqual(m["stroke_m"].shape, (3, 3))

    def test_a_cylinder_carried_twice_keeps_the_first_value(self):
        data = self.rows()
        tab = data["actuators_state"]
        for k in tab:
            tab[k] = np.concatenate([tab[k], tab[k][3:4]])  # gateway 0's part of tick 0.01 s again ...
        tab["force_N"][-1] = [9.0, 9.0, 0.0]  # ... with other values (a conflict)
        np.testing.assert_array_equal(report.merged_actuator_state(data)["force_N"][1], [4, 5, 6])

    def test_full_rows_are_the_record_as_it_is(self):
        # One gateway of the whole building: nothing NOT_CARRIED, rows not merged, even with one stamp twice
        # (a real-time gateway holding after the plant's end repeats its last command's stamp).
        data = {"actuators_state": {"t_s": np.array([0.0, 0.01, 0.01]), "status": np.ones((3, 2))}}
        self.assertIs(report.merged_actuator_state(data), data["actuators_state"])
        self.assertEqual(report.merged_actuator_state({}), {})

    def test_tpdo_missing_counts_carried_cylinder_periods_of_the_merged_rows(self):
        c = run([{"kind": "tpdo_missing_at_most", "count": 1}], self.rows())[0]
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("1 of 8 cylinder-periods without TPDO", c["detail"])  # 3 + 3 + 2: #2 not carried at 0.02 s
        self.assertIn("worst cylinder #2 1", c["detail"])
        self.assertIn("3 samples", c["detail"])

    def test_device_state_of_all_cylinders_holds_on_the_merged_rows(self):
        a = {"kind": "device_state_within", "fault": "silent", "actuator": "all", "state": "ACTIVE",
             "within_s": 0.0}
        c = run([a], self.rows(), fault_sim_s=0.0)[0]
        self.assertTrue(c["passed"], c["detail"])  # row by row no row had every cylinder ACTIVE
        c = run([dict(a, stays=True)], self.rows(), fault_sim_s=0.0)[0]
        self.assertFalse(c["passed"], c["detail"])  # #2 not carried at 0.02 s: no longer ACTIVE
        self.assertIn("left it at t = 0.020 s", c["detail"])
        c = run([{"kind": "device_state_within", "fault": "silent", "actuator": 2, "state": "ACTIVE",
                  "at_end": True}], self.rows(), fault_sim_s=0.0)[0]
        self.assertFalse(c["passed"], c["detail"])
        self.assertIn("not carried", c["detail"])

    def test_stays_bounds_the_final_stretch_and_at_end_takes_until_s(self):
        # One cylinder, flagged no_feedback at 0.01 s, a late TPDO clears it at 0.02 s, flagged from 0.03 s on.
        t = np.arange(6) * 0.01
        st = np.full((6, 1), 1)
        for i in (1, 3, 4):
            st[i, 0] |= report.STATUS_FLAGS["no_feedback"]
        st[5, 0] = 1  # the sample after the run's end: ACTIVE again (not flagged)
        data = {"actuators_state": {"t_s": t, "status": st.astype(float)}}
        a = {"kind": "device_state_within", "fault": "silent", "actuator": 0, "flag": "no_feedback",
             "within_s": 0.04, "stays": True}
        c = run([a], data, fault_sim_s=0.0)[0]
        self.assertFalse(c["passed"], c["detail"])  # not flagged at the end (0.05 s)
        data["actuators_state"]["status"][5, 0] = float(1 | report.STATUS_FLAGS["no_feedback"])
        c = run([a], data, fault_sim_s=0.0)[0]
        self.assertTrue(c["passed"], c["detail"])  # the final stretch from 0.03 s is within 40 ms
        self.assertIn("left it at t = 0.020 s", c["detail"])
        self.assertIn("held it from t = 0.030 s to the end, 30 ms after the fault", c["detail"])
        c = run([dict(a, within_s=0.02)], data, fault_sim_s=0.0)[0]
        self.assertFalse(c["passed"], c["detail"])  # 30 ms > 20 ms
        # at_end with until_s: the last sample at or before it
        e = {"kind": "device_state_within", "fault": "silent", "actuator": 0, "state": "ACTIVE", "at_end": True}
        self.assertFalse(run([e], data, fault_sim_s=0.0)[0]["passed"])  # 0.05 s: flagged
        c = run([dict(e, until_s=0.025)], data, fault_sim_s=0.0)[0]
        self.assertTrue(c["passed"], c["detail"])  # 0.02 s: ACTIVE, no flag
        self.assertIn("t = 0.020 s", c["detail"])

    def test_fault_reactions_see_a_change_of_the_building_not_of_the_gateway(self):
        result = {"events": [{"fault": "f", "kind": "kill", "target": "gw1", "sim_s": 0.005, "wall_s": 1.5}],
                  "sim_s": 0.02, "recorder_wall_offset_s": 0.0}
        md = "\n".join(report.fault_reactions(scenario([]), self.rows(), result))
        # the first change after the fault: #2 flagged at 0.01 s (not the step from gateway 0's row to 1's)
        self.assertIn("#2 ACTIVE->ACTIVE+no_feedback", md)
        self.assertNotIn("not carried->", md)

    def test_the_cylinder_force_plot_is_made_from_the_merged_rows(self):
        with tempfile.TemporaryDirectory() as d:
            made = report.plots(self.rows(), Path(d))
            self.assertIn("plots/cylinder_forces.png", made)


class DeadlineMissesWithinFloor(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.log = Path(self.tmp.name) / "timer_floor.log"
        self.log.write_text('bench_timer: SCHED_FIFO 50\n{"bench":"timer","rt_priority":50,"rt_ok":true,"rate_hz":100,'
                            '"wakeups":500,"median_ms":0.05,"p99_ms":0.2,"max_ms":12.0,"deadline_ms":10,'
                            '"over_deadline":2}\n')

    def check(self, misses, ticks=201, **extra):
        late = np.full(ticks, 0.001)
        late[:misses] = 0.0125
        data = {"plant_truth": {"t_s": np.arange(ticks) * 0.01, "lateness_s": late},
                "model_info": {"control_period_s": np.array([[0.01]])}}
        a = {"kind": "deadline_misses_within_floor", "process": "timer_floor", **extra}
        return run([a], data, logs={"timer_floor": str(self.log)})[0]

    def test_floor_plus_one_per_10000_ticks_rounded_up_passes(self):
        c = self.check(3)  # floor 2 + ceil(201 / 10000) = 3
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("3 of 201 plant ticks", c["detail"])
        self.assertIn("allowed 3", c["detail"])

    def test_one_more_fails(self):
        c = self.check(4)
        self.assertFalse(c["passed"], c["detail"])

    def test_per_10000_ticks(self):
        self.assertTrue(self.check(5, ticks=20_000, per_10000_ticks=1.5)["passed"])  # 2 + ceil(3.0)
        self.assertFalse(self.check(6, ticks=20_000, per_10000_ticks=1.5)["passed"])

    def test_no_floor_summary_fails_clearly(self):
        self.log.write_text("bench_timer: killed\n")
        c = self.check(0)
        self.assertFalse(c["passed"])
        self.assertIn("no bench_timer summary of process 'timer_floor'", c["detail"])


class MemoryGrowthAtMost(unittest.TestCase):
    @staticmethod
    def series(mib_per_min, start_kB=30_000, seconds=120):
        # a start-up climb of 5 MiB in the first 10 s (not counted: only the second half is), then the slope
        return [[float(t), start_kB + (5 * 1024 if t >= 10 else 512 * t) + mib_per_min * 1024 * t / 60.0]
                for t in range(seconds)]

    def check(self, memory, **extra):
        return run([{"kind": "memory_growth_at_most", "mib_per_min": 0.1, **extra}], {}, memory_kB=memory)[0]

    def test_flat_passes_and_a_leak_fails(self):
        c = self.check({"hil-recorder": self.series(0.0), "mpc": self.series(0.05)})
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("hil-recorder +0.000", c["detail"])
        c = self.check({"hil-recorder": self.series(1.5), "mpc": self.series(0.0)})
        self.assertFalse(c["passed"], c["detail"])
        self.assertIn("hil-recorder +1.500", c["detail"])

    def test_one_process_by_name(self):
        memory = {"hil-recorder": self.series(1.5), "mpc": self.series(0.0)}
        self.assertTrue(self.check(memory, process="mpc")["passed"])
        c = self.check(memory, process="estimator")  # not sampled (e.g. in a guest host): fails, says so
        self.assertFalse(c["passed"])
        self.assertIn("estimator no samples", c["detail"])

    def test_the_same_slope_as_the_memory_table(self):
        s = self.series(0.7)
        self.assertAlmostEqual(report.memory_growth_mib_per_min(s), 0.7, places=6)
        self.assertTrue(math.isnan(report.memory_growth_mib_per_min(s[:3])))


class HealthEventsAtMost(unittest.TestCase):
    def data(self, texts):
        n = len(texts)
        return {"system_health": {
            "t_s": 1.7e9 + np.arange(n, dtype=float), "wall_s": 10.0 + np.arange(n, dtype=float),
            "severity": np.full(n, 2), "code": np.full(n, 803), "source": ["actuator_gw"] * n, "text": texts}}

    A = {"kind": "health_events_at_most", "source": "actuator_gw", "code": 803, "text_contains": "went stale"}

    def test_the_start_up_event_is_not_a_stale_command(self):
        c = run([self.A], self.data(["no mpc/command received yet; every cylinder to HOLD"]))[0]
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("0 events", c["detail"])

    def test_a_stale_command_fails(self):
        c = run([self.A], self.data(["no mpc/command received yet; every cylinder to HOLD",
                                     "mpc/command seq 70 went stale (past valid_until_ns 860000000)"]))[0]
        self.assertFalse(c["passed"], c["detail"])
        self.assertIn("1 events", c["detail"])
        self.assertIn("seq 70 went stale", c["detail"])

    def test_at_most_and_code(self):
        two = self.data(["seq 1 went stale", "seq 2 went stale"])
        self.assertTrue(run([dict(self.A, at_most=2)], two)[0]["passed"])
        self.assertTrue(run([dict(self.A, code=813)], two)[0]["passed"])  # no 813 at all


class GuestClocks(unittest.TestCase):
    """A guest host's processes stamp with the guest's CLOCK_REALTIME: health stamps and the bus log are put on
    this host's clock with the offset rig_clock_offset estimates (docs/rig-guest.md, "The two hosts' clocks")."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        logs = Path(self.tmp.name)
        (logs / "plant_sim.log").write_text(
            '[info] plant_sim: [5007] plant_sim finished: {"ticks": 1, "input_clock_delta_min_ns": 31400000}\n')
        (logs / "gw.log").write_text('[info] actuator_gw: [824] {"command_clock_delta_min_ns":-30600000}\n')
        self.result = {"logs": {"plant_sim": str(logs / "plant_sim.log"), "gw_rig": str(logs / "gw.log")}}
        proc = lambda name, exe, host: types.SimpleNamespace(name=name, exe=exe, host=host)  # noqa: E731
        self.sc = types.SimpleNamespace(
            hosts={"rig": {"kind": "uml", "can_interfaces": ["vcan0"]}, "ctl": {"kind": "netns"}},
            processes=[proc("gw_rig", "actuator_gw", "rig"), proc("cyl", "cylinder_sim", "rig"),
                       proc("plant_sim", "plant_sim", "local"), proc("mpc", "mpc", "ctl")])

    def test_offsets_by_process_and_bus_log(self):
        # d1 = -30.6 ms, d2 = 31.4 ms: the guest 31.0 ms behind, +- 0.4 ms
        offsets = report.guest_clock_offsets(self.sc, self.result)
        self.assertEqual(sorted(offsets), ["cyl", "gw_rig"])  # the guest's processes only
        for v in offsets.values():
            self.assertAlmostEqual(v, -0.031, places=12)
        self.assertAlmostEqual(report.bus_log_clock_offset(self.sc, self.result, "vcan0"), -0.031)
        self.assertEqual(report.bus_log_clock_offset(self.sc, self.result, "vcan9"), 0.0)
        self.sc.hosts["rig"]["kind"] = "netns"  # a namespace shares this host's clock
        self.assertEqual(report.guest_clock_offsets(self.sc, self.result), {})

    def test_host_stamped_events_of_the_guest_move_to_this_clock(self):
        epoch = 1_797_000_000.0  # this host's clock at launcher wall 0
        data = {"system_health": {
            "t_s": np.array([epoch + 5.0 - 0.031, epoch + 5.0, 0.25]), "wall_s": np.array([5.1, 5.1, 5.2]),
            "severity": np.array([2, 2, 2]), "code": np.array([814, 7003, 6001]),
            "source": ["cyl", "mpc", "plant_sim"], "text": ["", "", ""]}}
        ev = report.health_events(data, 0.0, epoch, report.guest_clock_offsets(self.sc, self.result))
        self.assertAlmostEqual(ev[0]["wall_s"], 5.0, places=6)  # the guest's stamp, 31 ms behind, corrected
        self.assertAlmostEqual(ev[0]["t_s"], epoch + 5.0, places=6)
        self.assertAlmostEqual(ev[1]["wall_s"], 5.0, places=6)  # this host's process: as it was
        self.assertEqual(ev[2]["t_s"], 0.25)  # simulation stamp: untouched
        self.assertAlmostEqual(ev[2]["wall_s"], 5.2)


def process_logs(tmp, texts: dict) -> dict:
    """The run's result["logs"] for processes whose log texts are given: each written to TMP/NAME.log."""
    logs = {}
    for name, text in texts.items():
        path = Path(tmp) / f"{name}.log"
        path.write_text(text)
        logs[name] = str(path)
    return logs


class PlannedInputPeriods(unittest.TestCase):
    """Each actuator_gw's summary: SYNC periods that sent a planned input (docs/mpc.md, "Planned inputs")."""

    def test_the_last_summary_of_each_gateway_and_none_without_it(self):
        with tempfile.TemporaryDirectory() as tmp:
            result = {"logs": process_logs(tmp, {
                "gw_rig": '[info] actuator_gw: [824] {"commands":3,"planned_input_periods":1}\n'
                          '[info] actuator_gw: [824] {"commands":201,"syncs":220,"planned_input_periods":17}\n',
                "plant_sim": '[info] plant_sim: [5007] plant_sim finished: {"ticks": 1}\n'})}
            result["logs"]["gone"] = str(Path(tmp) / "missing.log")
            self.assertEqual(report.planned_input_periods(result), {"gw_rig": 17})
            rows = report.timing_and_memory({}, result, Path(tmp))
            self.assertTrue(any("gw_rig: SYNC periods on a planned input" in r and "| 17 |" in r for r in rows), rows)


class EndToEndLatency(unittest.TestCase):
    """OUT/rpdo.csv (actuator_gw) and t0_realtime_ns of plant_sim's final summary."""
    T0 = 1_797_490_181_000_000_017  # CLOCK_REALTIME ns: beyond a double's 53 bits

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.out = Path(self.tmp.name)
        (self.out / "logs").mkdir()
        self.log = self.out / "logs" / "plant_sim.log"
        self.result = {"events": [], "sim_s": 1.0, "logs": {"plant_sim": str(self.log)}, "out": self.out}

    def write(self, latencies_ns, t0=T0, unsent=0):
        # First the command of frame 0, sent before the clock started (plant_sim's start handshake): left out.
        rows = ["stamp_ns,seq,sent_realtime_ns", f"0,0,{self.T0 - 5_000_000}"]
        rows += [f"{k * 10_000_000},{k},{self.T0 + k * 10_000_000 + lat}" for k, lat in enumerate(latencies_ns, 1)]
        rows += [f"{(len(latencies_ns) + k) * 10_000_000},{len(latencies_ns) + k},0" for k in range(1, unsent + 1)]
        (self.out / "rpdo.csv").write_text("\n".join(rows) + "\n")
        summary = {"ticks": 101, "simulated_s": 1} | ({} if t0 is None else {"t0_realtime_ns": t0})
        self.log.write_text("[info] plant_sim: [5000] plant_sim started: ...\n"
                            f"[info] plant_sim: [5007] plant_sim finished: {json.dumps(summary)}\n"
                            "[info] done: 1.000 s simulated\n")

    def test_loader(self):
        self.write([1_000_001, 2_500_000, 12_000_000], unsent=2)
        lat = report.end_to_end_latency(self.out, self.result)
        self.assertEqual(lat["missing"], "")
        np.testing.assert_allclose(lat["latency_s"], [1.000001e-3, 2.5e-3, 12e-3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(lat["stamp_s"], [0.01, 0.02, 0.03])
        self.assertEqual(lat["unsent"], 2)
        self.assertEqual(lat["start"], 1)

    def test_the_commands_way_adds_up(self):
        # rpdo.csv with the command's way (actuator_gw's source/reception/taken columns): compute + transit + rig
        # is the end-to-end latency, each part on its own host's clock (the rig's put on this host's).
        rows = ["stamp_ns,seq,sent_realtime_ns,source_realtime_ns,reception_realtime_ns,taken_realtime_ns",
                f"0,0,{self.T0 - 5_000_000},0,0,0"]
        for k, (comp, transit, rig) in enumerate([(1_500_000, 400_000, 3_000_000), (2_000_000, 30_000_000, 100_000)], 1):
            frame = self.T0 + k * 10_000_000
            rows.append(f"{k * 10_000_000},{k},{frame + comp + transit + rig},{frame + comp},"
                        f"{frame + comp + transit},{frame + comp + transit + 50_000}")
        rows.append("30000000,3,0,1,2,3")  # superseded before its slot: never sent
        self.write([])
        (self.out / "rpdo.csv").write_text("\n".join(rows) + "\n")
        lat = report.end_to_end_latency(self.out, self.result)
        parts = lat["parts"]
        np.testing.assert_allclose(parts["compute_s"], [1.5e-3, 2e-3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(parts["transit_s"], [0.4e-3, 30e-3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(parts["rig_s"], [3e-3, 0.1e-3], rtol=0, atol=1e-12)
        np.testing.assert_allclose(parts["compute_s"] + parts["transit_s"] + parts["rig_s"], lat["latency_s"],
                                   rtol=0, atol=1e-12)
        self.assertEqual(lat["unsent"], 1)
        md = "\n".join(report.timing_and_memory({}, self.result, self.out))
        self.assertIn("mpc/command written -> received on the rig", md)
        # The old three columns: no parts.
        self.write([1_000_000])
        self.assertNotIn("parts", report.end_to_end_latency(self.out, self.result))

    def test_what_is_missing(self):
        self.assertIn("rpdo.csv", report.end_to_end_latency(self.out, self.result)["missing"])
        self.write([1_000_000], t0=0)
        self.assertIn("t0_realtime_ns is 0", report.end_to_end_latency(self.out, self.result)["missing"])
        self.write([1_000_000], t0=None)
        self.assertIn("no t0_realtime_ns", report.end_to_end_latency(self.out, self.result)["missing"])
        self.log.write_text("no summary\n")
        self.assertIn("summary", report.end_to_end_latency(self.out, self.result)["missing"])

    def test_rig_clock_offset_is_subtracted(self):
        # The rig's clock 7 ms ahead of this host's (its rpdo.csv times 7 ms late); transits 0.4 ms there and
        # 0.6 ms back: d1 = 7.4 ms, d2 = -6.4 ms -> offset (d1 - d2) / 2 = 6.9 ms, +- (d1 + d2) / 2 = 0.5 ms.
        self.write([7_000_000 + 3_000_000, 7_000_000 + 5_000_000])
        self.log.write_text(self.log.read_text().replace('"ticks": 101', '"input_clock_delta_min_ns": -6400000, "ticks": 101'))
        gw_log = self.out / "logs" / "actuator_gw.log"
        gw_log.write_text('[info] actuator_gw: [824] {"commands":3,"command_clock_delta_min_ns":7400000,"tx":[]}\n')
        self.result["logs"]["actuator_gw"] = str(gw_log)
        self.assertEqual(report.rig_clock_offset(self.result), {"offset_ns": 6_900_000, "uncertainty_ns": 500_000})
        lat = report.end_to_end_latency(self.out, self.result)
        np.testing.assert_allclose(lat["latency_s"], [3.1e-3, 5.1e-3], rtol=0, atol=1e-12)
        c = self.check(p99=20)
        self.assertIn("rig clock +6.900 ms from this host's, +- 0.500 ms (subtracted)", c["detail"])
        # Without the gateway's figure (an older actuator_gw, or no command taken: null) nothing is subtracted,
        # and the detail says so.
        gw_log.write_text('[info] actuator_gw: [824] {"commands":0,"command_clock_delta_min_ns":null,"tx":[]}\n')
        self.assertIn("missing", report.rig_clock_offset(self.result))
        np.testing.assert_allclose(report.end_to_end_latency(self.out, self.result)["latency_s"], [10e-3, 12e-3],
                                   rtol=0, atol=1e-12)
        self.assertIn("rig clock taken as this host's (no command_clock_delta_min_ns", self.check(p99=20)["detail"])

    def check(self, **bounds):
        data = {"model_info": {"control_period_s": np.array([[0.01]])}}
        return report.evaluate(scenario([{"kind": "end_to_end_latency_below_ms", **bounds}]), data, self.result, {},
                               out=self.out)[0]

    def test_assertion_passes_and_fails(self):
        self.write([3_000_000] * 99 + [25_000_000])  # one late sample: p99 3.22 ms (numpy's interpolation)
        c = self.check(p99=20)
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("100 command samples", c["detail"])
        self.assertIn("p99 3.220 ms", c["detail"])
        self.assertIn("1 later than 10 ms", c["detail"])
        self.assertFalse(self.check(p99=20, max=20)["passed"])
        self.assertTrue(self.check(p99=20, max=30)["passed"])
        self.write([3_000_000] * 97 + [25_000_000] * 3)  # three: p99 25 ms
        self.assertFalse(self.check(p99=20)["passed"])

    def test_assertion_fails_saying_what_is_missing(self):
        c = self.check(p99=20)
        self.assertFalse(c["passed"])
        self.assertIn("no end-to-end latency: no ", c["detail"])
        self.assertIn("rpdo.csv", c["detail"])

    def test_timing_table_row(self):
        self.write([3_000_000] * 9 + [11_000_000])
        data = {"model_info": {"control_period_s": np.array([[0.01]])}}
        md = "\n".join(report.timing_and_memory(data, self.result, self.out))
        self.assertIn("| end-to-end: sensor frame stamp -> RPDO on the bus (wall clock) | 3.000 ms |", md)
        self.assertIn("1 of 10 command samples later than one control period (10 ms)", md)
        self.write([3_000_000], t0=0)  # lockstep: no row
        self.assertNotIn("end-to-end", "\n".join(report.timing_and_memory(data, self.result, self.out)))

    def test_plot(self):
        if importlib.util.find_spec("matplotlib") is None:
            self.skipTest("no matplotlib")
        self.write([3_000_000] * 10)
        self.assertIn("plots/end_to_end_latency.png", report.plots({}, self.out, self.result))
        self.assertTrue((self.out / "plots" / "end_to_end_latency.svg").exists())


class SyncPeriodsLostAtMost(unittest.TestCase):
    """sync_periods_lost_at_most on a synthetic bus log (candump -L): SYNCs on a 10 ms grid with jitter, TPDOs and
    foreign frames between them; periods lost are counted against the grid from the last SYNC before the fault."""
    T0 = 1_700_000_000.0
    PERIOD = 0.01

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.out = Path(self.tmp.name)
        (self.out / "can").mkdir()

    def tearDown(self):
        self.tmp.cleanup()

    def write(self, skip=(), n=200):
        """SYNC k at T0 + k period (+ up to 4 ms late for odd k), a TPDO and a foreign frame after each, and an
        extended-id frame and an error frame whose digits read 080 at the end; the SYNCs in `skip` are missing."""
        rng = np.random.default_rng(1)
        lines = []
        for k in range(n):
            t = self.T0 + k * self.PERIOD + (rng.uniform(0, 0.004) if k % 2 else 0.0)
            if k not in skip:
                lines.append(f"({t:.6f}) vcan0 080#")
            lines.append(f"({t + 0.001:.6f}) vcan0 185#0100A086010000")
            lines.append(f"({t + 0.002:.6f}) vcan0 7FF#DEADBEEF")
        lines.append(f"({self.T0 + n * self.PERIOD:.6f}) vcan0 00000080#00")
        lines.append(f"({self.T0 + n * self.PERIOD:.6f}) vcan0 20000080#0000000000000000")
        (self.out / "can" / "vcan0.log").write_text("\n".join(lines) + "\n")

    def check(self, fault_at_s=None, result=None, **keys):
        """The assertion's row; `result` the run's (its logs: a floor, plant_sim's summary), else one without logs."""
        sc = scenario([{"kind": "sync_periods_lost_at_most", "period_s": "{period_s}", **keys}])
        sc.resolved_variables = {"period_s": "0.01"}
        sc.can_interfaces = ["vcan0"]
        events = [] if fault_at_s is None else [{"fault": "flood", "sim_s": 0.5, "wall_s": 10.5,
                                                 "epoch_s": self.T0 + fault_at_s}]
        return report.evaluate(sc, {}, dict(result or {"sim_s": 2.0}, events=events), {}, out=self.out)[0]

    def test_a_grid_the_phase_lock_moves_loses_nothing_but_a_gap_still_counts(self):
        # 400 periods of 10.02 ms (the grid moved by 8 ms in all, most of a period): no gap is a lost period.
        t = self.T0 + np.cumsum(np.full(400, 0.01002))
        self.assertEqual(report.sync_periods(t, self.PERIOD)["lost"], 0)
        # One SYNC missing (a 20 ms gap) and one gap of 31 ms (two lost): three.
        t2 = np.delete(t, 100)
        t2[300:] += 0.021
        self.assertEqual(report.sync_periods(t2, self.PERIOD)["lost"], 3)

    def test_the_sync_stamps(self):
        self.write(n=3)
        np.testing.assert_allclose(report.bus_sync_stamps(self.out / "can" / "vcan0.log")[[0, 2]],
                                   [self.T0, self.T0 + 0.02], atol=1e-6)
        self.assertEqual(report.bus_sync_stamps(self.out / "can" / "vcan0.log").size, 3)

    def test_jitter_loses_no_period(self):
        self.write()
        c = self.check()
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("0 SYNC periods lost the whole log (200 SYNCs", c["detail"])

    def test_skipped_periods_are_counted_from_the_fault_on(self):
        self.write(skip={30, 150, 151})
        c = self.check(fault_at_s=1.0, fault="flood")
        self.assertFalse(c["passed"], c["detail"])
        self.assertIn("2 SYNC periods lost from the last SYNC before fault flood", c["detail"])
        self.assertIn("whole log: 3 lost of 200", c["detail"])
        self.assertRegex(c["detail"], r"max 2[6-9]\.\d ms at \+0\.520 s")  # 149 may be up to 4 ms late
        c = self.check(fault_at_s=1.0, fault="flood", at_most=2)
        self.assertTrue(c["passed"], c["detail"])
        c = self.check(fault_at_s=1.6, fault="flood")  # after the missing ones
        self.assertTrue(c["passed"], c["detail"])

    def test_a_gap_across_the_fault_s_request_counts(self):
        self.write(skip={100, 101})
        c = self.check(fault_at_s=0.995, fault="flood")
        self.assertIn("2 SYNC periods lost", c["detail"])

    def test_from_the_first_new_id_after_the_request(self):
        # SYNCs 100 and 101 lost after the request at 0.995 s, before the first new id (0x123 at 1.025 s): left out
        self.write(skip={100, 101, 150})
        path = self.out / "can" / "vcan0.log"
        with open(path, "a") as f:
            f.write(f"({self.T0 + 1.025:.6f}) vcan0 123#00\n")
        self.assertAlmostEqual(report.first_new_id_after(path, self.T0 + 0.995), self.T0 + 1.025, places=5)
        self.assertIsNone(report.first_new_id_after(path, self.T0 + 1.5))
        c = self.check(fault_at_s=0.995, fault="flood", start="first_new_id")
        self.assertIn("1 SYNC periods lost from the last SYNC before fault flood's first frame on the bus (+0.030 s",
                      c["detail"])
        c = self.check(fault_at_s=0.995, fault="flood")
        self.assertIn("3 SYNC periods lost from the last SYNC before fault flood to the end", c["detail"])

    def test_beyond_the_background_rate_before_the_request(self):
        # 4 of the 151 grid periods before the request lost (2.6 %): the 50-period window may lose 2 (1.3, rounded up)
        self.write(skip={30, 60, 90, 120, 160, 170})
        c = self.check(fault_at_s=1.5, fault="flood", beyond_background=True)
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("2 SYNC periods lost", c["detail"])
        self.assertIn("bound 2 = at_most + 2 (the background: 4 lost of 151 before the request)", c["detail"])
        self.write(skip={30, 60, 90, 120, 160, 170, 180})
        c = self.check(fault_at_s=1.5, fault="flood", beyond_background=True)
        self.assertFalse(c["passed"], c["detail"])
        self.write(skip={160, 170})  # none lost before: none allowed
        c = self.check(fault_at_s=1.5, fault="flood", beyond_background=True)
        self.assertFalse(c["passed"], c["detail"])
        self.assertIn("at_most + 0", c["detail"])

    def test_periods_the_rig_s_floor_lost_are_the_machine_s(self):
        # A bench_timer on the rig's host late 3 times by more than a period: 3 lost SYNC periods are allowed.
        log = self.out / "rig_floor.log"
        log.write_text('{"bench":"timer","rate_hz":100.0,"wakeups":200,"median_ms":0.1,"p99_ms":0.5,'
                       '"max_ms":35.0,"deadline_ms":10.0,"over_deadline":3}\n')
        result = {"events": [], "sim_s": 2.0, "logs": {"rig_floor": str(log)}}

        def check(**keys):
            return self.check(result=result, **keys)

        self.write(skip={50, 51, 52})
        c = check(floor="rig_floor")
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("bound 3 = at_most + floor rig_floor 3 of 200 wake-ups later than 10 ms", c["detail"])
        self.assertFalse(check()["passed"], "without the floor none is allowed")
        self.write(skip={50, 51, 52, 120})
        self.assertFalse(check(floor="rig_floor")["passed"])
        c = check(floor="no_such_timer")
        self.assertFalse(c["passed"])
        self.assertIn("floor: no bench_timer summary of process 'no_such_timer'", c["detail"])
        log.write_text(log.read_text().replace('"deadline_ms":10.0', '"deadline_ms":5.0'))
        c = check(floor="rig_floor")
        self.assertFalse(c["passed"])
        self.assertIn("its deadline is 5 ms, the SYNC period 10 ms", c["detail"])

    def test_the_floor_s_own_stalls_in_the_window_by_the_gaps_rule(self):
        # rig_floor's late_events (rig clock = the bus log's): one 24 ms stall at SYNC 50 (wake-ups 24.2 and 14.5 ms
        # late: two above half a period, as the 34 ms SYNC gap it causes rounds to two lost periods), and a 40 ms
        # stall before the fault's request, outside the window.
        log = self.out / "rig_floor.log"
        ev = [[self.T0 + 0.300, 40.5], [self.T0 + 0.301, 30.6], [self.T0 + 0.302, 20.7], [self.T0 + 0.303, 10.9],
              [self.T0 + 0.500 + 0.0242, 24.2], [self.T0 + 0.510 + 0.0145, 14.5]]
        log.write_text('{"bench":"timer","rate_hz":100.0,"wakeups":200,"median_ms":0.1,"p99_ms":0.5,"max_ms":40.5,'
                       f'"deadline_ms":10.0,"over_deadline":5,"late_events":{json.dumps(ev)}}}\n')
        result = {"events": [], "sim_s": 2.0, "logs": {"rig_floor": str(log)}}
        self.write(skip={50, 51})
        c = self.check(fault_at_s=0.4, fault="flood", result=result, floor="rig_floor")
        self.assertTrue(c["passed"], c["detail"])
        self.assertIn("bound 2 = at_most + floor rig_floor 2 wake-ups in the window later than half a period (5 ms)",
                      c["detail"])
        self.write(skip={50, 51, 52})
        self.assertFalse(self.check(fault_at_s=0.4, fault="flood", result=result, floor="rig_floor")["passed"])
        # A full list (32: some may be missing) falls back to the whole run's wake-ups later than the deadline.
        full = ev + [[self.T0 + 1.9 + 1e-3 * k, 6.0] for k in range(32 - len(ev))]
        log.write_text(log.read_text().replace(json.dumps(ev), json.dumps(full)))
        c = self.check(fault_at_s=0.4, fault="flood", result=result, floor="rig_floor")
        self.assertIn("floor rig_floor 5 of 200 wake-ups later than 10 ms", c["detail"])

    def test_the_run_s_window_leaves_start_up_and_shut_down_out(self):
        # Simulation time 0 at T0 + 0.5 s (plant_sim's t0_realtime_ns; this host's clock is the log's): the SYNCs
        # lost before 0.3 s and after 1.0 s of simulation time are outside the window.
        self.write(skip={40, 100, 170, 171})
        log = self.out / "plant_sim.log"
        log.write_text("[info] plant_sim: [5007] plant_sim finished: "
                       + json.dumps({"ticks": 101, "t0_realtime_ns": int(round((self.T0 + 0.5) * 1e9))}) + "\n")
        result = {"events": [], "sim_s": 1.0, "logs": {"plant_sim": str(log)}}

        def check(**keys):
            return self.check(result=result, **keys)

        c = check(after_s=0.3, until_s=1.0)  # SYNC 100 (sim 0.5 s) is inside, 40 (-0.1 s) and 170/171 (1.2 s) not
        self.assertIn("1 SYNC periods lost from t = 0.3 s to 1 s", c["detail"])
        self.assertIn("whole log: 4 lost", c["detail"])
        c = check(after_s=0.6)
        self.assertIn("2 SYNC periods lost from t = 0.6 s to the end", c["detail"])
        result["logs"] = {}
        c = check(after_s=0.3)
        self.assertFalse(c["passed"])
        self.assertIn("t0_realtime_ns", c["detail"])

    def test_a_fault_s_window_ends_at_until_s(self):
        # The fault at T0 + 0.995 s; the run ends at simulation time 1.0 s = T0 + 1.5 s: SYNC 120 (T0 + 1.2 s) lost
        # inside the window, 170/171 (T0 + 1.7 s, the shut-down) after its end.
        self.write(skip={120, 170, 171})
        log = self.out / "plant_sim.log"
        log.write_text("[info] plant_sim: [5007] plant_sim finished: "
                       + json.dumps({"ticks": 101, "t0_realtime_ns": int(round((self.T0 + 0.5) * 1e9))}) + "\n")
        result = {"events": [], "sim_s": 1.0, "logs": {"plant_sim": str(log)}}
        c = self.check(fault_at_s=0.995, result=result, fault="flood", until_s=1.0)
        self.assertIn("1 SYNC periods lost from the last SYNC before fault flood to t = 1 s", c["detail"])
        c = self.check(fault_at_s=0.995, result=result, fault="flood")
        self.assertIn("3 SYNC periods lost from the last SYNC before fault flood to the end", c["detail"])
        result["logs"] = {}
        c = self.check(fault_at_s=0.995, result=result, fault="flood", until_s=1.0)
        self.assertFalse(c["passed"])
        self.assertIn("after_s / until_s need plant_sim's t0_realtime_ns", c["detail"])

    def test_no_bus_log(self):
        c = self.check()
        self.assertFalse(c["passed"])
        self.assertIn("no bus log", c["detail"])


class LoopStalls(unittest.TestCase):
    """The loops' stalls with their wall clock (wake_late_events / work_events of actuator_gw and cylinder_sim,
    late_events of bench_timer): grouped per 50 ms window, the floors that saw them named, tabled from the
    plant's start."""
    T0 = 1_798_204_460_000_000_000

    def test_grouped_by_window_with_the_floors_named(self):
        with tempfile.TemporaryDirectory() as tmp:
            logs = Path(tmp)
            result = {"logs": process_logs(tmp, {
                "actuator_gw": '[info] actuator_gw: [824] {"wake_late_events":[[1798204464.780,31.0]],'
                               '"work_events":[[1798204466.546,49.9]]}\n',
                "cylinder_sim": '[info] cylinder_sim: [824] {"wake_late_events":[[1798204464.783,22.1],'
                                '[1798204467.348,19.6]],"work_events":[]}\n',
                "rig_floor": 'wake-ups 400: ...\n{"bench":"timer","rate_hz":100.0,"wakeups":400,"median_ms":0.1,'
                             '"p99_ms":0.3,"max_ms":24.2,"over_deadline":1,"deadline_ms":10.0,'
                             '"late_events":[[1798204464.778,24.2],[1798204464.779,14.5],[1798204466.545,40.5]]}\n',
                "plant_sim": f'[info] plant_sim: [5007] plant_sim finished: {{"ticks": 1, "t0_realtime_ns": {self.T0}}}\n'})}
            rows = report.loop_stalls(result)
            self.assertEqual(len(rows), 3, rows)
            # One stall that all three saw (the floor's two consecutive late wake-ups: the larger shown).
            self.assertEqual(rows[0]["by"], {"rig_floor": ("late", 24.2), "actuator_gw": ("late", 31.0),
                                             "cylinder_sim": ("late", 22.1)})
            self.assertEqual(rows[0]["floors"], ["rig_floor"])
            self.assertEqual(rows[1]["by"], {"rig_floor": ("late", 40.5), "actuator_gw": ("work", 49.9)})
            # cylinder_sim alone: no floor saw it.
            self.assertEqual(rows[2]["by"], {"cylinder_sim": ("late", 19.6)})
            self.assertEqual(rows[2]["floors"], [])
            md = report.timing_and_memory({}, result, logs)
            self.assertIn("| +4.778 s | late 31.0 ms | late 22.1 ms | late 24.2 ms | rig_floor |", md)
            self.assertIn("| +7.348 s | - | late 19.6 ms | - | - |", md)

    def test_no_events_no_table(self):
        with tempfile.TemporaryDirectory() as tmp:
            result = {"logs": process_logs(tmp, {
                "actuator_gw": '[info] actuator_gw: [824] {"wake_late_events":[],"work_events":[]}\n'})}
            self.assertEqual(report.loop_stalls(result), [])
            self.assertFalse(any("Stalls" in r for r in report.timing_and_memory({}, result, Path(tmp))))


class Goal(unittest.TestCase):
    """goal = true: evaluated and reported, but a goal not met does not fail the run."""

    def test_a_goal_not_met_is_marked_and_does_not_fail_the_run(self):
        a = {"kind": "health_events_at_most", "name": "no stale command", "source": "plant_sim", "code": 5001,
             "at_most": 0, "goal": True}
        c = run([a], health_record([(0.2, "plant_sim", 5001)]))[0]
        self.assertFalse(c["passed"])
        self.assertTrue(c["goal"])

    def test_an_assertion_without_goal_is_strict(self):
        a = {"kind": "health_events_at_most", "source": "plant_sim", "code": 5001, "at_most": 0}
        c = run([a], health_record([(0.2, "plant_sim", 5001)]))[0]
        self.assertFalse(c["passed"])
        self.assertFalse(c["goal"])


class SelfContainedReport(unittest.TestCase):
    """report.md and report.html of a small synthetic run (written once for the class: the plots take the time):
    no absolute path (everything relative to the run directory), the HTML self-contained (plots inlined as SVG,
    no <img> file), the Markdown rendered (a table is a <table>), the verdict and each assertion's result
    coloured, the names on the plots' axes."""

    @classmethod
    def setUpClass(cls):
        if importlib.util.find_spec("matplotlib") is None or importlib.util.find_spec("markdown") is None:
            raise unittest.SkipTest("no matplotlib or python3-markdown")
        cls.tmp = tempfile.TemporaryDirectory()
        cls.out = Path(cls.tmp.name).resolve() / "run"
        (cls.out / "logs").mkdir(parents=True)
        building = cls.out / "building.toml"  # the names, as the building file gives them
        building.write_text('actuator = [{ name = "A_left" }, { name = "A_right" }]\n'
                            'sensor = [{ name = "top_ux", kind = "displacement" }, '
                            '{ name = "rate_left", kind = "stroke_rate" }]\n')
        t = np.arange(50) * 0.01
        x = np.zeros((50, 12))
        x[:, 6 + 4] = 0.02 * np.exp(-t)  # DOF 4 sways most
        data = {
            "plant_truth": {"t_s": t, "seq": np.arange(50), "x": x, "supplied_J": -t, "dissipated_J": t,
                            "hamiltonian_J": 100 * np.exp(-t), "lateness_s": np.zeros(50)},
            "plant_sensors": {"t_s": t, "values": np.c_[0.5 * np.exp(-t), 0.1 * t], "valid": np.ones((50, 2))},
            "mpc_command": {"t_s": t, "force_N": np.c_[1e3 * np.ones(50), -4e3 * np.ones(50)]},
            # DOF names as the record may carry them; actuator and sensor names from the building file
            "model_info": {"force_max_N": np.array([[5e3, 5e3]]), "control_period_s": np.array([[0.01]]),
                           "dof_names": np.array([f"node {k} ux" for k in range(6)])},
        } | health_record([(0.2, "plant_sim", 5001)])
        cls.sc = types.SimpleNamespace(
            name="synthetic", description="A description with <b>markup</b> stays text.",
            asserts=[{"kind": "health_events_at_most", "name": "no rejected input", "source": "plant_sim",
                      "code": 5001, "at_most": 0},
                     {"kind": "energy_balance_closes", "name": "balance", "tolerance_rel": 1.0}],
            resolved_variables={"building": str(building), "out": str(cls.out)}, references={}, registry=REGISTRY)
        cls.data = data
        result = {"events": [{"wall_s": 0.5, "sim_s": 0.1, "what": f"wrote {cls.out}/rpdo.csv"}],
                  "sim_s": 0.49, "wall_s": 1.0, "domain_id": 7, "recorded": True,
                  "exit_codes": {"plant_sim": [0]}, "restarts": {"plant_sim": 0},
                  "logs": {"plant_sim": str(cls.out / "logs" / "plant_sim.log")},
                  "version": {"version": "0.1.0", "commit": "abcdef123456"}}
        with unittest.mock.patch.object(report, "_load", return_value=data):
            cls.passed, _ = report.write_report(cls.sc, cls.out, cls.out / "record.mat", result)
        cls.md = (cls.out / "report.md").read_text()
        cls.page = (cls.out / "report.html").read_text()

    @classmethod
    def tearDownClass(cls):
        cls.tmp.cleanup()

    def has(self, text, where=None):
        self.assertTrue(text in (self.page if where is None else where), f"{text!r} not in the report")

    def test_no_absolute_path_and_no_external_file(self):
        import re
        self.assertFalse(self.passed)
        for text in (self.md, self.page):
            self.assertNotIn(self.tmp.name, text)
            self.assertNotIn(str(Path(self.tmp.name).resolve()), text)
        for line in ("| plant_sim | [0] | 0 | logs/plant_sim.log |", "Record: `record.mat`", "wrote rpdo.csv",
                     "![forces](plots/forces.png)", "commit `abcdef123456`"):
            self.has(line, self.md)
        self.assertEqual(re.findall(r"<img\b", self.page), [])
        self.assertEqual(re.findall(r"\b(?:src|href)=[\"'](?!#|data:)", self.page), [])  # in-page references only
        self.assertEqual(self.page.count("<svg"), len(list((self.out / "plots").glob("*.svg"))))
        self.assertGreaterEqual(self.page.count("<svg"), 4)
        ids = re.findall(r'\bid="([^"]+)"', self.page)
        self.assertEqual(len(ids), len(set(ids)), "the inlined plots' ids collide")
        for ref in set(re.findall(r'url\(#([^)]+)\)', self.page)) | set(re.findall(r'href="#([^"]+)"', self.page)):
            self.assertIn(ref, ids)

    def test_markdown_rendered_and_verdict_coloured(self):
        self.has("<th>assertion</th>")
        self.assertNotIn("**", self.page)
        self.has("<code>record.mat</code>")
        self.has("&lt;b&gt;markup&lt;/b&gt;")  # text, not HTML
        self.has("<body class='fail'>")
        self.has("<strong class='verdict fail'>FAIL</strong>")
        self.has("<td class='fail'><strong>FAIL</strong></td>")
        self.has("<td class='pass'>pass</td>")
        page = report._html("t", "Result: **PASS** (1/1 assertions)\n\n| a | b |\n|---|---|\n| x | pass |\n", True)
        self.has("<strong class='verdict pass'>PASS</strong>", page)
        self.has("<body class='pass'>", page)
        self.has("<td class='pass'>pass</td>", page)

    def test_a_pipe_in_a_detail_stays_in_its_cell(self):
        self.has("<td>|residual| / H(0) = ")
        self.has("| balance | pass | \\|residual\\| / H(0) = ", self.md)

    def test_names_on_the_axes(self):
        # matplotlib's SVG keeps each text as a comment beside its glyphs
        self.has("<!-- sensor top_ux [m] -->")
        self.has("<!-- A_right -->")  # the largest peak force, named from the building file
        self.has("<!-- displacement of DOF node 4 ux [mm] -->")

    def test_names_from_the_record_first_then_the_building_file(self):
        labels = report.plot_labels(self.sc, {"model_info": {"sensor_names": ["s_first", "rate_left"]}})
        self.assertEqual(labels, {"actuators": ["A_left", "A_right"], "sensors": ["s_first", "rate_left"],
                                  "sensor_units": ["SI", "m/s"], "dofs": []})
        units = {"model_info": {"sensor_names": ["s_first", "rate_left"], "sensor_units": np.array([["rad", "m/s"]])}}
        self.assertEqual(report.plot_labels(self.sc, units)["sensor_units"], ["rad", "m/s"])  # the record's first
        rot = self.out / "rot.toml"
        rot.write_text('sensor = [{ name = "tilt", kind = "displacement", node = 4, component = "ry" }, '
                       '{ name = "spin", kind = "velocity", node = 4, component = "rz" }]\n')
        sc = types.SimpleNamespace(resolved_variables={"building": str(rot)})
        self.assertEqual(report.plot_labels(sc, {})["sensor_units"], ["rad", "rad/s"])
        rows = {"model_info": {"actuator_names": np.array([["old_a", "old_b"], ["A_1", "A_2"]])}}  # per sample
        self.assertEqual(report.plot_labels(self.sc, rows)["actuators"], ["A_1", "A_2"])
        self.assertEqual(report.plot_labels(types.SimpleNamespace(resolved_variables={}), {}),
                         {"actuators": [], "sensors": [], "sensor_units": [], "dofs": []})


class RelativePaths(unittest.TestCase):
    def test_the_run_directory_and_only_it_is_made_relative(self):
        self.assertEqual(report.relative_text("a /r/out/logs/p.log, b /r/out. c /r/out2/q d /r/out.bak", "/r/out"),
                         "a logs/p.log, b .. c /r/out2/q d /r/out.bak")
        self.assertEqual(report.relative("/r/out/record.h5", Path("/r/out")), "record.h5")
        self.assertEqual(report.relative(None, Path("/r/out")), "none")


class BuildVersion(unittest.TestCase):
    """run.json's "version": what the run's executables answer to --version (idl/version.hpp)."""

    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.tmp.cleanup)
        self.bin = Path(self.tmp.name)

    def exe(self, body):
        p = self.bin / "plant_sim"
        p.write_text("#!/bin/sh\n" + body + "\n")
        p.chmod(0o755)

    def test_version_and_commit(self):
        self.exe('echo "plant_sim 0.1.0 (commit f9ab368c632a-dirty)"')
        self.assertEqual(report.build_version(self.bin), {"version": "0.1.0", "commit": "f9ab368c632a-dirty"})

    def test_unknown_with_the_reason(self):
        v = report.build_version(self.bin)
        self.assertEqual((v["version"], v["commit"]), ("unknown", "unknown"))
        self.assertIn("plant_sim --version", v["error"])
        self.exe("echo nonsense; exit 3")
        self.assertIn("exit 3, printed 'nonsense'", report.build_version(self.bin)["error"])


if __name__ == "__main__":
    unittest.main()
