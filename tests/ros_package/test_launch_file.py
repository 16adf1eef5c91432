"""launch/navfield.launch.py, as far as this machine can check it: NOT with ros2 launch.

`launch` and `launch_ros` are not on PyPI, so `ros2 launch` cannot run here. These tests
compile the installed launch file, run its generate_launch_description() against
launch_recorder (a recorder of the few launch APIs the file uses, which derives the command
lines launch_ros 0.28 would start; its docstring says which rules it follows), check every
path and argument those command lines name, and then start the recorded command lines
themselves, unchanged, and look at the nodes from an rclpy peer: names, namespace, the
cmd_vel remap, the parameters the launch file sets, /clock with use_sim_time, a goal driven.
A node that does not accept its command line exits at once with a message, which fails them.
"""

from __future__ import annotations

import py_compile

import pytest
import yaml

import launch_recorder
from conftest import wait_alive, wait_for_endpoints

ARGUMENTS = {"namespace", "world", "navigator_params", "sim_params", "use_sim_time", "autostart",
             "use_simulator", "log_level", "cmd_vel"}


@pytest.fixture
def launch_file(share):
    return share / "launch" / "navfield.launch.py"


@pytest.fixture
def record(launch_file, ament_env, tmp_path, monkeypatch):
    """evaluate(name=value, ...): the recorded launch for those launch arguments, with the
    ament index of the install space (as `source install/setup.bash` gives it)."""
    monkeypatch.setenv("AMENT_PREFIX_PATH", ament_env["AMENT_PREFIX_PATH"])

    def evaluate(**arguments):
        return launch_recorder.evaluate(str(launch_file), arguments, str(tmp_path))

    return evaluate


def test_launch_file_compiles(launch_file, tmp_path):
    py_compile.compile(str(launch_file), cfile=str(tmp_path / "launch.pyc"), doraise=True)


def test_default_command_lines(record, prefix, share):
    launch = record()
    assert set(launch.arguments) == ARGUMENTS
    config = share / "config"
    assert launch.configurations == {
        "namespace": "", "world": str(config / "worlds" / "case2.yaml"),
        "navigator_params": str(config / "navigator.yaml"),
        "sim_params": str(config / "sim_robot.yaml"), "use_sim_time": "false",
        "autostart": "true", "use_simulator": "true", "log_level": "info", "cmd_vel": "cmd_vel"}
    nav, sim = launch.processes
    world = str(config / "worlds" / "case2.yaml")
    for p, exe, params in ((nav, "navigator", "navigator.yaml"), (sim, "sim_robot", "sim_robot.yaml")):
        assert p.cmd[0] == str(prefix / "lib" / "navfield" / exe)
        assert p.parameter_files[0] == str(config / params)
        generated = p.parameter_files[1]
        tail = [] if exe == "sim_robot" else ["-r", "cmd_vel:=cmd_vel"]
        assert p.cmd[1:] == ["--ros-args", "--log-level", "info", "--ros-args",
                             "-r", f"__node:={exe}", "-r", "__ns:=/",
                             "--params-file", str(config / params),
                             "--params-file", generated] + tail
        with open(generated) as f:
            assert yaml.safe_load(f) == p.generated[generated]
    assert nav.generated[nav.parameter_files[1]] == {"/navigator": {"ros__parameters": {
        "world_file": world, "use_sim_time": False, "autostart": True}}}
    assert sim.generated[sim.parameter_files[1]] == {"/sim_robot": {"ros__parameters": {
        "world_file": world, "publish_clock": False, "autostart": True}}}


def test_arguments_change_the_command_lines(record):
    launch = record(namespace="robot1", cmd_vel="cmd_vel_nav", use_sim_time="true",
                    autostart="false", log_level="debug")
    nav, sim = launch.processes
    assert nav.cmd[nav.cmd.index("__ns:=/robot1") - 1] == "-r"
    assert "__ns:=/robot1" in sim.cmd
    assert nav.cmd[-2:] == ["-r", "cmd_vel:=cmd_vel_nav"]
    assert not any(a.startswith("cmd_vel") for a in sim.cmd), "the simulated robot keeps cmd_vel"
    assert nav.cmd[1:4] == ["--ros-args", "--log-level", "debug"]
    assert nav.generated[nav.parameter_files[1]]["/robot1/navigator"]["ros__parameters"] == {
        "world_file": launch.configurations["world"], "use_sim_time": True, "autostart": False}
    assert sim.generated[sim.parameter_files[1]]["/robot1/sim_robot"]["ros__parameters"] == {
        "world_file": launch.configurations["world"], "publish_clock": True, "autostart": False}
    assert [p.executable for p in record(use_simulator="false").processes] == ["navigator"]


def test_bad_launch_arguments_are_refused(record, tmp_path):
    with pytest.raises(launch_recorder.RecorderError, match="does not declare"):
        record(nmespace="robot1")
    with pytest.raises(launch_recorder.RecorderError, match="'maybe' is not one of"):
        record(use_simulator="maybe")
    with pytest.raises(launch_recorder.RecorderError, match="is not a file"):
        record(navigator_params=str(tmp_path / "missing.yaml"))


def start(processes, launch):
    return {p.executable: processes.start(p.executable, p.cmd) for p in launch.processes}


def get_parameters(peer, node: str, names: list[str]) -> dict:
    from rcl_interfaces.srv import GetParameters
    from rclpy.parameter import parameter_value_to_python

    req = GetParameters.Request()
    req.names = names
    resp = peer.call(GetParameters, f"{node}/get_parameters", req, timeout=20)
    return {n: parameter_value_to_python(v) for n, v in zip(names, resp.values)}


@pytest.mark.time_limit(120)
def test_recorded_launch_in_a_namespace_with_a_remap_and_sim_time(record, processes, peer):
    """namespace:=robot1 cmd_vel:=cmd_vel_nav use_sim_time:=true, started as recorded: both
    nodes are /robot1/*, the navigator commands on /robot1/cmd_vel_nav while the simulated
    robot listens on /robot1/cmd_vel, the simulated robot publishes /clock, and the
    parameters are those of the launch file."""
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import String

    from conftest import rclpy_conftest as rc

    launch = record(namespace="robot1", cmd_vel="cmd_vel_nav", use_sim_time="true")
    procs = start(processes, launch)
    wait_for_endpoints(peer, procs, [
        ("pub", "/robot1/cmd_vel_nav", "navigator", "/robot1"),
        ("sub", "/robot1/cmd_vel", "sim_robot", "/robot1"),
        ("pub", "/robot1/navigator/state", "navigator", "/robot1"),
        ("pub", "/clock", "sim_robot", "/robot1"),
        ("srv", "/robot1/navigator/get_parameters", "navigator", "/robot1"),
        ("srv", "/robot1/sim_robot/get_parameters", "sim_robot", "/robot1")])
    state = peer.record(String, "/robot1/navigator/state", rc.qos_latched())
    clock = peer.record(Clock, "/clock", rc.qos_best_effort(10))

    peer.wait_for(lambda: state.last is not None and len(clock) > 0, 30,
                  lambda: "no state or /clock from the recorded launch; " + peer.graph("/clock"))
    assert state.last.data == "idle"
    assert not peer.node.get_publishers_info_by_topic("/robot1/cmd_vel"), "cmd_vel was not remapped"
    world = launch.configurations["world"]
    assert get_parameters(peer, "/robot1/navigator", ["world_file", "use_sim_time", "autostart"]) == {
        "world_file": world, "use_sim_time": True, "autostart": True}
    assert get_parameters(peer, "/robot1/sim_robot", ["world_file", "publish_clock"]) == {
        "world_file": world, "publish_clock": True}
    for exe, p in procs.items():
        wait_alive(p, 0.2, exe, processes.log(exe))
        assert processes.stop(p) == 0, processes.log(exe)


@pytest.mark.time_limit(120)
def test_recorded_default_launch_drives_the_robot(record, processes, peer):
    """The default arguments, started as recorded: the navigator's commands reach the
    simulated robot (cmd_vel) and it moves towards a goal sent on goal_pose."""
    from conftest import rclpy_conftest as rc

    launch = record()
    procs = start(processes, launch)
    wait_for_endpoints(peer, procs, [
        ("pub", "/cmd_vel", "navigator", "/"), ("sub", "/cmd_vel", "sim_robot", "/"),
        ("pub", "/odom", "sim_robot", "/"), ("sub", "/goal_pose", "navigator", "/"),
        ("pub", "/navigator/state", "navigator", "/")])
    robot = rc.Robot(peer, ns="")
    robot.wait_ready(timeout=40)
    assert robot.state_now() == "idle"
    start_pose = robot.pose()
    robot.send_goal(0.0, 0.0, 0.0)

    def moved():
        x, y, _ = robot.pose()
        return (x - start_pose[0]) ** 2 + (y - start_pose[1]) ** 2 > 0.05 ** 2

    peer.wait_for(moved, 20, lambda: f"the robot did not move from {start_pose}; states {robot.states()}")
    for exe, p in procs.items():
        wait_alive(p, 0.2, exe, processes.log(exe))
        assert processes.stop(p) == 0, processes.log(exe)
    assert not any(s.startswith(("refused", "aborted")) for s in robot.states()), robot.states()
