#!/usr/bin/env python3
"""Odometry -> cmd_vel latency of a running navfield navigator, measured from rclpy (Fast DDS).

The same measurement as `navfield latency`, from a real ROS 2 client: send a goal, then publish
odometry alternately at two poses A and B (B is A turned by --turn), and time each from
publishing it to receiving the next cmd_vel (the navigator computes one command per odometry
message; see `navfield latency` for why the value is not matched). Prints one JSON line:
samples, lost, median/p90/p99/max/min in ms.

With --measure goal, goal to motion instead (as `navfield latency --measure goal`): the robot
stands at pose A (odometry every 20 ms throughout) and two goals G and G' (G turned by --turn)
go out alternately on goal_pose, each timed from publishing it to the first cmd_vel equal to
that goal's command at A, to the first non-zero cmd_vel in that command's direction (a start
from rest is the law's command scaled down by the acceleration limits); the navigator certifies
each goal anew.

    scripts/setup_ros_python.sh
    export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST ROS_DOMAIN_ID=60
    target/release/navfield navigator --world config/worlds/case2.yaml &
    .venv-ros/bin/python scripts/latency_rclpy.py --world config/worlds/case2.yaml --samples 1000
    .venv-ros/bin/python scripts/latency_rclpy.py --world config/worlds/case2.yaml --measure goal \
        --samples 100 --period-ms 300
"""

from __future__ import annotations

import argparse
import json
import math
import os
import random
import sys
import threading
import time

import yaml


def parse_pose(s: str) -> tuple[float, float, float]:
    parts = s.split(",")
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"'{s}': expected three numbers x,y,theta")
    out = []
    for name, p in zip(("x", "y", "theta"), parts):
        try:
            v = float(p)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} = '{p}': not a number") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"{name} = '{p}': not a finite number")
        out.append(v)
    return tuple(out)


def world_pose(world: str, key: str) -> tuple[float, float, float]:
    try:
        with open(world) as f:
            doc = yaml.safe_load(f)
    except OSError as e:
        sys.exit(f"latency_rclpy.py: --world {world}: {e}")
    v = doc.get(key) if isinstance(doc, dict) else None
    if not (isinstance(v, list) and len(v) == 3 and all(isinstance(c, (int, float)) for c in v)):
        sys.exit(f"latency_rclpy.py: {world}: no `{key}: [x, y, theta]`; give --{'pose' if key == 'start' else 'goal'}")
    return tuple(float(c) for c in v)


def quantile(xs: list[float], q: float) -> float:
    if not xs:
        return float("nan")
    k = min(max(math.ceil(q * len(xs)), 1), len(xs))
    return xs[k - 1]


def close(a, b) -> bool:
    return all(abs(x - y) <= 1e-9 * (1.0 + abs(x)) for x, y in zip(a, b))


def same_direction(a, b) -> bool:
    """Non-zero and along b up to round-off: the first command of a start from rest is the
    law's scaled down by the acceleration limits."""
    na, nb = math.hypot(*a), math.hypot(*b)
    return na > 0 and nb > 0 and abs(a[0] * b[1] - a[1] * b[0]) <= 1e-9 * na * nb and a[0] * b[0] + a[1] * b[1] > 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--namespace", default="")
    ap.add_argument("--navigator", default="navigator")
    ap.add_argument("--world", default="config/worlds/case2.yaml")
    ap.add_argument("--pose", type=parse_pose, help="x,y,theta of pose A (default: the world's start)")
    ap.add_argument("--goal", type=parse_pose, help="x,y,theta (default: the world's goal)")
    ap.add_argument("--turn", type=float, default=0.05)
    ap.add_argument("--frame", default="odom")
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--period-ms", type=float, default=30.0)
    ap.add_argument("--timeout", type=float, default=30.0)
    ap.add_argument("--measure", choices=("odometry", "goal"), default="odometry")
    a = ap.parse_args()
    if a.samples < 1:
        ap.error(f"--samples = {a.samples}: must be at least 1")
    for name, v in (("--turn", a.turn), ("--period-ms", a.period_ms), ("--timeout", a.timeout)):
        if not (math.isfinite(v) and v > 0):
            ap.error(f"{name} = {v}: must be finite and > 0")
    if os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") != "LOCALHOST":
        sys.exit("latency_rclpy.py: set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (discovery stays on this machine)")
    pose_a = a.pose or world_pose(a.world, "start")
    goal = a.goal or world_pose(a.world, "goal")
    pose_b = (pose_a[0], pose_a[1], pose_a[2] + a.turn)

    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from geometry_msgs.msg import PoseStamped, Twist
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String

    ns = "/" + a.namespace.strip("/") if a.namespace.strip("/") else ""
    rclpy.init()
    node = rclpy.create_node(f"latency_probe_rclpy_{os.getpid()}")
    rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
    odom_pub = node.create_publisher(Odometry, f"{ns}/odom", rel)
    goal_pub = node.create_publisher(PoseStamped, f"{ns}/goal_pose", QoSProfile(depth=5, reliability=ReliabilityPolicy.RELIABLE))
    lock = threading.Condition()
    latest = {"cmd": None, "t": 0.0, "n": 0, "state": None}

    def on_cmd(m: Twist) -> None:
        t = time.perf_counter()
        with lock:
            latest.update(cmd=(m.linear.x, m.angular.z), t=t, n=latest["n"] + 1)
            lock.notify_all()

    def on_state(m: String) -> None:
        with lock:
            latest["state"] = m.data
            lock.notify_all()

    node.create_subscription(Twist, f"{ns}/cmd_vel", on_cmd, rel)
    node.create_subscription(String, f"{ns}/{a.navigator}/state", on_state, latched)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    spinner = threading.Thread(target=ex.spin, daemon=True)
    spinner.start()

    def odom(z) -> Odometry:
        m = Odometry()
        m.header.stamp = node.get_clock().now().to_msg()
        m.header.frame_id = a.frame
        m.child_frame_id = "base_link"
        m.pose.pose.position.x, m.pose.pose.position.y = z[0], z[1]
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(z[2] / 2), math.cos(z[2] / 2)
        return m

    deadline = time.monotonic() + a.timeout
    while goal_pub.get_subscription_count() == 0 or odom_pub.get_subscription_count() == 0:
        if time.monotonic() > deadline:
            sys.exit(f"latency_rclpy.py: no navigator subscribes {ns}/goal_pose and {ns}/odom on ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}")
        time.sleep(0.05)
    odom_pub.publish(odom(pose_a))
    def goal_msg(q) -> PoseStamped:
        g = PoseStamped()
        g.header.stamp = node.get_clock().now().to_msg()
        g.header.frame_id = a.frame
        g.pose.position.x, g.pose.position.y = q[0], q[1]
        g.pose.orientation.z, g.pose.orientation.w = math.sin(q[2] / 2), math.cos(q[2] / 2)
        return g

    goal_pub.publish(goal_msg(goal))
    while True:
        odom_pub.publish(odom(pose_a))
        with lock:
            st = latest["state"]
        if st == "navigating":
            break
        if st and (st.startswith("refused") or st == "succeeded"):
            sys.exit(f"latency_rclpy.py: navigator state '{st}': choose another --pose or --goal")
        if time.monotonic() > deadline:
            sys.exit("latency_rclpy.py: the navigator did not start navigating in time")
        time.sleep(0.02)

    def learn(z):
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.4:
            odom_pub.publish(odom(z))
            time.sleep(0.02)
        with lock:
            return latest["cmd"]

    cmd_a = cmd_b = None
    if a.measure == "goal":
        goal_b = (goal[0], goal[1], goal[2] + a.turn)
        cmd_a = learn(pose_a)
        goal_pub.publish(goal_msg(goal_b))
        cmd_b = learn(pose_a)
        goal_pub.publish(goal_msg(goal))
        cmd_a2 = learn(pose_a)
        if cmd_a is None or not close(cmd_a, cmd_a2):
            sys.exit(f"latency_rclpy.py: the command at pose A is not steady ({cmd_a}, {cmd_a2})")
        if same_direction(cmd_a, cmd_b):
            sys.exit(f"latency_rclpy.py: the commands for the two goals have one direction ({cmd_a}, {cmd_b}): raise --turn")
        samples = [(goal_b, cmd_b), (goal, cmd_a)]
        alike, wait = same_direction, 2.0
    else:
        samples = [(pose_b, None), (pose_a, None)]
        alike, wait = (lambda got, want: True), 0.5

    # In goal mode the robot's odometry goes on every 20 ms, from a thread of its own.
    odom_stop = threading.Event()

    def odom_loop() -> None:
        while not odom_stop.wait(0.02):
            odom_pub.publish(odom(pose_a))

    odom_thread = threading.Thread(target=odom_loop, daemon=True)
    if a.measure == "goal":
        odom_thread.start()

    rng = random.Random(1)
    lat, lost = [], 0
    for k in range(a.samples):
        what, want = samples[k % 2]
        # The pause comes first: the navigator answers odometry at most every 15 ms (at 50 Hz),
        # and the odometry of the start went out just now.
        time.sleep(a.period_ms * rng.uniform(0.6, 1.4) * 1e-3)
        with lock:
            n0 = latest["n"]
        t0 = time.perf_counter()
        if a.measure == "goal":
            goal_pub.publish(goal_msg(what))
        else:
            odom_pub.publish(odom(what))
        got = None
        with lock:
            end = time.monotonic() + wait
            while got is None:
                if latest["n"] != n0 and latest["cmd"] is not None and alike(latest["cmd"], want):
                    got = latest["t"]
                    break
                n0 = latest["n"]
                left = end - time.monotonic()
                if left <= 0:
                    break
                lock.wait(left)
        if got is None:
            lost += 1
        else:
            lat.append((got - t0) * 1e3)
    odom_stop.set()
    lat.sort()
    print(json.dumps({
        "probe": "rclpy (Fast DDS)",
        "measure": a.measure,
        "samples": a.samples,
        "lost": lost,
        "median_ms": quantile(lat, 0.5),
        "p90_ms": quantile(lat, 0.9),
        "p99_ms": quantile(lat, 0.99),
        "max_ms": lat[-1] if lat else None,
        "min_ms": lat[0] if lat else None,
        "cmd_a": cmd_a,
        "cmd_b": cmd_b,
    }))
    ex.shutdown()
    spinner.join(timeout=2.0)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
