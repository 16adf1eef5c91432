"""The latency probes (`navfield latency` and scripts/latency_rclpy.py) against a navigator.

Their figures are benchmarks (BENCHMARKS.md); here only what they measure: every sample gets
its command, and in goal mode every goal is certified by the navigator before the command
that ends its sample (the figure includes the certification).
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from conftest import CASE2, REPO


def probe(cmd: list[str], env: dict) -> dict:
    r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, timeout=90)
    assert r.returncode == 0, f"{' '.join(cmd)} failed ({r.returncode}): {r.stderr.strip()[-2000:]}"
    return json.loads(r.stdout.strip().splitlines()[-1])


def check(report: dict, samples: int) -> None:
    assert report["samples"] == samples and report["lost"] == 0, report
    assert 0 < report["min_ms"] <= report["median_ms"] <= report["max_ms"], report


@pytest.mark.time_limit(150)
def test_goal_to_motion_probes_time_each_goal_through_its_certification(nodes, navfield_bin, ros_env):
    nav = nodes.navigator(CASE2)
    samples = 6
    certified = lambda: nav.log_text().count("certified with")  # noqa: E731
    for cmd in (
        [str(navfield_bin), "latency", "--world", str(CASE2), "--samples", "20"],
        [str(navfield_bin), "latency", "--world", str(CASE2), "--measure", "goal",
         "--samples", str(samples), "--period-ms", "200"],
        [sys.executable, str(REPO / "scripts" / "latency_rclpy.py"), "--world", str(CASE2),
         "--measure", "goal", "--samples", str(samples), "--period-ms", "200"],
    ):
        before = certified()
        report = probe(cmd, ros_env)
        goal_mode = "goal" in cmd
        check(report, samples if goal_mode else 20)
        assert report["measure"] == ("goal" if goal_mode else "odometry"), report
        # Odometry mode: one goal. Goal mode: that one, the two of the warm-up, and one per
        # sample, each certified before its command.
        want = 1 + (2 + samples if goal_mode else 0)
        assert certified() - before == want, (cmd, nav.tail())
