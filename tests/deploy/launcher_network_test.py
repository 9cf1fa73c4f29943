#!/usr/bin/python3
"""launcher_network_test: the launcher's [host.*] network (deploy/launcher/hil/hosts.py) with real namespaces,
before any guest has booted, as the recorder meets it.

setup_hosts makes the network of a scenario with two user-mode guest hosts (two taps on the launcher's bridge;
no guest is booted, so neither tap has a carrier). Then a DDS participant is made in the launcher's namespace,
as hil-launch makes the recorder's there before the guests boot (discovery_peer, with the launcher's participant
profile hil_participant_udp), and its SPDP announcements are read off the multicast group: it must announce the
bridge's address as its unicast locators. A bridge whose ports are all taps without a carrier is not running,
Fast DDS then lists only lo when the participant is made, and the participant announced 127.0.0.1 alone: no
guest ever reached it (tower-24-can.toml's record had nothing of its four guests; docs/launcher.md, "Guest
hosts and the bridge's carrier"). About 3 s; needs root (namespaces) and HIL_BIN_DIR (build/bin).
"""
import os
import socket
import struct
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("HIL_BIN_DIR", ROOT / "build" / "bin"))
sys.path.insert(0, str(ROOT / "deploy" / "launcher"))
from hil import hosts  # noqa: E402
from hil import scenario as sm  # noqa: E402

PREFIX = f"hnt{os.getpid() % 10000}"
BRIDGE = "10.213.0.254"
DOMAIN = 0  # the launcher's namespace is this test's own: no other participant hears its multicast
SPDP_PORT = 7400 + 250 * DOMAIN
LISTEN_S = 8.0  # the announcements come at once and then every 3 s

SCENARIO = """
[scenario]
name = "t"

[host.rig0]
kind = "uml"
address = "10.213.0.2/24"

[host.rig1]
kind = "uml"
address = "10.213.0.3/24"

[[process]]
name = "a"
exe = "plant_sim"
role = "clock"
"""

PID_SENTINEL, PID_DEFAULT_UNICAST, PID_METATRAFFIC_UNICAST, PID_PARTICIPANT_NAME = 0x01, 0x31, 0x32, 0x62


def spdp_participants(datagram: bytes) -> list[tuple[str, list[str]]]:
    """(participant name, ["IP:port" of its default and metatraffic unicast locators]) of each DATA(p)
    submessage of one RTPS datagram (RTPS 2.x: a 20-byte header, submessages, the parameter list in CDR)."""
    out = []
    if datagram[:4] != b"RTPS":
        return out
    i = 20
    while i + 4 <= len(datagram):
        sid, flags = datagram[i], datagram[i + 1]
        size = struct.unpack("<H" if flags & 1 else ">H", datagram[i + 2:i + 4])[0]
        body = datagram[i + 4:i + 4 + size]
        if sid == 0x15 and len(body) >= 4:  # DATA: extraFlags, octetsToInlineQos, readerId, writerId, sn
            p = 4 + struct.unpack("<H" if flags & 1 else ">H", body[2:4])[0]
            if flags & 0x02:  # inline QoS present: skip its parameter list
                p = _skip_parameters(body, p, "<" if flags & 1 else ">")
            if p + 4 <= len(body):
                e = "<" if body[p + 1] in (1, 3) else ">"  # encapsulation PL_CDR_LE / PL_CDR_BE
                name, locators = "", []
                p += 4
                while p + 4 <= len(body):
                    pid, plen = struct.unpack(e + "HH", body[p:p + 4])
                    value = body[p + 4:p + 4 + plen]
                    if pid == PID_SENTINEL:
                        break
                    if pid in (PID_DEFAULT_UNICAST, PID_METATRAFFIC_UNICAST) and plen >= 24:
                        port = struct.unpack(e + "I", value[4:8])[0]
                        locators.append(f"{socket.inet_ntoa(value[20:24])}:{port}")
                    if pid == PID_PARTICIPANT_NAME and plen >= 4:
                        n = struct.unpack(e + "I", value[:4])[0]
                        name = value[4:4 + n].rstrip(b"\0").decode(errors="replace")
                    p += 4 + plen
                if locators:
                    out.append((name, locators))
        if size == 0:
            break
        i += 4 + size
    return out


def _skip_parameters(body: bytes, p: int, e: str) -> int:
    while p + 4 <= len(body):
        pid, plen = struct.unpack(e + "HH", body[p:p + 4])
        p += 4 + plen
        if pid == PID_SENTINEL:
            break
    return p


def listen(seconds: float, name: str):
    """In the namespace this runs in: prints one line "NAME LOCATOR..." for the first DATA(p) of participant
    `name` on the SPDP group of DOMAIN, or nothing after `seconds`."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM, socket.IPPROTO_UDP)
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("", SPDP_PORT))
    for interface in (BRIDGE, "127.0.0.1"):
        s.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP,
                     socket.inet_aton("239.255.0.1") + socket.inet_aton(interface))
    s.settimeout(0.2)
    print("listening", flush=True)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        try:
            data, _ = s.recvfrom(65536)
        except socket.timeout:
            continue
        for who, locators in spdp_participants(data):
            if who == name:
                print(who, *locators, flush=True)
                return


class BridgeBeforeTheGuests(unittest.TestCase):
    def setUp(self):
        if os.geteuid() != 0:
            self.skipTest("needs root (network namespaces)")
        self.assertTrue((BIN / "discovery_peer").is_file(), f"{BIN / 'discovery_peer'} not built")
        self.tmp = tempfile.TemporaryDirectory()
        (Path(self.tmp.name) / "s.toml").write_text(SCENARIO)
        self.sc = sm.load_scenario(Path(self.tmp.name) / "s.toml")
        sm.resolve_host_kinds(self.sc, sm.resolve_variables(self.sc.variables))
        self.netns = {}
        self.procs = []
        self.addCleanup(self.cleanup)

    def cleanup(self):
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.communicate()
        hosts.teardown_hosts(self.netns)
        self.tmp.cleanup()

    def start(self, argv, env=None):
        p = subprocess.Popen(hosts.in_netns(self.netns["local"]) + argv, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.STDOUT, text=True)
        self.procs.append(p)
        return p

    def test_a_participant_made_before_the_guests_announces_the_bridge_address(self):
        self.netns = hosts.setup_hosts(self.sc, PREFIX)
        self.assertEqual(set(self.netns), {"local", "tap:rig0", "tap:rig1"})
        listener = self.start(["/usr/bin/python3", __file__, "--listen", str(LISTEN_S), "discovery_peer"])
        self.assertEqual(listener.stdout.readline().strip(), "listening")
        env = dict(os.environ, HIL_DDS_PARTICIPANT_PROFILE="hil_participant_udp", HIL_DOMAIN_ID=str(DOMAIN),
                   HIL_DDS_PROFILES=str(ROOT / "deploy" / "dds" / "profiles.xml"))
        for k in ("HIL_DDS_SECURITY_DIR", "ROS_DISCOVERY_SERVER"):
            env.pop(k, None)
        peer = self.start([str(BIN / "discovery_peer"), "--peers", "1", "--linger-s", str(LISTEN_S),
                           "--timeout-s", str(LISTEN_S)], env)
        heard, _ = listener.communicate(timeout=LISTEN_S + 10)
        self.assertTrue(heard.strip(), "no SPDP announcement of the participant was heard\n"
                        f"discovery_peer: {peer.poll()}")
        locators = heard.split()[1:]
        addresses = {loc.split(":")[0] for loc in locators}
        self.assertIn(BRIDGE, addresses, f"the participant announced {locators}: not the bridge's address (with "
                      "a bridge without carrier Fast DDS sees only lo and announces 127.0.0.1)")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--listen":
        listen(float(sys.argv[2]), sys.argv[3])
    else:
        unittest.main(verbosity=2)
