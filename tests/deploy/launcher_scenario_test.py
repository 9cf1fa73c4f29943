#!/usr/bin/python3
"""launcher_scenario_test: the scenario module of the launcher (deploy/launcher/hil/scenario.py) alone, no processes.

Codes in assertions by number or by name (`code = "actuator_gw.link_down"`), exit codes of process_exit by
number, name or signal; unknown names and numbers refused with file, key and reason; fault kinds checked
against the registry (the launcher's own and the FaultCommands: target type, performer run by the scenario);
--set overrides, {variables} and their errors; the launcher's fault parameters. Registry: the fixture
tests/deploy/registry_fixture.json (the registry's schema).
"""
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import scenario as sm  # noqa: E402
from hil.registry import FaultKind, Registry  # noqa: E402

REGISTRY = Registry.load(Path(__file__).resolve().parent / "registry_fixture.json")

HEAD = """
[scenario]
name = "t"
can_interfaces = ["vcan0"]

[[process]]
name = "cylinder_sim"
exe = "cylinder_sim"

[[process]]
name = "plant_sim"
exe = "plant_sim"
role = "clock"

[[process]]
name = "trigger"
exe = "hil-rogue"
args = ["--topic", "mpc/command", "--on-fault", "go"]

[[fault]]
name = "f"
at_s = 0.1
kind = "stuck"
target = "A05"
"""


class Base(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        self.n = 0

    def tearDown(self):
        self.tmp.cleanup()

    def load(self, extra: str = "", head: str = HEAD, registry=REGISTRY) -> sm.Scenario:
        self.n += 1
        self.path = Path(self.tmp.name) / f"s{self.n}.toml"
        self.path.write_text(head + extra)
        return sm.load_scenario(self.path, registry)

    def refused(self, extra: str, pattern: str, head: str = HEAD):
        with self.assertRaises(sm.ScenarioError) as e:
            self.load(extra, head)
        self.assertIn(str(self.path), str(e.exception))
        self.assertRegex(str(e.exception), pattern)
        return str(e.exception)


def health_assert(code: str, source: str = "actuator_gw") -> str:
    return (f'\n[[assert]]\nkind = "health_event_after_fault"\nfault = "f"\nsource = "{source}"\ncode = {code}\n'
            f"within_s = 0.1\n")


def exit_assert(code: str) -> str:
    return f'\n[[assert]]\nkind = "process_exit"\nprocess = "plant_sim"\ncode = {code}\n'


class Codes(Base):
    def test_a_name_becomes_its_number(self):
        sc = self.load(health_assert('"actuator_gw.link_down"') + health_assert("813"))
        self.assertEqual([a["code"] for a in sc.asserts], [811, 813])
        self.assertIs(sc.registry, REGISTRY)

    def test_health_events_at_most_takes_names_too(self):
        sc = self.load('\n[[assert]]\nkind = "health_events_at_most"\ncode = "actuator_gw.command_stale"\n')
        self.assertEqual(sc.asserts[0]["code"], 803)

    def test_an_unknown_name_is_refused_with_a_suggestion(self):
        msg = self.refused(health_assert('"actuator_gw.link_dwn"'),
                           r"assert\[0\]\.code: 'actuator_gw.link_dwn' is not a health code name of the registry")
        self.assertIn("did you mean actuator_gw.link_down", msg)
        self.assertIn("registry_fixture.json", msg)

    def test_a_number_not_in_the_registry_is_refused(self):
        self.refused(health_assert("8110"), r"assert\[0\]\.code: 8110 is not a health code of the registry")

    def test_a_code_of_another_type_is_refused(self):
        self.refused(health_assert("1.5"), r"assert\[0\]\.code: expected code, got float 1.5 \(a code number or a "
                                           r"name of the registry\)")
        self.refused(health_assert("true"), r"expected code, got bool True")

    def test_exit_codes_by_number_name_or_signal(self):
        self.assertEqual(self.load(exit_assert('"usage"')).asserts[0]["code"], 2)
        self.assertEqual(self.load(exit_assert("0")).asserts[0]["code"], 0)
        self.assertEqual(self.load(exit_assert("-9")).asserts[0]["code"], -9)  # killed by SIGKILL
        self.refused(exit_assert("77"), r"77 is not an exit code of the registry .*known: 0 ok, 1 failure, 2 usage")
        self.refused(exit_assert('"okay"'), r"'okay' is not an exit code .*did you mean ok")
        # an exit code is no health code, and a health code name no exit code
        self.refused(exit_assert('"actuator_gw.link_down"'), r"is not an exit code")
        self.refused(health_assert('"ok"'), r"'ok' is not a health code name")

    def test_without_a_registry_only_the_schema_is_checked(self):
        sc = self.load(health_assert('"whatever"'), registry=None)
        self.assertEqual(sc.asserts[0]["code"], "whatever")
        self.assertIsNone(sc.registry)


class FaultKinds(Base):
    def fault(self, kind: str, target: str, extra: str = "") -> str:
        return f'\n[[fault]]\nname = "g"\nat_s = 0.2\nkind = "{kind}"\ntarget = "{target}"\n{extra}'

    def test_the_shipped_shapes_load(self):
        sc = self.load(self.fault("sensor_spike", "plant_sim:optical_n25_ux", "parameters = [1e-3, 0.05]")
                       + self.fault("sensor_dropout", "plant_sim:*").replace('"g"', '"h"')
                       + self.fault("silent", "cylinder_sim/A03").replace('"g"', '"i"')
                       + self.fault("clear", "cylinder_sim").replace('"g"', '"j"')
                       + self.fault("clear", "plant_sim").replace('"g"', '"k"')
                       + self.fault("burst", "go").replace('"g"', '"l"')
                       + self.fault("kill", "trigger").replace('"g"', '"m"'))
        self.assertEqual(len(sc.faults), 8)

    def test_an_unknown_kind_is_refused(self):
        self.refused(self.fault("stuk", "A05"), r"fault\[1\] \(g\)\.kind: unknown fault kind 'stuk' .*did you mean stuck")

    def test_a_target_of_the_wrong_type_is_refused(self):
        self.refused(self.fault("sensor_spike", "optical_n25_ux"),
                     r"fault\[1\] \(g\)\.target: 'optical_n25_ux' is not a plant_sim_sensor .*begin with \"plant_sim:\"")
        self.refused(self.fault("stuck", "plant_sim:x"), r"'plant_sim:x' is not a cylinder .*not a cylinder name")
        self.refused(self.fault("stuck", "plant_sim"), r"'plant_sim' is a process of the scenario, not a cylinder")
        self.refused(self.fault("burst", "trigger"), r"no hil-rogue process of the scenario has --on-fault trigger \(go\)")
        self.refused(self.fault("clear", "vcan0:x"), r"'vcan0:x' is not a fault_target")

    def test_the_performer_must_run(self):
        head = HEAD.replace('exe = "cylinder_sim"', 'exe = "actuator_gw"')
        self.refused("", r"fault\[0\] \(f\): 'stuck' is performed by cylinder_sim, and no process of the scenario "
                         r"runs it", head=head)
        # an exe given by a variable is known only at the run: not refused here
        self.load("\n[variables]\nsim = \"cylinder_sim\"\n", head=HEAD.replace('exe = "cylinder_sim"', 'exe = "{sim}"'))

    def test_the_launcher_and_the_registry_must_agree(self):
        doc = REGISTRY
        fake = Registry(doc.health_codes, doc.exit_codes,
                        [k for k in doc.fault_kinds if k.kind != "stuck"]
                        + [FaultKind("stuck", "launcher", "cylinder", (), "x")])
        with self.assertRaisesRegex(sm.ScenarioError, r"'stuck' is performed by launcher in the registry, but not by "
                                                      r"this launcher"):
            self.load(registry=fake)

    def test_launcher_fault_parameters(self):
        self.refused(self.fault("can_down", "vcan0"), r"can_down needs duration_s > 0")
        self.refused(self.fault("can_flood", "vcan1", "duration_s = 1"), r"'vcan1' is not one of the scenario's "
                                                                         r"can_interfaces \(vcan0\)")
        self.refused(self.fault("can_error_frames", "vcan0", "parameters = [0.5]"), r"error_class must be an integer")
        self.refused(self.fault("command_loss", "plant_sim"), r"give that process host = \"NAME\"")
        self.refused(self.fault("kill", "ghost"), r"'ghost' is not a process of the scenario")


class Variables(Base):
    def test_set_overrides_only_the_scenarios_variables(self):
        sc = self.load('\n[variables]\nduration_s = "1.0"\nextra = ""\n')
        sm.apply_overrides(sc, ["duration_s=0.3", "extra=a=b"])
        self.assertEqual(sc.variables["duration_s"], "0.3")
        self.assertEqual(sc.variables["extra"], "a=b")
        with self.assertRaisesRegex(sm.ScenarioError, r"--set 'durations_s=2': .* has no variable 'durations_s' "
                                                      r"\(did you mean duration_s\?\); its variables: duration_s, extra"):
            sm.apply_overrides(sc, ["durations_s=2"])
        with self.assertRaisesRegex(sm.ScenarioError, r"--set 'nothing': expected VAR=VALUE"):
            sm.apply_overrides(sc, ["nothing"])

    def test_variables_resolve_through_each_other(self):
        v = sm.resolve_variables({"root": "/r", "b": "{root}/deploy/b.toml", "c": "{b}.x"})
        self.assertEqual(v["c"], "/r/deploy/b.toml.x")
        with self.assertRaisesRegex(sm.ScenarioError, r"references do not resolve"):
            sm.resolve_variables({"a": "{b}x", "b": "{a}y"})

    def test_expand_errors_are_scenario_errors(self):
        self.assertEqual(sm.expand("{a}-{{b}}", {"a": "1"}), "1-{b}")
        with self.assertRaisesRegex(sm.ScenarioError, r"unknown variable 'nope'"):
            sm.expand("{nope}", {})
        with self.assertRaisesRegex(sm.ScenarioError, r"not a text with \{variables\}"):
            sm.expand("a{b", {})
        with self.assertRaisesRegex(sm.ScenarioError, r"not a text with \{variables\}"):
            sm.expand("{0}", {})

    def test_root_is_predefined(self):
        self.assertEqual(self.load().variables["root"], str(ROOT))


class Schema(Base):
    def test_errors_name_file_and_key(self):
        self.refused('\n[[process]]\nname = "x"\nexe = "y"\nrestart = "sometimes"\n',
                     r"process\[3\]\.restart: 'sometimes' is not one of never, on-failure, always")
        self.refused('\n[[assert]]\nkind = "energy_vanishes"\n', r"assert\[0\]\.kind: unknown assertion")
        self.refused("", r"exactly one process needs role = \"clock\"", head=HEAD.replace('role = "clock"', ""))

    def test_scheduled_faults_are_plant_sims(self):
        f = sm.FaultSpec(at_s=0.1, kind="sensor_spike", target="plant_sim:x")
        self.assertTrue(sm.scheduled(f))
        self.assertTrue(sm.scheduled(sm.FaultSpec(at_s=0.1, kind="clear", target="plant_sim")))
        self.assertFalse(sm.scheduled(sm.FaultSpec(at_s=0.1, kind="stuck", target="A05")))
        self.assertFalse(sm.scheduled(sm.FaultSpec(at_s=0.1, kind="kill", target="plant_sim")))


if __name__ == "__main__":
    unittest.main(verbosity=2)
