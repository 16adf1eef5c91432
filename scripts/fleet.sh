#!/usr/bin/env bash
# N robot pairs (navigator + simulated robot) in one process, each driving to its own goal in
# one world over DDS on loopback; prints arrivals, late control cycles, CPU time and memory.
#
#   scripts/fleet.sh 10                       # 10 robots in config/worlds/room.yaml, seed 1
#   scripts/fleet.sh 50 --json                # the report as JSON
#   scripts/fleet.sh 25 --seed 7 --world config/worlds/case2.yaml --timeout 200
#
# Exit status 0 only if every robot arrived. Further options: target/release/navfield fleet --help
set -euo pipefail
cd "$(dirname "$0")/.."

if [ $# -lt 1 ] || ! [[ "$1" =~ ^[0-9]+$ ]]; then
  echo "usage: scripts/fleet.sh N [navfield fleet options]  (N: number of robots, a positive integer)" >&2
  exit 2
fi
n="$1"
shift

export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST       # discovery stays on this machine
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-43}"
# Per-node start-up lines would be 2N lines of noise; warnings still show.
export RUST_LOG="${RUST_LOG:-warn,rustdds=error,rustdds::network::udp_listener=off,rustdds::discovery::discovery_db=off,rustdds::dds::pubsub=off,ros2_client=error}"

# Each robot pair holds about 250 file descriptors (navfield::ros::fleet::FDS_PER_PAIR): use
# as many as the hard limit allows.
ulimit -n "$(ulimit -Hn)" 2>/dev/null || true

cargo build --release --locked --quiet
echo "fleet: $n robots, ROS_DOMAIN_ID=$ROS_DOMAIN_ID, $(nproc) cores" >&2
exec target/release/navfield fleet --robots "$n" "$@"
