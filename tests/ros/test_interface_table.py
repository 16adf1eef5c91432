"""README's table of names ("Names and remapping") against the nodes' endpoints in the ROS
graph, as rclpy sees them, and package.xml's interface dependencies against the types of
those endpoints.

Both nodes run under /robot1 twice: with the default parameters (the table's rows without
"only with"), and with every "only with" condition met (all rows). The endpoints of each node
(publishers, subscriptions, services, actions) must be exactly the table's, with their types;
conftest's NODE_ENDPOINTS (what the suite waits for) must be among them.
"""

from __future__ import annotations

import importlib
import re

import pytest
from catkin_pkg.package import parse_package
from rclpy.action import graph as action_graph

from conftest import NODE_ENDPOINTS, REPO, WORLDS

NS = "/robot1"
COLLISION_TOPIC = "bumper"
# Conditions of the table's "only with" rows and the parameters that meet them.
CONDITIONS = {
    "`use_sim_time: true`": {"use_sim_time": True},
    "`publish_clock: true`": {"publish_clock": True},
    "`collision_topic` set": {"collision_topic": COLLISION_TOPIC},
}
KINDS = {"publisher", "subscription", "service", "action"}
LAUNCH_DEPENDS = {"ament_index_python", "launch", "launch_ros"}


def table_rows() -> list[dict]:
    """The rows of README's table under "#### Names and remapping"."""
    text = (REPO / "README.md").read_text()
    section = text.split("#### Names and remapping", 1)[1]
    rows, started = [], False
    for line in section.splitlines():
        if line.startswith("| node | name | kind | type |"):
            started = True
            continue
        if not started:
            continue
        if not line.startswith("|"):
            break
        if line.startswith("|---"):
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        assert len(cells) == 5, f"README table row with {len(cells)} cells: {line}"
        node, names, kind, types, note = cells
        assert node in ("navigator", "sim_robot", "both"), line
        assert kind in KINDS, line
        m = re.fullmatch(r"the value of `(\w+)`", names)
        name_list = [None] if m else re.findall(r"`([^`]+)`", names)
        type_list = re.findall(r"`([^`]+)`", types)
        if len(type_list) == 1:
            type_list *= len(name_list)
        assert name_list and len(type_list) == len(name_list), f"names and types do not pair: {line}"
        condition = None
        if note.startswith("only with "):
            condition = note[len("only with "):]
            assert condition in CONDITIONS, f"unknown condition in README: {condition}"
        for n, t in zip(name_list, type_list):
            for who in (("navigator", "sim_robot") if node == "both" else (node,)):
                rows.append({"node": who, "name": n, "kind": kind, "type": t,
                             "condition": condition, "line": line})
    assert rows, "README has no table under '#### Names and remapping'"
    return rows


def resolve(name: str, node: str) -> str:
    if name.startswith("/"):
        return name
    if name.startswith("~/"):
        return f"{NS}/{node}/{name[2:]}"
    return f"{NS}/{name}"


def expected(rows: list[dict], conditions: set) -> set:
    out = set()
    for r in rows:
        if r["condition"] is not None and r["condition"] not in conditions:
            continue
        name = COLLISION_TOPIC if r["name"] is None else r["name"]
        out.add((r["node"], r["kind"], resolve(name, r["node"]), r["type"]))
    return out


def graph_endpoints(peer, node: str) -> set:
    """The node's endpoints; an action's hidden `_action/` topics and services are the action."""
    n = peer.node
    out = set()
    for kind, f in (("publisher", n.get_publisher_names_and_types_by_node),
                    ("subscription", n.get_subscriber_names_and_types_by_node),
                    ("service", n.get_service_names_and_types_by_node)):
        for name, types in f(node, NS):
            if "/_action/" in name:
                continue
            for t in types:
                out.add((node, kind, name, t))
    for name, types in action_graph.get_action_server_names_and_types_by_node(n, node, NS):
        for t in types:
            out.add((node, "action", name, t))
    return out


def hidden_action_types(peer, node: str) -> set:
    n = peer.node
    out = set()
    for f in (n.get_publisher_names_and_types_by_node, n.get_service_names_and_types_by_node):
        for name, types in f(node, NS):
            if "/_action/" in name:
                out.update(types)
    return out


def start(nodes, peer, extra_nav: dict, extra_sim: dict):
    world = WORLDS / "case2.yaml"
    procs = [nodes.sim_robot(world, "--namespace", "robot1", **extra_sim),
             nodes.navigator(world, "--namespace", "robot1", **extra_nav)]
    peer.discover(procs)
    return procs


def compare(peer, rows, conditions) -> None:
    want = expected(rows, conditions)
    got: set = set()

    def complete():
        nonlocal got
        got = graph_endpoints(peer, "navigator") | graph_endpoints(peer, "sim_robot")
        return got == want

    if not peer.spin_until(complete, 15.0):
        missing = sorted(want - got)
        extra = sorted(got - want)
        pytest.fail(f"README's table and the graph differ (conditions {sorted(conditions)}):\n"
                    f"in the table, not in the graph: {missing}\n"
                    f"in the graph, not in the table: {extra}", pytrace=False)


def test_table_rows_parse_and_cover_the_suites_endpoints():
    rows = table_rows()
    listed = {(r["node"], r["kind"], resolve(r["name"], r["node"])) for r in rows if r["name"]}
    kinds = {"pub": "publisher", "sub": "subscription"}
    for node, endpoints in NODE_ENDPOINTS.items():
        for kind, name in endpoints:
            full = name if name.startswith("/") else f"{NS}/{name}"
            assert (node, kinds[kind], full) in listed, f"conftest's {node} {kind} {name} is not in README"


@pytest.mark.time_limit(120)
def test_table_lists_exactly_the_default_endpoints(nodes, peer):
    rows = table_rows()
    start(nodes, peer, {}, {})
    compare(peer, rows, set())


def interface_packages(type_names: set) -> set:
    """The packages of these ROS types (`pkg/msg|srv|action/Name`) and of every type their
    fields use, recursively, read from the rclpy classes."""
    seen_types, packages = set(), set()
    todo = list(type_names)
    while todo:
        t = todo.pop()
        if t in seen_types:
            continue
        seen_types.add(t)
        pkg, kind, name = t.split("/")
        packages.add(pkg)
        module = importlib.import_module(f"{pkg}.{kind}")
        if kind == "msg":
            classes = [getattr(module, name)]
        elif kind == "srv":
            cls = getattr(module, name)
            classes = [cls.Request, cls.Response]
        else:
            base = name.split("_")[0]
            cls = getattr(module, base)
            classes = [cls.Goal, cls.Result, cls.Feedback, cls.Impl.SendGoalService.Request,
                       cls.Impl.SendGoalService.Response, cls.Impl.GetResultService.Request,
                       cls.Impl.GetResultService.Response, cls.Impl.FeedbackMessage,
                       cls.Impl.CancelGoalService.Request, cls.Impl.CancelGoalService.Response,
                       cls.Impl.GoalStatusMessage]
        for c in classes:
            for field_type in c.get_fields_and_field_types().values():
                for ref_pkg, ref in re.findall(r"([a-z0-9_]+)/([A-Za-z0-9_]+)", field_type):
                    # an action's goal, result and feedback are `pkg/Action_Goal` in its messages
                    part = re.fullmatch(r"[A-Za-z0-9]+_(Goal|Result|Feedback)", ref)
                    todo.append(f"{ref_pkg}/{'action' if part else 'msg'}/{ref}")
    return packages


@pytest.mark.time_limit(120)
def test_table_and_package_xml_with_every_condition(nodes, peer):
    """Every "only with" condition met: the table lists exactly the endpoints, and
    package.xml's interface exec_depends are exactly the packages of their types (and of the
    types inside them: Header's builtin_interfaces, Marker's sensor_msgs, the action's
    unique_identifier_msgs, ...)."""
    rows = table_rows()
    nav = {**CONDITIONS["`use_sim_time: true`"], **CONDITIONS["`collision_topic` set"]}
    start(nodes, peer, nav, CONDITIONS["`publish_clock: true`"])
    compare(peer, rows, set(CONDITIONS))
    types = {t for (_, _, _, t) in expected(rows, set(CONDITIONS))}
    hidden = hidden_action_types(peer, "navigator")
    assert any(t.endswith("_SendGoal") for t in hidden), f"no action services in the graph: {hidden}"
    used = interface_packages(types | hidden)
    pkg = parse_package(str(REPO / "package.xml"))
    declared = {d.name for d in pkg.exec_depends} - LAUNCH_DEPENDS
    assert declared == used, (f"package.xml's interface exec_depends differ from the packages the "
                              f"nodes' types use: missing {sorted(used - declared)}, "
                              f"extra {sorted(declared - used)}")
