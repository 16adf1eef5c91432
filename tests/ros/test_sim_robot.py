"""The simulated robot alone, driven by rclpy: exact arcs, speed limits, the command timeout,
initialpose, ~/reset, contact with obstacles, TwistStamped commands, and its frames (tf
relative to the namespace, map -> odom, frame_prefix, initialpose in odom and in map)."""

from __future__ import annotations

import math
import time

import pytest
from geometry_msgs.msg import PoseWithCovarianceStamped, Twist, TwistStamped
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from std_msgs.msg import Bool
from std_srvs.srv import Empty
from tf2_msgs.msg import TFMessage

from conftest import (
    CASE1,
    Peer,
    Robot,
    pose_of_odom,
    qos_latched,
    qos_reliable,
    set_yaw,
    stamp_ns,
    twist,
    wrap,
    yaw_of,
)

ODOM_PERIOD_NS = 20_000_000  # odom_rate 50 Hz


def arc(z0, v, w, t):
    """The unicycle under a constant (v, w) for t seconds, from z0."""
    x, y, th = z0
    if abs(w) < 1e-12:
        return (x + v * t * math.cos(th), y + v * t * math.sin(th), th)
    return (x + v / w * (math.sin(th + w * t) - math.sin(th)),
            y - v / w * (math.cos(th + w * t) - math.cos(th)),
            th + w * t)


def samples(robot):
    """(stamp ns, pose, (v, w)) of every odometry message so far."""
    out = []
    for m in robot.odom.msgs:
        t = m.twist.twist
        out.append((stamp_ns(m.header.stamp), pose_of_odom(m), (t.linear.x, t.angular.z)))
    return out


def check_arc(segment, before, v, w, tol=1e-6):
    """Every sample of `segment` (moving at (v, w)) lies on the closed-form arc from `before`
    (the last sample before the motion), with the start of motion found from the first sample.
    Returns (t0 ns as float, worst error)."""
    (t_b, z0, _), (t1, z1, _) = before, segment[0]
    if abs(w) > 1e-12:
        dt1 = wrap(z1[2] - z0[2]) / w
    else:
        dt1 = math.hypot(z1[0] - z0[0], z1[1] - z0[1]) / abs(v)
    t0 = t1 - dt1 * 1e9
    assert t_b - 1 <= t0 <= t1 + 1, f"motion starts at {t0} ns, outside ({t_b}, {t1}]"
    worst = 0.0
    for t, z, _ in segment:
        e = arc(z0, v, w, (t - t0) * 1e-9)
        err = max(abs(z[0] - e[0]), abs(z[1] - e[1]), abs(wrap(z[2] - e[2])))
        worst = max(worst, err)
        assert err < tol, f"at {(t - t0) * 1e-9:.4f} s of motion: odom {z}, arc {e}, error {err:.3g}"
    return t0, worst


def drive(peer, pub, msg_fn, seconds, rate=20.0):
    """Publishes msg_fn() at `rate` Hz for `seconds` (spinning meanwhile)."""
    t = peer.every(1.0 / rate, lambda: pub.publish(msg_fn()))
    pub.publish(msg_fn())
    peer.spin_for(seconds)
    t.cancel()


def wait_stopped(peer, robot, timeout=3.0):
    def stopped():
        m = robot.odom.last
        return m is not None and m.twist.twist.linear.x == 0.0 and m.twist.twist.angular.z == 0.0
    peer.wait_for(stopped, timeout, lambda: f"the robot does not stop: {robot.odom.last.twist.twist}")


def initialpose(x, y, yaw, frame="odom"):
    m = PoseWithCovarianceStamped()
    m.header.frame_id = frame
    m.pose.pose.position.x = float(x)
    m.pose.pose.position.y = float(y)
    set_yaw(m.pose.pose.orientation, yaw)
    return m


def segments(ss, u):
    """Indices of maximal runs of samples moving at exactly u."""
    runs, cur = [], []
    for i, s in enumerate(ss):
        if s[2] == u:
            cur.append(i)
        elif cur:
            runs.append(cur)
            cur = []
    if cur:
        runs.append(cur)
    return runs


@pytest.mark.time_limit(90)
def test_constant_command_follows_the_exact_arc_and_limits_apply(nodes, peer):
    z_init = (1.0, -0.5, 0.3)
    nodes.sim_robot(None, initial_pose=list(z_init))
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    cmd = peer.publisher(Twist, "/cmd_vel", qos_reliable(10))
    robot.wait_ready()
    peer.wait_for_subscribers(cmd, what="(the sim's cmd_vel subscription)")
    peer.spin_for(0.2)
    first = robot.odom.msgs[0]
    assert (first.header.frame_id, first.child_frame_id) == ("odom", "base_link")
    assert max(abs(a - b) for a, b in zip(pose_of_odom(robot.odom.last), z_init)) < 1e-12

    # 1. A constant (v, w) for about 2 s, then silence: the robot stops cmd_vel_timeout (1 s) later.
    v, w = 0.6, 0.8
    n0 = len(robot.odom)
    drive(peer, cmd, lambda: twist(v, w), 2.0)
    wait_stopped(peer, robot)
    peer.spin_for(0.3)
    ss = samples(robot)
    runs = [r for r in segments(ss, (v, w)) if r[0] >= n0]
    assert len(runs) == 1, f"the motion is not one run at ({v}, {w}): {len(runs)} runs"
    run = runs[0]
    assert len(run) >= 120, f"only {len(run)} odometry samples while moving (50 Hz for ~3 s expected)"
    before = ss[run[0] - 1]
    assert before[2] == (0.0, 0.0) and max(abs(a - b) for a, b in zip(before[1], z_init)) < 1e-12
    t0, worst = check_arc([ss[i] for i in run], before, v, w)
    print(f"arc: {len(run)} samples, worst error {worst:.3g}")
    # Stopped on the arc, about 3 s after the start (2 s of commands plus the 1 s timeout).
    rest = ss[run[-1] + 1:]
    assert rest and all(s[2] == (0.0, 0.0) for s in rest)
    z_stop = rest[0][1]
    assert all(s[1] == z_stop for s in rest), "the robot moves after it stopped"
    t_stop = wrap(z_stop[2] - z_init[2]) / w
    e = arc(z_init, v, w, t_stop)
    assert max(abs(z_stop[0] - e[0]), abs(z_stop[1] - e[1])) < 1e-6, f"stopped off the arc: {z_stop} vs {e}"
    print(f"moved for {t_stop:.4f} s; stopped at {z_stop}")
    assert 2.8 < t_stop < 3.4, f"moved for {t_stop:.3f} s: the 1 s cmd_vel_timeout did not end it"
    # Odometry stamps lie on the 50 Hz grid.
    stamps = [s[0] for s in ss]
    assert all((t - stamps[0]) % ODOM_PERIOD_NS == 0 for t in stamps), "odometry stamps off the 20 ms grid"
    assert all(b > a for a, b in zip(stamps, stamps[1:])), "odometry stamps not increasing"

    # 2. Too fast: clamped to max_linear_speed 2.0 and max_angular_speed 4.0, still an exact arc.
    n1 = len(robot.odom)
    drive(peer, cmd, lambda: twist(3.0, -6.0), 0.5)
    drive(peer, cmd, lambda: twist(0.0, 0.0), 0.2)
    ss = samples(robot)
    runs = [r for r in segments(ss, (2.0, -4.0)) if r[0] >= n1]
    assert len(runs) == 1 and len(runs[0]) >= 15, f"clamped runs: {[len(r) for r in runs]}"
    check_arc([ss[i] for i in runs[0]], ss[runs[0][0] - 1], 2.0, -4.0)
    assert not [s for s in ss[n1:] if abs(s[2][0]) > 2.0 or abs(s[2][1]) > 4.0]
    # A zero command stops it at once, not after the timeout.
    assert ss[-1][2] == (0.0, 0.0)


@pytest.mark.time_limit(60)
def test_initialpose_teleports_and_reset_returns(nodes, peer):
    z_init = (1.0, -0.5, 0.3)
    nodes.sim_robot(None, initial_pose=list(z_init))
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    cmd = peer.publisher(Twist, "/cmd_vel", qos_reliable(10))
    ip = peer.publisher(PoseWithCovarianceStamped, "/initialpose", qos_reliable(5))
    robot.wait_ready()
    peer.wait_for_subscribers(ip, what="(the sim's initialpose subscription)")
    peer.wait_for_subscribers(cmd)

    def at(z, tol=1e-12):
        def pred():
            p = robot.pose()
            return p is not None and max(abs(p[0] - z[0]), abs(p[1] - z[1]), abs(wrap(p[2] - z[2]))) < tol
        return pred

    ip.publish(initialpose(2.0, 1.0, -1.0))
    peer.wait_for(at((2.0, 1.0, -1.0)), 5, lambda: f"initialpose: the robot is at {robot.pose()}")

    drive(peer, cmd, lambda: twist(0.5, 0.5), 0.4)
    assert not at((2.0, 1.0, -1.0), 1e-3)(), "the robot did not move"
    r = peer.call(Empty, "/sim_robot/reset", Empty.Request())
    assert r is not None
    peer.wait_for(at(z_init), 5, lambda: f"~/reset: the robot is at {robot.pose()}, initial pose {z_init}")
    # Reset drops the command in force: it stays there.
    peer.spin_for(0.4)
    assert at(z_init)() and robot.odom.last.twist.twist.linear.x == 0.0

    # A new initial_pose parameter moves the robot only at the next reset.
    client = AsyncParameterClient(peer.node, "/sim_robot")
    peer.wait_for(client.services_are_ready, 20, "sim_robot parameter services")
    res = peer.wait_future(client.set_parameters([Parameter("initial_pose", value=[-2.0, 3.0, 1.5])]), 10, "set")
    assert res.results[0].successful, res.results[0].reason
    peer.spin_for(0.3)
    assert at(z_init)(), f"moved on the parameter change alone: {robot.pose()}"
    peer.call(Empty, "/sim_robot/reset", Empty.Request())
    peer.wait_for(at((-2.0, 3.0, 1.5)), 5, lambda: f"reset to the new initial_pose: at {robot.pose()}")
    # A bad initial_pose is refused.
    res = peer.wait_future(client.set_parameters([Parameter("initial_pose", value=[1.0, 2.0])]), 10, "set")
    assert not res.results[0].successful and res.results[0].reason.strip()
    # publish_clock is read-only.
    res = peer.wait_future(client.set_parameters([Parameter("publish_clock", value=True)]), 10, "set")
    assert not res.results[0].successful and "read-only" in res.results[0].reason


def test_a_sample_sent_as_soon_as_a_new_publisher_matches_arrives_at_once(nodes, peer, domain_id):
    """A one-shot publisher (`ros2 topic pub --once`, a goal from a script) publishes as soon as
    its participant has matched the node's reader, which can be before the node has matched the
    new writer: the node discards that sample. Fast DDS sends it again only when asked, and
    a preemptive ACKNACK only brings its next periodic heartbeat, 3 s later, by which time a
    one-shot publisher is gone. The patched rustdds (patches/rustdds/) asks for the discarded
    samples when the writer matches. Each try here is a fresh DDS participant that publishes
    an initialpose the moment its writer matches, and must see it taken within 1 s."""
    nodes.sim_robot(None)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    robot.wait_ready()
    slow = []
    for k in range(6):
        z = (0.5 * k - 1.0, 0.25 * k, 0.1 * k)
        sender = Peer(domain_id, name=f"one_shot_{k}")
        try:
            ip = sender.publisher(PoseWithCovarianceStamped, "/initialpose", qos_reliable(5))
            sender.wait_for_subscribers(ip, what="(the sim's initialpose subscription)")
            ip.publish(initialpose(*z))
            t0 = time.monotonic()

            def arrived():
                sender.spin_once(0.0)
                p = robot.pose()
                return p is not None and math.dist(p[:2], z[:2]) < 1e-9

            if not peer.spin_until(arrived, 1.0):
                peer.spin_until(arrived, 4.0)
                slow.append((k, round(time.monotonic() - t0, 2), robot.pose()))
        finally:
            sender.close()
    assert not slow, (f"initialpose sent by a new participant at match taken late or never "
                      f"(try, s, pose): {slow}")


def test_a_robot_profile_gives_noisy_odometry_and_a_base_that_ramps_and_clamps(nodes, peer):
    """`--robot config/robots/small_base.yaml`: odometry at rest scatters by the profile's
    2 mm; a command of 1 m/s is clamped to 0.22 m/s and reached through the 2.5 m/s² ramp
    and the 50 ms lag, not at once (the statistics of the plant itself: src/sim/base.rs)."""
    from conftest import REPO
    nodes.sim_robot(None, "--robot", str(REPO / "config" / "robots" / "small_base.yaml"))
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    cmd = peer.publisher(Twist, "/cmd_vel", qos_reliable(10))
    robot.wait_ready()
    peer.wait_for_subscribers(cmd)
    n0 = len(robot.odom.msgs)
    peer.wait_for(lambda: len(robot.odom.msgs) >= n0 + 150, 10, "150 odometry messages at rest")
    xs = [m.pose.pose.position.x for m in robot.odom.msgs[n0:]]
    mean = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - mean) ** 2 for x in xs) / len(xs))
    assert 0.0015 < sd < 0.0027, f"odometry x at rest scatters by {sd} m, the profile says 0.002"
    n1 = len(robot.odom.msgs)
    drive(peer, cmd, lambda: twist(1.0, 0.0), 1.0)
    v = [m.twist.twist.linear.x for m in robot.odom.msgs[n1:]]
    assert max(v) <= 0.22 + 1e-9, f"faster than the clamp: {max(v)}"
    assert max(v) > 0.2, f"never near the clamp: {v}"
    # The first messages after the command: still ramping (2.5 m/s² reaches 0.22 in 88 ms).
    moving = [x for x in v if x > 0.0]
    assert moving and moving[0] < 0.15, f"no ramp: {moving[:5]}"


@pytest.mark.time_limit(60)
def test_collision_with_an_obstacle_of_case1(nodes, peer):
    nodes.sim_robot(CASE1)  # the world's start (-3.85, 0, 0), facing the pillar O1 (x >= -2.5)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    cmd = peer.publisher(Twist, "/cmd_vel", qos_reliable(10))
    ip = peer.publisher(PoseWithCovarianceStamped, "/initialpose", qos_reliable(5))
    robot.wait_ready()
    peer.wait_for_subscribers(cmd)
    peer.wait_for_subscribers(ip)
    assert robot.collisions() == [False]
    assert max(abs(a - b) for a, b in zip(robot.pose(), (-3.85, 0.0, 0.0))) < 1e-12

    drive(peer, cmd, lambda: twist(2.0, 0.0), 1.2)
    peer.wait_for(lambda: robot.collision.last.data, 3, f"no collision; the robot is at {robot.pose()}")
    # It stopped at the pillar's surface, and stays there while the commands go on.
    drive(peer, cmd, lambda: twist(2.0, 0.0), 0.5)
    x, y, th = robot.pose()
    assert -2.52 < x <= -2.5 + 1e-9 and abs(y) < 1e-9, f"stopped at {(x, y, th)}"
    assert robot.odom.last.twist.twist.linear.x == 0.0
    assert robot.collisions() == [False, True], robot.collisions()
    # A late joiner gets the latched true.
    late = peer.record(Bool, "/sim_robot/collision", qos_latched())
    peer.wait_for(lambda: late.last is not None, 5, "no latched collision for a late joiner")
    assert late.last.data is True

    # An initialpose inside O1 is refused; one in free space clears the contact.
    ip.publish(initialpose(-1.5, 0.0, 0.0))
    peer.spin_for(0.5)
    assert math.hypot(robot.pose()[0] - x, robot.pose()[1] - y) < 1e-12, f"teleported into O1: {robot.pose()}"
    assert robot.collision.last.data is True
    ip.publish(initialpose(-3.85, 1.0, 0.5))
    peer.wait_for(lambda: robot.collision.last.data is False, 5, "collision not cleared by initialpose")
    peer.wait_for(lambda: math.hypot(robot.pose()[0] + 3.85, robot.pose()[1] - 1.0) < 1e-12, 5,
                  lambda: f"at {robot.pose()}")
    peer.call(Empty, "/sim_robot/reset", Empty.Request())
    peer.wait_for(lambda: max(abs(a - b) for a, b in zip(robot.pose(), (-3.85, 0.0, 0.0))) < 1e-12, 5,
                  lambda: f"reset: at {robot.pose()}")


@pytest.mark.time_limit(60)
def test_twist_stamped_mode(nodes, peer):
    nodes.sim_robot(None, stamped_cmd_vel=True)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    cmd = peer.publisher(TwistStamped, "/cmd_vel", qos_reliable(10))
    robot.wait_ready()
    peer.wait_for_subscribers(cmd, what="(a TwistStamped subscription of the sim)")
    types = {i.topic_type for i in peer.node.get_subscriptions_info_by_topic("/cmd_vel") if i.node_name == "sim_robot"}
    assert types == {"geometry_msgs/msg/TwistStamped"}, types

    def msg():
        m = TwistStamped()
        m.header.frame_id = "base_link"
        m.header.stamp = peer.node.get_clock().now().to_msg()
        m.twist.linear.x = 0.5
        m.twist.angular.z = -0.25
        return m

    n0 = len(robot.odom)
    drive(peer, cmd, msg, 1.0)
    wait_stopped(peer, robot)
    ss = samples(robot)
    runs = [r for r in segments(ss, (0.5, -0.25)) if r[0] >= n0]
    assert len(runs) == 1 and len(runs[0]) >= 60, f"runs at (0.5, -0.25): {[len(r) for r in runs]}"
    check_arc([ss[i] for i in runs[0]], ss[runs[0][0] - 1], 0.5, -0.25)


# ------------------------------------------------------------------------------------------
# Frames: tf relative to the namespace, map -> odom, frame_prefix, initialpose frames.

def compose(a, b):
    """The planar transform a ∘ b, (x, y, yaw)."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


def inverse(a):
    c, s = math.cos(a[2]), math.sin(a[2])
    return (-(c * a[0] + s * a[1]), s * a[0] - c * a[1], -a[2])


def pose_err(a, b):
    return max(abs(a[0] - b[0]), abs(a[1] - b[1]), abs(wrap(a[2] - b[2])))


def transforms(msg):
    """{(parent, child): (stamp ns, (x, y, yaw))} of one TFMessage."""
    out = {}
    for t in msg.transforms:
        tr = t.transform
        out[(t.header.frame_id, t.child_frame_id)] = (
            stamp_ns(t.header.stamp), (tr.translation.x, tr.translation.y, yaw_of(tr.rotation)))
    return out


def wait_logged(peer, proc, text, since, timeout=5.0):
    """Waits for `text` in the node's log after offset `since`; returns the line."""
    def found():
        return text in proc.log_text()[since:]
    peer.wait_for(found, timeout, lambda: f"no log line with {text!r}:\n{proc.tail(10)}")
    return next(line for line in proc.log_text()[since:].splitlines() if text in line)


def check_tf_follows_odometry(peer, robot, tf, odom, base, map_frame, n=10):
    """Each of the last `n` odometry messages has a tf message of its stamp with
    odom -> base = its pose and, with a map frame, map -> odom; returns the latest map -> odom."""
    odoms = robot.odom.msgs[-n:]
    # The two topics arrive independently: wait (briefly) for tf to catch up with odometry.
    stamps = {stamp_ns(m.header.stamp) for m in odoms}
    peer.spin_until(lambda: stamps <= {stamp_ns(m.transforms[0].header.stamp) for m in tf.msgs}, 2.0)
    by_stamp = {}
    for m in tf.msgs:
        tr = transforms(m)
        assert all(s == stamp_ns(m.transforms[0].header.stamp) for s, _ in tr.values()), \
            f"transforms of one tf message at different stamps: {tr}"
        by_stamp[stamp_ns(m.transforms[0].header.stamp)] = tr
    want = {(odom, base)} | ({(map_frame, odom)} if map_frame else set())
    last = None
    for m in odoms:
        t = stamp_ns(m.header.stamp)
        assert t in by_stamp, f"no tf at the odometry stamp {t}"
        tr = by_stamp[t]
        assert set(tr) == want, f"tf at {t}: {sorted(tr)}, want {sorted(want)}"
        assert pose_err(tr[(odom, base)][1], pose_of_odom(m)) < 1e-12, f"odom -> base {tr[(odom, base)]} vs odometry {pose_of_odom(m)}"
        last = tr.get((map_frame, odom), (None, None))[1]
    return last


@pytest.mark.time_limit(60)
def test_namespaced_sim_with_a_frame_prefix_publishes_on_its_own_tf(nodes, peer):
    z_init = (1.0, -0.5, 0.3)
    sim = nodes.sim_robot(None, "--namespace", "robot1", frame_prefix="robot1/", initial_pose=list(z_init))
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, ns="robot1", navigator=False)
    tf = peer.record(TFMessage, "/robot1/tf", qos_reliable(1000))
    root_tf = peer.record(TFMessage, "/tf", qos_reliable(1000))
    ip = peer.publisher(PoseWithCovarianceStamped, "/robot1/initialpose", qos_reliable(5))
    robot.wait_ready()
    peer.wait_for_subscribers(ip, what="(the sim's /robot1/initialpose subscription)")
    peer.wait_for(lambda: len(tf) >= 20, 10, lambda: f"{len(tf)} messages on /robot1/tf; {peer.graph('/robot1/tf')}")

    m = robot.odom.last
    assert (m.header.frame_id, m.child_frame_id) == ("robot1/odom", "robot1/base_link")
    # The map is shared: not prefixed; identity at the start.
    t = check_tf_follows_odometry(peer, robot, tf, "robot1/odom", "robot1/base_link", "map")
    assert t == (0.0, 0.0, 0.0), f"map -> robot1/odom at the start: {t}"
    # Nothing on the global /tf, and no publisher there.
    assert len(root_tf) == 0, f"{len(root_tf)} messages on /tf: {transforms(root_tf.last)}"
    pubs = [(e.node_name, e.node_namespace) for e in peer.node.get_publishers_info_by_topic("/tf")]
    assert not pubs, f"publishers of /tf: {pubs}"

    # initialpose frames carry the prefix: the bare 'odom' is refused, 'robot1/odom' taken.
    since = len(sim.log_text())
    ip.publish(initialpose(2.0, 1.0, -1.0, frame="odom"))
    line = wait_logged(peer, sim, "header.frame_id 'odom'", since)
    assert "'robot1/odom'" in line and "'map'" in line and "WARN" in line.upper(), line
    peer.spin_for(0.3)
    assert pose_err(robot.pose(), z_init) < 1e-12, f"moved by a refused initialpose: {robot.pose()}"
    ip.publish(initialpose(2.0, 1.0, -1.0, frame="robot1/odom"))
    peer.wait_for(lambda: pose_err(robot.pose(), (2.0, 1.0, -1.0)) < 1e-12, 5,
                  lambda: f"initialpose in robot1/odom: at {robot.pose()}")

    # At run time: a map frame that is the robot's odom frame is refused; another one is taken.
    client = AsyncParameterClient(peer.node, "/robot1/sim_robot")
    peer.wait_for(client.services_are_ready, 20, "sim_robot parameter services")
    res = peer.wait_future(client.set_parameters([Parameter("map_frame", value="robot1/odom")]), 10, "set")
    assert not res.results[0].successful and "must differ" in res.results[0].reason, res.results[0].reason
    res = peer.wait_future(client.set_parameters([Parameter("map_frame", value="world")]), 10, "set")
    assert res.results[0].successful, res.results[0].reason
    peer.wait_for(lambda: ("world", "robot1/odom") in transforms(tf.last), 5,
                  lambda: f"tf after map_frame := world: {sorted(transforms(tf.last))}")
    assert sim.alive()


@pytest.mark.time_limit(60)
def test_without_a_map_frame_tf_has_odom_to_base_only(nodes, peer):
    sim = nodes.sim_robot(None, map_frame="")
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    tf = peer.record(TFMessage, "/tf", qos_reliable(1000))
    ip = peer.publisher(PoseWithCovarianceStamped, "/initialpose", qos_reliable(5))
    robot.wait_ready()
    peer.wait_for_subscribers(ip)
    peer.wait_for(lambda: len(tf) >= 20, 10, lambda: f"{len(tf)} messages on /tf")
    check_tf_follows_odometry(peer, robot, tf, "odom", "base_link", None)
    # No map frame: an initialpose in 'map' is one in an unknown frame.
    since = len(sim.log_text())
    ip.publish(initialpose(2.0, 1.0, -1.0, frame="map"))
    line = wait_logged(peer, sim, "header.frame_id 'map'", since)
    assert "no map frame" in line, line
    peer.spin_for(0.3)
    assert pose_err(robot.pose(), (0.0, 0.0, 0.0)) < 1e-12, f"moved: {robot.pose()}"


@pytest.mark.time_limit(90)
def test_initialpose_in_map_moves_map_to_odom_and_in_odom_teleports(nodes, peer):
    start = (-3.85, 0.0, 0.0)  # the world's start, facing the pillar O1 (x + 1.5)^4 + y^4 <= 1
    sim = nodes.sim_robot(CASE1)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    tf = peer.record(TFMessage, "/tf", qos_reliable(2000))
    ip = peer.publisher(PoseWithCovarianceStamped, "/initialpose", qos_reliable(5))
    cmd = peer.publisher(Twist, "/cmd_vel", qos_reliable(10))
    robot.wait_ready()
    peer.wait_for_subscribers(ip)
    peer.wait_for_subscribers(cmd)
    peer.wait_for(lambda: len(tf) >= 20, 10, lambda: f"{len(tf)} messages on /tf")

    # 1. At the start map -> odom is the identity, at every odometry stamp.
    t0 = check_tf_follows_odometry(peer, robot, tf, "odom", "base_link", "map")
    assert t0 == (0.0, 0.0, 0.0), f"map -> odom at the start: {t0}"

    # 2. initialpose in map: the odometry does not jump; map -> odom ∘ odom -> base = the request.
    want = (-3.0, 1.5, 0.5)
    n = len(robot.odom)
    ip.publish(initialpose(*want, frame="map"))

    def map_to_odom_moved():
        return tf.last is not None and transforms(tf.last)[("map", "odom")][1] != (0.0, 0.0, 0.0)

    peer.wait_for(map_to_odom_moved, 5, "map -> odom did not change after an initialpose in map")
    peer.spin_for(0.3)
    jumps = [pose_of_odom(m) for m in robot.odom.msgs[n:] if pose_err(pose_of_odom(m), start) > 1e-9]
    assert not jumps, f"the odometry jumped at an initialpose in map: {jumps[:3]}"
    t1 = check_tf_follows_odometry(peer, robot, tf, "odom", "base_link", "map")
    assert pose_err(compose(t1, robot.pose()), want) < 1e-9, \
        f"map -> odom {t1} ∘ odom -> base {robot.pose()} = {compose(t1, robot.pose())}, requested {want}"

    # 3. The world is in map: an initialpose in odom that is free in odom coordinates but
    # lands in O1 through map -> odom is refused.
    q_in_o1 = (-3.0, -2.5, 0.0)
    x, y, _ = compose(t1, q_in_o1)
    assert (x + 1.5) ** 4 + y ** 4 < 1.0 and (q_in_o1[0] + 1.5) ** 4 + q_in_o1[1] ** 4 > 1.0
    since = len(sim.log_text())
    ip.publish(initialpose(*q_in_o1, frame="odom"))
    line = wait_logged(peer, sim, "touches obstacle 'O1'", since)
    assert "refused" in line, line
    peer.spin_for(0.3)
    assert pose_err(robot.pose(), start) < 1e-12, f"moved by a refused initialpose: {robot.pose()}"

    # 4. initialpose in odom (and with an empty frame): a teleport as before, map -> odom kept.
    for frame, q in (("odom", (-2.0, -3.0, 0.2)), ("", (-2.5, -3.2, -0.4))):
        ip.publish(initialpose(*q, frame=frame))
        peer.wait_for(lambda: pose_err(robot.pose(), q) < 1e-12, 5,
                      lambda: f"initialpose in {frame!r}: odometry at {robot.pose()}, want {q}")
        peer.spin_for(0.1)
        t = check_tf_follows_odometry(peer, robot, tf, "odom", "base_link", "map", n=3)
        assert pose_err(t, t1) < 1e-12, f"map -> odom changed on a teleport in odom: {t} vs {t1}"

    # 5. A frame that is neither: refused with a warning naming it and both accepted; the
    # robot stays and the node goes on.
    z = robot.pose()
    since = len(sim.log_text())
    ip.publish(initialpose(1.0, 1.0, 0.0, frame="elsewhere"))
    line = wait_logged(peer, sim, "header.frame_id 'elsewhere'", since)
    assert "'odom'" in line and "'map'" in line and "refused" in line and "WARN" in line.upper(), line
    n = len(robot.odom)
    peer.spin_for(0.5)
    assert sim.alive() and len(robot.odom) >= n + 15, "odometry stopped after a refused initialpose"
    assert pose_err(robot.pose(), z) < 1e-12, f"moved by an initialpose in 'elsewhere': {robot.pose()}"

    # 6. ~/reset: back at the world's start, map -> odom the identity.
    peer.call(Empty, "/sim_robot/reset", Empty.Request())
    peer.wait_for(lambda: pose_err(robot.pose(), start) < 1e-12, 5, lambda: f"reset: at {robot.pose()}")
    peer.spin_for(0.1)
    t = check_tf_follows_odometry(peer, robot, tf, "odom", "base_link", "map", n=3)
    assert t == (0.0, 0.0, 0.0), f"map -> odom after ~/reset: {t}"


@pytest.mark.time_limit(60)
def test_diagnostics_warn_when_commands_stop(nodes, peer):
    """`/diagnostics` every second: OK at rest with the odometry counted; WARN "no cmd_vel"
    once a command has timed out (cmd_vel_timeout), with the command's age."""
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    nodes.sim_robot(None, cmd_vel_timeout=0.5)
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    diags = peer.record(DiagnosticArray, "/diagnostics", qos_reliable(100))
    cmd = peer.publisher(Twist, "/cmd_vel", qos_reliable(10))
    robot.wait_ready()

    def mine():
        return [st for m in diags.msgs for st in m.status if st.name == "/sim_robot: simulated base"]

    peer.wait_for(lambda: mine(), 5, "no /diagnostics from the sim robot")
    st = mine()[-1]
    values = {kv.key: kv.value for kv in st.values}
    assert st.level == DiagnosticStatus.OK, st
    assert values["command age (s)"] == "none" and int(values["odometry sent"]) > 0, values
    peer.wait_for_subscribers(cmd)
    cmd.publish(twist(0.2, 0.0))
    n = len(mine())
    peer.wait_for(lambda: len(mine()) > n and mine()[-1].level == DiagnosticStatus.WARN, 4,
                  lambda: f"no WARN after the command timed out: {mine()[-1] if mine() else None}")
    st = mine()[-1]
    assert st.message.startswith("no cmd_vel for ") and "cmd_vel_timeout 0.5 s" in st.message, st.message
    assert float({kv.key: kv.value for kv in st.values}["command age (s)"]) > 0.5


@pytest.mark.time_limit(60)
def test_lifecycle_pauses_the_simulation_until_active(nodes, peer):
    """autostart false: no odometry until a lifecycle manager configures and activates the sim;
    then commands move it; deactivate stops it at once and pauses odometry; activate again
    resumes where it stopped."""
    from lifecycle_msgs.msg import Transition
    from lifecycle_msgs.srv import ChangeState, GetState

    nodes.sim_robot(None, autostart=False, initial_pose=[1.0, 2.0, 0.0])
    peer.discover(nodes.running_nodes())
    robot = Robot(peer, navigator=False)
    cmd = peer.publisher(Twist, "/cmd_vel", qos_reliable(10))

    def change(tid):
        return peer.call(ChangeState, "/sim_robot/change_state",
                         ChangeState.Request(transition=Transition(id=tid))).success

    assert peer.call(GetState, "/sim_robot/get_state", GetState.Request()).current_state.label == "unconfigured"
    peer.spin_for(0.5)
    assert len(robot.odom) == 0, "odometry before the sim is active"
    assert change(Transition.TRANSITION_CONFIGURE) and change(Transition.TRANSITION_ACTIVATE)
    peer.wait_for(lambda: len(robot.odom) > 5, 5, "no odometry once active")
    assert math.dist(robot.pose()[:2], (1.0, 2.0)) < 1e-9
    peer.wait_for_subscribers(cmd)
    drive = peer.every(0.05, lambda: cmd.publish(twist(0.3, 0.0)))
    peer.wait_for(lambda: robot.pose()[0] > 1.1, 5, "the robot does not move")
    drive.cancel()
    assert change(Transition.TRANSITION_DEACTIVATE)
    peer.spin_for(0.3)
    n, paused_at = len(robot.odom), robot.pose()
    peer.spin_for(0.5)
    assert len(robot.odom) == n, "odometry while inactive"
    assert change(Transition.TRANSITION_ACTIVATE)
    peer.wait_for(lambda: len(robot.odom) > n + 5, 5, "no odometry after activating again")
    # It stopped at once at the deactivate (within one odometry period of the last sample
    # before it, at 0.3 m/s) and did not move while paused or after.
    after = [pose_of_odom(m) for m in robot.odom.msgs[n:]]
    assert math.dist(after[0][:2], paused_at[:2]) < 0.3 * 0.02 + 1e-9, (after[0], paused_at)
    assert all(p == after[0] for p in after), after
    assert robot.odom.last.twist.twist.linear.x == 0.0
