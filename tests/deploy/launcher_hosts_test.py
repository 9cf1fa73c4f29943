#!/usr/bin/python3
"""launcher_hosts_test: the launcher's network of [host.*] tables (deploy/launcher/hil/hosts.py) alone, without root.

`ip` and `nsenter` are replaced by fakes on PATH that log each command (and fail one on request), so the test
sees what the launcher would do: the bridge in its own namespace, a veth pair per netns host with the host's
address inside, a tap per guest host, the rig's CAN interfaces moved with it; on a failure what was made is
removed and the error names the failed command; the teardown moves CAN interfaces back before it deletes
the namespaces; the bridge gets a veth pair of its own and the set-up waits for its carrier (fails without
it). Also the bridge's address and the namespace prefix of commands. With real namespaces:
launcher_network_test.
"""
import os
import sys
import tempfile
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import hosts  # noqa: E402
from hil import scenario as sm  # noqa: E402

FAKE_IP = """#!/bin/sh
echo "${HIL_FAKE_NS:-host} ip $*" >> "$HIL_FAKE_LOG"
case "$*" in
  *"$HIL_FAKE_FAIL"*) [ -n "$HIL_FAKE_FAIL" ] && { echo "RTNETLINK answers: File exists"; exit 2; } ;;
esac
case "$*" in
  "-o link show") printf '1: lo: <LOOPBACK,UP>\\n7: hil1v0b@if8: <BROADCAST,MULTICAST,UP>\\n' ;;
  "-o link show dev "*) if [ -n "$HIL_FAKE_NO_CARRIER" ]; then
                          printf '2: %s: <NO-CARRIER,BROADCAST,MULTICAST,UP> mtu 1500\\n' "$5"
                        else
                          printf '2: %s: <BROADCAST,MULTICAST,UP,LOWER_UP> mtu 1500\\n' "$5"
                        fi ;;
esac
exit 0
"""
# nsenter --net=/run/netns/NS CMD...: runs CMD with HIL_FAKE_NS=NS
FAKE_NSENTER = """#!/bin/sh
ns="${1#--net=/run/netns/}"
shift
HIL_FAKE_NS="$ns" exec "$@"
"""

SCENARIO = """
[scenario]
name = "t"
can_interfaces = ["hilfake7"]

[host.rig]
address = "10.210.0.2/24"
can_interfaces = ["hilfake7"]

[host.pc]
kind = "uml"
address = "10.210.0.3/24"

[[process]]
name = "a"
exe = "plant_sim"
role = "clock"
"""


class Network(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.TemporaryDirectory()
        d = Path(self.tmp.name)
        for name, text in (("ip", FAKE_IP), ("nsenter", FAKE_NSENTER)):
            (d / name).write_text(text)
            (d / name).chmod(0o755)
        self.log = d / "log"
        self.saved = {k: os.environ.get(k) for k in ("PATH", "HIL_FAKE_LOG", "HIL_FAKE_FAIL", "HIL_FAKE_NO_CARRIER")}
        os.environ.update(PATH=f"{d}:{os.environ['PATH']}", HIL_FAKE_LOG=str(self.log), HIL_FAKE_FAIL="")
        (d / "s.toml").write_text(SCENARIO)
        self.sc = sm.load_scenario(d / "s.toml")
        sm.resolve_host_kinds(self.sc, sm.resolve_variables(self.sc.variables))

    def tearDown(self):
        for k, v in self.saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        self.tmp.cleanup()

    def commands(self) -> list[str]:
        return self.log.read_text().splitlines() if self.log.exists() else []

    def test_setup_makes_bridge_veth_tap_and_moves_the_rigs_bus(self):
        netns = hosts.setup_hosts(self.sc, "hilT")
        self.assertEqual(netns, {"local": "hilT-lan", "can:hilfake7": "hilT-rig", "rig": "hilT-rig", "tap:pc": "hilTt1"})
        cmds = self.commands()
        for expected in ("host ip netns add hilT-lan",
                         "hilT-lan ip link add hilTbr type bridge",
                         "hilT-lan ip addr add 10.210.0.254/24 dev hilTbr",   # the launcher's end: highest free
                         # the bridge's own veth pair: its carrier before any guest has taken its tap
                         "hilT-lan ip link add hilTka type veth peer name hilTkb",
                         "hilT-lan ip link set hilTka master hilTbr",
                         "hilT-lan ip link set hilTkb up",
                         "hilT-lan ip link set hilTka up",
                         "hilT-lan ip link add hilTv0a type veth peer name hilTv0b",
                         "hilT-lan ip link set hilTv0b netns hilT-rig",
                         "hilT-rig ip addr add 10.210.0.2/24 dev hilTv0b",
                         "hilT-rig ip route add 224.0.0.0/4 dev hilTv0b",
                         "host ip link set hilfake7 netns hilT-rig",
                         "hilT-rig ip link set hilfake7 up",
                         "hilT-lan ip tuntap add dev hilTt1 mode tap",
                         "hilT-lan ip link set hilTt1 master hilTbr"):
            self.assertIn(expected, cmds)
        # set-up ends by waiting for the bridge's carrier (the recorder's participant is made next)
        self.assertEqual(cmds[-1], "hilT-lan ip -o link show dev hilTbr")
        # nothing is configured outside the namespaces but creating them and moving the bus
        outside = [c for c in cmds if c.startswith("host ")]
        self.assertEqual(outside, ["host ip netns add hilT-lan", "host ip netns add hilT-rig",
                                   "host ip link set hilfake7 netns hilT-rig"])

    def test_a_failed_step_removes_what_was_made_and_names_the_command(self):
        os.environ["HIL_FAKE_FAIL"] = "hilTv0a type veth"
        with self.assertRaisesRegex(RuntimeError, r"\[host\.\*\] namespaces: network set-up: 'nsenter "
                                                  r"--net=/run/netns/hilT-lan ip link add hilTv0a type veth .*' "
                                                  r"failed: RTNETLINK answers: File exists"):
            hosts.setup_hosts(self.sc, "hilT")
        cmds = self.commands()
        self.assertIn("host ip netns delete hilT-lan", cmds)
        self.assertIn("host ip netns delete hilT-rig", cmds)

    def test_a_bridge_without_carrier_fails_the_set_up(self):
        os.environ["HIL_FAKE_NO_CARRIER"] = "1"
        saved, hosts.CARRIER_TIMEOUT_S = hosts.CARRIER_TIMEOUT_S, 0.2
        try:
            with self.assertRaisesRegex(RuntimeError, r"\[host\.\*\] namespaces: network set-up: the bridge "
                                                      r"hilTbr has no carrier after 0.2 s"):
                hosts.setup_hosts(self.sc, "hilT")
        finally:
            hosts.CARRIER_TIMEOUT_S = saved
        self.assertIn("host ip netns delete hilT-lan", self.commands())

    def test_teardown_moves_buses_back_first_and_keeps_taps(self):
        me = str(os.getpid())
        hosts.teardown_hosts({"local": "hilT-lan", "can:vcan0": "hilT-rig", "rig": "hilT-rig", "tap:pc": "hilTt1"})
        self.assertEqual(self.commands(), [f"hilT-rig ip link set vcan0 netns {me}", "host ip link set vcan0 up",
                                           "host ip netns delete hilT-lan", "host ip netns delete hilT-rig"])

    def test_host_device_is_the_namespaces_veth(self):
        self.assertEqual(hosts.host_device("hilT-rig"), "hil1v0b")

    def test_bridge_address_and_prefix(self):
        self.assertEqual(hosts.bridge_address(self.sc), "10.210.0.254/24")
        self.sc.hosts["rig"]["address"] = "10.210.0.254/24"
        self.assertEqual(hosts.bridge_address(self.sc), "10.210.0.253/24")
        self.assertEqual(hosts.in_netns(None), [])
        self.assertEqual(hosts.in_netns("x"), ["nsenter", "--net=/run/netns/x"])


if __name__ == "__main__":
    unittest.main(verbosity=2)
