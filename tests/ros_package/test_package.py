"""The installed ROS 2 package: its manifest, its layout in the install space, its executables
found through the ament index as `ros2 run` finds them, and both nodes started from there
with the installed configuration.
"""

from __future__ import annotations

import filecmp
import os
import subprocess
import sys
import tomllib

import pytest
from catkin_pkg.package import parse_package

from conftest import REPO, wait_alive, wait_for_endpoints

ROS2 = REPO / "scripts" / "ros2"
EXECUTABLES = ("navigator", "sim_robot")
LAUNCH_DEPENDS = {"ament_index_python", "launch", "launch_ros"}


def cargo_package() -> dict:
    with open(REPO / "Cargo.toml", "rb") as f:
        return tomllib.load(f)["package"]


def test_package_xml_matches_cargo_toml():
    pkg = parse_package(str(REPO / "package.xml"))  # validates the manifest (format 3)
    cargo = cargo_package()
    assert pkg.package_format == 3
    assert pkg.name == cargo["name"]
    assert pkg.version == cargo["version"]
    assert [str(lic) for lic in pkg.licenses] == [cargo["license"]]
    assert pkg.get_build_type() == "ament_cargo"
    assert len(pkg.maintainers) == 1 and pkg.maintainers[0].email
    exec_depends = {d.name for d in pkg.exec_depends}
    assert LAUNCH_DEPENDS <= exec_depends, "the launch file imports ament_index_python, launch, launch_ros"
    assert not pkg.build_depends and not pkg.buildtool_depends, "cargo builds it; no ROS build dependency"
    assert cargo["metadata"]["ros"]["install_to_share"] == ["config", "launch"]


def test_installed_layout(prefix, share):
    for exe in EXECUTABLES:
        path = prefix / "lib" / "navfield" / exe
        assert path.is_file() and os.access(path, os.X_OK), f"{path} is not an executable file"
    index = prefix / "share" / "ament_index" / "resource_index"
    assert (index / "packages" / "navfield").is_file()
    # Cargo.toml's [package.metadata.ros-env]: no entry that colcon-ros-cargo would patch
    assert not (index / "rust_packages" / "navfield").exists()
    assert filecmp.cmp(share / "package.xml", REPO / "package.xml", shallow=False)
    for folder in ("config", "launch"):
        cmp = filecmp.dircmp(REPO / folder, share / folder)

        def differences(c, where):
            out = [f"{where}/{n}: only in the repository" for n in c.left_only]
            out += [f"{where}/{n}: only installed" for n in c.right_only]
            _, mismatch, errors = filecmp.cmpfiles(c.left, c.right, c.common_files, shallow=False)
            out += [f"{where}/{n}: differs" for n in mismatch + errors]
            for name, sub in c.subdirs.items():
                out += differences(sub, f"{where}/{name}")
            return out

        assert differences(cmp, folder) == []
    assert (share / "launch" / "navfield.launch.py").is_file()
    assert (share / "config" / "worlds" / "case2.yaml").is_file()


def test_ament_index_finds_the_package(prefix, ament_env):
    code = ("from ament_index_python.packages import get_package_prefix, "
            "get_package_share_directory; print(get_package_prefix('navfield')); "
            "print(get_package_share_directory('navfield'))")
    r = subprocess.run([sys.executable, "-c", code], env=ament_env,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == [str(prefix), str(prefix / "share" / "navfield")]


@pytest.mark.parametrize("exe, usage", [("navigator", "Usage: navigator [OPTIONS]"),
                                        ("sim_robot", "Usage: sim_robot [OPTIONS]")])
def test_ros2_run_starts_the_installed_executable(exe, usage, ament_env):
    r = subprocess.run([str(ROS2), "run", "navfield", exe, "--help"], env=ament_env,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 0, r.stderr
    assert usage in r.stdout
    # a bad argument: the node's own message and status (2), passed through ros2 run
    r = subprocess.run([str(ROS2), "run", "navfield", exe, "--ros-args", "--bogus"], env=ament_env,
                       capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert f"{exe}: error:" in r.stderr and "--bogus" in r.stderr
    assert "[ros2run]: Process exited with failure 2" in r.stdout


def test_ros2_run_refuses_what_the_package_does_not_install(ament_env):
    # the multi-command binary needs `--features cli` to be installed (Cargo.toml)
    r = subprocess.run([str(ROS2), "run", "navfield", "navfield"], env=ament_env,
                       capture_output=True, text=True, timeout=30)
    assert (r.returncode, r.stderr.strip()) == (1, "No executable found")


@pytest.mark.time_limit(90)
def test_installed_nodes_start_with_the_installed_configuration(share, processes, peer):
    """Both nodes through `ros2 run`, under /pkgcheck, with the share's parameter files and
    world: the navigator says idle on ~/state, the simulated robot sends odometry."""
    from nav_msgs.msg import Odometry
    from std_msgs.msg import String

    from conftest import rclpy_conftest as rc

    world = share / "config" / "worlds" / "case2.yaml"
    started = {}
    for exe, params in (("sim_robot", "sim_robot.yaml"), ("navigator", "navigator.yaml")):
        started[exe] = processes.start(exe, [
            str(ROS2), "run", "navfield", exe, "--ros-args", "-r", "__ns:=/pkgcheck",
            "--params-file", str(share / "config" / params), "-p", f"world_file:={world}"])
    wait_for_endpoints(peer, started, [
        ("pub", "/pkgcheck/navigator/state", "navigator", "/pkgcheck"),
        ("pub", "/pkgcheck/odom", "sim_robot", "/pkgcheck")])
    state = peer.record(String, "/pkgcheck/navigator/state", rc.qos_latched())
    odom = peer.record(Odometry, "/pkgcheck/odom", rc.qos_reliable(100))
    peer.wait_for(lambda: state.last is not None and len(odom) > 0, 30,
                  lambda: f"no state or odometry from the installed nodes; {peer.graph()}")
    assert state.last.data == "idle"
    for exe, p in started.items():
        wait_alive(p, 0.5, exe, processes.log(exe))
        assert processes.stop(p) == 0, processes.log(exe)
    assert f"world 'case2' ({world})" in processes.log("sim_robot")
