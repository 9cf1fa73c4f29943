#!/usr/bin/python3
"""launcher_registry_test: the launcher's reader of the registry (deploy/launcher/hil/registry.py), without processes.

On the fixture (tests/deploy/registry_fixture.json, the registry's schema): look-ups by number and by name,
suggestions for a misspelt name, and every malformed file refused with its path and what is wrong. On the
registry the build writes (HIL_REGISTRY, default build/share/hil/registry.json; the ctest sets it): it loads,
it holds every code the report interprets by name, the fault kinds it says the launcher performs are exactly
the ones the launcher implements, and every shipped scenario passes the launcher's checks against it.
"""
import json
import os
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import report  # noqa: E402
from hil import scenario  # noqa: E402
from hil.registry import Registry, RegistryError, registry_path  # noqa: E402

FIXTURE = Path(__file__).resolve().parent / "registry_fixture.json"
BUILT = Path(os.environ.get("HIL_REGISTRY", ROOT / "build" / "share" / "hil" / "registry.json"))


class Fixture(unittest.TestCase):
    def setUp(self):
        self.r = Registry.load(FIXTURE)

    def test_codes_by_number_and_by_name(self):
        self.assertEqual(self.r.health("actuator_gw.link_down").code, 811)
        self.assertEqual(self.r.health(811).name, "actuator_gw.link_down")
        self.assertEqual(self.r.health(811).source, "actuator_gw")
        self.assertIsNone(self.r.health(99999))
        self.assertIsNone(self.r.health("actuator_gw.nothing"))
        self.assertEqual(self.r.exit("ok").code, 0)
        self.assertEqual(self.r.exit(2).name, "usage")
        self.assertEqual(self.r.health_code("cylinder_sim.fault_injected"), 820)

    def test_fault_kinds(self):
        k = self.r.fault_kind("sensor_spike")
        self.assertEqual((k.performer, k.target, k.params), ("plant_sim", "plant_sim_sensor", ("amplitude", "probability")))
        self.assertEqual(self.r.fault_kind("can_down").performer, "launcher")
        self.assertIsNone(self.r.fault_kind("nope"))

    def test_a_missing_name_is_an_error_with_a_suggestion(self):
        with self.assertRaisesRegex(RegistryError, r"registry_fixture.json: no health code named "
                                                   r"'actuator_gw.link_dwn' \(did you mean actuator_gw.link_down"):
            self.r.health_code("actuator_gw.link_dwn")
        with self.assertRaisesRegex(RegistryError, "no health code named '811'"):
            self.r.health_code(811)  # the report names its codes; a number is no name

    def test_the_path_beside_bin(self):
        self.assertEqual(registry_path(Path("/x/build/bin")), Path("/x/build/share/hil/registry.json"))
        self.assertEqual(registry_path("/x/build/bin/"), Path("/x/build/share/hil/registry.json"))


class Malformed(unittest.TestCase):
    def load(self, doc) -> str:
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "registry.json"
            p.write_text(doc if isinstance(doc, str) else json.dumps(doc))
            with self.assertRaises(RegistryError) as e:
                Registry.load(p)
            self.assertIn(str(p), str(e.exception))
            return str(e.exception)

    def good(self) -> dict:
        return json.loads(FIXTURE.read_text())

    def test_a_missing_file_says_to_build(self):
        with self.assertRaisesRegex(RegistryError, r"/nonexistent/registry.json: no registry .* build the project"):
            Registry.load("/nonexistent/registry.json")

    def test_bad_json_and_bad_shapes(self):
        self.assertIn("not valid JSON", self.load("{"))
        self.assertIn("expected a JSON object", self.load("[]"))
        doc = self.good()
        del doc["exit_codes"]
        self.assertIn("'exit_codes' must be a list", self.load(doc))

    def test_wrong_field_types(self):
        doc = self.good()
        doc["health_codes"][0]["code"] = "800"
        self.assertIn("health_codes[0].code: expected int, got '800'", self.load(doc))
        doc = self.good()
        doc["health_codes"][1]["code"] = True
        self.assertIn("health_codes[1].code: expected int", self.load(doc))
        doc = self.good()
        doc["fault_kinds"][0]["params"] = ["a", 1]
        self.assertIn("fault_kinds[0].params: expected list", self.load(doc))
        doc = self.good()
        del doc["fault_kinds"][2]["performer"]
        self.assertIn("fault_kinds[2].performer: expected str, got None", self.load(doc))
        doc = self.good()
        doc["fault_kinds"][0]["params_text"] = 3
        self.assertIn("fault_kinds[0].params_text: expected str", self.load(doc))

    def test_duplicates(self):
        doc = self.good()
        doc["health_codes"].append(dict(doc["health_codes"][0], name="other.name"))
        self.assertIn("health code 800 appears twice", self.load(doc))
        doc = self.good()
        doc["health_codes"].append(dict(doc["health_codes"][0], code=1))
        self.assertIn("health code name 'actuator_gw.bus_load' appears twice", self.load(doc))
        doc = self.good()
        doc["fault_kinds"].append(doc["fault_kinds"][0])
        self.assertIn("fault kind 'kill' appears twice", self.load(doc))


class Built(unittest.TestCase):
    """The registry of this build (written by hil-registry at every build: target hil_registry_json)."""

    def setUp(self):
        self.assertTrue(BUILT.exists(), f"{BUILT}: no registry; build the target hil_registry_json")
        self.r = Registry.load(BUILT)

    def test_it_holds_the_codes_the_report_interprets(self):
        report.check_registry(self.r)
        self.assertEqual(report.bus_load_code(self.r), 800)
        self.assertEqual(report.ack_codes(self.r), {820, 821, 822})

    def test_the_launcher_performs_exactly_the_kinds_the_registry_gives_it(self):
        ours = {k.kind for k in self.r.fault_kinds if k.performer == scenario.LAUNCHER_PERFORMER}
        self.assertEqual(ours, scenario.PROCESS_FAULTS | scenario.LAUNCHER_FAULTS)

    def test_every_other_target_type_is_known_to_the_launcher(self):
        others = {k.target for k in self.r.fault_kinds if k.performer != scenario.LAUNCHER_PERFORMER}
        self.assertLessEqual(others, set(scenario.TARGET_TYPES))

    def test_every_shipped_scenario_passes_its_checks(self):
        # comparison files (hil-compare: a [comparison] table, e.g. paper-comparison.toml) are not scenarios
        files = [p for p in sorted((ROOT / "deploy/scenarios").rglob("*.toml")) if "[comparison]" not in p.read_text()]
        self.assertGreater(len(files), 10)
        for p in files:
            with self.subTest(scenario=p.name):
                sc = scenario.load_scenario(p, self.r)
                self.assertIs(sc.registry, self.r)
                for a in sc.asserts:
                    if "code" in a:
                        self.assertIsInstance(a["code"], int)


if __name__ == "__main__":
    unittest.main(verbosity=2)
