"""Fixtures for the checks of the installed ROS 2 package (scripts/check_ros_package.sh).

These tests read a colcon install space: NAVFIELD_ROS_INSTALL names its directory (the
workspace's `install`), which scripts/check_ros_package.sh builds and passes. Without it the
run stops with an error (the tests are not skipped). The ROS domain, the loopback discovery,
the rclpy peer and the per-test time limit are those of the rclpy suite (tests/ros/conftest.py,
loaded here under another module name).
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

_spec = importlib.util.spec_from_file_location("navfield_rclpy_conftest",
                                               REPO / "tests" / "ros" / "conftest.py")
rclpy_conftest = importlib.util.module_from_spec(_spec)
sys.modules["navfield_rclpy_conftest"] = rclpy_conftest
_spec.loader.exec_module(rclpy_conftest)

# The rclpy suite's fixtures and hooks, registered for these tests too.
domain_id = rclpy_conftest.domain_id
ros_env = rclpy_conftest.ros_env
pytest_runtest_call = rclpy_conftest.pytest_runtest_call
pytest_runtest_makereport = rclpy_conftest.pytest_runtest_makereport
Peer = rclpy_conftest.Peer


def pytest_configure(config):
    rclpy_conftest.pytest_configure(config)
    if not os.environ.get("NAVFIELD_ROS_INSTALL"):
        raise pytest.UsageError(
            "NAVFIELD_ROS_INSTALL is not set: these tests check a colcon install of the package; "
            "run scripts/check_ros_package.sh, which builds one and runs them")


@pytest.fixture(scope="session")
def install() -> Path:
    """The colcon install space (`<workspace>/install`)."""
    path = Path(os.environ["NAVFIELD_ROS_INSTALL"]).resolve()
    if not (path / "navfield").is_dir():
        pytest.fail(f"{path} holds no navfield package (NAVFIELD_ROS_INSTALL)", pytrace=False)
    return path


@pytest.fixture(scope="session")
def prefix(install) -> Path:
    """The package's prefix, `install/navfield` (colcon's isolated layout)."""
    return install / "navfield"


@pytest.fixture(scope="session")
def share(prefix) -> Path:
    return prefix / "share" / "navfield"


@pytest.fixture
def ament_env(ros_env, prefix) -> dict:
    """This test's ROS environment with the package first in the ament index, as
    `source install/setup.bash` leaves it (over the rclpy venv's interface packages)."""
    env = dict(ros_env)
    venv = Path(sys.executable).parent.parent
    env["AMENT_PREFIX_PATH"] = os.pathsep.join([str(prefix), str(venv)])
    return env


class Processes:
    """Processes a test starts, each in a new process group, stopped at teardown (SIGINT to
    the group, then SIGKILL), their output in files under tmp."""

    def __init__(self, env: dict, tmp: Path):
        self.env = env
        self.tmp = tmp
        self.procs: list[tuple[str, subprocess.Popen, Path]] = []

    def start(self, label: str, cmd: list[str]) -> subprocess.Popen:
        log = self.tmp / f"{label}.log"
        with open(log, "w") as f:
            p = subprocess.Popen(cmd, env=self.env, stdout=f, stderr=subprocess.STDOUT,
                                 stdin=subprocess.DEVNULL, start_new_session=True, cwd=self.tmp)
        self.procs.append((label, p, log))
        return p

    def stop(self, p: subprocess.Popen, timeout: float = 8.0) -> int:
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGINT)
            try:
                p.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait(timeout=10)
        return p.returncode

    def log(self, label: str) -> str:
        for name, _, log in self.procs:
            if name == label:
                return log.read_text(errors="replace")
        return ""

    def stop_all(self) -> None:
        for _, p, _ in reversed(self.procs):
            try:
                self.stop(p)
            except Exception:  # noqa: BLE001 - teardown must reach every process
                if p.poll() is None:
                    p.kill()

    def report(self) -> str:
        return "\n".join(f"----- {label} ({' '.join(p.args)}), exit {p.returncode} -----\n"
                         + "\n".join(log.read_text(errors="replace").splitlines()[-30:])
                         for label, p, log in self.procs)


@pytest.fixture
def processes(request, ament_env, tmp_path):
    ps = Processes(ament_env, tmp_path)
    try:
        yield ps
    finally:
        ps.stop_all()
        rep = getattr(request.node, "rep_call", None)
        if rep is not None and rep.failed and ps.procs:
            print(f"\n===== process logs (ROS_DOMAIN_ID={ament_env['ROS_DOMAIN_ID']}) =====")
            print(ps.report())


@pytest.fixture
def peer(domain_id, processes):
    """An rclpy peer on this test's domain; closed before the processes stop."""
    p = Peer(domain_id)
    try:
        yield p
    finally:
        p.close()


def wait_alive(p: subprocess.Popen, seconds: float, what: str, log: str = "") -> None:
    """Fails if `p` exits within `seconds`."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        if p.poll() is not None:
            pytest.fail(f"{what} exited with status {p.returncode} within {seconds} s:\n{log}",
                        pytrace=False)
        time.sleep(0.05)


def wait_for_endpoints(peer, procs: dict, wanted, timeout: float = 10.0) -> None:
    """Waits until the peer knows each endpoint of `wanted`, a list of (kind, name, node,
    namespace) with kind pub, sub or srv (a server); call it before the test makes its own
    endpoints. One participant, no retries, as the rclpy suite's Peer.discover."""
    def known(kind, name, node, ns):
        if kind == "srv":
            return any(n == name for n, _ in peer.node.get_service_names_and_types_by_node(node, ns))
        f = (peer.node.get_publishers_info_by_topic if kind == "pub"
             else peer.node.get_subscriptions_info_by_topic)
        return any(e.node_name == node and e.node_namespace == ns for e in f(name))

    def missing():
        out = []
        for kind, name, node, ns in wanted:
            try:
                ok = known(kind, name, node, ns)
            except Exception:  # noqa: BLE001 - rclpy raises for a node it does not know yet
                ok = False
            if not ok:
                out.append(f"{ns.rstrip('/')}/{node} {kind} {name}")
        return out

    if peer.spin_until(lambda: not missing(), timeout):
        return
    dead = [name for name, p in procs.items() if p.poll() is not None]
    if dead:
        pytest.fail(f"process(es) exited: {dead}", pytrace=False)
    pytest.fail(f"after {timeout:.0f} s the peer still lacks {missing()}; {peer.graph()}", pytrace=False)
