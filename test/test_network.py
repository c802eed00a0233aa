"""Who can reach a graph that nao-cpg starts: this machine only (loopback and shared memory), unless
the network is allowed explicitly (NAO_CPG_ALLOW_NETWORK=1, ``nao-cpg --allow-network``).

The injection tests play another host: a network namespace of their own joined to this machine by a
veth pair, with addresses of a private test range on the two ends of the pair and nothing else (no
default route: from inside, only the pair's other end is reachable). A participant in it names this
machine's end of the pair as its initial peer, as an intruder on the LAN would name the machine's
address, and tries what the hardening issue saw done: discover the graph, reset the sim, move
HeadYaw, and have cpg_node overwrite a file of its choosing (set_parameters(model_file) + ~/learn).
With the network allowed it succeeds (which shows the intruder works); by default it finds nothing.
They need root (CAP_NET_ADMIN) and iproute2's ``ip``, and skip, saying why, without them.

Run as a script (``python test_network.py intrude ...``) this file is the intruder itself.
"""
from __future__ import annotations

import argparse
import ipaddress
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

from nao_cpg.graph import ALLOW_NETWORK_ENV, DDS_ENV_KEYS, NodeGraph, ros_env

ORIGINAL = "the user's own file: must stay as it is\n"
INTRUDER_DISCOVERY_S = 12.0  # several times what it takes when the graph is reachable (about 1-3 s here)


# ------------------------------------------------------------------ the sockets a process listens on
def _address(hex_address: str) -> tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, int]:
    host, port = hex_address.split(":")
    raw = bytes.fromhex(host)
    if len(raw) == 4:
        return ipaddress.IPv4Address(raw[::-1]), int(port, 16)
    return ipaddress.IPv6Address(b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))), int(port, 16)


def listening_sockets(pid: int) -> list[tuple[str, ipaddress.IPv4Address | ipaddress.IPv6Address, int]]:
    """(protocol, address, port) of every UDP socket and listening TCP socket of process ``pid``,
    from /proc (what ``ss -ulpn`` / ``ss -tlpn`` show, without needing ss)."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[len("socket:["):-1])
    found = []
    for proto in ("udp", "udp6", "tcp", "tcp6"):
        try:
            rows = Path(f"/proc/{pid}/net/{proto}").read_text().splitlines()[1:]
        except OSError:
            continue
        for row in rows:
            fields = row.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if inode in inodes and (proto.startswith("udp") or state == "0A"):  # 0A: TCP LISTEN
                found.append((proto, *_address(local)))
    return found


def off_loopback(pids: list[int]) -> list[str]:
    """The sockets of ``pids`` that take traffic from other hosts (bound neither to a loopback nor to
    a multicast group address), as 'pid proto address:port'."""
    return [f"{pid} {proto} {addr}:{port}" for pid in pids for proto, addr, port in listening_sockets(pid)
            if not (addr.is_loopback or addr.is_multicast)]


def network_env(**overrides: str) -> dict:
    """os.environ as a user who opts in to the network would have it, discovery kept LOCALHOST
    (so that the graph itself sends to no network; it still answers whoever finds it)."""
    env = {k: v for k, v in os.environ.items() if k not in DDS_ENV_KEYS or k == "ROS_DOMAIN_ID"}
    env.update({"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", **overrides})
    return env


def start_sim_and_cpg(graph: NodeGraph) -> list[int]:
    return [graph.start("sim_node").pid, graph.start("cpg_node").pid]


def wait_for_nodes(ros, names: tuple[str, ...] = ("sim_node", "cpg_node"), timeout: float = 30.0) -> None:
    assert ros.spin_until(lambda: set(names) <= set(ros.node.get_node_names()), timeout), \
        f"the test process did not discover {names} over loopback: {ros.node.get_node_names()}"


# ------------------------------------------------------------------ without root: the bound sockets
def test_ros_env_is_loopback_only_unless_the_network_is_allowed(tmp_path):
    user = tmp_path / "mine.xml"
    base = {"FASTDDS_DEFAULT_PROFILES_FILE": str(user), "ROS_STATIC_PEERS": "192.0.2.7",
            "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "PATH": "/usr/bin"}
    env = ros_env(5, base=base)
    assert Path(env["FASTDDS_DEFAULT_PROFILES_FILE"]).name == "fastdds_localhost.xml"
    assert Path(env["FASTDDS_DEFAULT_PROFILES_FILE"]).is_file()
    assert "ROS_STATIC_PEERS" not in env and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SYSTEM_DEFAULT"
    for opted_in in (ros_env(5, base={**base, ALLOW_NETWORK_ENV: "1"}), ros_env(5, base=base, allow_network=True)):
        assert opted_in["FASTDDS_DEFAULT_PROFILES_FILE"] == str(user)
        assert opted_in["ROS_STATIC_PEERS"] == "192.0.2.7" and opted_in["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET"
    assert ros_env(5, base={"PATH": "/usr/bin"}, allow_network=True)["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"


@pytest.mark.graph
@pytest.mark.skipif(not Path("/proc/self/net/udp").exists(), reason="reads sockets from Linux's /proc")
@pytest.mark.parametrize("allow_network", [False, True], ids=["default", "network-allowed"])
def test_graph_processes_listen_on_loopback_only_unless_allowed(tmp_path, ros, allow_network):
    with NodeGraph(domain_id=int(os.environ["ROS_DOMAIN_ID"]), workdir=tmp_path / "graph",
                   allow_network=allow_network, base_env=network_env() if allow_network else None) as graph:
        pids = start_sim_and_cpg(graph)
        wait_for_nodes(ros)
        deadline = time.monotonic() + 30.0  # on a loaded machine a transport may open its sockets later
        while not all(listening_sockets(p) for p in pids) and time.monotonic() < deadline:
            time.sleep(0.2)
        exposed = off_loopback(pids + [os.getpid()])
        if allow_network:  # the check sees sockets on every interface when there are some
            assert any(entry.startswith(tuple(f"{p} " for p in pids)) for entry in exposed), exposed
        else:
            assert not exposed, f"sockets that take traffic from other hosts: {exposed}"
            assert all(listening_sockets(p) for p in pids)


# ------------------------------------------------------------------ with root: another host, made here
@dataclass
class OtherHost:
    namespace: str
    host_ip: str  # this machine's end of the veth pair
    ns_ip: str    # the other host's address
    ip: str       # the ip command


def _ip(ip: str, *args: str, check: bool = True) -> subprocess.CompletedProcess:
    result = subprocess.run([ip, *args], capture_output=True, text=True, timeout=30)
    if check and result.returncode:
        raise RuntimeError(f"ip {' '.join(args)}: {result.stderr.strip()}")
    return result


@pytest.fixture
def test_host():
    """A network namespace joined to this machine by a veth pair: 10.213.<domain id>.1/30 here,
    .2/30 in the namespace; deleted again (namespace, and with it the pair) at teardown."""
    ip = shutil.which("ip") or next((p for p in ("/usr/sbin/ip", "/sbin/ip") if os.access(p, os.X_OK)), None)
    if not sys.platform.startswith("linux") or ip is None:
        pytest.skip("needs Linux network namespaces and iproute2's `ip` (not installed here)")
    net = ipaddress.ip_network(f"10.213.{int(os.environ['ROS_DOMAIN_ID']) % 256}.0/30")
    host_ip, ns_ip = (str(a) for a in net.hosts())
    used = [line for line in _ip(ip, "-4", "-o", "addr", "show").stdout.splitlines()
            if any(ipaddress.ip_interface(w).ip in net for w in line.split() if "/" in w and w[0].isdigit())]
    if used:
        pytest.skip(f"the test range {net} is already in use on this machine: {used}")
    tag = f"{os.getpid() % 100000}"
    namespace, veth_here, veth_there = f"nao_cpg_test_{tag}", f"ncpg{tag}h", f"ncpg{tag}n"
    made = _ip(ip, "netns", "add", namespace, check=False)
    if made.returncode:
        pytest.skip(f"cannot create a network namespace (root / CAP_NET_ADMIN needed): {made.stderr.strip()}")
    try:
        _ip(ip, "link", "add", veth_here, "type", "veth", "peer", "name", veth_there)
        _ip(ip, "link", "set", veth_there, "netns", namespace)
        _ip(ip, "addr", "add", f"{host_ip}/{net.prefixlen}", "dev", veth_here)
        _ip(ip, "link", "set", veth_here, "up")
        for args in (("addr", "add", f"{ns_ip}/{net.prefixlen}", "dev", veth_there), ("link", "set", veth_there, "up"),
                     ("link", "set", "lo", "up")):
            _ip(ip, "-n", namespace, *args)
        yield OtherHost(namespace, host_ip, ns_ip, ip)
    finally:
        _ip(ip, "netns", "del", namespace, check=False)
        _ip(ip, "link", "del", veth_here, check=False)  # gone with the namespace, unless moving it failed


INTRUDER_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com">
  <profiles>
    <transport_descriptors>
      <transport_descriptor>
        <transport_id>veth</transport_id>
        <type>UDPv4</type>
        <maxInitialPeersRange>20</maxInitialPeersRange>
      </transport_descriptor>
    </transport_descriptors>
    <participant profile_name="intruder" is_default_profile="true">
      <rtps>
        <userTransports><transport_id>veth</transport_id></userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>
        <builtin>
          <metatrafficUnicastLocatorList>
            <locator><udpv4><address>{ns_ip}</address></udpv4></locator>
          </metatrafficUnicastLocatorList>
          <initialPeersList>
            <locator><udpv4><address>{host_ip}</address></udpv4></locator>
          </initialPeersList>
        </builtin>
      </rtps>
    </participant>
  </profiles>
</dds>
"""


def run_intruder(host: OtherHost, workdir: Path, target: Path) -> dict:
    """The intruder (this file as a script) in the namespace: UDP only (another host shares no
    memory with this one), no multicast, its initial peer this machine's end of the pair (the
    namespace has no other route, so nothing it sends can go further): what it saw and did."""
    workdir.mkdir(parents=True, exist_ok=True)
    profile = workdir / "intruder.xml"
    profile.write_text(INTRUDER_PROFILE.format(ns_ip=host.ns_ip, host_ip=host.host_ip))
    report = workdir / "intruder.json"
    env = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": os.environ.get("HOME", "/root"),
           "ROS_DOMAIN_ID": os.environ["ROS_DOMAIN_ID"], "ROS_AUTOMATIC_DISCOVERY_RANGE": "SYSTEM_DEFAULT",
           "RMW_IMPLEMENTATION": "rmw_fastrtps_cpp", "FASTDDS_DEFAULT_PROFILES_FILE": str(profile),
           "SKIP_DEFAULT_XML_FILE": "1", "ROS_LOG_DIR": str(workdir / "ros_log"), "AMENT_PREFIX_PATH": sys.prefix,
           "PYTHONUNBUFFERED": "1"}
    cmd = [host.ip, "netns", "exec", host.namespace, sys.executable, __file__, "intrude", "--report", str(report),
           "--target", str(target), "--seconds", str(INTRUDER_DISCOVERY_S)]
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=INTRUDER_DISCOVERY_S + 240)
    assert done.returncode == 0 and report.exists(), f"the intruder failed ({done.returncode}):\n{done.stderr[-3000:]}"
    return json.loads(report.read_text())


@pytest.mark.graph
def test_intruder_on_another_host_reaches_a_graph_that_allows_the_network(test_host, tmp_path):
    """The control: the opt-in graph is what every graph was before (LOCALHOST discovery, sockets on
    every interface), and the intruder finds it, resets the sim, moves HeadYaw, overwrites a file."""
    target = tmp_path / "precious.yaml"
    target.write_text(ORIGINAL)
    with NodeGraph(domain_id=int(os.environ["ROS_DOMAIN_ID"]), workdir=tmp_path / "graph", allow_network=True,
                   base_env=network_env()) as graph:
        start_sim_and_cpg(graph)
        seen = run_intruder(test_host, tmp_path / "intruder", target)
    print(json.dumps(seen, indent=1))
    assert {"sim_node", "cpg_node"} <= set(seen["nodes"]), seen["nodes"]
    assert "/joint_states" in seen["topics"] and "/reset_simulation" in seen["services"]
    reset = seen["reset_simulation"]
    assert reset == {"answered": True, "success": True, "message": reset["message"]}
    assert seen["head_yaw"] is not None and seen["head_yaw"] > 0.5, seen["head_yaw"]
    assert seen["set_parameters"]["answered"] and seen["learn"]["answered"], seen
    if seen["set_parameters"]["success"] and seen["learn"]["success"]:
        assert target.read_text() != ORIGINAL, "cpg_node said it saved the model, but the file is unchanged"


@pytest.mark.graph
def test_intruder_on_another_host_finds_nothing_of_a_default_graph(test_host, tmp_path, graph, ros):
    target = tmp_path / "precious.yaml"
    target.write_text(ORIGINAL)
    start_sim_and_cpg(graph)
    wait_for_nodes(ros)  # the graph is up and answers on this machine ...
    seen = run_intruder(test_host, tmp_path / "intruder", target)
    print(json.dumps(seen, indent=1))
    # ... and the other host saw none of it, nor got any answer
    assert not {"sim_node", "cpg_node"} & set(seen["nodes"]), seen["nodes"]
    assert not [t for t in seen["topics"] if t not in ("/parameter_events", "/rosout")], seen["topics"]
    assert not [s for s in seen["services"] if not s.startswith("/intruder/")], seen["services"]
    for call in ("reset_simulation", "set_parameters", "learn"):
        assert not seen[call]["answered"], (call, seen[call])
    assert seen["head_yaw"] is None
    assert target.read_text() == ORIGINAL
    wait_for_nodes(ros)  # still there for the user


# ------------------------------------------------------------------ the intruder (run as a script)
def intrude(report: Path, target: str, seconds: float) -> None:
    import rclpy
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from sensor_msgs.msg import JointState
    from std_srvs.srv import Trigger
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

    rclpy.init()
    node = rclpy.create_node("intruder")

    def spin_until(condition, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if condition():
                return True
            rclpy.spin_once(node, timeout_sec=0.05)
        return condition()

    def call(srv_type, name: str, request, timeout: float) -> dict:
        client = node.create_client(srv_type, name)
        if not client.wait_for_service(timeout_sec=3.0):
            return {"answered": False}
        future = client.call_async(request)
        if not spin_until(future.done, timeout) or future.result() is None:
            return {"answered": False}
        return {"answered": True, **result_of(future.result())}

    def result_of(response) -> dict:
        if hasattr(response, "results"):
            return {"success": response.results[0].successful, "message": response.results[0].reason}
        return {"success": response.success, "message": response.message}

    t0 = time.monotonic()
    def graph_seen() -> bool:
        services = {n for n, _ in node.get_service_names_and_types()}
        nodes = set(node.get_node_names())
        return {"/reset_simulation", "/cpg_node/learn"} <= services and {"sim_node", "cpg_node"} <= nodes
    found = spin_until(graph_seen, seconds)
    seen = {"discovered_after_s": round(time.monotonic() - t0, 2) if found else None,
            "nodes": sorted(node.get_node_names()),
            "topics": sorted(n for n, _ in node.get_topic_names_and_types()),
            "services": sorted(n for n, _ in node.get_service_names_and_types())}
    seen["reset_simulation"] = call(Trigger, "/reset_simulation", Trigger.Request(), 10.0)

    head_yaw: list[float] = []

    def on_state(msg) -> None:
        if "HeadYaw" in msg.name:
            head_yaw.append(msg.position[list(msg.name).index("HeadYaw")])
    node.create_subscription(JointState, "/joint_states", on_state, 10)
    pub = node.create_publisher(JointTrajectory, "/joint_trajectory", 10)
    seen["head_yaw"] = None
    if spin_until(lambda: pub.get_subscription_count() > 0 and head_yaw, 5.0):
        cmd = JointTrajectory(joint_names=["HeadYaw"])
        cmd.points = [JointTrajectoryPoint(positions=[1.0])]
        cmd.points[0].time_from_start.nanosec = 300_000_000
        pub.publish(cmd)
        spin_until(lambda: head_yaw[-1] > 0.9, 5.0)
        seen["head_yaw"] = round(head_yaw[-1], 3)

    value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=target)
    seen["set_parameters"] = call(SetParameters, "/cpg_node/set_parameters",
                                  SetParameters.Request(parameters=[Parameter(name="model_file", value=value)]), 10.0)
    seen["learn"] = call(Trigger, "/cpg_node/learn", Trigger.Request(), 180.0)
    report.write_text(json.dumps(seen))
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description="the intruder of test_network.py")
    ap.add_argument("what", choices=["intrude"])
    ap.add_argument("--report", type=Path, required=True)
    ap.add_argument("--target", required=True)
    ap.add_argument("--seconds", type=float, required=True)
    a = ap.parse_args()
    intrude(a.report, a.target, a.seconds)
