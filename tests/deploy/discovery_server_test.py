#!/usr/bin/python3
"""discovery_server_test: Fast DDS discovery across two hosts without multicast, through a discovery server of
package fastdds-tools (`fastdds discovery`), as docs/launcher.md, "Many hosts without multicast: a discovery
server" describes it.

Two network namespaces joined by a veth pair stand for two hosts; an nftables rule in each drops every
multicast datagram (Fast DDS picks the outgoing interface itself, so a missing multicast route alone would
not stop it). In the first runs the server (`fastdds discovery -i 0 -l ADDR -p 11811`) and the DDS round-trip
test (dds_roundtrip_test: nine topic types out and back), in the second its echo peer (dds_echo_peer), both
with the launcher's participant profile hil_participant_udp and ROS_DISCOVERY_SERVER=ADDR:11811. Passes when
every sample came back. The control comes first: without the server the two do not find each other within
CONTROL_S (on one host they match in under a second) while the drop rules count the multicast they dropped on
both sides. About 12 s; needs root (namespaces, nft) and HIL_BIN_DIR (build/bin).
"""
import os
import signal
import subprocess
import sys
import tempfile
import time
import unittest
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("HIL_BIN_DIR", ROOT / "build" / "bin"))
TAG = f"hds{os.getpid() % 100000}"
NS_A, NS_B = f"{TAG}a", f"{TAG}b"
ADDR_A, ADDR_B = "10.212.0.1", "10.212.0.2"
PORT = 11811
CONTROL_S = 6.0


def sh(*argv, ns=None, check=True):
    prefix = ["nsenter", f"--net=/run/netns/{ns}"] if ns else []
    r = subprocess.run(prefix + list(argv), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if check and r.returncode != 0:
        raise RuntimeError(f"{' '.join(prefix + list(argv))}: {r.stdout.strip()}")
    return r.stdout


class DiscoveryServerTest(unittest.TestCase):
    def setUp(self):
        if os.geteuid() != 0:
            self.skipTest("needs root (network namespaces, nftables)")
        for exe in ("dds_roundtrip_test", "dds_echo_peer"):
            self.assertTrue((BIN / exe).is_file(), f"{BIN / exe} not built")
        self.server = None
        self.tmp = tempfile.TemporaryDirectory()
        self.addCleanup(self.cleanup)  # also when the set-up fails half-way
        sh("ip", "netns", "add", NS_A)
        sh("ip", "netns", "add", NS_B)
        sh("ip", "link", "add", f"{TAG}x", "type", "veth", "peer", "name", f"{TAG}y", ns=NS_A)
        sh("ip", "link", "set", f"{TAG}y", "netns", NS_B, ns=NS_A)
        for ns, dev, addr in ((NS_A, f"{TAG}x", ADDR_A), (NS_B, f"{TAG}y", ADDR_B)):
            sh("ip", "addr", "add", f"{addr}/24", "dev", dev, ns=ns)
            sh("ip", "link", "set", dev, "up", ns=ns)
            sh("ip", "link", "set", "lo", "up", ns=ns)
            sh("nft", "add", "table", "ip", "hds", ns=ns)
            sh("nft", "add", "chain", "ip", "hds", "in", "{ type filter hook input priority 0 ; }", ns=ns)
            sh("nft", "add", "rule", "ip", "hds", "in", "ip", "daddr", "224.0.0.0/4", "counter", "drop", ns=ns)

    def cleanup(self):
        if getattr(self, "server", None) is not None:
            self.server.terminate()
            try:
                self.server.wait(5)
            except subprocess.TimeoutExpired:
                self.server.kill()
                self.server.wait()
        self.kill_peers()
        for ns in (NS_A, NS_B):  # the veth pair and the nft tables go with their namespaces
            subprocess.run(["ip", "netns", "delete", ns], stderr=subprocess.DEVNULL)
        self.tmp.cleanup()

    def dropped(self, ns) -> int:
        out = sh("nft", "list", "table", "ip", "hds", ns=ns)
        return int(out.split("counter packets")[1].split()[0])

    def roundtrip(self, env, timeout_s):
        """dds_roundtrip_test in host A (its peer in B); its exit status, None when stopped after timeout_s (its
        process group then, and what runs in host B: its peer)."""
        p = subprocess.Popen(["nsenter", f"--net=/run/netns/{NS_A}", str(BIN / "dds_roundtrip_test")], env=env,
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
        try:
            out, _ = p.communicate(timeout=timeout_s)
            return p.returncode, out
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            out, _ = p.communicate()
            self.kill_peers()
            return None, out

    def kill_peers(self):
        """The echo peer runs in a process group of its own (idl/child_process.hpp): end what runs in host B."""
        r = subprocess.run(["ip", "netns", "pids", NS_B], stdout=subprocess.PIPE, text=True)
        for pid in r.stdout.split():
            try:
                os.kill(int(pid), signal.SIGKILL)
            except (ProcessLookupError, ValueError):
                pass

    def test_two_hosts_without_multicast_discover_through_the_server(self):
        # dds_roundtrip_test starts HIL_BIN_DIR/dds_echo_peer: here a wrapper that starts it in the other host.
        fake_bin = Path(self.tmp.name)
        peer = fake_bin / "dds_echo_peer"
        peer.write_text(f"#!/bin/sh\nexec nsenter --net=/run/netns/{NS_B} {BIN / 'dds_echo_peer'} \"$@\"\n")
        peer.chmod(0o755)
        env = dict(os.environ, HIL_BIN_DIR=str(fake_bin), HIL_DDS_PARTICIPANT_PROFILE="hil_participant_udp",
                   HIL_DDS_PROFILES=str(ROOT / "deploy" / "dds" / "profiles.xml"))
        env.pop("HIL_DDS_SECURITY_DIR", None)
        env.pop("ROS_DISCOVERY_SERVER", None)
        rc, out = self.roundtrip(env, CONTROL_S)
        self.assertNotEqual(rc, 0, "without the server the two found each other: multicast was not cut\n" + out[-2000:])
        self.assertGreater(self.dropped(NS_A), 0, "no multicast dropped in host A")
        self.assertGreater(self.dropped(NS_B), 0, "no multicast dropped in host B")

        log = open(fake_bin / "server.log", "wb")
        self.server = subprocess.Popen(["nsenter", f"--net=/run/netns/{NS_A}", "fastdds", "discovery", "-i", "0",
                                        "-l", ADDR_A, "-p", str(PORT)], stdout=log, stderr=subprocess.STDOUT)
        log.close()
        time.sleep(1.0)
        self.assertIsNone(self.server.poll(), (fake_bin / "server.log").read_text())
        rc, out = self.roundtrip(dict(env, ROS_DISCOVERY_SERVER=f"{ADDR_A}:{PORT}"), 60)
        self.assertEqual(rc, 0, out[-3000:])


if __name__ == "__main__":
    unittest.main(argv=sys.argv[:1] + sys.argv[1:])
