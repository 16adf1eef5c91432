#!/usr/bin/env bash
# The demo: builds navfield, starts the simulated robot and the navigator on one of the
# paper's worlds over ROS 2 (DDS on loopback only), sends the goal, shows progress, and
# plots the path actually driven. Exit status 0 only if the robot arrived without collision.
#
#   scripts/demo.sh                                  # Case 2 of the paper, goal (0, 0, 0)
#   WORLD=config/worlds/case1.yaml START=-3.85,0.3,0 scripts/demo.sh
#   GOAL=-0.5,2.5,1.0 SPEED=8 scripts/demo.sh        # another goal, 8x faster than real time
#   ROBOT=config/robots/small_base.yaml TOLERANCE=0.05 scripts/demo.sh
#                                  # a real base (limits, lag, noisy odometry), 5 cm / 0.05 rad
set -euo pipefail
cd "$(dirname "$0")/.."

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST       # discovery stays on this machine
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
WORLD="${WORLD:-config/worlds/case2.yaml}"
GOAL="${GOAL:-0,0,0}"
START="${START:-}"                                    # default: the world file's start
SPEED="${SPEED:-4}"                                   # simulated seconds per wall second
OUT="${OUT:-out/demo}"
TIMEOUT="${TIMEOUT:-300}"
ROBOT="${ROBOT:-}"                                    # a robot profile for both nodes
TOLERANCE="${TOLERANCE:-0.01}"                        # the navigator's goal tolerances, m and rad
robot=()
if [ -n "$ROBOT" ]; then robot=(--robot "$ROBOT"); fi

cargo build --release --locked --quiet
bin=target/release/navfield
mkdir -p "$OUT"

initial=""
if [ -n "$START" ]; then initial="    initial_pose: [${START}]"; fi
cat > "$OUT/sim_robot.yaml" <<YAML
/**:
  ros__parameters:
    publish_clock: true
    speed_factor: ${SPEED}
${initial}
YAML
cat > "$OUT/navigator.yaml" <<YAML
/**:
  ros__parameters:
    use_sim_time: true
    xy_goal_tolerance: ${TOLERANCE}
    yaw_goal_tolerance: ${TOLERANCE}
YAML

pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -INT "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
}
trap cleanup EXIT

"$bin" sim-robot --world "$WORLD" "${robot[@]}" --params-file "$OUT/sim_robot.yaml" >"$OUT/sim_robot.log" 2>&1 &
pids+=($!)
"$bin" navigator --world "$WORLD" "${robot[@]}" --params-file "$OUT/navigator.yaml" >"$OUT/navigator.log" 2>&1 &
pids+=($!)

IFS=, read -r gx gy gth <<<"$GOAL"
echo "demo: world $WORLD, goal ($gx, $gy, $gth), ${SPEED}x real time, ROS_DOMAIN_ID=$ROS_DOMAIN_ID"
# The watcher starts first, so that it records the path from the start pose.
"$bin" watch --goal="$GOAL" --world "$WORLD" --plot "$OUT/demo.png" --timeout "$TIMEOUT" --progress 1 \
  >"$OUT/result.json" &
watcher=$!
sleep 1
"$bin" goal -- "$gx" "$gy" "$gth"
status=0
wait "$watcher" || status=$?
cat "$OUT/result.json"
if [ "$status" -eq 0 ]; then
  echo "demo: arrived without collision; the driven path is in $OUT/demo.png, logs in $OUT/"
else
  echo "demo: FAILED (see $OUT/navigator.log and $OUT/sim_robot.log)" >&2
fi
exit "$status"
