"""The network of a run with [host.*] tables: network namespaces, the launcher's bridge, veth pairs, the taps
of guest hosts, and where the CAN interfaces go (docs/launcher.md). Everything is made inside namespaces the
launcher creates (no address is set outside them) and removed again at the end of the run.
"""
from __future__ import annotations

import ipaddress
import os
import shlex
import subprocess
import time
from pathlib import Path

from .scenario import Scenario, guest_interfaces


def in_netns(ns: str | None) -> list[str]:
    """Command prefix that runs a command in network namespace ns (none: []). nsenter enters only the network
    namespace; `ip netns exec` also makes a mount namespace (mount --make-rslave /), which fails where / is no
    mount point (a chroot, such as a clean-machine check)."""
    return ["nsenter", f"--net=/run/netns/{ns}"] if ns else []


def _ip(*args, netns: str | None = None):
    argv = in_netns(netns) + list(args)
    r = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"network set-up: '{shlex.join(argv)}' failed: {r.stdout.strip()}")


def bridge_address(sc: Scenario) -> str:
    """The launcher's end of the [host.*] network: the highest host address of their network not taken."""
    addrs = [ipaddress.IPv4Interface(h["address"]) for h in sc.hosts.values()]
    taken = {a.ip for a in addrs}
    net = addrs[0].network
    ip = next(a for a in reversed(list(net.hosts())) if a not in taken)
    return f"{ip}/{net.prefixlen}"


TAP_TXQUEUELEN = 10000  # a guest host's tap device: packets queued towards the guest
CARRIER_TIMEOUT_S = 5.0  # the bridge has its carrier this soon after set-up, or the set-up fails


def _bridge_has_carrier(lan: str, br: str) -> bool:
    r = subprocess.run(in_netns(lan) + ["ip", "-o", "link", "show", "dev", br], stdout=subprocess.PIPE,
                       stderr=subprocess.STDOUT, text=True)
    flags = r.stdout.split("<", 1)[1].split(">", 1)[0].split(",") if "<" in r.stdout else []
    return r.returncode == 0 and "LOWER_UP" in flags and "NO-CARRIER" not in flags


def wait_for_carrier(lan: str, br: str, timeout_s: float | None = None):
    """Returns once the bridge br (in namespace lan) has its carrier (running, as Fast DDS lists interfaces);
    RuntimeError after timeout_s (default CARRIER_TIMEOUT_S)."""
    timeout_s = CARRIER_TIMEOUT_S if timeout_s is None else timeout_s
    deadline = time.monotonic() + timeout_s
    while not _bridge_has_carrier(lan, br):
        if time.monotonic() > deadline:
            raise RuntimeError(f"network set-up: the bridge {br} has no carrier after {timeout_s:g} s")
        time.sleep(0.05)


def setup_hosts(sc: Scenario, prefix: str) -> dict[str, str]:
    """The scenario's network, all inside network namespaces the launcher creates (no address is set outside
    them): the launcher's own namespace PREFIX-lan holds a bridge with an address in the [host.*] network, and
    this host's processes (local ones and the recorder) run there. Each [host.NAME] of kind "netns" becomes a
    namespace of its own joined to the bridge by a veth pair; each of kind "uml" gets a tap device on the
    bridge, which its user-mode guest takes as vec0 (guest_host.py). UDP between all of them, multicast
    discovery included. A veth pair of the bridge's own (PREFIXka on the bridge, PREFIXkb) gives the bridge its
    carrier before any guest has booted; setup_hosts returns once the bridge has it (the recorder's DDS
    participant is made next). CAN interfaces of netns hosts move into their namespace; the scenario's other CAN
    interfaces on this host move into the launcher's. Returns the namespace of each host ("local": the
    launcher's; "tap:NAME": the tap of a guest host; "can:IFACE": where IFACE is); on an error what was made is
    removed again and RuntimeError says what failed."""
    netns: dict[str, str] = {}
    lan, br = f"{prefix}-lan", f"{prefix}br"
    try:
        _ip("ip", "netns", "add", lan)
        netns["local"] = lan
        _ip("ip", "link", "set", "lo", "up", netns=lan)
        _ip("ip", "link", "add", br, "type", "bridge", netns=lan)
        _ip("ip", "link", "set", br, "type", "bridge", "forward_delay", "0", "mcast_snooping", "0", netns=lan)
        _ip("ip", "addr", "add", bridge_address(sc), "dev", br, netns=lan)
        _ip("ip", "link", "set", br, "up", "multicast", "on", netns=lan)
        _ip("ip", "route", "add", "224.0.0.0/4", "dev", br, netns=lan)
        # The bridge's carrier from the start: a veth pair of its own, one end a port of the bridge. A bridge
        # whose ports are only taps has no carrier until a guest takes its tap, and a DDS participant made
        # then (the recorder starts before the guests boot) sees no interface but lo: Fast DDS lists only
        # running interfaces, once, when the participant is made. It then announced 127.0.0.1 alone and no
        # guest's writer ever reached it (tower-24-can.toml recorded nothing of its four guests; with one guest
        # the recorder usually won the race against the bridge's carrier going down, docs/launcher.md).
        keep_a, keep_b = f"{prefix}ka", f"{prefix}kb"
        _ip("ip", "link", "add", keep_a, "type", "veth", "peer", "name", keep_b, netns=lan)
        _ip("ip", "link", "set", keep_a, "master", br, netns=lan)
        _ip("ip", "link", "set", keep_b, "up", netns=lan)
        _ip("ip", "link", "set", keep_a, "up", netns=lan)
        for i, (h, spec) in enumerate(sc.hosts.items()):
            if spec.get("kind", "netns") == "uml":
                tap = f"{prefix}t{i}"
                _ip("ip", "tuntap", "add", "dev", tap, "mode", "tap", netns=lan)
                _ip("ip", "link", "set", tap, "master", br, netns=lan)
                # Room for 10 000 packets towards the guest (the default is 1000): a guest that is slow to read
                # its link for a moment then loses nothing (docs/architecture.md, "QoS").
                _ip("ip", "link", "set", tap, "txqueuelen", str(TAP_TXQUEUELEN), netns=lan)
                _ip("ip", "link", "set", tap, "up", netns=lan)
                netns["tap:" + h] = tap
                continue
            ns = f"{prefix}-{h}"
            a, b = f"{prefix}v{i}a", f"{prefix}v{i}b"
            _ip("ip", "netns", "add", ns)
            netns[h] = ns
            _ip("ip", "link", "add", a, "type", "veth", "peer", "name", b, netns=lan)
            _ip("ip", "link", "set", b, "netns", ns, netns=lan)
            _ip("ip", "link", "set", a, "master", br, netns=lan)
            _ip("ip", "link", "set", a, "up", netns=lan)
            _ip("ip", "addr", "add", spec["address"], "dev", b, netns=ns)
            _ip("ip", "link", "set", b, "up", "multicast", "on", netns=ns)
            _ip("ip", "link", "set", "lo", "up", netns=ns)
            _ip("ip", "route", "add", "224.0.0.0/4", "dev", b, netns=ns)
            for can in spec.get("can_interfaces", []):  # the rig's buses go with it
                _ip("ip", "link", "set", can, "netns", ns)
                netns.setdefault("can:" + can, ns)
                _ip("ip", "link", "set", can, "up", netns=ns)
        for can in sc.can_interfaces:  # the rest of this host's buses go with its processes
            if "can:" + can not in netns and can not in guest_interfaces(sc) and Path(f"/sys/class/net/{can}").exists():
                _ip("ip", "link", "set", can, "netns", lan)
                netns["can:" + can] = lan
                _ip("ip", "link", "set", can, "up", netns=lan)
        wait_for_carrier(lan, br)
    except (RuntimeError, OSError) as e:
        teardown_hosts(netns)
        raise RuntimeError(f"[host.*] namespaces: {e}")
    except KeyboardInterrupt:  # a stop signal while setting up: nothing half-made stays behind
        teardown_hosts(netns)
        raise
    return netns


def host_device(netns: str) -> str:
    """The veth end inside a namespace made by setup_hosts (the namespace's only interface besides lo)."""
    r = subprocess.run(in_netns(netns) + ["ip", "-o", "link", "show"], stdout=subprocess.PIPE, text=True)
    for line in r.stdout.splitlines():
        name = line.split(":")[1].strip().split("@")[0]
        if name != "lo":
            return name
    raise RuntimeError(f"namespace {netns} has no veth")


def teardown_hosts(netns: dict[str, str]):
    for h, ns in netns.items():  # CAN interfaces back to this host's namespace first (a netns takes vcan with it)
        if h.startswith("can:"):
            can = h[4:]
            subprocess.run(in_netns(ns) + ["ip", "link", "set", can, "netns", str(os.getpid())],
                           check=False, stderr=subprocess.DEVNULL)
            subprocess.run(["ip", "link", "set", can, "up"], check=False, stderr=subprocess.DEVNULL)
    for h, ns in netns.items():  # deleting a namespace deletes what it holds: veth pairs, taps, the bridge
        if not h.startswith(("can:", "tap:")):
            subprocess.run(["ip", "netns", "delete", ns], check=False, stderr=subprocess.DEVNULL)


