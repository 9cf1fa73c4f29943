#!/usr/bin/python3
"""launcher_schema_test: the scenario file is as strict as a building file (deploy/launcher/hil/scenario.py,
docs/scenario-format.md, "Checks"), one test per rule, no processes.

Unknown keys at every level (the allowed ones listed from the schema), missing keys, types, ranges, choices,
references (faults, processes, [reference], CAN interfaces, health sources, fault parameters), variables
resolved before the run (names, values, --set), times within the run; [scenario] dds_profiles (dds_qos.py); the
acknowledgement of each fault by its performer (faults.fault_acknowledgements); every shipped scenario loads;
every key of the schema is documented. Registry: the fixture tests/deploy/registry_fixture.json, and the
build's ($HIL_REGISTRY) for the shipped scenarios when it exists.
"""
import os
import re
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import dds_qos, faults, report  # noqa: E402
from hil import scenario as sm  # noqa: E402
from hil.registry import Registry  # noqa: E402

FIXTURE = Path(__file__).resolve().parent / "registry_fixture.json"
REGISTRY = Registry.load(FIXTURE)

HEAD = """
[scenario]
name = "t"
timeout_s = 60
can_interfaces = ["vcan0"]

[variables]
duration_s = "1.0"
bound = "0.01"

[reference]
ideal_J = 9000.0

[[process]]
name = "cylinder_sim"
exe = "cylinder_sim"

[[process]]
name = "plant_sim"
exe = "plant_sim"
role = "clock"
args = ["--duration-s", "{duration_s}"]

[[process]]
name = "floor"
exe = "bench_timer"

[[fault]]
name = "f"
at_s = 0.1
kind = "stuck"
target = "A05"
"""


class Base(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.dir = Path(self.tmp.name)
        self.n = 0

    def tearDown(self):
        self.tmp.cleanup()

    def load(self, extra: str = "", head: str = HEAD, registry=REGISTRY) -> sm.Scenario:
        self.n += 1
        self.path = self.dir / f"s{self.n}.toml"
        self.path.write_text(head + extra)
        return sm.load_scenario(self.path, registry)

    def refused(self, extra: str, pattern: str, head: str = HEAD) -> str:
        with self.assertRaises(sm.ScenarioError) as e:
            self.load(extra, head)
        msg = str(e.exception)
        self.assertTrue(msg.startswith(f"{self.path}: "), msg)  # the file first
        self.assertRegex(msg, pattern)
        return msg


def assertion(kind: str, body: str = "") -> str:
    return f'\n[[assert]]\nkind = "{kind}"\n{body}\n'


class UnknownKeys(Base):
    """Rule: a key the schema does not have is refused, at every level, with the allowed keys listed."""

    def test_in_scenario_with_the_allowed_keys_and_a_suggestion(self):
        msg = self.refused("", r"\[scenario\] unknown key 'durations_s'; allowed: name, description, timeout_s, ",
                           head=HEAD.replace("timeout_s = 60", "timeout_s = 60\ndurations_s = 3"))
        for k in sm.SCENARIO_KEYS:
            self.assertIn(k, msg.split("allowed:")[1])
        self.refused("", r"unknown key 'timeout'.*\(did you mean timeout_s\?\)",
                     head=HEAD.replace("timeout_s = 60", "timeout = 60"))

    def test_in_a_process(self):
        self.refused("", r"process\[1\] unknown key 'restarts' \(did you mean restart\?\); allowed: name, exe, args, "
                         r"host, restart, max_restarts, role, start_delay_s",
                     head=HEAD.replace('role = "clock"', 'role = "clock"\nrestarts = 2'))

    def test_in_a_fault(self):
        self.refused("", r"fault\[0\] unknown key 'at' \(did you mean at_s\?\); allowed: name, at_s, kind, target, "
                         r"duration_s, parameters", head=HEAD.replace('target = "A05"', 'target = "A05"\nat = 1'))

    def test_in_an_assertion_per_kind(self):
        # within_s belongs to health_event_after_fault, not to process_exit: the allowed ones are the kind's
        self.refused(assertion("process_exit", 'process = "plant_sim"\nwithin_s = 1'),
                     r"assert\[0\] unknown key 'within_s'; allowed: kind, name, goal, process, code$")
        self.refused(assertion("health_event_after_fault", 'fault = "f"\nwithin_ms = 50'),
                     r"unknown key 'within_ms' \(did you mean within_s\?\); allowed: kind, name, goal, fault, code, "
                     r"source, text_contains, within_s, clock")

    def test_in_a_host(self):
        self.refused('\n[host.rig]\naddress = "10.0.0.2/24"\nadress = "x"\n',
                     r"\[host.rig\] unknown key 'adress' \(did you mean address\?\); allowed: address, kind, "
                     r"can_interfaces, rt_priority, rt_runtime_us, softirq_rt_priority, agent_rt_priority")

    def test_a_top_level_table(self):
        self.refused("\n[varibles]\nx = 1\n", r"unknown table 'varibles' \(did you mean variables\?\); allowed: "
                                              r"scenario, variables, process, fault, assert, host, reference")

    def test_an_unknown_assertion_kind(self):
        self.refused(assertion("energy_decreasin"), r"assert\[0\]\.kind: unknown assertion 'energy_decreasin' "
                                                    r"\(did you mean energy_decreasing\?\)")


class MissingKeys(Base):
    """Rule: a required key is named when it is missing."""

    def test_required_keys(self):
        self.refused("", r"\[scenario\] missing key 'name'", head=HEAD.replace('name = "t"\n', "", 1))
        self.refused("", r"fault\[0\] missing key 'target'", head=HEAD.replace('target = "A05"\n', ""))
        self.refused(assertion("record_complete"), r"assert\[0\] missing key 'topic'")
        self.refused(assertion("process_exit"), r"assert\[0\] missing key 'process'")
        self.refused('\n[host.rig]\nkind = "netns"\n', r"\[host.rig\] missing key 'address' \(its veth address")
        self.refused("\n[[assert]]\nname = \"x\"\n", r"assert\[0\]: missing key 'kind'")

    def test_one_of_several(self):
        self.refused(assertion("tpdo_missing_at_most", "after_s = 0.1"), r"tpdo_missing_at_most needs fraction or count")
        self.refused(assertion("end_to_end_latency_below_ms"), r"needs p99 or max")
        self.refused(assertion("bus_load_percent"), r"needs at_least or at_most")


class Types(Base):
    """Rule: each key has one type; the error says which and what was given."""

    def test_scalars(self):
        self.refused("", r"\[scenario\]\.timeout_s: expected float, got str 'long'",
                     head=HEAD.replace("timeout_s = 60", 'timeout_s = "long"'))
        self.refused("", r"process\[1\]\.max_restarts: expected int, got float 1.5",
                     head=HEAD.replace('role = "clock"', 'role = "clock"\nmax_restarts = 1.5'))
        self.refused(assertion("device_state_within", 'fault = "f"\nstays = "yes"'),
                     r"assert\[0\]\.stays: expected bool, got str 'yes' \(true or false\)")
        self.refused("", r"\[scenario\]\.security: expected bool", head=HEAD.replace("timeout_s = 60", "security = 1"))

    def test_lists(self):
        self.refused("", r"\[scenario\]\.wait_for_topics: expected list, got str 'plant/truth' \(a list of strings\)",
                     head=HEAD.replace("timeout_s = 60", 'wait_for_topics = "plant/truth"'))
        self.refused("", r"fault\[0\]\.parameters: expected list, got list \['a'\] \(a list of numbers\)",
                     head=HEAD.replace('target = "A05"', 'target = "A05"\nparameters = ["a"]'))
        self.refused("", r"process\[1\]\.args: expected list, got list \[True\] \(a list of strings or numbers\)",
                     head=HEAD.replace('args = ["--duration-s", "{duration_s}"]', 'args = [true]'))

    def test_a_number_or_a_variable(self):
        self.refused(assertion("withdrawn_at_least_J", "value = true"),
                     r"assert\[0\]\.value: expected number, got bool True \(or a text with \{variables\} that is one\)")
        self.load(assertion("withdrawn_at_least_J", 'value = "{bound}"'))  # resolved: 0.01

    def test_tables(self):
        self.refused("\n[[host]]\naddress = 1\n", r"\[host\]: expected tables \[host.NAME\]")
        self.refused("", r"\[reference\]\.ideal_J: expected a number of joules > 0, got 'much'",
                     head=HEAD.replace("ideal_J = 9000.0", 'ideal_J = "much"'))


class Ranges(Base):
    """Rule: numbers within their range (times >= 0, severities 0..3, fractions 0..1, finite)."""

    def test_scenario_and_process(self):
        self.refused("", r"\[scenario\]\.timeout_s: must be > 0, got 0.0", head=HEAD.replace("timeout_s = 60", "timeout_s = 0"))
        self.refused("", r"\[scenario\]\.domain_id: must be <= 232, got 300",
                     head=HEAD.replace("timeout_s = 60", "timeout_s = 60\ndomain_id = 300"))
        self.refused("", r"process\[1\]\.start_delay_s: must be >= 0, got -1.0",
                     head=HEAD.replace('role = "clock"', 'role = "clock"\nstart_delay_s = -1'))

    def test_faults(self):
        self.refused("", r"fault\[0\]\.at_s: must be >= 0, got -0.1", head=HEAD.replace("at_s = 0.1", "at_s = -0.1"))
        self.refused("", r"fault\[0\]\.at_s: must be a finite number, got nan", head=HEAD.replace("at_s = 0.1", "at_s = nan"))
        self.refused("", r"fault\[0\]\.duration_s: must be >= 0",
                     head=HEAD.replace('target = "A05"', 'target = "A05"\nduration_s = -2'))

    def test_assertions(self):
        self.refused(assertion("no_health_event", "min_severity = 4"), r"assert\[0\]\.min_severity: must be <= 3, got 4")
        self.refused(assertion("tpdo_missing_at_most", "fraction = 1.5"), r"assert\[0\]\.fraction: must be <= 1")
        self.refused(assertion("health_events_at_most", "at_most = 1.5"), r"at_most: must be a whole number, got 1.5")
        self.refused(assertion("final_energy_fraction_below", "value = 0"), r"value: must be > 0, got 0.0")
        self.refused(assertion("final_energy_fraction_below", "value = inf"), r"value: must be a finite number")
        self.refused("", r"\[reference\]\.ideal_J: expected a number of joules > 0, got -1",
                     head=HEAD.replace("ideal_J = 9000.0", "ideal_J = -1"))

    def test_process_names_make_log_files(self):
        self.refused("", r"process\[2\]\.name: 'the floor': a process name is letters",
                     head=HEAD.replace('name = "floor"', 'name = "the floor"'))


class Choices(Base):
    """Rule: a key with a fixed set of values names them."""

    def test_enumerations(self):
        self.refused("", r"process\[1\]\.restart: 'sometimes' is not one of never, on-failure, always",
                     head=HEAD.replace('role = "clock"', 'role = "clock"\nrestart = "sometimes"'))
        self.refused("", r"process\[1\]\.role: 'clk' is not one of , clock", head=HEAD.replace('"clock"', '"clk"'))
        self.refused(assertion("health_event_after_fault", 'fault = "f"\nclock = "cpu"'),
                     r"clock: 'cpu' is not one of sim, wall")
        self.refused(assertion("device_state_within", 'fault = "f"\nstate = "ON"'),
                     r"state: 'ON' is not one of NOT_READY, ACTIVE, HOLD, FAULT_HOLD, FAULT_DISABLED")
        self.refused(assertion("device_state_within", 'fault = "f"\nflag = "lost"'),
                     r"flag: 'lost' is not one of node_lost, no_feedback")

    def test_topics(self):
        self.refused(assertion("record_complete", 'topic = "plant/thruth"'),
                     r"assert\[0\]\.topic: 'plant/thruth': not a topic here \(one of plant/sensors, plant/truth")
        self.refused(assertion("forces_within_limits", 'topic = "plant/truth"'), r"'plant/truth': not a topic here")
        self.load(assertion("forces_within_limits", 'topic = "actuators_state"'))  # a record struct name too
        self.refused("", r"\[scenario\]\.wait_for_topics: 'plant/tru': not a topic",
                     head=HEAD.replace("timeout_s = 60", 'wait_for_topics = ["plant/tru"]'))
        self.refused("", r"\[scenario\]\.dds_best_effort: 'system/heath': not a topic",
                     head=HEAD.replace("timeout_s = 60", 'dds_best_effort = ["system/heath"]'))

    def test_the_reports_names_are_the_schemas(self):
        self.assertEqual(tuple(report.DEVICE_STATES), sm.DEVICE_STATE_NAMES)
        self.assertEqual(tuple(report.STATUS_FLAGS), sm.STATUS_FLAG_NAMES)


class References(Base):
    """Rule: whatever a key names exists, and is something that accepts it."""

    def test_an_assertions_fault_process_reference_and_interface(self):
        self.refused(assertion("health_event_after_fault", 'fault = "g"'),
                     r"assert\[0\]\.fault: 'g' names no fault of the scenario \(f\)")
        self.refused(assertion("process_exit", 'process = "mpc"'),
                     r"assert\[0\]\.process: 'mpc' is not a process of the scenario \(cylinder_sim, plant_sim, floor\)")
        self.refused(assertion("withdrawn_fraction_of_at_least", 'reference = "ideal"\nvalue = 0.9'),
                     r"assert\[0\]\.reference: 'ideal' is not an entry of \[reference\] \(ideal_J\)")
        self.refused(assertion("bus_load_percent", 'interface = "vcan1"\nat_most = 50'),
                     r"assert\[0\]\.interface: 'vcan1' is not one of the scenario's can_interfaces \(vcan0\)")
        self.refused(assertion("deadline_misses_within_floor", 'process = "plant_sim"'),
                     r"'plant_sim' runs plant_sim, not bench_timer")
        self.load(assertion("deadline_misses_within_floor", 'process = "floor"'))
        # sync_periods_lost_at_most's floor: a bench_timer process too, named before the run, not after it.
        self.refused(assertion("sync_periods_lost_at_most", 'period_s = 0.01\nfloor = "rig_floor"'),
                     r"assert\[0\]\.floor: 'rig_floor' is not a process of the scenario \(cylinder_sim, plant_sim, floor\)")
        self.refused(assertion("sync_periods_lost_at_most", 'period_s = 0.01\nfloor = "plant_sim"'),
                     r"assert\[0\]\.floor: 'plant_sim' runs plant_sim, not bench_timer")
        self.load(assertion("sync_periods_lost_at_most", 'period_s = 0.01\nfloor = "floor"\nafter_s = 1'))
        self.refused(assertion("sync_periods_lost_at_most", 'period_s = 0.01\nfault = "f"\nafter_s = 1'),
                     r"after_s and fault exclude each other")

    def test_a_health_source_of_the_registry(self):
        self.refused(assertion("no_health_event", 'source = "actuatorgw"'),
                     r"assert\[0\]\.source: 'actuatorgw' raises no health code of the registry \(sources: .*\) "
                     r"\(did you mean actuator_gw\?\)")

    def test_a_faults_target_kind_and_parameters(self):
        self.refused("", r"fault\[0\] \(f\)\.kind: unknown fault kind 'stuk'", head=HEAD.replace('"stuck"', '"stuk"'))
        self.refused("", r"fault\[0\] \(f\)\.target: 'plant_sim' is not a cylinder .*: 'plant_sim' is a process of the scenario",
                     head=HEAD.replace('"A05"', '"plant_sim"'))
        self.refused("", r"fault\[0\] \(f\)\.parameters: 'stuck' takes at most 0 parameter\(s\), got \[1.0\]",
                     head=HEAD.replace('target = "A05"', 'target = "A05"\nparameters = [1]'))
        self.refused('\n[[fault]]\nname = "d"\nat_s = 0.2\nkind = "sensor_dropout"\ntarget = "plant_sim:*"\n'
                     "parameters = [1.5]\n", r"fault\[1\] \(d\)\.parameters: probability must be in \[0, 1\], got 1.5")
        self.refused("", r"fault\[0\]\.target: 'ghost' is not a process of the scenario",
                     head=HEAD.replace('kind = "stuck"\ntarget = "A05"', 'kind = "kill"\ntarget = "ghost"'))

    def test_cylinders_and_sensors_of_the_building(self):
        head = (HEAD.replace('exe = "cylinder_sim"', 'exe = "cylinder_sim"\nargs = ["--config", "{building}"]')
                .replace('args = ["--duration-s"', 'args = ["--building", "{building}", "--duration-s"')
                .replace('bound = "0.01"', 'bound = "0.01"\nbuilding = "{root}/deploy/buildings/paper-6storey.toml"'))
        self.load(head=head)
        self.refused("", r"fault\[0\] \(f\)\.target: 'A50' is not a cylinder of .*paper-6storey.toml \(A01, A02, A03, "
                         r"A04, A05, A06, ...\) \(did you mean A\d\d\?\)", head=head.replace('"A05"', '"A50"'))
        self.refused("", r"'A29' is not a cylinder", head=head.replace('"A05"', '"cylinder_sim/A29"'))
        sensor = '\n[[fault]]\nname = "s"\nat_s = 0.2\nkind = "sensor_dropout"\ntarget = "plant_sim:{}"\n'
        self.load(sensor.format("stroke_A01") + sensor.format("#0").replace('"s"', '"t"'), head=head)
        self.refused(sensor.format("stroke_A1"), r"fault\[1\] \(s\)\.target: 'stroke_A1' is not a sensor of "
                                                 r".*paper-6storey.toml \(did you mean stroke_A\d\d", head=head)
        self.refused(sensor.format("#999"), r"'#999' is not a sensor index of .*paper-6storey.toml \(#0..#", head=head)
        self.refused(assertion("device_state_within", 'fault = "f"\nactuator = "A5"'),
                     r"assert\[0\]\.actuator: 'A5' is neither \"all\" nor an actuator of .*\(did you mean A\d\d", head=head)
        self.refused(assertion("device_state_within", 'fault = "f"\nactuator = 28'),
                     r"assert\[0\]\.actuator: 28 is not an actuator index of .* \(0..27\)", head=head)

    def test_names_are_unique(self):
        self.refused('\n[[fault]]\nname = "f"\nat_s = 0.2\nkind = "silent"\ntarget = "A03"\n',
                     r"fault names must be unique \(assertions name them\), got \['f', 'f'\]")
        self.refused("", r"process names must be unique", head=HEAD.replace('name = "floor"', 'name = "plant_sim"'))

    def test_a_process_host(self):
        self.refused("", r"process\[2\]\.host: 'mars' is not 'local' nor a \[host.\*\] of the scenario \(none\)",
                     head=HEAD.replace('exe = "bench_timer"', 'exe = "bench_timer"\nhost = "mars"'))


class Variables(Base):
    """Rule: variables resolve before anything starts; what they give is checked like a literal."""

    def test_names_and_values(self):
        self.refused('', r"\[variables\] 'out': reserved, the launcher gives \{out\} for each run",
                     head=HEAD.replace('bound = "0.01"', 'out = "/x"'))
        self.refused('', r"\[variables\] 'a-b': a variable name is letters, digits and '_'",
                     head=HEAD.replace('bound = "0.01"', '"a-b" = "1"'))
        self.refused('', r"\[variables\]\.bound: values must be strings or numbers, got \[1\]",
                     head=HEAD.replace('bound = "0.01"', 'bound = [1]'))

    def test_every_argument_expands_with_the_file_named(self):
        self.refused("", r"process 'plant_sim' args: '\{duraton_s\}': unknown variable 'duraton_s'",
                     head=HEAD.replace('"{duration_s}"]', '"{duraton_s}"]'))
        self.refused("", r"\[variables\]\.bound: references do not resolve \(a cycle through bound\)",
                     head=HEAD.replace('bound = "0.01"', 'bound = "{loop}"\nloop = "{bound}"'))

    def test_an_assertion_value_from_a_variable_is_a_number_in_range(self):
        self.refused(assertion("final_energy_fraction_below", 'value = "{building}"'), r"unknown variable 'building'")
        self.refused(assertion("final_energy_fraction_below", 'value = "{duration_s}x"'),
                     r"assert\[0\]\.value: '\{duration_s\}x' is '1.0x', not a number")
        self.refused(assertion("tpdo_missing_at_most", 'fraction = "{duration_s}1"'),
                     r"assert\[0\]\.fraction: '\{duration_s\}1' = 1.01: must be <= 1")

    def test_set_is_checked_before_the_run(self):
        sc = self.load(assertion("record_complete", 'topic = "plant/truth"\nuntil_s = "{duration_s}"'))
        sm.apply_overrides(sc, ["duration_s=0.05"])  # shorter than the fault's at_s = 0.1
        with self.assertRaisesRegex(sm.ScenarioError, r"fault\[0\] \(f\)\.at_s: 0.1 s is not within the run "
                                                      r"\(0 <= at_s < 0.05 s"):
            sm.check_resolved(sc, sm.resolve_variables(sc.variables))
        with self.assertRaisesRegex(sm.ScenarioError, r"--set 'bonud=1': .* has no variable 'bonud' \(did you mean "
                                                      r"bound\?\)"):
            sm.apply_overrides(sc, ["bonud=1"])


class Times(Base):
    """Rule: times lie within the run (the clock's --duration-s, and timeout_s for wall-clock durations)."""

    def test_a_fault_after_the_end(self):
        self.refused("", r"fault\[0\] \(f\)\.at_s: 1 s is not within the run \(0 <= at_s < 1 s, the clock's "
                         r"--duration-s\): it would never be injected", head=HEAD.replace("at_s = 0.1", "at_s = 1.0"))

    def test_a_plant_sim_fault_ends_within_the_run(self):
        extra = '\n[[fault]]\nname = "d"\nat_s = 0.8\nkind = "sensor_dropout"\ntarget = "plant_sim:*"\nduration_s = 0.3\n'
        self.refused(extra, r"fault\[1\] \(d\)\.duration_s: the fault would end at 1.1 s \(simulation time\), after "
                            r"the run's end \(1 s\)")
        self.load(extra.replace("0.3", "0.2"))

    def test_a_wall_clock_duration_within_the_timeout(self):
        self.refused("", r"fault\[0\] \(f\)\.duration_s: 90 wall s is longer than the run may take \(\[scenario\] "
                         r"timeout_s = 60\)", head=HEAD.replace('target = "A05"', 'target = "A05"\nduration_s = 90'))
        # a wall-clock duration may outlast the simulated time (a lockstep run over CAN runs slower than real time)
        self.load(head=HEAD.replace('target = "A05"', 'target = "A05"\nduration_s = 5'))

    def test_assertion_times(self):
        self.refused(assertion("record_complete", 'topic = "plant/truth"\nuntil_s = 2'),
                     r"assert\[0\]\.until_s: 2 s is beyond the run's end \(1 s")
        self.refused(assertion("tpdo_missing_at_most", 'count = 1\nafter_s = "{duration_s}1"'),
                     r"assert\[0\]\.after_s: 1.01 s is beyond the run's end")

    def test_without_a_duration_times_are_not_bounded(self):
        sc = self.load(head=HEAD.replace('args = ["--duration-s", "{duration_s}"]', "").replace("at_s = 0.1", "at_s = 50"))
        self.assertIsNone(sm.check_resolved(sc, sm.resolve_variables(sc.variables)))
        self.refused("", r"--duration-s 'x' is not a number", head=HEAD.replace('"{duration_s}"]', '"x"]'))


class DdsProfiles(Base):
    """Rule: [scenario] dds_profiles is the user's file, checked before the run and used instead of the default."""

    def profiles(self, text: str) -> Path:
        p = self.dir / "mine.xml"
        p.write_text(text)
        return p

    def test_the_default_and_the_users(self):
        sc = self.load()
        self.assertEqual(dds_qos.profiles_source(sc, sm.resolve_variables(sc.variables)), dds_qos.DEFAULT_PROFILES)
        sc = self.load(head=HEAD.replace("timeout_s = 60", 'dds_profiles = "mine.xml"'))
        self.assertEqual(dds_qos.profiles_source(sc, sm.resolve_variables(sc.variables)), self.dir / "mine.xml")
        sc = self.load(head=HEAD.replace("timeout_s = 60", 'dds_profiles = "{root}/deploy/dds/profiles.xml"'))
        src = dds_qos.profiles_source(sc, sm.resolve_variables(sc.variables))
        self.assertEqual(src, ROOT / "deploy/dds/profiles.xml")
        dds_qos.check_profiles(src, ["mpc/command"], "x: [scenario]")

    def test_a_users_file_is_checked(self):
        with self.assertRaisesRegex(sm.ScenarioError, r"x: \[scenario\]\.dds_profiles: .*nothing.xml: no such file"):
            dds_qos.check_profiles(self.dir / "nothing.xml", [], "x: [scenario]")
        with self.assertRaisesRegex(sm.ScenarioError, r"not a readable XML profiles file"):
            dds_qos.check_profiles(self.profiles("<dds"), [], "x: [scenario]")
        ns = dds_qos.NS
        bare = self.profiles(f'<dds xmlns="{ns}"><profiles><participant profile_name="mine"/></profiles></dds>')
        with self.assertRaisesRegex(sm.ScenarioError, r"has no <participant profile_name=\"hil_participant_udp\">"):
            dds_qos.check_profiles(bare, [], "x: [scenario]")
        ok = self.profiles(f'<dds xmlns="{ns}"><profiles><participant profile_name="hil_participant_udp"/>'
                           f"</profiles></dds>")
        dds_qos.check_profiles(ok, [], "x: [scenario]")
        with self.assertRaisesRegex(sm.ScenarioError, r"dds_best_effort: no data_writer and data_reader profile for "
                                                      r"mpc/command in .*mine.xml"):
            dds_qos.check_profiles(ok, ["mpc/command"], "x: [scenario]")

    def test_best_effort_applies_to_the_users_file(self):
        text = (ROOT / "deploy/dds/profiles.xml").read_text().replace("<name>hil</name>", "<name>mine</name>")
        out = dds_qos.best_effort_profiles(self.profiles(text), ["mpc/command"], self.dir / "run.xml")
        written = out.read_text()
        self.assertIn("<name>mine</name>", written)  # the user's file, not the default
        self.assertIn("BEST_EFFORT", written)

    def test_the_variable_must_expand(self):
        sc = self.load(head=HEAD.replace("timeout_s = 60", 'dds_profiles = "{nope}/p.xml"')) if False else None
        self.refused("", r"\[scenario\]\.dds_profiles: '\{nope\}/p.xml': unknown variable 'nope'",
                     head=HEAD.replace("timeout_s = 60", 'dds_profiles = "{nope}/p.xml"'))
        del sc


def health(source: str, code: int, text: str, wall_s: float) -> dict:
    return {"source": source, "code": code, "text": text, "wall_s": wall_s, "t_s": 0.0, "severity": 1}


def injected(name: str, kind: str, target: str, wall_s: float, scheduled: bool = False) -> dict:
    return {"fault": name, "kind": kind, "target": target, "wall_s": wall_s, "sim_s": 0.1, "scheduled": scheduled,
            "what": f"fault {name}: {kind} {target}"}


class Acknowledgements(Base):
    """Rule: a fault that its performer never acknowledges fails the run (one report row per fault)."""

    EXTRA = ('\n[[fault]]\nname = "d"\nat_s = 0.3\nkind = "sensor_dropout"\ntarget = "plant_sim:*"\n'
             '\n[[fault]]\nname = "k"\nat_s = 0.5\nkind = "kill"\ntarget = "floor"\n'
             '\n[[fault]]\nname = "all"\nat_s = 0.6\nkind = "clear"\ntarget = "cylinder_sim"\n')

    def checks(self, events: list, health_events: list, logs=None) -> dict:
        sc = self.load(self.EXTRA)
        result = {"events": events, "sim_s": 1.0, "logs": logs or {}}
        return {c["name"].split()[1]: c for c in faults.fault_acknowledgements(sc, result, health_events)}

    def test_each_performer_acknowledges(self):
        c = self.checks([injected("f", "stuck", "A05", 2.0), injected("d", "sensor_dropout", "plant_sim:*", 3.0, True),
                         injected("k", "kill", "floor", 4.0), injected("all", "clear", "cylinder_sim", 5.0)],
                        [health("plant_sim", 5004, "fault scheduled at t = 0 s: sensor_dropout on plant_sim:* from "
                                               "t = 0.3 s for ever", 1.0),  # before at_s: sent ahead
                         health("cylinder_sim", 820, "A05: fault stuck", 2.01),
                         health("cylinder_sim", 821, "A01: fault clear", 5.02)])
        self.assertEqual({k: v["passed"] for k, v in c.items()}, {"f": True, "d": True, "k": True, "all": True})
        self.assertEqual(c["f"]["name"], "fault f (stuck A05) acknowledged by cylinder_sim")
        self.assertEqual(c["all"]["name"], "fault all (clear cylinder_sim) acknowledged by cylinder_sim")
        self.assertIn("performed by the launcher", c["k"]["detail"])
        self.assertIn("cylinder_sim #820", c["f"]["detail"])

    def test_no_acknowledgement_fails_and_says_why(self):
        c = self.checks([injected("f", "stuck", "A05", 2.0), injected("d", "sensor_dropout", "plant_sim:*", 3.0, True)],
                        [health("cylinder_sim", 820, "A05: fault stuck", 1.0),  # before the injection: not this one
                         health("cylinder_sim", 820, "A06: fault stuck", 2.1),  # another cylinder
                         health("plant_sim", 5004, "fault applied at t = 0.3 s: sensor_dropout on plant_sim for ever",
                                3.1),  # another target
                         health("plant_sim", 5003, "fault rejected: bad probability", 3.1)])
        self.assertFalse(c["f"]["passed"])
        self.assertIn("cylinder_sim never acknowledged it (no health event cylinder_sim.fault_injected or "
                      "cylinder_sim.fault_cleared naming stuck on A05)", c["f"]["detail"])
        self.assertFalse(c["d"]["passed"])
        self.assertIn("it rejected a fault command: fault rejected: bad probability", c["d"]["detail"])
        self.assertFalse(c["k"]["passed"])
        self.assertIn("never injected: the run ended at simulation t = 1.000 s, before at_s = 0.5 s", c["k"]["detail"])

    def test_a_signal_to_an_exited_process_is_not_performed(self):
        class Exited:
            def __init__(self):
                self.signals = []

            def poll(self):
                return 0

            def signal(self, sig):
                self.signals.append(sig)

        proc, events = Exited(), []
        faults.inject(sm.FaultSpec(at_s=0.5, kind="kill", target="floor", name="k"), {"floor": proc}, None, events,
                      4.0, 0.5)
        self.assertEqual((proc.signals, events[0]["performed"]), ([], False))
        self.assertIn("not performed, floor had already exited (0)", events[0]["what"])
        c = self.checks(events, [])
        self.assertFalse(c["k"]["passed"])
        self.assertIn("the launcher could not perform it", c["k"]["detail"])

    def test_a_launcher_fault_that_acts_after_the_loop_ended_fails(self):
        late = injected("k", "kill", "floor", 4.0)
        late["sim_s"] = 1.0  # the run's end (checks(): sim_s 1.0)
        c = self.checks([late], [])
        self.assertFalse(c["k"]["passed"])
        self.assertIn("acted only after the loop had ended (simulation t = 1.000 s)", c["k"]["detail"])
        c = self.checks([injected("k", "kill", "floor", 4.0)], [])
        self.assertTrue(c["k"]["passed"])

    def test_one_acknowledgement_per_fault(self):
        sc = self.load('\n[[fault]]\nname = "g"\nat_s = 0.2\nkind = "stuck"\ntarget = "A05"\n')
        result = {"events": [injected("f", "stuck", "A05", 2.0), injected("g", "stuck", "A05", 2.5)], "sim_s": 1.0}
        got = faults.fault_acknowledgements(sc, result, [health("cylinder_sim", 820, "A05: fault stuck for 1 s", 2.6)])
        self.assertEqual([c["passed"] for c in got], [True, False])  # one event acknowledges one fault, not both

    def test_hil_rogue_acknowledges_in_its_log(self):
        head = HEAD + '\n[[process]]\nname = "rogue"\nexe = "hil-rogue"\nargs = ["--on-fault", "go"]\n'
        sc = self.load('\n[[fault]]\nname = "b"\nat_s = 0.2\nkind = "burst"\ntarget = "go"\n', head=head)
        log = self.dir / "rogue.log"
        result = {"events": [injected("b", "burst", "go", 2.0)], "sim_s": 1.0, "logs": {"rogue": str(log)}}
        log.write_text("rogue: model 'x'\n")
        b = faults.fault_acknowledgements(sc, result, [])[-1]
        self.assertFalse(b["passed"])
        self.assertIn("hil-rogue publishes no health event", b["detail"])
        log.write_text("[info] rogue: triggered by FaultCommand 'burst' on go (stamp t = 0.200 s)\n")
        self.assertTrue(faults.fault_acknowledgements(sc, result, [])[-1]["passed"])

    def test_the_registry_holds_the_codes(self):
        faults.check_registry(REGISTRY)
        trimmed = Registry([h for h in REGISTRY.health_codes if h.name != "plant_sim.fault_applied"],
                           REGISTRY.exit_codes, REGISTRY.fault_kinds)
        with self.assertRaisesRegex(Exception, r"no health code named 'plant_sim.fault_applied'"):
            faults.check_registry(trimmed)


class Shipped(unittest.TestCase):
    """Every scenario file of the repository passes every check (deploy/scenarios, its faults/, tests/scenarios)."""

    def files(self) -> list[Path]:
        files = sorted((ROOT / "deploy/scenarios").rglob("*.toml")) + sorted((ROOT / "tests/scenarios").rglob("*.toml"))
        # comparison files (hil-compare) are not scenarios; tests/scenarios/data holds deliberately bad ones
        return [p for p in files if "[comparison]" not in p.read_text() and "/data/" not in str(p)]

    def test_every_scenario_loads(self):
        registries = [REGISTRY]
        built = Path(os.environ.get("HIL_REGISTRY", ROOT / "build/share/hil/registry.json"))
        if built.exists():
            registries.append(Registry.load(built))
        files = self.files()
        self.assertGreater(len(files), 20)
        for r in registries:
            for p in files:
                with self.subTest(scenario=str(p.relative_to(ROOT)), registry=str(r.path)):
                    sc = sm.load_scenario(p, r)
                    dds_qos.check_profiles(dds_qos.profiles_source(sc, sm.resolve_variables(sc.variables)),
                                           sc.best_effort_topics, f"{p}: [scenario]")


class Documented(unittest.TestCase):
    """Every key of the schema is named in docs/scenario-format.md (`key`), so the page and the checks agree."""

    def test_every_key(self):
        doc = (ROOT / "docs/scenario-format.md").read_text()
        keys = set(sm.SCENARIO_KEYS) | set(sm.PROCESS_KEYS) | set(sm.FAULT_KEYS) | set(sm.HOST_KEYS)
        keys |= set(sm.ASSERT_COMMON) | set(sm.ASSERT_KINDS)
        for kind_keys in sm.ASSERT_KEYS.values():
            keys |= set(kind_keys)
        missing = sorted(k for k in keys if not re.search(rf"`{re.escape(k)}`|\b{re.escape(k)} =", doc))
        self.assertEqual(missing, [], "keys of deploy/launcher/hil/scenario.py not in docs/scenario-format.md")


if __name__ == "__main__":
    unittest.main(verbosity=2)
