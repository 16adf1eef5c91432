"""Tests of scripts/ros2, the rclpy stand-in for the ROS 2 command line.

Run with the repository's ROS venv (scripts/setup_ros_python.sh makes it):

    .venv-ros/bin/python -m pytest tests/ros/test_ros2_shim.py

Each test runs `scripts/ros2` as a subprocess against an rclpy peer that lives
in this process, on its own ROS_DOMAIN_ID (150-169) and with
ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so nothing leaves the machine and tests
running side by side do not see each other. Every subprocess has a timeout and
is killed in a finally block; every wait is bounded.
"""

import fcntl
import math
import os
from pathlib import Path
import subprocess
import threading
import time

import numpy
import pytest
import yaml

try:
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from rclpy.signals import SignalHandlerOptions
except ImportError as e:  # pragma: no cover - a clear message instead of a skip
    raise ImportError(
        'rclpy is missing: run these tests with the ROS venv, '
        '`.venv-ros/bin/python -m pytest tests/ros/test_ros2_shim.py` '
        '(scripts/setup_ros_python.sh creates it): %s' % e)

from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped, Twist
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from std_msgs.msg import String
from std_srvs.srv import Empty, Trigger

REPO = Path(__file__).resolve().parents[2]
ROS2 = REPO / 'scripts' / 'ros2'
EXAMPLES = REPO / 'msg_examples'
CLI_TIMEOUT = 40.0


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------

def cli_env(domain, discovery='LOCALHOST'):
    env = dict(os.environ)
    env.pop('ROS_LOCALHOST_ONLY', None)
    env['ROS_DOMAIN_ID'] = str(domain)
    if discovery is None:
        env.pop('ROS_AUTOMATIC_DISCOVERY_RANGE', None)
    else:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = discovery
    return env


def run_ros2(args, domain, *, discovery='LOCALHOST', timeout=CLI_TIMEOUT, exe=ROS2, cwd=None):
    """Run `ros2 ARGS`; returns (returncode, stdout, stderr, seconds)."""
    start = time.monotonic()
    proc = subprocess.Popen(
        [str(exe), *args], stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True, env=cli_env(domain, discovery),
        cwd=str(cwd) if cwd else '/')
    try:
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate(timeout=10)
            pytest.fail('ros2 %s did not finish within %g s\nstdout:\n%s\nstderr:\n%s'
                        % (' '.join(args), timeout, out, err))
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    return proc.returncode, out, err, time.monotonic() - start


def wait_for(predicate, timeout, what):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if predicate():
            return
        time.sleep(0.02)
    pytest.fail('timed out after %g s waiting for %s' % (timeout, what))


class Peer:
    """An rclpy node in this process, spun by a background thread."""

    def __init__(self, domain, name):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)

    def start(self):
        """Spin; create every entity before this (rclpy is not thread safe there)."""
        self._thread.start()
        return self

    def _spin(self):
        while not self._stop.is_set() and self.context.ok():
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except ExternalShutdownException:
                return

    def close(self):
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5)
        self.executor.shutdown(timeout_sec=1)
        self.node.destroy_node()
        self.context.try_shutdown()


@pytest.fixture
def peer_factory(monkeypatch):
    # rcl reads the discovery range when a context is initialised.
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.delenv('ROS_LOCALHOST_ONLY', raising=False)
    peers, locks = [], []

    def make(domain, name):
        # Another test run on this machine may use the same fixed domain: take it in turn
        # (the same lock files as conftest's domains).
        if domain not in [d for d, _ in locks]:
            f = open('/tmp/navfield-rostest-domain-%d.lock' % domain, 'w')
            end = time.monotonic() + 120
            while True:
                try:
                    fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
                    break
                except OSError:
                    if time.monotonic() > end:
                        f.close()
                        pytest.fail('ROS_DOMAIN_ID %d stayed locked by another test run for 120 s' % domain)
                    time.sleep(0.1)
            locks.append((domain, f))
        peer = Peer(domain, name)
        peers.append(peer)
        return peer
    yield make
    for peer in peers:
        peer.close()
    for _, f in locks:
        fcntl.flock(f, fcntl.LOCK_UN)
        f.close()


def example(name):
    return (EXAMPLES / name).read_text()


def real_cli_fill(msg, values):
    """What rosidl_runtime_py.set_message_fields (the real `ros2 topic pub`) does.

    Used to check that the msg_examples bodies are valid for the real CLI too,
    not only for the stand-in.
    """
    import array
    for name, value in values.items():
        field = getattr(msg, name)  # AttributeError for a wrong name, as there
        ftype = type(field)
        if ftype is array.array:
            new = ftype(field.typecode, value)
        elif ftype is numpy.ndarray:
            new = numpy.array(value, dtype=field.dtype)
            assert new.shape == field.shape, name
        elif type(value) is ftype:
            new = value
        else:
            try:
                new = ftype(value)
            except TypeError:
                new = ftype()
                real_cli_fill(new, value)
        setattr(msg, name, new)


# ---------------------------------------------------------------------------
# ros2 topic pub
# ---------------------------------------------------------------------------

def test_pub_once_goal_pose_is_received(peer_factory):
    domain = 150
    peer = peer_factory(domain, 'goal_listener')
    got = []
    peer.node.create_subscription(
        PoseStamped, '/goal_pose', got.append,
        QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE,
                   durability=DurabilityPolicy.VOLATILE))
    peer.start()

    rc, out, err, secs = run_ros2(
        ['topic', 'pub', '--once', '/goal_pose', 'geometry_msgs/msg/PoseStamped',
         example('goal_pose.yaml')], domain)
    assert rc == 0, err
    lines = out.splitlines()
    assert 'publisher: beginning loop' in lines
    published = [ln for ln in lines if ln.startswith('publishing #1: ')]
    assert published == [
        "publishing #1: geometry_msgs.msg.PoseStamped(header=std_msgs.msg.Header("
        "stamp=builtin_interfaces.msg.Time(sec=0, nanosec=0), frame_id='odom'), "
        "pose=geometry_msgs.msg.Pose(position=geometry_msgs.msg.Point(x=0.0, y=0.0, z=0.0), "
        "orientation=geometry_msgs.msg.Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)))"]
    # The message was delivered before the command returned (reliable + acked).
    wait_for(lambda: got, 2.0, 'the goal at the rclpy subscriber')
    assert len(got) == 1
    goal = got[0]
    assert goal.header.frame_id == 'odom'
    assert (goal.header.stamp.sec, goal.header.stamp.nanosec) == (0, 0)
    p, q = goal.pose.position, goal.pose.orientation
    assert (p.x, p.y, p.z) == (0.0, 0.0, 0.0)
    assert (q.x, q.y, q.z, q.w) == (0.0, 0.0, 0.0, 1.0)
    print('pub --once goal_pose: %.2f s' % secs)


def test_msg_examples_initialpose_and_cmd_vel(peer_factory):
    domain = 151
    peer = peer_factory(domain, 'sim_listener')
    poses, twists = [], []
    peer.node.create_subscription(PoseWithCovarianceStamped, '/initialpose', poses.append,
                                  QoSProfile(depth=5))
    # like the simulated robot: cmd_vel best effort
    peer.node.create_subscription(Twist, '/cmd_vel', twists.append,
                                  QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
    peer.start()

    rc, out, err, _ = run_ros2(
        ['topic', 'pub', '--once', '/initialpose',
         'geometry_msgs/msg/PoseWithCovarianceStamped', example('initialpose.yaml')], domain)
    assert rc == 0, err
    rc, out, err, _ = run_ros2(
        ['topic', 'pub', '-t', '2', '-r', '20', '/cmd_vel', 'geometry_msgs/Twist',
         example('cmd_vel.yaml')], domain)
    assert rc == 0, err
    assert out.count('publishing #') == 2 and 'publishing #2: ' in out

    wait_for(lambda: poses and len(twists) >= 2, 2.0, 'initialpose and cmd_vel')
    pose = poses[0]
    assert pose.header.frame_id == 'odom'
    assert (pose.pose.pose.position.x, pose.pose.pose.position.y) == (3.5, 3.5)
    assert pose.pose.pose.orientation.w == 1.0 and pose.pose.pose.orientation.z == 0.0
    cov = numpy.asarray(pose.pose.covariance).reshape(6, 6)
    assert cov[0, 0] == 0.25 and cov[1, 1] == 0.25
    assert math.isclose(cov[5, 5], 0.06853891945200942)
    assert numpy.count_nonzero(cov) == 3
    tw = twists[0]
    assert (tw.linear.x, tw.linear.y, tw.linear.z) == (0.2, 0.0, 0.0)
    assert (tw.angular.x, tw.angular.y, tw.angular.z) == (0.0, 0.0, 0.3)


@pytest.mark.parametrize('name, cls', [
    ('goal_pose.yaml', PoseStamped),
    ('initialpose.yaml', PoseWithCovarianceStamped),
    ('cmd_vel.yaml', Twist),
])
def test_msg_examples_are_valid_for_the_real_cli(name, cls):
    text = example(name)
    assert text.startswith('# '), 'a comment line first, saying how to use it'
    values = yaml.safe_load(text)
    assert isinstance(values, dict)
    real_cli_fill(cls(), values)


def test_pub_rejects_bad_fields_and_types():
    domain = 153
    cases = [
        (['/goal_pose', 'geometry_msgs/msg/PoseStamped', '{poze: {position: {x: 1.0}}}'],
         "Failed to populate field: 'PoseStamped' object has no attribute 'poze'"),
        (['/goal_pose', 'geometry_msgs/msg/PoseStamped', '{pose: {position: {x: abc}}}'],
         "Failed to populate field: 'pose.position.x' must be a number (float64)"),
        (['/goal_pose', 'geometry_msgs/msg/PoseStamped', '{pose: {positon: {x: 1.0}}}'],
         "Failed to populate field: 'Pose' object has no attribute 'positon'"),
        (['/initialpose', 'geometry_msgs/msg/PoseWithCovarianceStamped',
          '{pose: {covariance: [1.0, 2.0]}}'],
         "'pose.covariance' must be a list of exactly 36 values"),
        (['/goal_pose', 'geometry_msgs/msg/PoseStamped', '[1, 2]'],
         'The passed value needs to be a dictionary in YAML format'),
        (['/turtle1/pose', 'turtlesim/msg/Pose', '{}'],
         "the package 'turtlesim' is not installed"),
        (['/goal_pose', 'geometry_msgs/msg/PoseStampd', '{}'],
         'did you mean geometry_msgs/msg/PoseStamped'),
    ]
    for args, expected in cases:
        rc, out, err, secs = run_ros2(['topic', 'pub', '--once', *args], domain, timeout=20)
        assert rc == 1, (args, out, err)
        assert expected in err, (args, err)
        assert 'publisher: beginning loop' not in out
        assert 'Traceback' not in err
        # fails before waiting for any subscriber
        assert secs < 10, (args, secs)


# ---------------------------------------------------------------------------
# ros2 topic echo
# ---------------------------------------------------------------------------

def test_echo_once_prints_yaml(peer_factory):
    domain = 154
    peer = peer_factory(domain, 'navigator')
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    state = peer.node.create_publisher(String, '~/state', latched)
    state.publish(String(data='navigating'))
    odom = peer.node.create_publisher(
        Odometry, '/odom', QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))

    def tick():
        m = Odometry()
        m.header.frame_id = 'odom'
        m.child_frame_id = 'base_link'
        m.pose.pose.position.x = 3.5
        m.pose.pose.position.y = 1.25
        m.pose.pose.orientation.w = 1.0
        m.twist.twist.angular.z = 0.3
        odom.publish(m)
    peer.node.create_timer(0.05, tick)
    peer.start()

    # type discovered from the graph; transient local adopted from the publisher
    rc, out, err, secs = run_ros2(['topic', 'echo', '--once', '/navigator/state'], domain)
    assert rc == 0, err
    assert out == 'data: navigating\n---\n'
    print('echo --once (latched): %.2f s' % secs)

    rc, out, err, _ = run_ros2(
        ['topic', 'echo', '--once', '--field', 'pose.pose', '/odom'], domain)
    assert rc == 0, err
    assert out.endswith('---\n')
    assert out == ('position:\n  x: 3.5\n  y: 1.25\n  z: 0.0\n'
                   'orientation:\n  x: 0.0\n  y: 0.0\n  z: 0.0\n  w: 1.0\n---\n')

    rc, out, err, _ = run_ros2(
        ['topic', 'echo', '--once', '/odom', 'nav_msgs/msg/Odometry'], domain)
    assert rc == 0, err
    doc = yaml.safe_load(out.split('---\n')[0])
    assert list(doc) == ['header', 'child_frame_id', 'pose', 'twist']
    assert doc['header'] == {'stamp': {'sec': 0, 'nanosec': 0}, 'frame_id': 'odom'}
    assert doc['child_frame_id'] == 'base_link'
    assert doc['pose']['pose']['position'] == {'x': 3.5, 'y': 1.25, 'z': 0.0}
    assert doc['twist']['twist']['angular']['z'] == 0.3
    assert doc['pose']['covariance'] == [0.0] * 36

    rc, out, err, _ = run_ros2(
        ['topic', 'echo', '--once', '--field', 'pose.poze', '/odom'], domain)
    assert rc == 1
    assert "Invalid field 'pose.poze'" in err and 'poze' in err


# ---------------------------------------------------------------------------
# ros2 param
# ---------------------------------------------------------------------------

def test_param_list_get_set(peer_factory):
    domain = 155
    peer = peer_factory(domain, 'navigator')
    node = peer.node
    node.declare_parameter('k_l', 1.0)
    node.declare_parameter('world_frame', 'odom')
    node.declare_parameter('saddle_escape', True)

    def check(params):
        for p in params:
            if p.name == 'k_l' and p.value < 0.0:
                return SetParametersResult(successful=False, reason='k_l must be >= 0')
        return SetParametersResult(successful=True)
    node.add_on_set_parameters_callback(check)
    peer.start()

    rc, out, err, _ = run_ros2(['param', 'list', '/navigator'], domain)
    assert rc == 0, err
    names = out.splitlines()
    for want in ('  k_l', '  saddle_escape', '  use_sim_time', '  world_frame'):
        assert want in names
    assert names == sorted(names)

    assert run_ros2(['param', 'get', '/navigator', 'k_l'], domain)[:2] == \
        (0, 'Double value is: 1.0\n')
    assert run_ros2(['param', 'get', 'navigator', 'world_frame'], domain)[:2] == \
        (0, 'String value is: odom\n')
    assert run_ros2(['param', 'get', '/navigator', 'saddle_escape'], domain)[:2] == \
        (0, 'Boolean value is: True\n')

    rc, out, err, _ = run_ros2(['param', 'set', '/navigator', 'k_l', '0.5'], domain)
    assert (rc, out) == (0, 'Set parameter successful\n'), err
    assert node.get_parameter('k_l').value == 0.5
    assert run_ros2(['param', 'get', '/navigator', 'k_l'], domain)[:2] == \
        (0, 'Double value is: 0.5\n')

    rc, out, err, _ = run_ros2(['param', 'set', '/navigator', 'k_l', '-1.0'], domain)
    assert rc == 1
    assert err == 'Setting parameter failed: k_l must be >= 0\n'
    assert node.get_parameter('k_l').value == 0.5

    rc, out, err, _ = run_ros2(['param', 'get', '/navigator', 'no_such_param'], domain)
    assert rc == 1 and 'Parameter not set' in err

    rc, out, err, secs = run_ros2(['param', 'get', '/nobody', 'k_l'], domain)
    assert rc == 1 and 'Node not found' in err


# ---------------------------------------------------------------------------
# ros2 service, node and topic lists
# ---------------------------------------------------------------------------

def test_service_call_trigger_and_empty(peer_factory):
    domain = 156
    peer = peer_factory(domain, 'navigator')
    calls = []

    def cancel(request, response):
        calls.append('cancel')
        response.success = True
        response.message = 'goal canceled'
        return response

    def reset(request, response):
        calls.append('reset')
        return response
    peer.node.create_service(Trigger, '~/cancel', cancel)
    peer.node.create_service(Empty, '/sim_robot/reset', reset)
    peer.start()

    rc, out, err, secs = run_ros2(
        ['service', 'call', '/navigator/cancel', 'std_srvs/srv/Trigger'], domain)
    assert rc == 0, err
    assert out.replace('waiting for service to become available...\n', '') == (
        'requester: making request: std_srvs.srv.Trigger_Request()\n\n'
        'response:\n'
        "std_srvs.srv.Trigger_Response(success=True, message='goal canceled')\n\n")
    print('service call Trigger: %.2f s' % secs)

    rc, out, err, _ = run_ros2(
        ['service', 'call', '/sim_robot/reset', 'std_srvs/srv/Empty', '{}'], domain)
    assert rc == 0, err
    assert 'response:\nstd_srvs.srv.Empty_Response()\n' in out
    assert calls == ['cancel', 'reset']

    rc, out, err, _ = run_ros2(
        ['service', 'call', '/navigator/cancel', 'std_srvs/srv/Trigger', '{force: true}'],
        domain)
    assert rc == 1 and "'Trigger_Request' object has no attribute 'force'" in err
    assert calls == ['cancel', 'reset']


def test_action_list_and_send_goal(peer_factory):
    """`ros2 action send_goal --feedback` against an rclpy NavigateToPose server: accepted,
    feedback echoed, the result and SUCCEEDED printed; a goal the server rejects prints
    "Goal was rejected." and exits 1."""
    from nav2_msgs.action import NavigateToPose
    from rclpy.action import ActionServer, GoalResponse

    domain = 159
    peer = peer_factory(domain, 'navigator')

    def on_goal(goal):
        return GoalResponse.ACCEPT if goal.pose.pose.position.x >= 0 else GoalResponse.REJECT

    def execute(handle):
        fb = NavigateToPose.Feedback()
        fb.distance_remaining = 1.5
        handle.publish_feedback(fb)
        time.sleep(0.2)
        handle.succeed()
        return NavigateToPose.Result(error_code=0, error_msg='')

    ActionServer(peer.node, NavigateToPose, '/navigate_to_pose', execute, goal_callback=on_goal)
    peer.start()
    rc, out, err, _ = run_ros2(['action', 'list', '-t'], domain)
    assert rc == 0 and '/navigate_to_pose [nav2_msgs/action/NavigateToPose]' in out, (out, err)
    goal = "{pose: {header: {frame_id: odom}, pose: {position: {x: 1.0}, orientation: {w: 1.0}}}}"
    rc, out, err, _ = run_ros2(['action', 'send_goal', '--feedback', '/navigate_to_pose',
                                'nav2_msgs/action/NavigateToPose', goal], domain)
    assert rc == 0, err
    assert 'Goal accepted with ID: ' in out and 'distance_remaining: 1.5' in out, out
    assert out.rstrip().endswith('Goal finished with status: SUCCEEDED'), out
    rc, out, err, _ = run_ros2(['action', 'send_goal', '/navigate_to_pose', 'nav2_msgs/action/NavigateToPose',
                                goal.replace('x: 1.0', 'x: -1.0')], domain)
    assert rc == 1 and out.rstrip().endswith('Goal was rejected.'), (rc, out, err)
    rc, out, err, _ = run_ros2(['action', 'send_goal', '/navigate_to_pose', 'nav2_msgs/action/NavigateToPos',
                                '{}'], domain)
    assert rc == 1 and 'did you mean nav2_msgs/action/NavigateToPose' in err, (out, err)


def test_node_topic_service_lists(peer_factory):
    domain = 157
    peer = peer_factory(domain, 'navigator')
    peer.node.create_publisher(String, '~/state', 1)
    peer.node.create_subscription(PoseStamped, 'goal_pose', lambda m: None, 5)
    peer.node.create_service(Trigger, '~/cancel', lambda req, resp: resp)
    peer.start()

    def listed(args, wanted):
        # Each call is a fresh participant, and a Fast DDS peer may be found only at its next
        # periodic announcement, up to 3 s later (scripts/ros2 says so): one call that watches
        # the graph for 5 s.
        rc, out, err, _ = run_ros2([*args, '--spin-time', '5'], domain)
        assert rc == 0, err
        return out, out.splitlines()

    out, lines = listed(['node', 'list'], ['/navigator'])
    assert lines == ['/navigator'], out  # the CLI's own node is hidden

    out, lines = listed(['topic', 'list', '-t'], ['/goal_pose [geometry_msgs/msg/PoseStamped]',
                                                  '/navigator/state [std_msgs/msg/String]'])
    assert '/goal_pose [geometry_msgs/msg/PoseStamped]' in lines, out
    assert '/navigator/state [std_msgs/msg/String]' in lines, out
    assert lines == sorted(lines)

    out, lines = listed(['service', 'list'], ['/navigator/cancel'])
    assert '/navigator/cancel' in lines, out


# ---------------------------------------------------------------------------
# discovery range guard, help, symlinks
# ---------------------------------------------------------------------------

def test_refuses_to_run_without_discovery_range(tmp_path):
    domain = 158
    for discovery in (None, '', 'everywhere'):
        rc, out, err, secs = run_ros2(['topic', 'list'], domain, discovery=discovery, timeout=20)
        assert rc == 2, (discovery, out, err)
        assert out == ''
        assert 'ROS_AUTOMATIC_DISCOVERY_RANGE' in err
        assert 'export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' in err

    # help needs no DDS and so no variable
    rc, out, err, _ = run_ros2(['--help'], domain, discovery=None, timeout=20)
    assert rc == 0, err
    for word in ('topic', 'node', 'service', 'param'):
        assert word in out

    # through a symlink, from another working directory
    link = tmp_path / 'bin' / 'ros2'
    link.parent.mkdir()
    link.symlink_to(ROS2)
    rc, out, err, _ = run_ros2(['topic', 'pub', '--help'], domain, discovery=None,
                               exe=link, cwd=tmp_path, timeout=20)
    assert rc == 0, err
    assert '--once' in out and '--qos-reliability' in out
    rc, out, err, _ = run_ros2(['topic', 'list'], domain, exe=link, cwd=tmp_path)
    assert rc == 0, err
    assert '/rosout' in out.splitlines()


def test_run_finds_executables_through_the_ament_index(tmp_path, monkeypatch):
    """`ros2 run PKG EXE [args]`: the executable PREFIX/lib/PKG/EXE of the package's prefix in
    AMENT_PREFIX_PATH (as ros2run resolves it), its arguments passed on, its exit status
    returned; ros2run's messages for an unknown package or executable. No DDS here."""
    domain = 158
    prefix = tmp_path / 'install' / 'demo_pkg'
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / 'demo_pkg').touch()
    lib = prefix / 'lib' / 'demo_pkg'
    (lib / '.hidden').mkdir(parents=True)
    hello = lib / 'hello'
    hello.write_text('#!/bin/sh\necho "hello from $0: $* FOO=$FOO"\nexit "${EXIT:-0}"\n')
    hello.chmod(0o755)
    (lib / 'not_executable').write_text('#!/bin/sh\necho never\n')
    hidden = lib / '.hidden' / 'secret'
    hidden.write_text('#!/bin/sh\necho never\n')
    hidden.chmod(0o755)
    other = tmp_path / 'other_prefix'
    (other / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    monkeypatch.setenv('AMENT_PREFIX_PATH', os.pathsep.join([str(other), str(prefix)]))

    rc, out, err, _ = run_ros2(['run', 'demo_pkg', 'hello', 'a', '--ros-args', '-r', 'x:=y'], domain)
    assert rc == 0, err
    assert out.strip() == 'hello from %s: a --ros-args -r x:=y FOO=' % hello

    rc, out, err, _ = run_ros2(['run', '--prefix', 'env FOO=1', 'demo_pkg', 'hello'], domain)
    assert rc == 0, err
    assert out.strip().endswith('FOO=1')

    monkeypatch.setenv('EXIT', '3')
    rc, out, err, _ = run_ros2(['run', 'demo_pkg', 'hello'], domain)
    assert rc == 3
    assert out.splitlines()[-1] == '[ros2run]: Process exited with failure 3'
    monkeypatch.delenv('EXIT')

    for exe in ('missing', 'not_executable', 'secret'):
        rc, out, err, _ = run_ros2(['run', 'demo_pkg', exe], domain)
        assert (rc, out, err.strip()) == (1, '', 'No executable found'), exe

    rc, out, err, _ = run_ros2(['run', 'no_such_pkg', 'hello'], domain)
    assert (rc, out, err.strip()) == (1, '', "Package 'no_such_pkg' not found")

    # run starts a node: the same refusal as every command that touches DDS
    rc, out, err, _ = run_ros2(['run', 'demo_pkg', 'hello'], domain, discovery=None)
    assert rc == 2 and out == '' and 'ROS_AUTOMATIC_DISCOVERY_RANGE' in err
