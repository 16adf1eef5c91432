#!/usr/bin/env bash
# The ROS 2 package (package.xml, Cargo.toml's [package.metadata.ros], launch/), built and
# checked as far as this machine allows without a ROS 2 installation:
#
#  1. colcon with colcon-ros-cargo and cargo-ament-build from PyPI, pinned, in the git-ignored
#     venv .venv-colcon (made once; refreshed when the pins change);
#  2. a colcon workspace target/ros-package/ws with the repository as src/navfield;
#  3. `colcon build --cargo-args --release`, as README's "In a ROS 2 workspace" says, with
#     AMENT_PREFIX_PATH naming the rclpy venv (.venv-ros: the interface packages the nodes
#     speak, where a ROS installation would be sourced);
#  4. a second `colcon build` with install/setup.bash sourced (the usual rebuild), checking
#     that colcon-ros-cargo's .cargo/config.toml patches nothing;
#  5. tests/ros_package with the rclpy venv: the manifest, the installed layout, the ament
#     index, `ros2 run` (scripts/ros2), both nodes started from the install with the
#     installed configuration, and the launch file, which is compiled and evaluated by a
#     recorder of the launch API because `launch`/`launch_ros` are not on PyPI: `ros2 launch`
#     itself is NOT run here (tests/ros_package/launch_recorder.py says what it does).
#
# By default the workspace's build/navfield is the repository's cargo target directory
# (CARGO_TARGET_DIR or target/), so colcon's `cargo build --release` finds what
# `cargo build --release` built and takes seconds (colcon leaves its colcon_build.rc and
# colcon_command_prefix_build.sh* there). Then cargo runs in the repository itself,
# so it does not read the workspace's .cargo/config.toml; step 4 reads it.
# `--copy` builds as a clone in ws/src would: the repository's files (those git tracks or
# does not ignore) copied to target/ros-package/copy-ws/src/navfield, built in that
# workspace's own build/ (a full release build the first time; kept for the next run).
#
# Needs: cargo, python3 with venv, the rclpy venv (scripts/setup_ros_python.sh makes it).
# Anything it cannot do is a failure (exit status 1); it skips nothing.
set -euo pipefail
cd "$(dirname "$0")/.."
REPO="$(pwd)"

# DDS discovery stays on this machine (loopback only): the tests start both nodes.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST

die() {
  echo "check_ros_package.sh: ERROR: $*" >&2
  exit 1
}
say() {
  echo "check_ros_package.sh: $*" >&2
}

mode=reuse
case "${1:-}" in
  "") ;;
  --copy) mode=copy ;;
  *) die "unknown argument '$1' (usage: scripts/check_ros_package.sh [--copy])" ;;
esac

command -v cargo >/dev/null 2>&1 || die "cargo not found; install a Rust toolchain first"
ROS_PY="$REPO/.venv-ros/bin/python"
[[ -x "$ROS_PY" ]] || die "$ROS_PY is missing: run scripts/setup_ros_python.sh first"
PYTHON="${PYTHON:-python3}"
command -v "$PYTHON" >/dev/null 2>&1 || die "'$PYTHON' not found"

# ------------------------------------------------------------------ 1. colcon, pinned
# What `pip install colcon-common-extensions==0.3.0 colcon-ros-cargo==0.2.0` resolved to
# (pip freeze) when this script was written; colcon-ros-cargo brings cargo-ament-build as a
# PyPI wheel (the crate's own binary, built by its maintainers with maturin), the same
# version as `cargo install cargo-ament-build --locked --version 0.1.11` would build. To move
# on, run that pip install in a scratch venv and copy its `pip freeze` here.
REQUIREMENTS="$(cat <<'EOF'
colcon-common-extensions==0.3.0
colcon-ros-cargo==0.2.0
cargo-ament-build==0.1.11
colcon-argcomplete==0.3.3
colcon-bash==0.5.0
colcon-cargo==0.2.0
colcon-cd==0.1.1
colcon-cmake==0.2.30
colcon-core==0.21.3
colcon-defaults==0.2.9
colcon-devtools==0.3.0
colcon-library-path==0.2.1
colcon-metadata==0.3.1
colcon-notification==0.3.3
colcon-output==0.2.15
colcon-package-information==0.4.1
colcon-package-selection==0.2.10
colcon-parallel-executor==0.4.0
colcon-pkg-config==0.1.0
colcon-powershell==0.5.0
colcon-python-setup-py==0.2.9
colcon-recursive-crawl==0.2.3
colcon-ros==0.5.0
colcon-test-result==0.3.8
colcon-zsh==0.5.0
argcomplete==3.9.1
catkin-pkg==1.1.1
coverage==7.18.0
distlib==0.4.5
docutils==0.23.1
empy==4.2.1
iniconfig==2.3.1
notify2==0.3.1
packaging==26.4
pluggy==1.7.0
Pygments==2.21.0
pyparsing==3.3.4
pytest==9.2.0
pytest-cov==7.1.0
pytest-repeat==0.9.4
pytest-rerunfailures==16.7
python-dateutil==4.0.0
PyYAML==6.0.5
setuptools==65.5.0
toml==0.10.2
tzdata==2026.6
EOF
)"
VENV="$REPO/.venv-colcon"
STAMP="$VENV/.navfield-colcon-stamp"
PY_VERSION="$("$PYTHON" -c 'import sys; print("%d.%d.%d" % sys.version_info[:3])')"
WANT="$(printf '%s\npython=%s\n' "$REQUIREMENTS" "$PY_VERSION" | sha256sum | cut -d' ' -f1)"
t0=$SECONDS
if [[ -x "$VENV/bin/colcon" && -x "$VENV/bin/cargo-ament-build" && -f "$STAMP" \
      && "$(cat "$STAMP")" == "$WANT" ]]; then
  say "$VENV is up to date"
else
  git check-ignore -q "$VENV" 2>/dev/null \
    || say "WARNING: $VENV is not git-ignored; add '/.venv-colcon' to .gitignore"
  say "building $VENV (python $PY_VERSION)"
  rm -f "$STAMP"
  "$PYTHON" -m venv --clear "$VENV" || die "'$PYTHON -m venv' failed (apt-get install python3-venv)"
  printf '%s\n' "$REQUIREMENTS" >"$VENV/requirements-colcon.txt"
  PIP_DISABLE_PIP_VERSION_CHECK=1 "$VENV/bin/python" -m pip install --no-input -q \
      --only-binary=:all: --no-binary=empy -r "$VENV/requirements-colcon.txt" \
    || die "pip could not install the pinned colcon packages (no network to PyPI?)"
  echo "$WANT" >"$STAMP"
fi
"$VENV/bin/cargo-ament-build" --help >/dev/null || die "cargo-ament-build from $VENV does not run"
say "colcon venv: $((SECONDS - t0)) s"

# ------------------------------------------------------------------ 2. the workspace
TARGET="${CARGO_TARGET_DIR:-$REPO/target}"
case "$TARGET" in /*) ;; *) TARGET="$REPO/$TARGET" ;; esac
if [[ "$mode" == reuse ]]; then
  WS="$REPO/target/ros-package/ws"
  rm -rf "$WS"
  mkdir -p "$WS/src" "$WS/build" "$TARGET"
  ln -s "$REPO" "$WS/src/navfield"
  ln -s "$TARGET" "$WS/build/navfield"
else
  WS="$REPO/target/ros-package/copy-ws"
  rm -rf "$WS/src" "$WS/install" "$WS/log" "$WS/.cargo"
  mkdir -p "$WS/src/navfield"
  # tar keeps the files' times, so that cargo finds a kept build/ up to date.
  git ls-files -z --cached --others --exclude-standard \
    | (cd "$REPO" && tar --null -T - --ignore-failed-read -cf -) \
    | tar -xf - -C "$WS/src/navfield" \
    || die "could not copy the repository into $WS/src/navfield"
fi

# ------------------------------------------------------------------ 3. colcon build
colcon_build() {
  (cd "$WS" && PATH="$VENV/bin:$PATH" "$VENV/bin/colcon" build \
     --event-handlers desktop_notification- --cargo-args --release)
}
t0=$SECONDS
AMENT_PREFIX_PATH="$REPO/.venv-ros" colcon_build || die "colcon build failed (log in $WS/log)"
say "colcon build ($mode): $((SECONDS - t0)) s"
[[ -x "$WS/install/navfield/lib/navfield/navigator" ]] \
  || die "colcon build installed no $WS/install/navfield/lib/navfield/navigator"

# ------------------------------------------------------------------ 4. rebuild, sourced
# colcon-ros-cargo writes .cargo/config.toml in the workspace: a [patch.crates-io] entry for
# each Rust package of the sourced prefixes that registered itself (`rust_packages`).
no_patches() {
  local config="$WS/.cargo/config.toml"
  [[ -f "$config" ]] || die "colcon-ros-cargo wrote no $config"
  "$VENV/bin/python" - "$config" <<'EOF' || die "$config: colcon-ros-cargo patched crates (above)"
import sys, toml
patches = toml.load(sys.argv[1]).get("patch", {}).get("crates-io", {})
if patches:
    sys.exit("patches: %r" % patches)
EOF
}
no_patches
t0=$SECONDS
# shellcheck disable=SC1091 # written by colcon
( set +u; source "$WS/install/setup.bash"; export AMENT_PREFIX_PATH="$AMENT_PREFIX_PATH:$REPO/.venv-ros"
  colcon_build ) || die "the second colcon build (install/setup.bash sourced) failed"
no_patches
say "colcon build again, install sourced: $((SECONDS - t0)) s"

# `ros2 run` as a user types it after sourcing the install space
# shellcheck disable=SC1091
out="$( set +u; source "$WS/install/setup.bash"; "$REPO/scripts/ros2" run navfield navigator --help )" \
  || die "scripts/ros2 run navfield navigator --help failed after sourcing $WS/install/setup.bash"
grep -q '^Usage: navigator \[OPTIONS\]' <<<"$out" \
  || die "ros2 run navfield navigator --help printed no usage line:
$out"

# ------------------------------------------------------------------ 5. the tests
t0=$SECONDS
status=0
NAVFIELD_ROS_INSTALL="$WS/install" "$ROS_PY" -m pytest -q -p no:cacheprovider tests/ros_package \
  || status=$?
say "tests/ros_package: $((SECONDS - t0)) s"
if [[ "$status" -eq 5 ]]; then
  die "tests/ros_package collected no tests"
fi
[[ "$status" -eq 0 ]] || die "tests/ros_package failed (status $status)"
say "the ROS 2 package checks passed ($mode)"
