"""Start nao_cpg nodes as processes on a DDS domain of their own, and end them all (no ROS import).

Used by the ``nao-cpg`` command and by the graph tests. Every process gets the graph's
``ROS_DOMAIN_ID`` and takes DDS traffic on loopback and shared memory only: Fast DDS runs with
``config/fastdds_localhost.xml`` (UDPv4 bound to 127.0.0.1, SHM, discovery of 127.0.0.1 peers only),
so a graph neither hears nor disturbs other ROS 2 graphs on the machine, and no other host can
reach it, even one that names this machine as an initial peer. ``allow_network`` (the
``NAO_CPG_ALLOW_NETWORK=1`` environment variable, ``nao-cpg --allow-network``) opts out: the
processes then use the user's own DDS settings, with LOCALHOST discovery unless
``ROS_AUTOMATIC_DISCOVERY_RANGE`` says otherwise, and listen on every interface.
"""
from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml


_CLAIMED: dict[int, tuple[int, object]] = {}  # pid -> (domain id, open lock file)


def free_domain_id() -> int:
    """A domain id for this process (1..100; 0 stays the user's default), the same on every call.

    Starts from one derived from the pid and takes the first id whose lock file
    (``<tmp>/nao_cpg_ros_domain_<id>.lock``) it can flock, holding the lock until the process ends,
    so that two graphs started on this machine at the same time (two test runs, a test run and a
    demo) never share a domain by a pid coincidence. Falls back to the pid-derived id."""
    pid = os.getpid()
    if pid in _CLAIMED:
        return _CLAIMED[pid][0]
    first = 1 + pid % 100
    try:
        import fcntl
    except ImportError:  # not POSIX
        return first
    for k in range(100):
        did = 1 + (first - 1 + k) % 100
        try:
            f = open(Path(tempfile.gettempdir()) / f"nao_cpg_ros_domain_{did}.lock", "a+")
        except OSError:
            return first
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _CLAIMED.clear()  # a forked child must not reuse its parent's claim
        _CLAIMED[pid] = (did, f)
        return did
    return first


#: The opt-in to DDS traffic from other hosts: "1" (or "true", "yes") in the environment.
ALLOW_NETWORK_ENV = "NAO_CPG_ALLOW_NETWORK"
#: The profile every graph process runs with unless the network is allowed.
LOCALHOST_PROFILE = "fastdds_localhost.xml"
#: Settings that would open a loopback-only participant to other hosts again (or replace its
#: transports): removed from the environment of a loopback-only graph.
_NETWORK_SETTINGS = ("ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER", "ROS_SUPER_CLIENT", "ROS2_EASY_MODE",
                     "FASTDDS_BUILTIN_TRANSPORTS", "FASTDDS_ENVIRONMENT_FILE")
#: Every variable ros_env sets or removes: a process that joins a graph (GraphClient) takes them on.
DDS_ENV_KEYS = ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_LOCALHOST_ONLY", "RMW_IMPLEMENTATION",
                "FASTDDS_DEFAULT_PROFILES_FILE", "SKIP_DEFAULT_XML_FILE", *_NETWORK_SETTINGS)


def network_allowed(env: dict | None = None) -> bool:
    """Whether ``env`` (default: os.environ) opts in to DDS traffic from other hosts."""
    value = (os.environ if env is None else env).get(ALLOW_NETWORK_ENV, "")
    return value.strip().lower() in ("1", "true", "yes")


def localhost_profile() -> Path:
    """The loopback-only Fast DDS profile: config/ of the source tree, or share/nao_cpg/config of
    this Python's prefix or of an AMENT_PREFIX_PATH entry (an installed package)."""
    prefixes = [sys.prefix] + [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    candidates = [Path(__file__).resolve().parents[1] / "config" / LOCALHOST_PROFILE] + [
        Path(p) / "share" / "nao_cpg" / "config" / LOCALHOST_PROFILE for p in prefixes]
    for cand in candidates:
        if cand.is_file():
            return cand
    # No fallback to Fast DDS's defaults: they listen on every interface.
    raise FileNotFoundError(f"{LOCALHOST_PROFILE} not found (looked in {', '.join(map(str, candidates))}); "
                            f"reinstall nao_cpg, or set {ALLOW_NETWORK_ENV}=1 to run with your own DDS settings")


def ros_env(domain_id: int, log_dir: str | Path | None = None, base: dict | None = None,
            allow_network: bool | None = None) -> dict:
    """The environment of a graph's processes: ``base`` (default os.environ) on ``domain_id``.

    Unless ``allow_network`` (default: ``NAO_CPG_ALLOW_NETWORK`` in ``base``), Fast DDS gets the
    loopback-only profile in place of any FASTDDS_DEFAULT_PROFILES_FILE of ``base``, and the
    settings that would reach other hosts (static peers, discovery servers, easy mode) are removed.
    ROS_AUTOMATIC_DISCOVERY_RANGE is then SYSTEM_DEFAULT, which leaves discovery to the profile:
    the rmw's LOCALHOST mode adds a UDPv4 locator of its own, for which Fast DDS opens a second,
    unrestricted UDPv4 transport (sockets on 0.0.0.0 and on the LAN address, measured)."""
    env = dict(os.environ if base is None else base)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env.pop("ROS_LOCALHOST_ONLY", None)
    if network_allowed(env) if allow_network is None else allow_network:
        env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    else:
        if domain_id > 231:  # the profile's 120 discovery ports per domain pass 65535 there
            raise ValueError(f"domain id {domain_id}: a loopback-only graph needs one of 0..231")
        for key in _NETWORK_SETTINGS:
            env.pop(key, None)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        env["FASTDDS_DEFAULT_PROFILES_FILE"] = str(localhost_profile())
        env["SKIP_DEFAULT_XML_FILE"] = "1"  # Fast DDS would also load DEFAULT_FASTDDS_PROFILES.xml of the cwd
    env.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    env["PYTHONUNBUFFERED"] = "1"
    if log_dir is not None:
        env["ROS_LOG_DIR"] = str(log_dir)
    if "AMENT_PREFIX_PATH" not in env:
        env["AMENT_PREFIX_PATH"] = sys.prefix
    return env


def find_executable(name: str, search: list[Path] | None = None) -> Path:
    """The installed executable ``name``: in ``search`` dirs, beside this Python (a venv's bin),
    on PATH, or in <prefix>/lib/nao_cpg of an AMENT_PREFIX_PATH entry (a colcon install)."""
    dirs = list(search or []) + [Path(sys.executable).parent]
    for d in dirs:
        if (d / name).is_file():
            return d / name
    found = shutil.which(name)
    if found:
        return Path(found)
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        cand = Path(prefix) / "lib" / "nao_cpg" / name
        if prefix and cand.is_file():
            return cand
    raise FileNotFoundError(f"executable {name!r} not found (is nao_cpg installed?)")


def write_params(path: Path, node: str, params: dict) -> Path:
    """A ROS parameter file ``{node: {ros__parameters: params}}``."""
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}, sort_keys=False))
    return path


class NodeGraph:
    """A set of node processes on one domain; ``stop()`` (or leaving the ``with``) ends them all."""

    def __init__(self, domain_id: int | None = None, workdir: str | Path | None = None,
                 executables: list[Path] | None = None, allow_network: bool | None = None,
                 base_env: dict | None = None):
        """``allow_network`` (default: ``NAO_CPG_ALLOW_NETWORK``) and ``base_env`` (default
        os.environ): see ros_env."""
        self.domain_id = free_domain_id() if domain_id is None else domain_id
        self._tmp = None if workdir else tempfile.TemporaryDirectory(prefix="nao_cpg_graph_")
        self.workdir = Path(workdir or self._tmp.name)
        self.workdir.mkdir(parents=True, exist_ok=True)
        base = dict(os.environ if base_env is None else base_env)
        self.allow_network = network_allowed(base) if allow_network is None else allow_network
        self.env = ros_env(self.domain_id, self.workdir / "ros_log", base, self.allow_network)
        own = base.get("FASTDDS_DEFAULT_PROFILES_FILE")
        if not self.allow_network and own and own != self.env["FASTDDS_DEFAULT_PROFILES_FILE"]:
            print(f"[nao_cpg] the graph's nodes run with {self.env['FASTDDS_DEFAULT_PROFILES_FILE']} (loopback "
                  f"only), not FASTDDS_DEFAULT_PROFILES_FILE={own}; {ALLOW_NETWORK_ENV}=1 "
                  f"(nao-cpg --allow-network) runs them with yours", file=sys.stderr)
        self.executables = executables
        self.procs: list[subprocess.Popen] = []

    def start(self, executable: str, params: dict | None = None, namespace: str | None = None,
              name: str | None = None, params_file: Path | None = None, ros_args: list[str] | None = None,
              log: str | None = None) -> subprocess.Popen:
        """Start ``executable --ros-args ...``; its stdout+stderr go to ``workdir/<log>.log``."""
        exe = find_executable(executable, self.executables)
        node = name or executable
        args = [str(exe), "--ros-args"]
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        if params:
            label = f"{namespace.strip('/').replace('/', '_')}_{node}" if namespace else node
            pfile = write_params(self.workdir / f"{label}_params.yaml", "/**", params)
            args += ["--params-file", str(pfile)]
        if namespace:
            args += ["-r", f"__ns:={namespace}"]
        if name:
            args += ["-r", f"__node:={name}"]
        args += ros_args or []
        out = open(self.workdir / f"{log or node}.log", "ab")
        proc = subprocess.Popen(args, env=self.env, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
        out.close()
        self.procs.append(proc)
        return proc

    def log(self, name: str) -> str:
        path = self.workdir / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    @staticmethod
    def end(proc: subprocess.Popen, timeout: float = 10.0) -> int:
        """SIGINT, then SIGTERM, then SIGKILL: the process's exit code."""
        for sig, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
            if proc.poll() is not None:
                break
            try:
                os.killpg(proc.pid, sig)
            except ProcessLookupError:
                break
            try:
                proc.wait(wait)
            except subprocess.TimeoutExpired:
                continue
        return proc.wait()

    def stop(self) -> None:
        for proc in reversed(self.procs):
            self.end(proc)
        self.procs.clear()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()
        if self._tmp is not None:
            self._tmp.cleanup()
