"""Two robots side by side on one domain: `--namespace robot1` and `--namespace robot2`."""

from __future__ import annotations

import math

import pytest

from conftest import CASE2, Robot, wrap

# Start and goal of each robot (wall time; a few seconds each at 50 Hz).
FLEET = {
    "robot1": ((1.0, 0.5, 0.3), (0.0, 0.0, 0.0)),
    "robot2": ((1.0, -1.0, 0.3), (0.0, -1.0, 0.0)),
}
# The navigator's default goal tolerances.
XY_TOL = YAW_TOL = 0.01


@pytest.mark.time_limit(120)
def test_two_namespaced_robots_reach_their_own_goals(nodes, peer):
    for ns, (start, _) in FLEET.items():
        nodes.sim_robot(CASE2, "--namespace", ns, name=f"{ns}_sim", initial_pose=list(start))
        nodes.navigator(CASE2, "--namespace", ns, name=f"{ns}_navigator")
    peer.discover(nodes.running_nodes())
    robots = {ns: Robot(peer, ns) for ns in FLEET}
    for r in robots.values():
        r.wait_ready()

    # The graph: four nodes in their namespaces, nothing in the root namespace.
    want = {(n, f"/{ns}") for ns in FLEET for n in ("navigator", "sim_robot")}
    peer.wait_for(lambda: want <= set(peer.node.get_node_names_and_namespaces()), 15,
                  lambda: f"nodes {peer.node.get_node_names_and_namespaces()}")

    def cmd_vel_ends(ns):
        pubs = {(e.node_name, e.node_namespace) for e in peer.node.get_publishers_info_by_topic(f"/{ns}/cmd_vel")}
        subs = {(e.node_name, e.node_namespace) for e in peer.node.get_subscriptions_info_by_topic(f"/{ns}/cmd_vel")}
        return pubs, subs

    for ns in FLEET:
        want_ends = ({("navigator", f"/{ns}")}, {("sim_robot", f"/{ns}")})
        peer.wait_for(lambda: cmd_vel_ends(ns) == want_ends, 15,
                      lambda: f"/{ns}/cmd_vel: publishers, subscriptions {cmd_vel_ends(ns)}, want {want_ends}")
        assert max(abs(a - b) for a, b in zip(robots[ns].pose(), FLEET[ns][0])) < 1e-12, robots[ns].pose()
    for t in ("/cmd_vel", "/odom", "/goal_pose", "/navigator/state", "/sim_robot/collision"):
        ends = peer.node.get_publishers_info_by_topic(t) + peer.node.get_subscriptions_info_by_topic(t)
        assert not [e for e in ends if e.node_name in ("navigator", "sim_robot")], f"a robot node uses {t}"

    for ns, (_, goal) in FLEET.items():
        robots[ns].send_goal(*goal)
    for r in robots.values():
        r.wait_state("navigating", 20)
    # Both drive at the same time.
    peer.spin_for(1.0)
    for ns, r in robots.items():
        assert r.state_now() == "navigating", f"{ns}: {r.states()}"
        assert math.dist(r.pose()[:2], FLEET[ns][0][:2]) > 0.05, f"{ns} did not move: {r.pose()}"

    for r in robots.values():
        r.wait_state("succeeded", 60)
    peer.spin_for(0.2)
    for ns, r in robots.items():
        goal = FLEET[ns][1]
        x, y, th = r.pose()
        assert math.hypot(x - goal[0], y - goal[1]) <= XY_TOL and abs(wrap(th - goal[2])) <= YAW_TOL, \
            f"{ns} succeeded at {(x, y, th)}, its goal is {goal}"
        assert r.collisions() and not any(r.collisions()), f"{ns}: collisions {r.collisions()}"
        assert not any(s.startswith("refused") for s in r.states()), r.states()
        # Each navigator took its own goal only. (~/state keeps its last sample: a reliable
        # reader may miss the short `planning`, as it may with any ROS 2 publisher of depth 1.)
        assert r.states().count("planning") <= 1 and r.states().count("succeeded") == 1, f"{ns}: {r.states()}"
    # Each navigator's success came while the other robot was still on its way or done too:
    # the two runs overlapped in time.
    t_nav = {ns: next(t for t, m in r.state.items if m.data == "navigating") for ns, r in robots.items()}
    t_done = {ns: next(t for t, m in r.state.items if m.data == "succeeded") for ns, r in robots.items()}
    assert max(t_nav.values()) < min(t_done.values()), f"not concurrent: navigating {t_nav}, succeeded {t_done}"
