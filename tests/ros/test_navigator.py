"""The navigator over DDS, seen from rclpy (Fast DDS): goals, commands, parameters, feedback,
bad input and faults. See README.md, "ROS 2 interface"."""

from __future__ import annotations

import math
import random
import signal
import subprocess
import time

import pytest
import yaml
from geometry_msgs.msg import PoseStamped, Twist
from nav_msgs.msg import Odometry, Path as NavPath
from rcl_interfaces.msg import ParameterType
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from conftest import (
    CASE2,
    REPO,
    Robot,
    navfield_control,
    odometry,
    pose_of_odom,
    pose_stamped,
    qos_latched,
    qos_reliable,
    stamp_s,
    wrap,
    yaw_of,
)

GOAL0 = (0.0, 0.0, 0.0)
# The Case 2 saddles as `navfield world` finds them (README, "The paper, reproduced").
CASE2_SADDLES = [(-4.2223, 0.2674), (4.6012, 1.0191)]


def near_goal(pose, goal, xy=0.02, yaw=0.02) -> bool:
    return math.hypot(pose[0] - goal[0], pose[1] - goal[1]) < xy and abs(wrap(pose[2] - goal[2])) < yaw


def is_zero(t: Twist) -> bool:
    return (t.linear.x, t.linear.y, t.linear.z, t.angular.x, t.angular.y, t.angular.z) == (0.0,) * 6


def speed(t: Twist) -> float:
    return math.hypot(t.linear.x, t.angular.z)


def sim_time_params(**extra) -> dict:
    return {"publish_clock": True, "speed_factor": 4.0, **extra}


class FakeRobot:
    """The peer as the robot: publishes odometry for a pose it is told, at 50 Hz (wall time)."""

    def __init__(self, peer, ns: str = ""):
        self.peer = peer
        self.pose: tuple[float, float, float] | None = None
        self.pub = peer.publisher(Odometry, "/odom" if not ns else f"/{ns}/odom", qos_reliable(10))
        peer.every(0.02, self._tick)

    def _tick(self):
        if self.pose is not None:
            self.pub.publish(odometry(*self.pose))

    def hold(self, pose, settle: float = 0.0):
        self.pose = tuple(float(v) for v in pose)
        if settle > 0:
            self.peer.spin_for(settle)


def cancel(peer, ns: str = "") -> Trigger.Response:
    r = peer.call(Trigger, "/navigator/cancel" if not ns else f"/{ns}/navigator/cancel", Trigger.Request())
    assert r.success, f"~/cancel answered success=false: {r.message!r}"
    return r


# ------------------------------------------------------------------------------------------
# Steps the tests share: taking a goal, and what must follow a fault or a bad goal.

WALL_TOL = {"xy_goal_tolerance": 0.02, "yaw_goal_tolerance": 0.02}
ODOM_TIMEOUT = 0.5  # the navigator's default odom_timeout, s


def at_rest(m) -> bool:
    """An odometry message of a robot that does not move."""
    return m.twist.twist.linear.x == 0.0 and m.twist.twist.angular.z == 0.0


def drive_to(robot, goal=GOAL0, frame="odom", timeout=20.0) -> None:
    """Sends a goal and waits until the navigator takes it: `navigating`, then a nonzero
    cmd_vel (and, with odometry recorded, the robot moving)."""
    n = len(robot.state)
    robot.send_goal(*goal, frame=frame)
    robot.wait_state("navigating", timeout, since=n)
    nc = len(robot.cmd)
    robot.peer.wait_for(lambda: any(not is_zero(t) for t in robot.cmd.since(nc)), 10, "no command while navigating")
    if robot.odom is not None:
        no = len(robot.odom)
        robot.peer.wait_for(lambda: any(not at_rest(m) for m in robot.odom.since(no)), 10,
                            lambda: f"the robot does not move: {robot.odom.last.twist.twist}")


def assert_commands_stay_zero(robot, nav, what: str, window: float = 0.5) -> None:
    """For `window` s from now on: no nonzero cmd_vel, the last one zero, the navigator alive."""
    n = len(robot.cmd)
    robot.peer.spin_for(window)
    late = [t for t in robot.cmd.since(n) if not is_zero(t)]
    assert not late, f"{what}: {len(late)} nonzero cmd_vel, e.g. {late[0]}"
    assert is_zero(robot.cmd.last), f"{what}: the last cmd_vel is {robot.cmd.last}"
    assert nav.alive(), f"{what}: the navigator exited ({nav.popen.returncode})"


def assert_stale_stop(robot, nav, t_fault: float, n_state: int, n_cmd: int) -> float:
    """Good odometry ended at `t_fault` (time.monotonic()): the first zero cmd_vel comes
    odom_timeout later (plus a control period and a margin), `stale_odom` within 1.5 s, and
    from then on the navigator keeps commanding zero and stays stale and alive. Returns when
    `stale_odom` arrived."""
    peer = robot.peer
    peer.wait_for(lambda: any(is_zero(t) for t in robot.cmd.since(n_cmd)), 3, "no zero cmd_vel after odometry stopped")
    i = next(i for i, (_, t) in enumerate(robot.cmd.items[n_cmd:], n_cmd) if is_zero(t))
    dt = robot.cmd.items[i][0] - t_fault
    print(f"zero cmd_vel {dt:.3f} s after the last good odometry")
    assert 0.4 < dt < ODOM_TIMEOUT + 0.02 + 0.25, \
        f"zero cmd_vel {dt:.3f} s after the last good odometry (odom_timeout {ODOM_TIMEOUT} s, period 0.02 s)"
    robot.wait_state("stale_odom", 3, since=n_state)
    t_stale = next(t for t, m in robot.state.items[n_state:] if m.data == "stale_odom")
    dt = t_stale - t_fault
    print(f"stale_odom {dt:.3f} s after the last good odometry")
    assert 0.4 < dt < 1.5, f"stale_odom {dt:.2f} s after the last good odometry (odom_timeout {ODOM_TIMEOUT} s)"
    # While stale: zero commands only, and they keep coming.
    n = len(robot.cmd)
    peer.spin_for(1.5)
    held = robot.cmd.items[n:]
    assert all(is_zero(t) for _, t in held), f"nonzero cmd_vel while stale: {[t for _, t in held if not is_zero(t)]}"
    later = [t for t, _ in held if t >= t_stale + 0.1]
    assert len(later) >= 10, f"only {len(later)} cmd_vel in the 1.4 s after stale_odom: the navigator should keep commanding zero"
    assert any(t - t_stale < 0.5 for t, _ in held), "no cmd_vel in the 0.5 s after stale_odom"
    assert robot.state_now() == "stale_odom", robot.states()
    assert nav.alive(), f"the navigator exited ({nav.popen.returncode})"
    return t_stale


def assert_stop_after_goal(robot, nav, what: str, n_cmd: int, window: float = 0.5) -> None:
    """After a goal the navigator did not take: from its first zero cmd_vel after index `n_cmd`
    on (the stop it sends on receiving a goal, before it publishes the new state) every
    command is zero, for `window` s more; the last one is zero; the navigator runs.

    The commands before that stop are not judged by when they were processed: rclpy may run
    the ~/state callback before that of a cmd_vel message sent earlier."""
    robot.peer.spin_for(window)
    cmds = robot.cmd.since(n_cmd)
    first = next((i for i, t in enumerate(cmds) if is_zero(t)), None)
    assert first is not None, f"{what}: no zero cmd_vel after the goal: {cmds[-3:]}"
    late = [t for t in cmds[first:] if not is_zero(t)]
    assert not late, f"{what}: {len(late)} nonzero cmd_vel after the stop, e.g. {late[0]}"
    assert is_zero(robot.cmd.last), f"{what}: the last cmd_vel is {robot.cmd.last}"
    assert nav.alive(), f"{what}: the navigator exited ({nav.popen.returncode})"


def assert_robot_stops_and_stays(robot, what: str, n_odom: int, t_ref: float, window: float = 0.3) -> None:
    """The odometry from index `n_odom` on shows the robot at rest within 0.9 s of `t_ref`
    (so stopped by a command, not by the sim's 1 s cmd_vel_timeout), and not moving from
    there for `window` s more."""
    peer = robot.peer
    peer.wait_for(lambda: any(at_rest(m) for m in robot.odom.since(n_odom)), 2,
                  lambda: f"{what}: the robot does not stop: {robot.odom.last.twist.twist}")
    i = next(i for i, (_, m) in enumerate(robot.odom.items[n_odom:], n_odom) if at_rest(m))
    t_rest, stop = robot.odom.items[i][0], pose_of_odom(robot.odom.items[i][1])
    assert t_rest - t_ref < 0.9, f"{what}: at rest only {t_rest - t_ref:.3f} s later: stopped by the timeout"
    peer.spin_for(window)
    after = robot.odom.since(i)
    assert len(after) > 5, f"{what}: {len(after)} odometry messages in {window} s"
    moved = [pose_of_odom(m) for m in after if not at_rest(m) or pose_of_odom(m) != stop]
    assert not moved, f"{what}: the robot moved after it stopped at {stop}: {moved[:3]}"


# ------------------------------------------------------------------------------------------
# 1. A goal by `scripts/ros2 topic pub --once`, both nodes running: the navigator takes it.

def _goal_from_example(text: str) -> tuple[float, float, float, str]:
    doc = yaml.safe_load(text) or {}
    pose = doc.get("pose", {}) or {}
    pos = pose.get("position", {}) or {}
    o = pose.get("orientation", {}) or {}

    class Q:
        x = float(o.get("x", 0.0))
        y = float(o.get("y", 0.0))
        z = float(o.get("z", 0.0))
        w = float(o.get("w", 1.0))

    frame = ((doc.get("header", {}) or {}).get("frame_id", "")) or ""
    return float(pos.get("x", 0.0)), float(pos.get("y", 0.0)), yaw_of(Q), frame


@pytest.mark.time_limit(90)
def test_goal_by_ros2_topic_pub_is_taken(nodes, peer, ros_env):
    """The goal of msg_examples/goal_pose.yaml, sent as the README says, is the one the
    navigator takes, and the robot sets off. That the robot then arrives, as `navfield
    simulate` does, is asserted by tests/ros_nodes.rs (case 1 and case 2)."""
    shim = REPO / "scripts" / "ros2"
    example = REPO / "msg_examples" / "goal_pose.yaml"
    missing = [str(p.relative_to(REPO)) for p in (shim, example) if not p.is_file()]
    if missing:
        pytest.fail(f"{' and '.join(missing)} missing: this test sends the goal with "
                    "`scripts/ros2 topic pub --once /goal_pose geometry_msgs/msg/PoseStamped "
                    "\"$(cat msg_examples/goal_pose.yaml)\"` as the README says", pytrace=False)
    text = example.read_text()
    gx, gy, gyaw, gframe = _goal_from_example(text)
    assert gframe in ("", "odom"), f"msg_examples/goal_pose.yaml has frame_id {gframe!r}; the navigator's global_frame is 'odom'"

    start = (3.5, 3.5, 0.0)  # config/worlds/case2.yaml's start
    nodes.sim_robot(CASE2, **sim_time_params())
    nodes.navigator(CASE2, use_sim_time=True)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer)
    markers = peer.record(MarkerArray, "/navigator/markers", qos_latched())
    robot.wait_ready()
    peer.wait_for(lambda: math.dist(robot.pose()[:2], start[:2]) < 1e-9, 10,
                  lambda: f"the sim robot is at {robot.pose()}, not at its start {start}")
    assert robot.state_now() == "idle"

    cmd = [str(shim), "topic", "pub", "--once", "/goal_pose", "geometry_msgs/msg/PoseStamped", text]
    proc = subprocess.Popen(cmd, cwd=REPO, env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # Keep spinning (the peer records the run) while the shim publishes.
        peer.spin_until(lambda: proc.poll() is not None, 45)
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)
            pytest.fail("scripts/ros2 topic pub --once did not return within 45 s", pytrace=False)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    out = proc.stdout.read() if proc.stdout else ""
    assert proc.returncode == 0, f"scripts/ros2 topic pub --once exited {proc.returncode}:\n{out}"
    print(f"scripts/ros2 topic pub --once printed:\n{out}")  # shown if what follows fails

    robot.wait_state(lambda s: s != "idle", 15)
    robot.wait_state("navigating", 15)
    assert not any(s.startswith("refused") for s in robot.states()), robot.states()
    # The goal the navigator holds (its ~/markers goal arrow) is the file's.

    def goal_markers():
        return [] if markers.last is None else [m for m in markers.last.markers if m.ns == "goal" and m.action == Marker.ADD]

    peer.wait_for(lambda: goal_markers(), 10, "no goal marker on ~/markers")
    g = goal_markers()[0].pose
    held = (g.position.x, g.position.y, yaw_of(g.orientation))
    assert max(abs(held[0] - gx), abs(held[1] - gy), abs(wrap(held[2] - gyaw))) < 1e-12, \
        f"the navigator holds the goal {held}, the file says ({gx}, {gy}, {gyaw})"
    # The robot sets off from the start.
    peer.wait_for(lambda: math.dist(robot.pose()[:2], start[:2]) > 0.05, 15,
                  lambda: f"the robot does not leave its start: at {robot.pose()}")


# ------------------------------------------------------------------------------------------
# 2. The peer as the robot: cmd_vel equals `navfield control` for the same pose.

def _case2_poses() -> list[tuple[float, float, float]]:
    fixed = [
        (-4.2, 0.27, 0.1), (4.6, 1.0, 0.2),            # near the two saddles
        (-4.2223, 0.2674, 0.1), (4.6012, 1.0191, -0.3),  # in R_i (within tau of a saddle)
        (-0.45, 0.0, 0.3), (1.45, 0.5, -0.4),          # 5 cm from the pillars
        (-0.499, 0.0, 2.0), (1.499, 0.5, 1.0),         # a millimetre from them
        (-1.5, 1.02, -1.2), (2.5, 3.02, 0.7),          # just above the pillars
        (4.4, 3.5, 2.0), (-4.9, 0.0, -2.5),            # near the boundary
        (3.5, 3.5, 0.0), (1.0, 0.5, 0.3), (0.3, -0.2, 3.0),
        (0.05, 0.0, 0.0), (0.0, 0.0, 1.0),             # near and at the goal position, heading off
        (-3.0, -3.0, -3.1), (2.0, -3.5, math.pi),
    ]
    rng = random.Random(20261212)
    rand = []
    while len(rand) < 13:
        x, y = rng.uniform(-4.8, 4.8), rng.uniform(-4.8, 4.8)
        th = rng.uniform(-math.pi, math.pi)
        if (x / 5) ** 4 + (y / 5) ** 4 > 0.9:
            continue
        if (x + 1.5) ** 4 + y ** 4 < 1.3 or (x - 2.5) ** 4 + ((y - 0.5) / 2.5) ** 4 < 1.3:
            continue
        rand.append((round(x, 4), round(y, 4), round(th, 4)))
    return fixed + rand


@pytest.mark.time_limit(150)
def test_cmd_vel_equals_navfield_control_for_the_same_pose(nodes, peer, tmp_path):
    # Without acceleration limits on either side: limited from rest, the first command would
    # depend on the hold time the node measures (its odometry period), not on the pose alone.
    poses = _case2_poses()
    free = _controller_file(tmp_path)
    expected = {p: navfield_control(CASE2, GOAL0, p, free) for p in poses}
    nodes.navigator(CASE2, **NO_ACCEL_LIMITS)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, odom=False, cmd=True, sim=False)
    pot = peer.record(Float64, "/navigator/potential", qos_reliable(2000))
    fake = FakeRobot(peer)
    robot.wait_ready()
    peer.wait_for_subscribers(fake.pub, what="(the navigator's odom subscription)")

    # Warm up the whole chain once.
    fake.hold(poses[0], settle=0.3)
    drive_to(robot)

    bad = []
    worst = 0.0
    for p in poses:
        cancel(peer)
        fake.hold(p, settle=0.25)  # the navigator's latest odometry is now p
        n_cmd, n_pot, n_state = len(robot.cmd), len(pot), len(robot.state)
        robot.send_goal(*GOAL0)    # a new goal: the supervisor and goal heading start again at p
        peer.wait_for(lambda: any(not is_zero(t) for t in robot.cmd.since(n_cmd)), 15,
                      lambda: f"no command after the goal for pose {p}; states {robot.states()[n_state:]}")
        peer.wait_for(lambda: len(pot) > n_pot, 5, f"no ~/potential after the goal for pose {p}")
        first = next(t for t in robot.cmd.since(n_cmd) if not is_zero(t))
        e = expected[p]
        v = pot.since(n_pot)[0].data
        err = max(abs(first.linear.x - e["u1"]), abs(first.angular.z - e["u2"]))
        worst = max(worst, err)
        others = (first.linear.y, first.linear.z, first.angular.x, first.angular.y)
        if err > 1e-9 or any(others) or abs(v - e["v"]) > 1e-9 * max(1.0, abs(e["v"])):
            bad.append(f"pose {p}: cmd_vel ({first.linear.x!r}, {first.angular.z!r}) others {others}, "
                       f"potential {v!r}; navfield control ({e['u1']!r}, {e['u2']!r}), v {e['v']!r}")
        states_now = [m.data for m in robot.state.since(n_state)]
        assert "planning" in states_now or "navigating" in states_now, f"pose {p}: states {states_now}"
    print(f"{len(poses)} poses, worst |cmd_vel - navfield control| = {worst:.3g}")
    assert not bad, f"{len(bad)} of {len(poses)} poses differ:\n" + "\n".join(bad)


# ------------------------------------------------------------------------------------------
# 3. Parameters through rclpy's parameter client.

# The navigator's acceleration limits off (parameters), as _controller_file has them offline.
NO_ACCEL_LIMITS = {"max_linear_accel": 0.0, "max_angular_accel": 0.0}


def _controller_file(tmp_path, **control) -> "Path":
    """An offline controller file with `control` values and no acceleration limits."""
    p = tmp_path / f"controller_{len(list(tmp_path.glob('controller_*.yaml')))}.yaml"
    p.write_text(yaml.safe_dump({"control": control, "limits": dict(NO_ACCEL_LIMITS)}))
    return p


def _value(pv):
    """An rcl_interfaces/ParameterValue as a Python value."""
    return {
        ParameterType.PARAMETER_BOOL: lambda: pv.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda: pv.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda: pv.double_value,
        ParameterType.PARAMETER_STRING: lambda: pv.string_value,
    }.get(pv.type, lambda: ("type", pv.type))()


@pytest.mark.time_limit(90)
def test_parameters_list_get_set_refuse(nodes, peer, tmp_path):
    pose = (3.5, 3.5, 0.0)
    # Without acceleration limits: the latest command is then the law's at the pose, whatever
    # came before it.
    want_1 = navfield_control(CASE2, GOAL0, pose, _controller_file(tmp_path))
    want_05 = navfield_control(CASE2, GOAL0, pose, _controller_file(tmp_path, k_l=0.5))
    nodes.navigator(CASE2, **NO_ACCEL_LIMITS)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, odom=False, cmd=True, sim=False)
    fake = FakeRobot(peer)
    robot.wait_ready()
    client = AsyncParameterClient(peer.node, "/navigator")
    peer.wait_for(client.services_are_ready, 20, "the navigator's parameter services are not there")

    names = peer.wait_future(client.list_parameters(), 10, "list_parameters").result.names
    for n in ("alpha", "beta", "k_l", "control_rate", "control_trigger", "saturation", "odom_timeout",
              "use_sim_time", "xy_goal_tolerance", "yaw_goal_tolerance", "global_frame", "plan_rate"):
        assert n in names, f"{n} not in the navigator's parameters {sorted(names)}"

    def get(*ns):
        r = peer.wait_future(client.get_parameters(list(ns)), 10, f"get_parameters {ns}")
        return [_value(v) for v in r.values]

    assert get("k_l", "alpha", "control_rate", "control_trigger", "saturation") == [1.0, 10.0, 50.0, "odometry", "bounded"]

    def set_(name, value):
        r = peer.wait_future(client.set_parameters([Parameter(name, value=value)]), 10, f"set_parameters {name}")
        assert len(r.results) == 1
        return r.results[0]

    fake.hold(pose, settle=0.3)
    robot.send_goal(*GOAL0)
    robot.wait_state("navigating", 20)

    def latest_matches(want, n0):
        def pred():
            ts = robot.cmd.since(n0)
            return bool(ts) and abs(ts[-1].linear.x - want["u1"]) < 1e-9 and abs(ts[-1].angular.z - want["u2"]) < 1e-9
        return pred

    peer.wait_for(latest_matches(want_1, 0), 10, lambda: f"cmd_vel {robot.cmd.last} is not {want_1}")
    before = speed(robot.cmd.last)
    assert 0.5 < before < 1.0, f"|u| = {before} at {pose} with k_l = 1"

    r = set_("k_l", 0.5)
    assert r.successful, f"k_l = 0.5 refused: {r.reason!r}"
    assert get("k_l") == [0.5]
    n0 = len(robot.cmd)
    peer.wait_for(latest_matches(want_05, n0), 10,
                  lambda: f"after k_l = 0.5 cmd_vel is {robot.cmd.last}, navfield control says {want_05}")
    after = speed(robot.cmd.last)
    assert after < 0.5 and after < before - 0.1, f"|u| {before} -> {after}"

    # An invalid value: refused with a reason, the old value kept, the command unchanged.
    r = set_("alpha", -1.0)
    assert not r.successful and r.reason.strip(), f"alpha = -1.0: successful={r.successful}, reason {r.reason!r}"
    assert get("alpha") == [10.0]
    n0 = len(robot.cmd)
    peer.spin_for(0.3)
    assert len(robot.cmd) > n0 and all(latest_matches(want_05, i)() for i in range(n0, len(robot.cmd)))

    # A wrong type and an unknown word are refused too.
    r = set_("saturation", "fast")
    assert not r.successful and r.reason.strip(), r
    assert get("saturation") == ["bounded"]
    r = set_("k_l", "big")
    assert not r.successful and r.reason.strip(), r
    assert get("k_l") == [0.5]

    # A read-only parameter refuses a change.
    r = set_("control_rate", 10.0)
    assert not r.successful and "read-only" in r.reason, f"control_rate: successful={r.successful}, reason {r.reason!r}"
    assert get("control_rate") == [50.0]

    r = set_("k_l", 1.0)
    assert r.successful, r.reason
    n0 = len(robot.cmd)
    peer.wait_for(latest_matches(want_1, n0), 10, lambda: f"after k_l = 1.0 again: {robot.cmd.last}")
    assert robot.state_now() == "navigating", robot.states()


# The read-only parameters: those config/navigator.yaml marks "(read-only)".
READ_ONLY = {line.split(":")[0].strip() for line in (REPO / "config" / "navigator.yaml").read_text().splitlines()
             if "(read-only)" in line and not line.lstrip().startswith("#")}


def navigator_parameters(nodes, peer):
    """A Case 2 navigator's parameter client, once its services answer, and its parameter names:
    those of config/navigator.yaml (which names every parameter at its default)."""
    nodes.navigator(CASE2)
    peer.discover(nodes.running_nodes())
    client = AsyncParameterClient(peer.node, "/navigator")
    peer.wait_for(client.services_are_ready, 20, "the navigator's parameter services are not there")
    names = peer.wait_future(client.list_parameters(), 10, "list_parameters").result.names
    shipped = yaml.safe_load((REPO / "config" / "navigator.yaml").read_text())
    want = set(shipped["navigator"]["ros__parameters"]) | set(shipped["/**"]["ros__parameters"])
    assert set(names) == want, sorted(set(names) ^ want)
    return client, names


@pytest.mark.time_limit(60)
def test_parameters_are_described(nodes, peer):
    """`ros2 param describe`: each parameter's description, type, read-only flag and rule, as navfield defines them."""
    client, names = navigator_parameters(nodes, peer)
    described = {}
    # One name per request, as `ros2 param describe NAME` asks.
    for name in names:
        r = peer.wait_future(client.describe_parameters([name]), 10, f"describe_parameters {name}")
        assert [d.name for d in r.descriptors] == [name]
        described[name] = r.descriptors[0]
    for name, d in described.items():
        if name == "use_sim_time":
            continue
        assert d.description and "not implemented" not in d.description, (name, d.description)
        assert d.read_only == (name in READ_ONLY), (name, d.read_only)
    assert described["control_rate"].description == "control loop rate, Hz"
    assert described["control_rate"].additional_constraints == "finite, > 0"
    assert described["control_rate"].type == ParameterType.PARAMETER_DOUBLE
    assert described["saturation"].additional_constraints == "one of none, bounded, normalized"
    assert described["saddle_escape"].type == ParameterType.PARAMETER_BOOL


@pytest.mark.time_limit(60)
def test_describe_all_navigator_parameters(nodes, peer):
    """What `rqt_reconfigure` and `ros2 param dump` ask for: every parameter's descriptor in one request.
    The reply (several kB) goes out as DATA_FRAG with the request's identity in its inline QoS."""
    client, names = navigator_parameters(nodes, peer)
    r = peer.wait_future(client.describe_parameters(names), 5, "describe_parameters for all parameters")
    assert [d.name for d in r.descriptors] == names
    for name, d in zip(names, r.descriptors):
        one = peer.wait_future(client.describe_parameters([name]), 5, f"describe_parameters {name}")
        assert d == one.descriptors[0], name
    g = peer.wait_future(client.get_parameters(names), 5, "get_parameters for all parameters")
    assert len(g.values) == len(names)
    for name, v in zip(names, g.values):
        one = peer.wait_future(client.get_parameters([name]), 5, f"get_parameters {name}")
        assert v == one.values[0], name


@pytest.mark.time_limit(60)
def test_rustdds_finds_a_route_to_every_reader(nodes, peer):
    """With RUST_LOG=warn, a navigator that talks to rclpy logs no rustdds 'No locators for
    RtpsReaderProxy': its writers reach every matched reader, its own participant's readers
    (loopback only) too. It logged about 30 a second before rustdds patch 0003."""
    nodes.env = {**nodes.env, "RUST_LOG": "warn"}
    client, names = navigator_parameters(nodes, peer)
    peer.wait_future(client.describe_parameters(names), 5, "describe_parameters for all parameters")
    peer.spin_for(3.0)
    nav = nodes.procs[-1]
    assert nav.alive(), nav.tail()
    bad = [line for line in nav.log_text().splitlines()
           if "No locators for" in line or "resolved route has no destination" in line]
    assert not bad, f"{len(bad)} lines, the first: {bad[0][:400]}"


@pytest.mark.time_limit(60)
def test_ros_args_set_parameters_namespace_and_node_name(nodes, peer):
    """`navfield navigator ... --ros-args -p NAME:=VALUE -r __ns:=... -r __node:=...`, as with any ROS 2 node."""
    nodes.navigator(CASE2, "--ros-args", "-p", "control_trigger:=timer", "-p", "k_l:=0.5",
                    "-r", "__ns:=/robot7", "-r", "__node:=nav")
    client = AsyncParameterClient(peer.node, "/robot7/nav")
    peer.wait_for(client.services_are_ready, 20, "/robot7/nav's parameter services are not there")
    r = peer.wait_future(client.get_parameters(["control_trigger", "k_l", "global_frame"]), 10, "get_parameters")
    assert [_value(v) for v in r.values] == ["timer", 0.5, "odom"]


@pytest.mark.time_limit(60)
def test_the_command_line_launch_ros_writes_with_a_remapped_cmd_vel(nodes, peer):
    """The arguments launch_ros gives a Node with a name, a namespace, two parameter
    dictionaries, a remapping and a log level (Nav2's bringup remaps cmd_vel:=cmd_vel_nav):
    the later parameter file wins, commands go to /robot1/cmd_vel_nav and none to /robot1/cmd_vel."""
    a = nodes.params_file("first", {"k_l": 0.4, "control_trigger": "timer"})
    b = nodes.params_file("second", {"k_l": 0.6})
    nav = nodes.navigator(CASE2, "--ros-args", "--log-level", "debug", "--ros-args", "-r", "__node:=nav",
                          "-r", "__ns:=/robot1", "--params-file", str(a), "--params-file", str(b),
                          "-r", "cmd_vel:=cmd_vel_nav", "--", "--ros-args", "--log-level", "rcl:=warn")
    client = AsyncParameterClient(peer.node, "/robot1/nav")
    peer.wait_for(client.services_are_ready, 20, "/robot1/nav's parameter services are not there")
    r = peer.wait_future(client.get_parameters(["k_l", "control_trigger"]), 10, "get_parameters")
    assert [_value(v) for v in r.values] == [0.6, "timer"]
    fake = FakeRobot(peer, ns="robot1")
    nav_cmds = peer.record(Twist, "/robot1/cmd_vel_nav", qos_reliable(1000))
    plain = peer.record(Twist, "/robot1/cmd_vel", qos_reliable(1000))
    goal = peer.publisher(PoseStamped, "/robot1/goal_pose", qos_reliable(5))
    fake.hold((3.5, 3.5, 0.0), settle=0.2)
    peer.wait_for_subscribers(goal)
    goal.publish(pose_stamped(*GOAL0))
    peer.wait_for(lambda: any(not is_zero(t) for t in nav_cmds.msgs), 15,
                  lambda: f"no command on /robot1/cmd_vel_nav; {peer.graph('/robot1/cmd_vel_nav', '/robot1/cmd_vel')}")
    peer.spin_for(0.5)
    assert not plain.msgs, f"{len(plain.msgs)} commands on /robot1/cmd_vel"
    assert not peer.node.get_publishers_info_by_topic("/robot1/cmd_vel")
    assert "[DEBUG]" in nav.log_text(), "--log-level debug gave no debug line"
    assert nav.alive()


@pytest.mark.time_limit(90)
def test_lifecycle_as_a_lifecycle_manager_drives_it(nodes, peer):
    """With autostart false the navigator waits unconfigured and refuses goals; configure and
    activate (as Nav2's lifecycle_manager calls them) let a goal drive the robot; deactivate stops
    it; a transition not available is refused; shutdown finalizes. Each transition is on
    ~/transition_event in its two steps."""
    from lifecycle_msgs.msg import State, Transition, TransitionEvent
    from lifecycle_msgs.srv import ChangeState, GetAvailableStates, GetAvailableTransitions, GetState

    nodes.sim_robot(CASE2)
    nodes.navigator(CASE2, autostart=False)
    peer.discover(nodes.running_nodes())
    events = peer.record(TransitionEvent, "/navigator/transition_event", qos_reliable(50))
    robot = Robot(peer, cmd=True)
    robot.wait_ready()

    def state():
        return peer.call(GetState, "/navigator/get_state", GetState.Request()).current_state

    def change(tid=0, label=""):
        return peer.call(ChangeState, "/navigator/change_state",
                         ChangeState.Request(transition=Transition(id=tid, label=label))).success

    def available():
        r = peer.call(GetAvailableTransitions, "/navigator/get_available_transitions",
                      GetAvailableTransitions.Request())
        return sorted(t.transition.label for t in r.available_transitions)

    assert (state().id, state().label) == (State.PRIMARY_STATE_UNCONFIGURED, "unconfigured")
    assert available() == ["configure", "shutdown"]
    states = peer.call(GetAvailableStates, "/navigator/get_available_states", GetAvailableStates.Request())
    assert {s.label for s in states.available_states} >= {"unconfigured", "inactive", "active", "finalized"}
    n = len(robot.state)
    robot.send_goal(*GOAL0)
    s = robot.wait_state(lambda s: s.startswith("refused"), 10, since=n)
    assert "not active (lifecycle state unconfigured)" in s, s
    assert not change(Transition.TRANSITION_ACTIVATE), "activate from unconfigured succeeded"
    assert change(Transition.TRANSITION_CONFIGURE)
    assert state().label == "inactive"
    assert change(label="activate")
    assert state().label == "active" and available() == ["deactivate", "shutdown"]
    drive_to(robot)
    n_cmd = len(robot.cmd)
    assert change(Transition.TRANSITION_DEACTIVATE)
    peer.wait_for(lambda: any(is_zero(c) for c in robot.cmd.since(n_cmd)), 2, "no stop on deactivate")
    assert robot.wait_state(lambda s: s.startswith("aborted"), 5) == "aborted: the navigator was deactivated"
    assert change(label="shutdown") and state().label == "finalized"
    peer.wait_for(lambda: len(events) >= 8, 5, f"transition events: {[(e.transition.label, e.goal_state.label) for e in events.msgs]}")
    steps = [(e.transition.id, e.start_state.label, e.goal_state.label) for e in events.msgs]
    assert steps[:2] == [(1, "unconfigured", "configuring"), (10, "configuring", "inactive")], steps
    assert steps[-2:] == [(6, "inactive", "shuttingdown"), (50, "shuttingdown", "finalized")], steps


# ------------------------------------------------------------------------------------------
# 4. Feedback topics: markers, plan, potential.

def _superellipse(cx, cy, a, b, n=4):
    return lambda x, y: abs((x - cx) / a) ** n + abs((y - cy) / b) ** n


@pytest.mark.time_limit(120)
def test_markers_plan_and_potential(nodes, peer):
    nodes.sim_robot(CASE2, **sim_time_params())
    nodes.navigator(CASE2, use_sim_time=True, plan_horizon=45.0)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer)
    markers = peer.record(MarkerArray, "/navigator/markers", qos_latched())
    plans = peer.record(NavPath, "/navigator/plan", qos_reliable(200))
    pot = peer.record(Float64, "/navigator/potential", qos_reliable(5000))
    robot.wait_ready()
    peer.wait_for(lambda: markers.last is not None, 10, "no ~/markers (transient local) for a late joiner")

    def by_ns(msg, ns):
        return [m for m in msg.markers if m.ns == ns and m.action == Marker.ADD]

    before = markers.last
    assert before.markers[0].action == Marker.DELETEALL, "the array should start with DELETEALL"
    outlines = by_ns(before, "obstacles")
    assert len(outlines) == 3, f"{len(outlines)} obstacle outlines: {[m.text for m in outlines]}"
    shapes = [_superellipse(0, 0, 5, 5), _superellipse(-1.5, 0, 1, 1), _superellipse(2.5, 0.5, 1, 2.5)]
    for m, f in zip(sorted(outlines, key=lambda m: m.id), shapes):
        assert m.type == Marker.LINE_STRIP and m.header.frame_id == "odom"
        assert len(m.points) > 20
        err = max(abs(f(p.x, p.y) - 1.0) for p in m.points)
        assert err < 1e-9, f"outline {m.id} ({m.text}) is off its superellipse by {err}"
    assert not by_ns(before, "critical_points")

    robot.send_goal(*GOAL0)
    peer.wait_for(lambda: by_ns(markers.last, "critical_points"), 20, "no critical_points markers after the goal")
    crit = by_ns(markers.last, "critical_points")
    got = sorted((m.pose.position.x, m.pose.position.y) for m in crit)
    assert len(got) == 2, f"critical points {got}"
    for (x, y), (sx, sy) in zip(got, sorted(CASE2_SADDLES)):
        assert math.hypot(x - sx, y - sy) < 2e-4, f"saddle marker at ({x}, {y}), expected ({sx}, {sy})"
    goal_m = by_ns(markers.last, "goal")
    assert len(goal_m) == 1 and math.hypot(goal_m[0].pose.position.x, goal_m[0].pose.position.y) < 1e-12
    assert len(by_ns(markers.last, "obstacles")) == 3

    robot.wait_state("succeeded", 90)
    odom_xy = [pose_of_odom(m) for m in robot.odom.msgs]

    assert len(plans) >= 5, f"only {len(plans)} plans"
    for i, pl in enumerate(plans.msgs):
        assert pl.header.frame_id == "odom" and len(pl.poses) >= 2, f"plan {i}: {len(pl.poses)} poses"
        p0 = pl.poses[0].pose
        d = min(math.hypot(p0.position.x - x, p0.position.y - y) for x, y, _ in odom_xy)
        assert d < 1e-9, f"plan {i} starts at ({p0.position.x}, {p0.position.y}), {d} m from any odometry pose"
        end = pl.poses[-1].pose
        e = math.hypot(end.position.x, end.position.y)
        assert e < 0.02, f"plan {i} (of {len(plans)}, {len(pl.poses)} poses) ends {e} m from the goal"
    first = plans.msgs[0].poses[0].pose.position
    assert math.hypot(first.x - 3.5, first.y - 3.5) < 0.05, f"the first plan starts at ({first.x}, {first.y})"

    vs = [m.data for m in pot.msgs]
    assert len(vs) > 100, f"{len(vs)} potential samples"
    assert vs[-1] < 0.05 * vs[0], f"potential {vs[0]} -> {vs[-1]}"
    ups = sum(1 for a, b in zip(vs, vs[1:]) if b > a + 1e-12)
    print(f"{len(plans)} plans; potential {vs[0]:.4g} -> {vs[-1]:.4g} in {len(vs)} samples, {ups} rises")
    assert ups <= 0.1 * len(vs), f"the potential rose in {ups} of {len(vs) - 1} steps"
    assert not any(robot.collisions())


@pytest.mark.time_limit(60)
def test_map_is_the_inflated_free_space_and_markers_reach_a_late_volatile_subscriber(nodes, peer):
    """`~/map` (transient local) is the world's inflated free space on a 0.05 m grid in
    global_frame, checked cell by cell against the world's obstacle functions (a circle O1 and a
    superellipse O2 inflated by the robot radius, the boundary shrunk by it); a volatile
    subscriber that joins late, as RViz's default Marker display, gets ~/markers within a second."""
    from nav_msgs.msg import OccupancyGrid
    from rclpy.qos import DurabilityPolicy

    nodes.navigator(CASE2)
    peer.discover(nodes.running_nodes())
    grids = peer.record(OccupancyGrid, "/navigator/map", qos_latched())
    peer.wait_for(lambda: grids.last is not None, 10, "no ~/map for a late joiner")
    g = grids.last
    assert g.header.frame_id == "odom"
    assert abs(g.info.resolution - 0.05) < 1e-6
    w, h = g.info.width, g.info.height
    assert len(g.data) == w * h and set(g.data) <= {0, 100}, (w, h, set(g.data))
    # Case 2 (robot_radius 0): inside the boundary, outside O1 and O2 (all superellipses of
    # exponent 4). Cells whose centre is within 2 % of an outline are not judged.
    shapes = [_superellipse(0, 0, 5, 5), _superellipse(-1.5, 0, 1, 1), _superellipse(2.5, 0.5, 1, 2.5)]
    ox, oy, res = g.info.origin.position.x, g.info.origin.position.y, g.info.resolution
    assert abs(ox + 5.0) < 1e-9 and abs(oy + 5.0) < 1e-9 and w == h == 200, (ox, oy, w, h)
    judged, wrong = 0, []
    for row in range(h):
        for col in range(w):
            x, y = ox + (col + 0.5) * res, oy + (row + 0.5) * res
            values = [f(x, y) for f in shapes]
            if any(abs(v - 1.0) < 0.02 for v in values):
                continue
            free = values[0] < 1.0 and all(v > 1.0 for v in values[1:])
            judged += 1
            if g.data[row * w + col] != (0 if free else 100):
                wrong.append((round(x, 3), round(y, 3), g.data[row * w + col]))
    assert judged > 0.9 * w * h and not wrong, f"{len(wrong)} of {judged} cells disagree with the world: {wrong[:5]}"
    # Markers, volatile and late: within a second (plus discovery).
    volatile = QoSProfile(depth=5, durability=DurabilityPolicy.VOLATILE)
    markers = peer.record(MarkerArray, "/navigator/markers", volatile)
    t0 = time.monotonic()
    peer.wait_for(lambda: markers.last is not None, 5, "no ~/markers for a volatile subscriber")
    print(f"markers after {time.monotonic() - t0:.2f} s")
    # Republished every second, whatever the middleware gives a volatile late joiner.
    n = len(markers)
    peer.wait_for(lambda: len(markers) >= n + 2, 3, "~/markers not republished every second")
    assert any(m.ns == "obstacles" for m in markers.last.markers)


@pytest.mark.time_limit(90)
def test_a_late_state_subscriber_gets_only_the_last_state(nodes, peer):
    """`ros2 topic echo --once /navigator/state` after some goals: ~/state is reliable, transient
    local, keep last 1, so a late subscriber, even one that keeps 10, gets the last state and
    nothing older, whether or not another subscriber followed the states as they were published.
    It got all the states published since the writer last cleaned its history (rustdds patch 0004)."""
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    nav = nodes.navigator(CASE2)
    peer.discover(nodes.running_nodes())
    goals = peer.publisher(PoseStamped, "/goal_pose", qos_reliable(5))
    peer.wait_for_subscribers(goals, what="/goal_pose")
    keeps_10 = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)

    def go_through_states(refused_x: float) -> str:
        """Refused, then planning and navigating (no odometry: stale_odom), then refused again."""
        for x in (7.0, 0.0, refused_x):
            goals.publish(pose_stamped(x, 0.0, 0.0))
            peer.spin_for(1.0)
        last = f"state: refused: goal = [{refused_x}, 0.0, 0.0]"
        peer.wait_for(lambda: last in nav.log_text(), 5, f"the navigator did not log '{last}'")
        return last.removeprefix("state: ")

    # Nobody follows ~/state while the navigator publishes its states.
    last = go_through_states(8.0)
    late = peer.record(String, "/navigator/state", keeps_10)
    peer.spin_for(2.0)
    got = [m.data for m in late.msgs]
    assert len(got) == 1 and got[0].startswith(last), got

    # A subscriber follows (and acknowledges) every state; then another one comes late.
    follower = peer.record(String, "/navigator/state", qos_latched())
    peer.wait_for(lambda: follower.last is not None, 5, "no ~/state for the follower")
    last = go_through_states(9.0)
    peer.wait_for(lambda: follower.last.data.startswith(last), 5, "the follower missed the last state")
    late = peer.record(String, "/navigator/state", keeps_10)
    peer.spin_for(2.0)
    got = [m.data for m in late.msgs]
    assert len(got) == 1 and got[0].startswith(last), got


@pytest.mark.time_limit(60)
def test_diagnostics_report_odometry_state_and_the_certificate(nodes, peer):
    """`/diagnostics` every second: WARN "no odometry" before the robot is up, then OK with the
    odometry rate and age; while driving, the goal's certificate and recoveries."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    nodes.navigator(CASE2)
    peer.discover(nodes.running_nodes())
    diags = peer.record(DiagnosticArray, "/diagnostics", qos_reliable(100))

    def mine():
        return [(t, st) for t, m in diags.items for st in m.status if st.name == "/navigator: navigation"]

    peer.wait_for(lambda: mine(), 5, "no /diagnostics from the navigator")
    st = mine()[-1][1]
    assert st.level == DiagnosticStatus.WARN and st.message == "no odometry", st
    assert st.hardware_id == "case2"
    nodes.sim_robot(CASE2)
    robot = Robot(peer)
    robot.wait_ready()
    n = len(mine())
    peer.wait_for(lambda: len(mine()) >= n + 2 and mine()[-1][1].level == DiagnosticStatus.OK, 5,
                  lambda: f"no OK status with odometry: {mine()[-1][1] if mine() else None}")
    values = {kv.key: kv.value for kv in mine()[-1][1].values}
    assert 45.0 < float(values["odometry rate (Hz)"]) < 55.0, values
    assert float(values["odometry age (s)"]) < 0.1, values
    assert values["state"] == "idle" and values["tf"] == "ok", values
    times = [t for t, _ in mine()]
    gaps = [b - a for a, b in zip(times, times[1:])]
    assert all(0.5 < g < 1.5 for g in gaps), f"/diagnostics not at 1 Hz: {gaps}"
    robot.send_goal(*GOAL0)
    robot.wait_state("navigating", 10)
    peer.wait_for(lambda: "certificate" in {kv.key for kv in mine()[-1][1].values}, 3, "no certificate while driving")
    values = {kv.key: kv.value for kv in mine()[-1][1].values}
    assert values["certificate"].startswith("κ 2"), values
    assert int(values["recoveries"]) >= 0


# ------------------------------------------------------------------------------------------
# 5. Faults and bad input.

@pytest.mark.time_limit(120)
@pytest.mark.parametrize("fault", ["sim_killed", "nan_odometry"])
def test_stale_odometry_stops_the_robot_and_good_odometry_resumes(fault, nodes, peer):
    """Odometry ends (the sim robot dies without a last word) or turns NaN/inf (ignored): the
    navigator stops the robot and reports `stale_odom`; good odometry again resumes the goal."""
    if fault == "sim_killed":
        sim = nodes.sim_robot(CASE2, name="sim_robot", initial_pose=[1.0, 0.5, 0.3])
        nav = nodes.navigator(CASE2, **WALL_TOL)
        peer.discover(nodes.running_nodes())
        robot = Robot(peer, cmd=True)
        robot.wait_ready()
    else:
        pose = (3.5, 3.5, 0.0)
        nav = nodes.navigator(CASE2)
        peer.discover(nodes.running_nodes())
        robot = Robot(peer, odom=False, cmd=True, sim=False)
        fake = FakeRobot(peer)
        robot.wait_ready()
        fake.hold(pose, settle=0.3)
    drive_to(robot)
    peer.spin_for(1.5)
    # A fake robot does not move: where the retimed law holds only short arcs, the watchdog
    # starts a stall manoeuvre after 1 s. Either way the goal is being driven.
    assert robot.state_now() in ("navigating", "escaping_stall"), robot.states()
    assert speed(robot.cmd.last) > 0.05, f"cmd_vel {robot.cmd.last}"

    n_state, n_cmd = len(robot.state), len(robot.cmd)
    t_kill = time.monotonic()
    if fault == "sim_killed":
        sim.kill()  # odometry stops without a last word
        t_fault = robot.odom.items[-1][0]
    else:
        t_fault = t_kill
        fake.hold((float("nan"), 3.5, 0.0))
    t_stale = assert_stale_stop(robot, nav, t_fault, n_state, n_cmd)
    assert t_stale - t_kill >= 0.8 * ODOM_TIMEOUT, f"stale_odom came too early: {t_stale - t_kill:.3f} s after the fault"

    if fault == "nan_odometry":
        fake.hold((3.5, float("inf"), float("nan")))
        assert_commands_stay_zero(robot, nav, "inf/NaN odometry", 0.3)
        assert robot.state_now() == "stale_odom"
        n = len(robot.state)
        fake.hold(pose)
        # Driving again, in the law or in the stall manoeuvre it was in.
        robot.wait_state(lambda s: s in ("navigating", "escaping_stall"), 5, since=n)
        return

    # The robot is where it stopped; a new sim there brings odometry back.
    here = robot.pose()
    # A new sim there, which the peer (started before it) must learn like any other node.
    again = nodes.sim_robot(CASE2, name="sim_robot_again", initial_pose=list(here))
    peer.discover([again])
    robot.wait_state("navigating", 30, since=len(robot.state) - 1)
    robot.wait_state("succeeded", 60)
    peer.spin_for(0.2)
    assert near_goal(robot.pose(), GOAL0), f"succeeded at {robot.pose()}"
    assert not any(robot.collisions())


# (what, goal, frame, words the refusal must say)
REFUSED_GOALS = [
    ("frame elsewhere", GOAL0, "elsewhere", ["'elsewhere'", "global_frame"]),
    ("inside O1", (-1.5, 0.0, 0.0), "odom", ["obstacle", "O1"]),
    ("outside", (7.0, 0.0, 0.0), "odom", ["outside"]),
    ("NaN", (float("nan"), 0.0, 0.0), "odom", ["not finite"]),
]


@pytest.mark.time_limit(120)
def test_refused_goals_stop_the_robot_and_the_next_goal_is_taken(nodes, peer):
    """Each bad goal is refused while the robot drives, with a reason; the navigator stops the
    robot at once and it stays put; the next good goal is taken."""
    nodes.sim_robot(CASE2, initial_pose=[3.5, 3.5, 0.0])
    nav = nodes.navigator(CASE2)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, cmd=True)
    robot.wait_ready()
    drive_to(robot)  # moving first, so that "stops" means something

    for what, goal, frame, words in REFUSED_GOALS:
        n_state, n_cmd, n_odom = len(robot.state), len(robot.cmd), len(robot.odom)
        robot.send_goal(*goal, frame=frame)
        s = robot.wait_state(lambda s: s.startswith("refused"), 20, since=n_state)
        t_refused = next(t for t, m in robot.state.items[n_state:] if m.data == s)
        for w in words:
            assert w in s, f"goal {what}: state {s!r} does not say {w!r}"
        assert_stop_after_goal(robot, nav, f"goal {what}", n_cmd)
        assert_robot_stops_and_stays(robot, f"goal {what}", n_odom, t_refused)
        assert robot.state_now() == s, robot.states()
        # The next good goal is taken (an empty frame_id counts as the world frame).
        drive_to(robot, frame="" if what == "NaN" else "odom")
    assert nav.alive()
    assert not any(robot.collisions())


@pytest.mark.time_limit(60)
def test_odometry_of_another_frame_is_refused_and_twist_stamped_is_in_the_base_frame(nodes, peer):
    """Odometry whose child_frame_id is not robot_base_frame is refused with a warning naming
    both frames (the robot gets no pose: no command but zeros); the robot's own odometry is
    taken, and TwistStamped commands carry robot_base_frame."""
    from geometry_msgs.msg import TwistStamped

    nav = nodes.navigator(CASE2, stamped_cmd_vel=True)
    peer.discover(nodes.running_nodes())
    cmds = peer.record(TwistStamped, "/cmd_vel", qos_reliable(1000))
    pub = peer.publisher(Odometry, "/odom", qos_reliable(10))
    robot = Robot(peer, odom=False, sim=False)
    robot.wait_ready()
    peer.wait_for_subscribers(pub)
    child = ["robot2/base_link"]
    peer.every(0.02, lambda: pub.publish(odometry(3.5, 3.5, 0.0, child=child[0])))
    robot.send_goal(*GOAL0)
    robot.wait_state("stale_odom", 10)
    peer.wait_for(lambda: "child_frame_id 'robot2/base_link' is not robot_base_frame 'base_link'" in nav.log_text(), 5,
                  "no warning about the odometry's frame")
    assert all(c.twist.linear.x == 0.0 and c.twist.angular.z == 0.0 for c in cmds.msgs), "moved on another robot's odometry"
    child[0] = "base_link"
    robot.wait_state("navigating", 10)
    peer.wait_for(lambda: any(c.twist.linear.x != 0.0 or c.twist.angular.z != 0.0 for c in cmds.msgs), 5, "no command")
    frames = {c.header.frame_id for c in cmds.msgs}
    assert frames == {"base_link"}, frames
    assert nav.alive()


@pytest.mark.time_limit(90)
def test_sim_stops_the_robot_when_the_navigator_dies(nodes, peer):
    sim = nodes.sim_robot(CASE2, initial_pose=[1.0, 1.5, 0.0])
    nav = nodes.navigator(CASE2, **WALL_TOL)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, cmd=True)
    robot.wait_ready()
    drive_to(robot)
    peer.spin_for(1.5)
    moving = robot.odom.last.twist.twist
    assert abs(moving.linear.x) + abs(moving.angular.z) > 0.05, f"not moving when the navigator dies: {moving}"

    nav.kill()  # no zero command at shutdown: the sim's cmd_vel_timeout (1 s) must stop it
    t_last_cmd = robot.cmd.items[-1][0]
    n = len(robot.odom)
    peer.wait_for(lambda: any(at_rest(m) for m in robot.odom.since(n)), 3,
                  lambda: f"odometry twist still {robot.odom.last.twist.twist} after the navigator died")
    i = next(i for i, (_, m) in enumerate(robot.odom.items[n:], n) if at_rest(m))
    dt = robot.odom.items[i][0] - t_last_cmd
    print(f"robot stopped {dt:.3f} s after the last cmd_vel")
    assert 0.9 < dt < 1.5, f"the robot stopped {dt:.3f} s after the last cmd_vel (cmd_vel_timeout 1.0 s)"
    stop = robot.odom.items[i][1]
    peer.spin_for(0.5)
    # Odometry goes on (the sim runs), and the robot stays exactly where it stopped.
    after = robot.odom.since(i)
    span = stamp_s(after[-1].header.stamp) - stamp_s(stop.header.stamp)
    assert span > 0.4, f"odometry stopped coming: {span:.3f} s of stamps in the 0.5 s after the stop"
    moved = [pose_of_odom(m) for m in after if not at_rest(m) or pose_of_odom(m) != pose_of_odom(stop)]
    assert not moved, f"the robot moved after it stopped at {pose_of_odom(stop)}: {moved[:3]}"
    assert sim.alive(), f"the sim robot exited ({sim.popen.returncode})"
    assert not any(robot.collisions())


@pytest.mark.time_limit(60)
def test_ctrl_c_stops_the_robot_and_ends_both_nodes_cleanly(nodes, peer):
    """SIGINT (Ctrl-C): the navigator sends a zero command before it goes, and exits 0; so does
    the sim robot; both say that they shut down."""
    sim = nodes.sim_robot(CASE2, initial_pose=[1.0, 1.5, 0.0])
    nav = nodes.navigator(CASE2)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, cmd=True)
    robot.wait_ready()
    drive_to(robot)
    peer.spin_for(1.0)
    n_cmd, n_odom = len(robot.cmd), len(robot.odom)
    nav.signal(signal.SIGINT)
    t = time.monotonic()
    peer.wait_for(lambda: any(is_zero(c) for c in robot.cmd.since(n_cmd)), 5, "no zero cmd_vel at shutdown")
    peer.wait_for(lambda: any(at_rest(m) for m in robot.odom.since(n_odom)), 5, "the robot did not stop")
    assert time.monotonic() - t < 0.9, "stopped by the timeout, not by the navigator's last command"
    for p in (nav, sim):
        if p is sim:
            p.signal(signal.SIGINT)
        try:
            status = p.popen.wait(10)
        except subprocess.TimeoutExpired:
            pytest.fail(f"{p.name} still runs 10 s after SIGINT", pytrace=False)
        assert status == 0, f"{p.name} exit status {status} on SIGINT:\n{p.tail()}"
        assert "shutting down" in p.log_text(), f"{p.name}: no shutdown message:\n{p.tail()}"


# ------------------------------------------------------------------------------------------
# The interface as the README documents it, seen on the wire by rclpy's graph.

@pytest.mark.time_limit(60)
def test_wire_interface_matches_the_readme(nodes, peer):
    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy as Dur, ReliabilityPolicy as Rel

    nodes.sim_robot(CASE2, **sim_time_params())
    nodes.navigator(CASE2, use_sim_time=True)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer)
    rosout = peer.record(Log, "/rosout", qos_reliable(1000))
    robot.wait_ready()

    R, BE, TL, V = Rel.RELIABLE, Rel.BEST_EFFORT, Dur.TRANSIENT_LOCAL, Dur.VOLATILE
    # (topic, node, pub/sub, type, reliability, durability or None)
    want = [
        ("/odom", "navigator", "sub", "nav_msgs/msg/Odometry", BE, None),
        ("/goal_pose", "navigator", "sub", "geometry_msgs/msg/PoseStamped", R, V),
        ("/clock", "navigator", "sub", "rosgraph_msgs/msg/Clock", None, None),
        ("/cmd_vel", "navigator", "pub", "geometry_msgs/msg/Twist", R, None),
        ("/navigator/state", "navigator", "pub", "std_msgs/msg/String", R, TL),
        ("/navigator/potential", "navigator", "pub", "std_msgs/msg/Float64", R, None),
        ("/navigator/markers", "navigator", "pub", "visualization_msgs/msg/MarkerArray", R, TL),
        ("/navigator/plan", "navigator", "pub", "nav_msgs/msg/Path", R, None),
        ("/cmd_vel", "sim_robot", "sub", "geometry_msgs/msg/Twist", BE, None),
        ("/initialpose", "sim_robot", "sub", "geometry_msgs/msg/PoseWithCovarianceStamped", R, None),
        ("/odom", "sim_robot", "pub", "nav_msgs/msg/Odometry", R, None),
        ("/tf", "sim_robot", "pub", "tf2_msgs/msg/TFMessage", R, None),
        ("/sim_robot/collision", "sim_robot", "pub", "std_msgs/msg/Bool", R, TL),
        ("/clock", "sim_robot", "pub", "rosgraph_msgs/msg/Clock", R, None),
        ("/rosout", "navigator", "pub", "rcl_interfaces/msg/Log", None, None),
        ("/rosout", "sim_robot", "pub", "rcl_interfaces/msg/Log", None, None),
    ]

    def problems():
        out = []
        for t, node, kind, typ, rel, dur in want:
            f = peer.node.get_publishers_info_by_topic if kind == "pub" else peer.node.get_subscriptions_info_by_topic
            ends = [e for e in f(t) if e.node_name == node and e.topic_type == typ]
            if not ends:
                seen = [(e.node_name, e.topic_type) for e in f(t)]
                out.append(f"{node} has no {kind} {t} [{typ}] (seen: {seen})")
                continue
            q = ends[0].qos_profile
            if rel is not None and q.reliability != rel:
                out.append(f"{node} {kind} {t}: reliability {q.reliability.name}, README says {rel.name}")
            if dur is not None and q.durability != dur:
                out.append(f"{node} {kind} {t}: durability {q.durability.name}, README says {dur.name}")
        return out

    peer.spin_until(lambda: not problems(), 15)
    assert not problems(), "\n".join(problems())

    services = dict(peer.node.get_service_names_and_types())
    want_srv = {"/navigator/cancel": "std_srvs/srv/Trigger", "/sim_robot/reset": "std_srvs/srv/Empty"}
    for n in ("navigator", "sim_robot"):
        for s in ("list_parameters", "get_parameters", "set_parameters", "describe_parameters",
                  "get_parameter_types", "set_parameters_atomically"):
            want_srv[f"/{n}/{s}"] = f"rcl_interfaces/srv/{''.join(w.capitalize() for w in s.split('_'))}"
    peer.spin_until(lambda: all(k in dict(peer.node.get_service_names_and_types()) for k in want_srv), 10)
    services = dict(peer.node.get_service_names_and_types())
    for name, typ in want_srv.items():
        assert typ in services.get(name, []), f"service {name}: {services.get(name)}, want {typ}"
    # The action, as `ros2 action list -t` finds it.
    from rclpy.action.graph import get_action_server_names_and_types_by_node

    def actions():
        return dict(get_action_server_names_and_types_by_node(peer.node, "navigator", "/"))

    peer.spin_until(lambda: "/navigate_to_pose" in actions(), 10)
    assert actions().get("/navigate_to_pose") == ["nav2_msgs/action/NavigateToPose"], actions()

    # Logs reach /rosout: a refused goal is logged as a warning by the navigator.
    n = len(rosout)
    robot.send_goal(7.0, 0.0, 0.0)
    peer.wait_for(lambda: any(m.name == "navigator" and m.level == Log.WARN and "refused" in m.msg
                              for m in rosout.since(n)), 10,
                  lambda: f"no warning on /rosout; got {[(m.name, m.level, m.msg) for m in rosout.since(n)]}")
