#!/usr/bin/env bash
# The whole test suite, from a fresh clone: sets up what it needs, then runs the Rust tests
# (library, offline simulations, both nodes over DDS), the ROS 2 package check (colcon) and the
# rclpy suite (a real ROS 2 peer).
set -euo pipefail
cd "$(dirname "$0")/.."

# DDS discovery stays on this machine (loopback only), for every test that starts a participant.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

if ! command -v cargo >/dev/null 2>&1; then
  echo "test.sh: cargo not found; install a Rust toolchain (rustup) first" >&2
  exit 1
fi

start=$(date +%s)
# Each phase's wall time, on stderr, so that a slow suite shows where its time goes.
phase() {
  local t0
  t0=$(date +%s)
  "$@"
  echo "test.sh: $* took $(( $(date +%s) - t0 )) s" >&2
}
# The rclpy venv (mostly downloads) is made while cargo compiles; its log is shown if it fails.
venv_log=$(mktemp)
venv_time=$(mktemp)
(
  t0=$(date +%s)
  scripts/setup_ros_python.sh
  echo "$(( $(date +%s) - t0 ))" >"$venv_time"
) >"$venv_log" 2>&1 &
venv_pid=$!
trap 'kill "$venv_pid" 2>/dev/null || true; rm -f "$venv_log" "$venv_time"' EXIT

# One feature set for the build and the tests (Cargo.toml says how), so the tests compile only
# the test harnesses and the dev-dependencies on top of the build.
phase cargo build --release --locked
# The core alone (model, control, sim): no ros2-client, rustdds, tokio, plotters or clap.
# (Its dependencies are built a second time here, with the fewer features they have without
# the middleware; `cargo check` instead saved nothing overall: the dev-dependencies it leaves
# unbuilt are then built by the full `cargo test`.)
phase cargo test --release --locked --no-default-features --lib
phase cargo test --release --locked
phase cargo bench --locked --bench core -- --test  # each benchmark once: a smoke test, no timing
# The random-world benchmark in quick mode: 3 worlds, 4 starts, continuous and 20 Hz.
phase target/release/navfield bench-worlds --worlds 3 --starts 4 --rates 20

if ! wait "$venv_pid"; then
  cat "$venv_log" >&2
  echo "test.sh: scripts/setup_ros_python.sh failed" >&2
  exit 1
fi
echo "test.sh: scripts/setup_ros_python.sh (alongside cargo) took $(cat "$venv_time") s" >&2

# The ROS 2 package: colcon build (colcon-ros-cargo from PyPI, reusing the release build
# above), the install space, ros2 run through the ament index, both installed nodes, and the
# launch file as far as it can be checked without ros2 launch. Fails if any of it cannot run.
phase scripts/check_ros_package.sh

# navfield against the independent Python reference (scripts/reference.py, numpy and scipy):
# the command and V at random poses, the saddles and the paper's two loops.
phase .venv-ros/bin/python -m pytest -q tests/reference

# The rclpy suite. No test collected (pytest's exit 5) is a failure, not a pass.
status=0
t0=$(date +%s)
.venv-ros/bin/python -m pytest -q tests/ros || status=$?
echo "test.sh: the rclpy suite took $(( $(date +%s) - t0 )) s" >&2
if [ "$status" -eq 5 ]; then
  echo "test.sh: the rclpy suite collected no tests" >&2
  exit 1
fi
[ "$status" -eq 0 ] || exit "$status"
echo "test.sh: all tests passed in $(( $(date +%s) - start )) s"
