"""navfield against the independent Python reference (scripts/reference.py).

The command (u1, u2) and V at random free poses of the paper's two worlds agree to 1e-9
relative; the saddles (position, V, θ_d, Hessian eigenvalues) agree; and the paper's two loops
agree within what two integrators at rtol 1e-8 leave (the reference: LSODA; navfield: DOPRI5
and RODAS4).

Run with `.venv-ros/bin/python -m pytest -q tests/reference`.
"""

import importlib.util
import json
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
BIN = REPO / "target" / "release" / "navfield"
WORLDS = {name: REPO / "config" / "worlds" / f"{name}.yaml" for name in ("case1", "case2")}
POSES = 20
COMMAND_RTOL = 1e-9
# Seconds by which the two integrators' runs may differ (observed: under 1e-3 s).
LOOP_TOL_S = 5e-3


def load_reference():
    spec = importlib.util.spec_from_file_location("reference", REPO / "scripts" / "reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


ref = load_reference()


@pytest.fixture(scope="session")
def navfield():
    if not BIN.exists():
        subprocess.run(["cargo", "build", "--release", "--locked"], cwd=REPO, check=True)
    return BIN


def run_json(*args):
    """The last line of a navfield command's output, as JSON."""
    out = subprocess.run([str(a) for a in args], capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def relative(a, b, scale):
    return abs(a - b) / scale


@pytest.mark.parametrize("name", WORLDS)
def test_the_command_and_v_agree_at_random_poses(navfield, name):
    world = ref.load_world(WORLDS[name])
    worst = {"u1": 0.0, "u2": 0.0, "v": 0.0}
    for point in ref.values(world, POSES, seed=11):
        pose = ",".join(repr(c) for c in point["pose"])
        nav = run_json(navfield, "control", "--world", WORLDS[name], f"--pose={pose}")
        norm = math.hypot(nav["u1"], nav["u2"])
        worst["u1"] = max(worst["u1"], relative(point["u1"], nav["u1"], norm))
        worst["u2"] = max(worst["u2"], relative(point["u2"], nav["u2"], norm))
        worst["v"] = max(worst["v"], relative(point["v"], nav["v"], abs(nav["v"])))
    print(f"{name}: max relative difference {worst}")
    assert max(worst.values()) < COMMAND_RTOL, worst


@pytest.mark.parametrize("name", WORLDS)
def test_the_gradient_and_hessian_match_differences_of_the_reference(name):
    # Self-consistency of the reference: V's value path against its analytic gradient, the
    # gradient against its complex-step Hessian.
    world = ref.load_world(WORLDS[name])
    h = 1e-6
    for point in ref.values(world, 5, seed=3):
        x, y, theta = point["pose"]
        q = np.array([x, y, theta - ref.goal_heading(world, theta)])
        for k in range(3):
            dq = np.eye(3)[k] * h
            fd = (ref.potential(world, *(q + dq)) - ref.potential(world, *(q - dq))) / (2 * h)
            assert fd == pytest.approx(point["gradient"][k], rel=1e-6, abs=1e-9)
            g1 = np.array(ref.potential_gradient(world, *(q + dq))[1])
            g0 = np.array(ref.potential_gradient(world, *(q - dq))[1])
            np.testing.assert_allclose((g1 - g0) / (2 * h), np.array(point["hessian"])[:, k],
                                       rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("name", WORLDS)
def test_the_saddles_agree(navfield, name):
    world = ref.load_world(WORLDS[name])
    report = run_json(navfield, "world", "--world", WORLDS[name])
    theirs = [p for p in report["critical_points"] if p["kind"] == "saddle"]
    ours = ref.saddles(world)
    assert len(ours) == len(theirs)
    for s, p in zip(ours, sorted(theirs, key=lambda p: (p["x"], p["y"]))):
        assert math.hypot(s.x - p["x"], s.y - p["y"]) < 1e-8
        assert s.value == pytest.approx(p["v"], rel=1e-12)
        d = ref.wrap(2 * (p["theta_s"] - world.goal[2])) / 2
        assert s.theta_d == pytest.approx(d + math.pi if d <= -math.pi / 2 else d, abs=1e-9)
        _, _, hess = ref.potential_hessian(world, s.x, s.y, 0.0)
        np.testing.assert_allclose(np.linalg.eigvalsh(hess), p["hessian_eigenvalues"],
                                   rtol=1e-7, atol=1e-12)


@pytest.mark.parametrize("name", WORLDS)
def test_the_papers_loops_agree(navfield, name):
    world = ref.load_world(WORLDS[name])
    nav = run_json(navfield, "simulate", "--world", WORLDS[name])
    ours = ref.simulate(world, ref.saddles(world), world.start)
    print(f"{name}: navfield {nav['time_to_goal_s']} s {nav['escape_intervals']}; "
          f"reference {ours['time_to_goal_s']} s {ours['escape_intervals']}")
    assert ours["reached"] and nav["reached"]
    assert ours["saddle_entries"] == nav["saddle_entries"]
    assert ours["time_to_goal_s"] == pytest.approx(nav["time_to_goal_s"], abs=LOOP_TOL_S)
    assert len(ours["escape_intervals"]) == len(nav["escape_intervals"])
    for a, b in zip(ours["escape_intervals"], nav["escape_intervals"]):
        np.testing.assert_allclose(a, b, atol=LOOP_TOL_S)
