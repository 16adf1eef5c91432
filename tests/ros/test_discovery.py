"""Discovery without retries: a fresh rclpy participant learns every endpoint of two namespaced
robot pairs within 2 s, whether it starts after the nodes or before them.

Trials per test: NAVFIELD_DISCOVERY_TRIALS (default 10 after, 4 before: about 40 s in all);
`NAVFIELD_DISCOVERY_TRIALS=100 .venv-ros/bin/python -m pytest -q -s tests/ros/test_discovery.py`
runs 100 of each and prints the times.
"""

from __future__ import annotations

import os
import time

import pytest

from conftest import CASE2, Peer

LIMIT_S = 2.0
# How long a trial goes on after LIMIT_S, so that the summary tells slow from never.
WATCH_S = 10.0
NAMESPACES = ("robot_0", "robot_1")


def trials(default: int) -> int:
    v = os.environ.get("NAVFIELD_DISCOVERY_TRIALS", "")
    if not v:
        return default
    try:
        n = int(v)
    except ValueError:
        raise pytest.UsageError(f"NAVFIELD_DISCOVERY_TRIALS = '{v}': not a whole number") from None
    if n < 1:
        raise pytest.UsageError(f"NAVFIELD_DISCOVERY_TRIALS = {n}: must be at least 1")
    return n


def start_pairs(nodes, tag: str = ""):
    for ns in NAMESPACES:
        nodes.sim_robot(CASE2, "--namespace", ns, name=f"{ns}_sim{tag}")
        nodes.navigator(CASE2, "--namespace", ns, name=f"{ns}_navigator{tag}")


def summary(times: list[float]) -> str:
    s = sorted(times)
    return (f"{len(s)} trials: median {s[len(s) // 2] * 1e3:.0f} ms, p90 {s[(9 * len(s)) // 10] * 1e3:.0f} ms, "
            f"over {LIMIT_S:.0f} s: {sum(t > LIMIT_S for t in s)}, "
            f"not within {WATCH_S:.0f} s: {sum(t > WATCH_S for t in s)}")


def learn(peer, procs, t0: float) -> tuple[list[str], float]:
    """What `peer` still lacks of the endpoints of `procs` LIMIT_S after t0, and the seconds
    from t0 until it knows them all (inf after WATCH_S)."""
    known = lambda: not peer.missing_endpoints(procs)  # noqa: E731
    missing = [] if peer.spin_until(known, max(0.0, t0 + LIMIT_S - time.monotonic())) \
        else peer.missing_endpoints(procs)
    if peer.spin_until(known, max(0.0, t0 + WATCH_S - time.monotonic())):
        return missing, time.monotonic() - t0
    return missing, float("inf")


@pytest.mark.time_limit(600)
def test_a_participant_started_after_the_nodes_learns_every_endpoint(domain_id, nodes):
    start_pairs(nodes)
    procs = nodes.running_nodes()
    # The nodes must be up (their endpoints made) before the trials: one participant that
    # waits for them, as long as a start-up takes on a loaded machine.
    first = Peer(domain_id, "discovery_first")
    try:
        first.wait_for(lambda: not first.missing_endpoints(procs), 20,
                       lambda: f"the nodes' endpoints never all appeared: missing {first.missing_endpoints(procs)}")
    finally:
        first.close()
    times, failures = [], []
    for i in range(trials(10)):
        t0 = time.monotonic()
        peer = Peer(domain_id, f"discovery_after_{i}")
        try:
            missing, t = learn(peer, procs, t0)
            times.append(t)
            if missing:
                failures.append(f"trial {i}: missing {missing}")
        finally:
            peer.close()
    print(f"\nparticipant after the nodes: {summary(times)}")
    assert not failures, f"{len(failures)} of {len(times)} trials missed endpoints after {LIMIT_S} s: {failures[:5]}"


@pytest.mark.time_limit(900)
def test_a_participant_started_before_the_nodes_learns_every_endpoint(domain_id, nodes):
    times, failures = [], []
    for i in range(trials(4)):
        peer = Peer(domain_id, f"discovery_before_{i}")
        try:
            peer.spin_for(0.2)
            t0 = time.monotonic()
            start_pairs(nodes, f"_{i}")
            procs = nodes.running_nodes()
            missing, t = learn(peer, procs, t0)
            times.append(t)
            if missing:
                failures.append(f"trial {i}: missing {missing}")
        finally:
            peer.close()
            nodes.stop_all()
    print(f"\nparticipant before the nodes (time from starting the node processes): {summary(times)}")
    assert not failures, f"{len(failures)} of {len(times)} trials missed endpoints after {LIMIT_S} s: {failures[:5]}"
