#!/usr/bin/python3
"""scenario_hosts_test: the launcher's scenario logic for hosts and QoS, without processes
(deploy/launcher/hil/scenario.py, hil/dds_qos.py): [host.*] kind (netns | uml | a {variable}), rt_priority,
command_loss refused in a guest host, which CAN interfaces live in a guest, and dds_best_effort's profiles copy."""
import sys
import tempfile
import unittest
import unittest.mock
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import dds_qos  # noqa: E402
from hil import scenario as hl  # noqa: E402

NS = "{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}"


def write(text: str) -> Path:
    f = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
    f.write(text)
    f.close()
    return Path(f.name)


SCENARIO = """
[scenario]
name = "t"
can_interfaces = ["vcan0"]
{extra}
[host.rig]
kind = "{kind}"
address = "10.204.0.2/24"
can_interfaces = ["vcan0"]
{host_extra}
[variables]
rig_kind = "uml"

[[process]]
name = "gw"
exe = "actuator_gw"
host = "rig"

[[process]]
name = "plant"
exe = "plant_sim"
role = "clock"
{faults}
"""


def scenario(kind="{rig_kind}", extra="", host_extra="", faults=""):
    return hl.load_scenario(write(SCENARIO.format(kind=kind, extra=extra, host_extra=host_extra, faults=faults)))


class HostKinds(unittest.TestCase):
    def test_a_variable_names_the_kind_and_set_overrides_it(self):
        sc = scenario()
        hl.resolve_host_kinds(sc, hl.resolve_variables(sc.variables))
        self.assertEqual(sc.hosts["rig"]["kind"], "uml")
        self.assertEqual(hl.guest_interfaces(sc), {"vcan0"})
        sc = scenario()
        hl.resolve_host_kinds(sc, hl.resolve_variables(dict(sc.variables, rig_kind="netns")))
        self.assertEqual(sc.hosts["rig"]["kind"], "netns")
        self.assertEqual(hl.guest_interfaces(sc), set())

    def test_an_unknown_kind_is_refused(self):
        with self.assertRaisesRegex(hl.ScenarioError, r"\[host.rig\].kind: 'vm' is not one of netns, uml"):
            scenario(kind="vm")
        sc = scenario()
        with self.assertRaisesRegex(hl.ScenarioError, r"'docker' is not one of netns, uml"):
            hl.resolve_host_kinds(sc, hl.resolve_variables(dict(sc.variables, rig_kind="docker")))

    def test_rt_priority_must_be_a_priority(self):
        with self.assertRaisesRegex(hl.ScenarioError, r"rt_priority: expected an integer in 0..99"):
            scenario(host_extra="rt_priority = 120")
        self.assertEqual(scenario(host_extra="rt_priority = 40").hosts["rig"]["rt_priority"], 40)

    def test_rt_runtime_us_is_minus_one_or_a_runtime_and_reaches_the_guest(self):
        for bad in ("-2", "1000001"):
            with self.assertRaisesRegex(hl.ScenarioError, r"\[host.rig\].rt_runtime_us: expected -1 \(no real-time "
                                        r"throttling in the guest\) or microseconds 0..1000000 per 1 s period, got"):
                scenario(host_extra=f"rt_runtime_us = {bad}")
        for bad in ("true", '"-1"'):
            with self.assertRaisesRegex(hl.ScenarioError, r"\[host.rig\].rt_runtime_us: expected int"):
                scenario(host_extra=f"rt_runtime_us = {bad}")
        self.assertEqual(scenario(host_extra="rt_runtime_us = -1").hosts["rig"]["rt_runtime_us"], -1)
        self.assertIsNone(scenario().hosts["rig"].get("rt_runtime_us"))
        # The guest's vcan-run gets it as VCAN_RUN_RT_RUNTIME_US (deploy/vcan-run writes it to the guest's
        # /proc/sys/kernel/sched_rt_runtime_us before the agent starts); unset, the variable is not passed (a
        # priority of 0 is, and vcan-run leaves that thread alone).
        from hil import guest_host
        seen = {}

        class Stop(Exception):
            pass

        def popen(argv, env=None, **kw):
            seen.update(env)
            raise Stop()
        with tempfile.TemporaryDirectory() as tmp, unittest.mock.patch.object(guest_host.subprocess, "Popen", popen):
            for kernel, expect in (({"rt_runtime_us": -1, "softirq_rt_priority": 32, "agent_rt_priority": 1},
                                    ("-1", "32", "1")),
                                   ({"rt_runtime_us": None, "softirq_rt_priority": 0}, (None, "0", None)),
                                   (None, (None, None, None))):
                seen.clear()
                g = guest_host.GuestHost("rig", "10.204.0.2/24", ["vcan0"], "lan", "tap0", Path(tmp) / "ctrl",
                                         Path(tmp), {"PATH": "/usr/bin"}, 60.0, 40, kernel)
                with self.assertRaises(Stop):
                    g.boot()
                g._alive.set()
                self.assertEqual((seen.get("VCAN_RUN_RT_RUNTIME_US"), seen.get("VCAN_RUN_SOFTIRQ_PRIORITY"),
                                  seen.get("VCAN_RUN_COMMAND_RT_PRIORITY")), expect)

    def test_softirq_rt_priority_must_be_a_priority(self):
        with self.assertRaisesRegex(hl.ScenarioError, r"softirq_rt_priority: expected an integer in 0..99"):
            scenario(host_extra="softirq_rt_priority = 100")
        self.assertEqual(scenario(host_extra="softirq_rt_priority = 32").hosts["rig"]["softirq_rt_priority"], 32)
        with self.assertRaisesRegex(hl.ScenarioError, r"agent_rt_priority: expected an integer in 0..99"):
            scenario(host_extra="agent_rt_priority = -1")

    def test_command_loss_in_a_guest_host_is_refused(self):
        sc = scenario(faults='[[fault]]\nat_s = 0.1\nkind = "command_loss"\ntarget = "gw"\n')
        with self.assertRaisesRegex(hl.ScenarioError, r"command_loss in a guest host"):
            hl.resolve_host_kinds(sc, hl.resolve_variables(sc.variables))


class BestEffortProfiles(unittest.TestCase):
    def kinds(self, path: Path, topic: str) -> set:
        out = set()
        for el in ET.parse(path).getroot().iter():
            if el.get("profile_name") == topic:
                qos = el.find(f"{NS}qos")
                out.add((qos.find(f"{NS}reliability/{NS}kind").text, qos.find(f"{NS}durability/{NS}kind").text))
        return out

    def test_only_the_named_topics_change(self):
        with tempfile.TemporaryDirectory() as d:
            out = dds_qos.best_effort_profiles(ROOT / "deploy/dds/profiles.xml", ["mpc/command"], Path(d) / "p.xml")
            self.assertEqual(self.kinds(out, "mpc/command"), {("BEST_EFFORT", "VOLATILE")})
            # hil-recorder's own reader profiles stay as the file has them: they change its history only, the
            # reliability and durability come from the topic's profile (idl/dds.cpp, create_reader), so its
            # reader matches the best-effort writers (scenario_can_realtime checks the record end to end)
            self.assertEqual(self.kinds(out, "hil-recorder/mpc/command"),
                             self.kinds(ROOT / "deploy/dds/profiles.xml", "hil-recorder/mpc/command"))
            self.assertEqual(self.kinds(out, "plant/truth"), self.kinds(ROOT / "deploy/dds/profiles.xml", "plant/truth"))

    def test_a_topic_without_profiles_is_an_error(self):
        with tempfile.TemporaryDirectory() as d:
            with self.assertRaisesRegex(hl.ScenarioError, r"no data_writer and data_reader profile for mpc/comand"):
                dds_qos.best_effort_profiles(ROOT / "deploy/dds/profiles.xml", ["mpc/comand"], Path(d) / "p.xml")

    def test_the_scenario_key_is_checked(self):
        with self.assertRaisesRegex(hl.ScenarioError, r"dds_best_effort: expected list, got str"):
            scenario(extra='dds_best_effort = "mpc/command"')
        self.assertEqual(scenario(extra='dds_best_effort = ["mpc/command"]').best_effort_topics, ["mpc/command"])


if __name__ == "__main__":
    unittest.main(verbosity=2)
