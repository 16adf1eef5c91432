"""Fixtures for the rclpy suite: navfield's nodes against a real ROS 2 peer (rclpy, Fast DDS).

Every test gets its own ROS_DOMAIN_ID in 170..229 (locked with a file in /tmp so that two runs
of the suite on one machine do not share a domain), discovery stays on loopback
(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST for this process and every child), each rclpy peer has
its own rclpy Context, and every process a test starts is stopped in teardown (SIGINT, then
SIGKILL), also when the test fails. A failing test prints the tail of each node's log.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional

import pytest
import yaml

# Before anything can start a DDS participant in this process: loopback discovery only.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
for _var in ("ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS", "FASTRTPS_DEFAULT_PROFILES_FILE",
             "FASTDDS_DEFAULT_PROFILES_FILE", "RMW_IMPLEMENTATION"):
    os.environ.pop(_var, None)

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rclpy.signals import SignalHandlerOptions  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
BIN = REPO / "target" / "release" / "navfield"
WORLDS = REPO / "config" / "worlds"
CASE1 = WORLDS / "case1.yaml"
CASE2 = WORLDS / "case2.yaml"
VENV_BIN = Path(sys.executable).parent

DOMAIN_FIRST, DOMAIN_LAST = 170, 229
DEFAULT_TEST_TIMEOUT = 150.0


# ----------------------------------------------------------------------------- QoS profiles

def qos_latched() -> QoSProfile:
    """Reliable, transient local, keep last 1 (what ~/state, ~/markers, ~/collision offer)."""
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


def qos_reliable(depth: int = 100) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def qos_best_effort(depth: int = 10) -> QoSProfile:
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.VOLATILE)


# ------------------------------------------------------------------------------ small maths

def wrap(a: float) -> float:
    """Angle into (-pi, pi]."""
    a = math.fmod(a + math.pi, 2.0 * math.pi)
    if a <= 0.0:
        a += 2.0 * math.pi
    return a - math.pi


def yaw_of(q) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), q.w * q.w + q.x * q.x - q.y * q.y - q.z * q.z)


def set_yaw(q, yaw: float) -> None:
    q.x = 0.0
    q.y = 0.0
    q.z = math.sin(0.5 * yaw)
    q.w = math.cos(0.5 * yaw)


def stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def pose_of_odom(msg) -> tuple[float, float, float]:
    p = msg.pose.pose
    return (p.position.x, p.position.y, yaw_of(p.orientation))


def odometry(x: float, y: float, yaw: float, frame: str = "odom", child: str = "base_link"):
    from nav_msgs.msg import Odometry

    m = Odometry()
    m.header.frame_id = frame
    m.child_frame_id = child
    m.pose.pose.position.x = float(x)
    m.pose.pose.position.y = float(y)
    set_yaw(m.pose.pose.orientation, yaw)
    return m


def pose_stamped(x: float, y: float, yaw: float, frame: str = "odom"):
    from geometry_msgs.msg import PoseStamped

    m = PoseStamped()
    m.header.frame_id = frame
    m.pose.position.x = float(x)
    m.pose.position.y = float(y)
    set_yaw(m.pose.orientation, yaw)
    return m


def twist(v: float, w: float):
    from geometry_msgs.msg import Twist

    t = Twist()
    t.linear.x = float(v)
    t.angular.z = float(w)
    return t


# ------------------------------------------------------------------------------- binaries

@pytest.fixture(scope="session")
def navfield_bin() -> Path:
    if not (BIN.is_file() and os.access(BIN, os.X_OK)):
        pytest.fail(f"{BIN} is missing: run cargo build --release (in {REPO})", pytrace=False)
    return BIN


def run_navfield(args: list[str], env: Optional[dict] = None, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Runs an offline navfield command (no DDS) and returns the completed process."""
    return subprocess.run([str(BIN), *args], cwd=REPO, env=env if env is not None else os.environ.copy(),
                          capture_output=True, text=True, timeout=timeout)


def navfield_control(world: Path, goal: tuple, pose: tuple, params: Optional[Path] = None,
                     rate: float = 50.0) -> dict:
    """`navfield control --rate`: the first command of a new goal at the node's control rate,
    as JSON (u1, u2, v)."""
    args = ["control", "--world", str(world), f"--goal={goal[0]!r},{goal[1]!r},{goal[2]!r}",
            f"--pose={pose[0]!r},{pose[1]!r},{pose[2]!r}", f"--rate={rate!r}"]
    if params is not None:
        args += ["--params", str(params)]
    r = run_navfield(args)
    assert r.returncode == 0, f"navfield {' '.join(args)} failed ({r.returncode}): {r.stderr.strip()}"
    return json.loads(r.stdout.strip().splitlines()[-1])


# ------------------------------------------------------------------------ ROS domain per test

_used_domains: set[int] = set()
_domain_locks: dict[int, object] = {}


def _lock_domain() -> int:
    """The next domain id of 170..229 not used yet in this session and not locked by another run."""
    candidates = [d for d in range(DOMAIN_FIRST, DOMAIN_LAST + 1) if d not in _used_domains]
    # After 60 tests, reuse (still locked against other runs).
    candidates += [d for d in range(DOMAIN_FIRST, DOMAIN_LAST + 1) if d in _used_domains]
    for d in candidates:
        f = open(f"/tmp/navfield-rostest-domain-{d}.lock", "w")
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.close()
            continue
        _used_domains.add(d)
        _domain_locks[d] = f
        return d
    pytest.fail(f"no free ROS_DOMAIN_ID in {DOMAIN_FIRST}..{DOMAIN_LAST} (other test runs hold them all)")


def _unlock_domain(d: int) -> None:
    f = _domain_locks.pop(d, None)
    if f is not None:
        fcntl.flock(f, fcntl.LOCK_UN)
        f.close()


@pytest.fixture
def domain_id():
    """A ROS_DOMAIN_ID unique to this test, set in os.environ (before any rclpy.init)."""
    d = _lock_domain()
    old = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(d)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    try:
        yield d
    finally:
        if old is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = old
        _unlock_domain(d)


@pytest.fixture
def ros_env(domain_id) -> dict:
    """The environment for every process of this test: its domain, loopback discovery, the venv first on PATH."""
    env = os.environ.copy()
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    env.setdefault("RUST_BACKTRACE", "1")
    return env


# ------------------------------------------------------------------------------ processes

@dataclass
class NodeProcess:
    name: str
    args: list[str]
    log: Path
    popen: subprocess.Popen
    ros_node: str = ""       # "navigator" / "sim_robot" ("" for other commands)
    namespace: str = ""      # "" or "robot1"
    started: float = field(default_factory=time.monotonic)

    def alive(self) -> bool:
        return self.popen.poll() is None

    def tail(self, lines: int = 40) -> str:
        try:
            text = self.log.read_text(errors="replace").splitlines()
        except OSError as e:
            return f"(no log: {e})"
        return "\n".join(text[-lines:])

    def log_text(self) -> str:
        try:
            return self.log.read_text(errors="replace")
        except OSError:
            return ""

    def signal(self, sig: int) -> None:
        if self.alive():
            self.popen.send_signal(sig)

    def stop(self, timeout: float = 6.0) -> Optional[int]:
        """SIGINT, then SIGKILL after `timeout`; returns the exit status."""
        if self.alive():
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(timeout=10)
        return self.popen.returncode

    def kill(self) -> None:
        """SIGKILL: the process dies without any last message."""
        if self.alive():
            self.popen.kill()
            self.popen.wait(timeout=10)


class Launcher:
    """Starts navfield nodes for one test and stops every one of them at teardown."""

    def __init__(self, env: dict, tmp: Path):
        self.env = env
        self.tmp = tmp
        self.procs: list[NodeProcess] = []
        self._n = 0

    def params_file(self, name: str, params: dict, sections: Optional[dict] = None) -> Path:
        """A ROS 2 parameter file: `/**: ros__parameters: params` (plus named sections)."""
        doc = {"/**": {"ros__parameters": params}}
        for k, v in (sections or {}).items():
            doc[k] = {"ros__parameters": v}
        p = self.tmp / f"{name}.yaml"
        p.write_text(yaml.safe_dump(doc, default_flow_style=None, sort_keys=False))
        return p

    def start(self, subcommand: str, *args: str, name: Optional[str] = None,
              params: Optional[dict] = None) -> NodeProcess:
        self._n += 1
        name = name or f"{subcommand}{self._n}"
        cmd = [str(BIN), subcommand]
        if params is not None:
            cmd += ["--params-file", str(self.params_file(f"{name}_params", params))]
        cmd += list(args)
        log = self.tmp / f"{name}.log"
        f = open(log, "w")
        popen = subprocess.Popen(cmd, cwd=REPO, env=self.env, stdout=f, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, start_new_session=True)
        f.close()
        ns = ""
        for i, a in enumerate(args):
            if a == "--namespace" and i + 1 < len(args):
                ns = args[i + 1].strip("/")
            elif a.startswith("--namespace="):
                ns = a.split("=", 1)[1].strip("/")
        ros_node = {"navigator": "navigator", "sim-robot": "sim_robot"}.get(subcommand, "")
        p = NodeProcess(name, cmd, log, popen, ros_node, ns)
        self.procs.append(p)
        return p

    def running_nodes(self) -> list[NodeProcess]:
        return [p for p in self.procs if p.ros_node and p.alive()]

    def sim_robot(self, world: Optional[Path] = None, *extra: str, name: str = "sim_robot", **params) -> NodeProcess:
        args = (["--world", str(world)] if world is not None else []) + list(extra)
        return self.start("sim-robot", *args, name=name, params=params)

    def navigator(self, world: Path, *extra: str, name: str = "navigator", **params) -> NodeProcess:
        return self.start("navigator", "--world", str(world), *extra, name=name, params=params)

    def stop_all(self) -> None:
        for p in reversed(self.procs):
            try:
                p.stop()
            except Exception:  # noqa: BLE001 - teardown must reach every process
                p.kill()

    def report(self) -> str:
        return "\n".join(f"----- {p.name} ({' '.join(p.args[1:])}), exit {p.popen.returncode} -----\n{p.tail()}"
                         for p in self.procs)


@pytest.hookimpl(hookwrapper=True, tryfirst=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    rep = outcome.get_result()
    setattr(item, f"rep_{rep.when}", rep)


@pytest.fixture
def nodes(request, ros_env, navfield_bin, tmp_path):
    launcher = Launcher(ros_env, tmp_path)
    try:
        yield launcher
    finally:
        launcher.stop_all()
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed and launcher.procs:
            print(f"\n===== node logs (ROS_DOMAIN_ID={ros_env['ROS_DOMAIN_ID']}) =====")
            print(launcher.report())


# ---------------------------------------------------------------------------- the rclpy peer

# Endpoints of each navfield node (README, "ROS 2 interface"), relative to its namespace unless
# absolute: what the peer must know before a test starts.
NODE_ENDPOINTS = {
    "navigator": [("pub", "navigator/state"), ("pub", "navigator/markers"), ("pub", "navigator/potential"),
                  ("pub", "navigator/plan"), ("pub", "cmd_vel"), ("sub", "odom"), ("sub", "goal_pose"),
                  ("pub", "/rosout")],
    "sim_robot": [("pub", "odom"), ("pub", "sim_robot/collision"), ("sub", "cmd_vel"), ("sub", "initialpose"),
                  ("pub", "tf"), ("pub", "/rosout")],
}


class Recorder:
    """Keeps every message of a subscription with its arrival time (time.monotonic())."""

    def __init__(self):
        self.items: list[tuple[float, object]] = []

    def __call__(self, msg):
        self.items.append((time.monotonic(), msg))

    def __len__(self):
        return len(self.items)

    @property
    def msgs(self) -> list:
        return [m for _, m in self.items]

    @property
    def last(self):
        return self.items[-1][1] if self.items else None

    def since(self, index: int) -> list:
        return [m for _, m in self.items[index:]]


class Peer:
    """An rclpy node on its own Context, spun by hand from the test."""

    def __init__(self, domain: int, name: str = "navfield_test_peer"):
        self.domain = domain
        self.name = name
        self._open()

    def _open(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=self.domain, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(self.name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._timers = []
        self._clients: dict = {}

    # Spinning
    def spin_once(self, timeout: float = 0.01) -> None:
        self.executor.spin_once(timeout_sec=timeout)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def spin_until(self, predicate: Callable[[], bool], timeout: float) -> bool:
        """Spins until `predicate()` holds (True) or `timeout` s pass (False)."""
        end = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            if time.monotonic() >= end:
                return bool(predicate())
            self.executor.spin_once(timeout_sec=min(0.01, max(0.0, end - time.monotonic())))

    def wait_for(self, predicate: Callable[[], bool], timeout: float, what: str | Callable[[], str]) -> None:
        """spin_until, failing the test with `what` (a string or a function giving one)."""
        if not self.spin_until(predicate, timeout):
            msg = what() if callable(what) else what
            pytest.fail(f"after {timeout:.1f} s: {msg}", pytrace=False)

    # Endpoints
    def record(self, msg_type, topic: str, qos: QoSProfile) -> Recorder:
        r = Recorder()
        self.node.create_subscription(msg_type, topic, r, qos)
        return r

    def publisher(self, msg_type, topic: str, qos: QoSProfile):
        return self.node.create_publisher(msg_type, topic, qos)

    def every(self, period: float, fn: Callable[[], None]):
        t = self.node.create_timer(period, fn)
        self._timers.append(t)
        return t

    def wait_for_subscribers(self, pub, count: int = 1, timeout: float = 20.0, what: str = "") -> None:
        self.wait_for(lambda: pub.get_subscription_count() >= count, timeout,
                      f"no subscriber matched {pub.topic_name} {what}")

    def call(self, srv_type, name: str, request, timeout: float = 20.0):
        """Calls a service, waiting for it first; returns the response."""
        key = (srv_type, name)
        client = self._clients.get(key)
        if client is None:
            client = self._clients[key] = self.node.create_client(srv_type, name)
        self.wait_for(lambda: client.service_is_ready(), timeout, f"service {name} not available")
        fut = client.call_async(request)
        self.wait_for(fut.done, timeout, f"no response from {name}")
        return fut.result()

    def wait_future(self, fut, timeout: float, what: str):
        self.wait_for(fut.done, timeout, what)
        exc = fut.exception()
        if exc is not None:
            raise exc
        return fut.result()

    def graph(self, *topics: str) -> str:
        """What this peer knows of the ROS graph, for failure messages."""
        parts = [f"nodes {sorted(self.node.get_node_names_and_namespaces())}"]
        for t in topics:
            pubs = [(e.node_name, e.node_namespace, e.topic_type) for e in self.node.get_publishers_info_by_topic(t)]
            subs = [(e.node_name, e.node_namespace, e.topic_type) for e in self.node.get_subscriptions_info_by_topic(t)]
            parts.append(f"{t}: publishers {pubs}, subscriptions {subs}")
        return "; ".join(parts)

    def missing_endpoints(self, procs: list["NodeProcess"]) -> list[str]:
        """The endpoints of the given navfield nodes that this peer's DDS participant does not know."""
        out = []
        for p in procs:
            for kind, name in NODE_ENDPOINTS[p.ros_node]:
                t = name if name.startswith("/") else topic(p.namespace, name)
                f = self.node.get_publishers_info_by_topic if kind == "pub" else self.node.get_subscriptions_info_by_topic
                want_ns = "/" + p.namespace if p.namespace else "/"
                if not any(e.node_name == p.ros_node and e.node_namespace == want_ns for e in f(t)):
                    out.append(f"{want_ns.rstrip('/')}/{p.ros_node} {kind} {t}")
        return out

    def discover(self, procs: list["NodeProcess"], timeout: float = 10.0) -> None:
        """Waits until this peer knows every endpoint of the navfield nodes `procs` (the time
        a node takes to start on a loaded machine, then well under a second: test_discovery.py
        measures it); call it before the test makes its own endpoints. One participant, no
        retries: a peer that cannot learn the nodes is a failure."""
        if self.spin_until(lambda: not self.missing_endpoints(procs), timeout):
            return
        dead = [p.name for p in procs if not p.alive()]
        if dead:
            pytest.fail(f"node process(es) exited: {dead}", pytrace=False)
        pytest.fail(f"after {timeout:.0f} s the rclpy peer still lacks {self.missing_endpoints(procs)}; "
                    f"{self.graph()}", pytrace=False)

    def close(self) -> None:
        try:
            for t in self._timers:
                t.cancel()
            self.executor.remove_node(self.node)
            self.node.destroy_node()
            self.executor.shutdown(timeout_sec=1.0)
        finally:
            if self.context.ok():
                rclpy.shutdown(context=self.context)


@pytest.fixture
def peer(domain_id, nodes):
    """The rclpy peer of this test; `nodes` comes first so that the peer is closed before the nodes stop."""
    p = Peer(domain_id)
    try:
        yield p
    finally:
        p.close()


# ----------------------------------------------------------- a time limit for every test

class TimeLimitExceeded(Exception):
    pass


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_call(item):
    """Fails a test whose body runs longer than its limit (default 150 s;
    `@pytest.mark.time_limit(S)`). Only the body: teardown always gets to stop the nodes."""
    m = item.get_closest_marker("time_limit")
    limit = float(m.args[0]) if m else DEFAULT_TEST_TIMEOUT

    def on_alarm(signum, frame):
        raise TimeLimitExceeded(f"test exceeded its time limit of {limit:.0f} s")

    old = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def pytest_configure(config):
    config.addinivalue_line("markers", "time_limit(seconds): a wall-clock limit for one test")


# ------------------------------------------------------------------------- shared waiting

def latest_state(rec: Recorder) -> Optional[str]:
    m = rec.last
    return None if m is None else m.data


def states(rec: Recorder) -> list[str]:
    return [m.data for m in rec.msgs]


def topic(ns: str, name: str) -> str:
    """`name` under the namespace `ns` ("" or "robot1")."""
    ns = ns.strip("/")
    return f"/{ns}/{name}" if ns else f"/{name}"


class Robot:
    """What the peer sees of one robot (navigator and/or sim) in namespace `ns`."""

    def __init__(self, peer: Peer, ns: str = "", odom: bool = True, cmd: bool = False,
                 navigator: bool = True, sim: bool = True):
        from geometry_msgs.msg import PoseStamped, Twist
        from nav_msgs.msg import Odometry
        from std_msgs.msg import Bool, String

        self.peer = peer
        self.ns = ns
        self.state = peer.record(String, topic(ns, "navigator/state"), qos_latched()) if navigator else None
        self.collision = peer.record(Bool, topic(ns, "sim_robot/collision"), qos_latched()) if sim else None
        self.odom = peer.record(Odometry, topic(ns, "odom"), qos_reliable(2000)) if odom else None
        self.cmd = peer.record(Twist, topic(ns, "cmd_vel"), qos_reliable(2000)) if cmd else None
        self.goal_pub = peer.publisher(PoseStamped, topic(ns, "goal_pose"), qos_reliable(5)) if navigator else None

    def state_now(self) -> Optional[str]:
        return latest_state(self.state)

    def states(self) -> list[str]:
        return states(self.state)

    def pose(self) -> Optional[tuple[float, float, float]]:
        return None if self.odom.last is None else pose_of_odom(self.odom.last)

    def wait_ready(self, timeout: float = 30.0) -> None:
        """The latched state (and collision) arrived, odometry flows, the goal subscription matched."""
        p = self.peer
        if self.state is not None:
            name = topic(self.ns, "navigator/state")
            p.wait_for(lambda: self.state.last is not None, timeout,
                       lambda: f"no {name} (is the navigator up on this domain?); {p.graph(name)}")
            p.wait_for_subscribers(self.goal_pub, timeout=timeout)
        if self.collision is not None:
            p.wait_for(lambda: self.collision.last is not None, timeout,
                       f"no {topic(self.ns, 'sim_robot/collision')}")
        if self.odom is not None and self.collision is not None:
            p.wait_for(lambda: len(self.odom) > 0, timeout, f"no {topic(self.ns, 'odom')}")

    def send_goal(self, x: float, y: float, yaw: float, frame: str = "odom") -> None:
        self.goal_pub.publish(pose_stamped(x, y, yaw, frame))

    def wait_state(self, want: str | Callable[[str], bool], timeout: float, since: int = 0) -> str:
        """Waits until a state message (from index `since` on) equals/satisfies `want`; returns it."""
        ok = want if callable(want) else (lambda s: s == want)
        found: list[str] = []

        def pred():
            for m in self.state.since(since):
                if ok(m.data):
                    found.append(m.data)
                    return True
            return False

        self.peer.wait_for(pred, timeout, lambda: f"{topic(self.ns, 'navigator/state')} never became "
                           f"{want if isinstance(want, str) else 'the expected state'}; states: {self.states()}"
                           f"; robot at {self.pose() if self.odom is not None else '?'}")
        return found[0]

    def collisions(self) -> list[bool]:
        return [m.data for m in self.collision.msgs]
