"""A recorder of the launch API, to read launch/navfield.launch.py without ROS 2's launch.

NOT ros2 launch. The packages `launch` and `launch_ros` are not on PyPI, so they cannot be
installed here, and nothing in this repository runs `ros2 launch`. This module stands in for
the few parts of their API that the launch file uses (`LaunchDescription`,
`DeclareLaunchArgument`, `LaunchConfiguration`, `IfCondition`, `launch_ros.actions.Node`;
`ament_index_python` is the real one) and turns the description into the command lines
launch_ros would start, following the rules of launch_ros 0.28.0's `Node` action and launch's
`DeclareLaunchArgument`, `LaunchConfiguration` and `IfCondition`, as read in their sources:

- the executable: `<package prefix>/lib/<package>/<executable>`, found through the ament
  index (`ExecutableInPackage`), which must exist and be executable;
- then `arguments`, then `--ros-args` and `ros_arguments` if given, then `--ros-args`,
  `-r __node:=NAME` (if `name`), `-r __ns:=NS` (the namespace made absolute: `''` is `/`),
  one `--params-file FILE` per entry of `parameters` (a path as it is; a dictionary written
  to a temporary file `{NODE: {ros__parameters: {...}}}` with NODE the node's full name when
  both name and namespace are given, else `/**`, each value read as YAML from its text as
  launch_ros does), then `-r FROM:=TO` per remapping;
- a launch argument set on the command line (`name:=value`) wins over its default; one
  without a default that is not set is an error; `IfCondition` accepts true/1/false/0.

It is stricter than launch where that finds mistakes: an argument that the file does not
declare, a parameter file that does not exist, or an API the recorder does not know are
errors (launch would ignore the first and only warn about the second). It does not start
the processes; the tests that use it start the recorded command lines themselves.
"""

from __future__ import annotations

import os
import shutil
import sys
import tempfile
import types
from dataclasses import dataclass, field
from typing import Optional

import yaml


class RecorderError(Exception):
    """The launch file cannot be read as launch would read it."""


# --------------------------------------------------------------------- the recorded API

class Substitution:
    def perform(self, context: "Context") -> str:
        raise NotImplementedError


class LaunchConfiguration(Substitution):
    def __init__(self, variable_name, default=None):
        if not isinstance(variable_name, str):
            raise RecorderError("LaunchConfiguration: only a plain name is supported here")
        self.name = variable_name
        self.default = default

    def perform(self, context):
        if self.name in context.configurations:
            return context.configurations[self.name]
        if self.default is None:
            raise RecorderError(f"launch configuration '{self.name}' does not exist")
        return perform(context, self.default)


class DeclareLaunchArgument:
    def __init__(self, name, *, default_value=None, description="", choices=None, **kwargs):
        if kwargs:
            raise RecorderError(f"DeclareLaunchArgument({name}): unsupported {sorted(kwargs)}")
        self.name = name
        self.default_value = default_value
        self.description = description
        self.choices = choices


class IfCondition:
    def __init__(self, predicate_expression):
        self.expression = predicate_expression

    def evaluate(self, context) -> bool:
        text = perform(context, self.expression).strip().lower()
        if text in ("true", "1"):
            return True
        if text in ("false", "0"):
            return False
        raise RecorderError(
            f"IfCondition: '{text}' is not one of true, 1, false, 0 (launch refuses it)")


class LaunchDescription:
    def __init__(self, initial_entities=None):
        self.entities = list(initial_entities or [])


class Node:
    KNOWN = {"executable", "package", "name", "namespace", "parameters", "remappings",
             "ros_arguments", "arguments", "condition", "output", "emulate_tty", "respawn",
             "respawn_delay"}

    def __init__(self, **kwargs):
        unknown = set(kwargs) - self.KNOWN
        if unknown:
            raise RecorderError(f"Node: arguments this recorder does not know: {sorted(unknown)}")
        if "executable" not in kwargs or "package" not in kwargs:
            raise RecorderError("Node: package and executable are needed here")
        self.kwargs = kwargs


def perform(context, value) -> str:
    """launch's perform_substitutions for a text, a substitution or a list of them."""
    if isinstance(value, str):
        return value
    if isinstance(value, Substitution):
        return value.perform(context)
    if isinstance(value, (list, tuple)):
        return "".join(perform(context, v) for v in value)
    raise RecorderError(f"not a substitution: {value!r}")


# --------------------------------------------------------------------- evaluation

@dataclass
class Context:
    configurations: dict = field(default_factory=dict)


@dataclass
class Process:
    """One process launch_ros would start."""
    package: str
    executable: str
    name: Optional[str]
    namespace: str
    cmd: list
    parameter_files: list      # the --params-file arguments, in order
    generated: dict            # generated parameter file -> its content (parsed)


@dataclass
class Launch:
    arguments: dict            # declared name -> DeclareLaunchArgument
    configurations: dict       # name -> value after the command line and the defaults
    processes: list


def _namespace(expanded: Optional[str]) -> Optional[str]:
    """launch_ros: prefix_namespace(None, ns) then make_namespace_absolute."""
    if expanded is None:
        return None
    ns = expanded if expanded == "/" else expanded.rstrip("/")
    return ns if ns.startswith("/") else "/" + ns


def _full_name(ns: str, name: str) -> str:
    return ("" if ns == "/" else ns) + "/" + name


def _parameter_value(context, name, value):
    """launch_ros's evaluate_parameter_dict for one value."""
    if isinstance(value, (bool, int, float)):
        return value
    text = perform(context, value)
    if text == "":
        text = "''"
    try:
        v = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise RecorderError(f"parameter {name}: '{text}' is not YAML ({e})")
    if isinstance(v, (bool, int, float, str)):
        return v
    raise RecorderError(f"parameter {name}: {type(v).__name__} values are not supported here")


def _executable(package, executable):
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError as e:
        raise RecorderError(f"package '{package}' not found in the ament index ({e})")
    libexec = os.path.join(prefix, "lib", package)
    if not os.path.exists(libexec):
        raise RecorderError(f"package '{package}' found at '{prefix}', but libexec directory "
                            f"'{libexec}' does not exist")
    found = shutil.which(executable, path=libexec)
    if found is None:
        raise RecorderError(f"executable '{executable}' not found in '{libexec}'")
    return found


def _node_process(context, node: Node, tmpdir: str) -> Process:
    k = node.kwargs
    package = perform(context, k["package"])
    executable = perform(context, k["executable"])
    cmd = [_executable(package, executable)]
    cmd += [perform(context, a) for a in k.get("arguments") or []]
    if k.get("ros_arguments") is not None:
        cmd += ["--ros-args"] + [perform(context, a) for a in k["ros_arguments"]]
    cmd += ["--ros-args"]
    name = perform(context, k["name"]) if k.get("name") is not None else None
    if name is not None:
        cmd += ["-r", f"__node:={name}"]
    namespace = _namespace(perform(context, k["namespace"]) if k.get("namespace") is not None
                           else None)
    if namespace is not None:
        cmd += ["-r", f"__ns:={namespace}"]
    files, generated = [], {}
    for entry in k.get("parameters") or []:
        if isinstance(entry, dict):
            params = {perform(context, key): _parameter_value(context, key, v)
                      for key, v in entry.items()}
            key = (_full_name(namespace, name) if name is not None and namespace is not None
                   else "/**")
            content = {key: {"ros__parameters": params}}
            fd, path = tempfile.mkstemp(prefix="launch_params_", dir=tmpdir)
            with os.fdopen(fd, "w") as f:
                yaml.dump(content, f, default_flow_style=False)
            generated[path] = content
        else:
            path = perform(context, entry)
            if not os.path.isfile(path):
                raise RecorderError(f"{executable}: parameter file '{path}' is not a file")
        files.append(path)
        cmd += ["--params-file", path]
    for src, dst in k.get("remappings") or []:
        cmd += ["-r", f"{perform(context, src)}:={perform(context, dst)}"]
    return Process(package, executable, name, namespace or "/", cmd, files, generated)


def _fake_modules():
    """The modules the launch file imports, holding the recorder's classes."""
    mods = {}
    for name in ("launch", "launch.actions", "launch.conditions", "launch.substitutions",
                 "launch_ros", "launch_ros.actions"):
        mods[name] = types.ModuleType(name)
    mods["launch"].LaunchDescription = LaunchDescription
    mods["launch.actions"].DeclareLaunchArgument = DeclareLaunchArgument
    mods["launch.conditions"].IfCondition = IfCondition
    mods["launch.substitutions"].LaunchConfiguration = LaunchConfiguration
    mods["launch_ros.actions"].Node = Node
    mods["launch"].actions = mods["launch.actions"]
    mods["launch"].conditions = mods["launch.conditions"]
    mods["launch"].substitutions = mods["launch.substitutions"]
    mods["launch_ros"].actions = mods["launch_ros.actions"]
    return mods


def load_description(path: str) -> LaunchDescription:
    """Runs the launch file's generate_launch_description() against the recorder."""
    saved = {n: sys.modules.get(n) for n in _fake_modules()}
    sys.modules.update(_fake_modules())
    try:
        namespace = {"__file__": path, "__name__": "navfield_launch_file"}
        with open(path) as f:
            code = compile(f.read(), path, "exec")
        exec(code, namespace)
        description = namespace["generate_launch_description"]()
    finally:
        for n, m in saved.items():
            if m is None:
                sys.modules.pop(n, None)
            else:
                sys.modules[n] = m
    if not isinstance(description, LaunchDescription):
        raise RecorderError("generate_launch_description() did not return a LaunchDescription")
    return description


def evaluate(path: str, launch_arguments: dict, tmpdir: str) -> Launch:
    """The processes `ros2 launch <path> name:=value ...` would start, in order."""
    description = load_description(path)
    context = Context(dict(launch_arguments))
    declared, processes = {}, []
    for entity in description.entities:
        if isinstance(entity, DeclareLaunchArgument):
            declared[entity.name] = entity
            if entity.name not in context.configurations:
                if entity.default_value is None:
                    raise RecorderError(f'Required launch argument "{entity.name}" was not provided.')
                context.configurations[entity.name] = perform(context, entity.default_value)
            value = context.configurations[entity.name]
            if entity.choices is not None and value not in entity.choices:
                raise RecorderError(f'Argument "{entity.name}" provided value "{value}" is not '
                                    f"valid. Valid options are: {entity.choices}")
        elif isinstance(entity, Node):
            condition = entity.kwargs.get("condition")
            if condition is not None and not condition.evaluate(context):
                continue
            processes.append(_node_process(context, entity, tmpdir))
        else:
            raise RecorderError(f"an entity this recorder does not know: {entity!r}")
    unknown = set(launch_arguments) - set(declared)
    if unknown:
        raise RecorderError(f"launch arguments the file does not declare: {sorted(unknown)}")
    return Launch(declared, context.configurations, processes)
