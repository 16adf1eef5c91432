#!/usr/bin/env python3
"""Print the field layout of every ROS 2 message type that src/ros/msg.rs mirrors,
as rclpy's generated classes define it, and compare it with msg.rs.

Run it with the venv made by scripts/setup_ros_python.sh:

    .venv-ros/bin/python scripts/check_msg_layout.py            # print + compare
    .venv-ros/bin/python scripts/check_msg_layout.py --print-only
    .venv-ros/bin/python scripts/check_msg_layout.py --golden   # CDR test vectors

For each type it prints `get_fields_and_field_types()` (field order is the
.msg order, which is the CDR wire order). It then parses msg.rs (every struct
whose doc comment is a link `[pkg/msg/Type](...)`), maps the Rust field types
to ROS type names and reports every difference; the exit code is 1 if there
is any.

Two things the Python classes do not show:
* An empty message or service part (std_srvs/Empty request and response,
  std_srvs/Trigger request) has no fields in Python, but its C/IDL definition
  (share/std_srvs/srv/*.idl) and so its wire form has one member,
  `uint8 structure_needs_at_least_one_member`. msg.rs carries that member; this
  script counts a struct whose only field is that member as empty.
* tf2_msgs is not on PyPI. Its TFMessage is compared with the definition of
  ros2/geometry2 tf2_msgs/msg/TFMessage.msg, written out below.

`--golden` prints rclpy's CDR serialization (hex, with the 4-byte
encapsulation header) of the sample messages that the unit tests in msg.rs
deserialize; padding bytes in Fast DDS output are not zeroed, so those tests
compare values, not bytes.
"""

import argparse
import glob
import importlib
import os
import re
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
DEFAULT_RS = os.path.join(HERE, "..", "src", "ros", "msg.rs")

# (ROS type, python module, python class). Order: as in msg.rs.
MIRRORED = [
    ("builtin_interfaces/msg/Time", "builtin_interfaces.msg", "Time"),
    ("builtin_interfaces/msg/Duration", "builtin_interfaces.msg", "Duration"),
    ("std_msgs/msg/Header", "std_msgs.msg", "Header"),
    ("std_msgs/msg/String", "std_msgs.msg", "String"),
    ("std_msgs/msg/Float64", "std_msgs.msg", "Float64"),
    ("std_msgs/msg/Bool", "std_msgs.msg", "Bool"),
    ("std_msgs/msg/ColorRGBA", "std_msgs.msg", "ColorRGBA"),
    ("geometry_msgs/msg/Vector3", "geometry_msgs.msg", "Vector3"),
    ("geometry_msgs/msg/Point", "geometry_msgs.msg", "Point"),
    ("geometry_msgs/msg/Quaternion", "geometry_msgs.msg", "Quaternion"),
    ("geometry_msgs/msg/Pose", "geometry_msgs.msg", "Pose"),
    ("geometry_msgs/msg/PoseStamped", "geometry_msgs.msg", "PoseStamped"),
    ("geometry_msgs/msg/PoseWithCovariance", "geometry_msgs.msg", "PoseWithCovariance"),
    ("geometry_msgs/msg/PoseWithCovarianceStamped", "geometry_msgs.msg", "PoseWithCovarianceStamped"),
    ("geometry_msgs/msg/Twist", "geometry_msgs.msg", "Twist"),
    ("geometry_msgs/msg/TwistStamped", "geometry_msgs.msg", "TwistStamped"),
    ("geometry_msgs/msg/TwistWithCovariance", "geometry_msgs.msg", "TwistWithCovariance"),
    ("geometry_msgs/msg/Transform", "geometry_msgs.msg", "Transform"),
    ("geometry_msgs/msg/TransformStamped", "geometry_msgs.msg", "TransformStamped"),
    ("nav_msgs/msg/MapMetaData", "nav_msgs.msg", "MapMetaData"),
    ("nav_msgs/msg/OccupancyGrid", "nav_msgs.msg", "OccupancyGrid"),
    ("nav_msgs/msg/Odometry", "nav_msgs.msg", "Odometry"),
    ("nav_msgs/msg/Path", "nav_msgs.msg", "Path"),
    ("sensor_msgs/msg/CompressedImage", "sensor_msgs.msg", "CompressedImage"),
    ("visualization_msgs/msg/UVCoordinate", "visualization_msgs.msg", "UVCoordinate"),
    ("visualization_msgs/msg/MeshFile", "visualization_msgs.msg", "MeshFile"),
    ("visualization_msgs/msg/Marker", "visualization_msgs.msg", "Marker"),
    ("visualization_msgs/msg/MarkerArray", "visualization_msgs.msg", "MarkerArray"),
    ("rosgraph_msgs/msg/Clock", "rosgraph_msgs.msg", "Clock"),
    ("tf2_msgs/msg/TFMessage", "tf2_msgs.msg", "TFMessage"),
    ("diagnostic_msgs/msg/KeyValue", "diagnostic_msgs.msg", "KeyValue"),
    ("diagnostic_msgs/msg/DiagnosticStatus", "diagnostic_msgs.msg", "DiagnosticStatus"),
    ("diagnostic_msgs/msg/DiagnosticArray", "diagnostic_msgs.msg", "DiagnosticArray"),
    ("action_msgs/srv/CancelGoal_Request", "action_msgs.srv", "CancelGoal.Request"),
    ("std_srvs/srv/Empty_Request", "std_srvs.srv", "Empty.Request"),
    ("std_srvs/srv/Empty_Response", "std_srvs.srv", "Empty.Response"),
    ("std_srvs/srv/Trigger_Request", "std_srvs.srv", "Trigger.Request"),
    ("std_srvs/srv/Trigger_Response", "std_srvs.srv", "Trigger.Response"),
]

# Not on PyPI: https://github.com/ros2/geometry2/blob/kilted/tf2_msgs/msg/TFMessage.msg
STATIC_FIELDS = {
    "tf2_msgs/msg/TFMessage": {"transforms": "sequence<geometry_msgs/TransformStamped>"},
}

DUMMY_MEMBER = "structure_needs_at_least_one_member"

# Rust primitive -> rosidl type name as get_fields_and_field_types() spells it.
RUST_PRIMITIVES = {
    "bool": "boolean",
    "u8": "uint8",
    "i8": "int8",
    "u16": "uint16",
    "i16": "int16",
    "u32": "uint32",
    "i32": "int32",
    "u64": "uint64",
    "i64": "int64",
    "f32": "float",
    "f64": "double",
    "String": "string",
    "std::string::String": "string",
}
# Types used in msg.rs that are defined elsewhere (ros2_client re-export).
RUST_FOREIGN = {"Time": "builtin_interfaces/Time", "GoalInfo": "action_msgs/GoalInfo"}
# A re-export (`pub use ...;` under a doc link) is checked against the wire
# form in ros2-client's source: its `Time` serializes through the private
# `repr::Time`. The unit test time_and_duration_helpers in msg.rs checks the
# bytes too.
REEXPORT_RE = re.compile(
    r"///\s*\[(?P<ros>[A-Za-z0-9_]+/msg/[A-Za-z0-9_]+)\]\([^)]*\)[^\n]*\n"
    r"(?:\s*///[^\n]*\n)*"
    r"\s*pub use (?P<path>[A-Za-z0-9_:]+);",
)
ROS2_CLIENT_REPR = {
    "ros2_client::builtin_interfaces::Time": (
        "builtin_interfaces.rs",
        re.compile(r"mod repr \{.*?pub struct Time \{(?P<body>[^}]*)\}", re.S),
    ),
}


def ros2_client_fields(path):
    """Fields of the wire form of a ros2_client type, from its source: the vendored copy
    (vendor/ros2-client), else the cargo registry's."""
    if path not in ROS2_CLIENT_REPR:
        return None, "no rule to find the wire form of %s" % path
    fname, rx = ROS2_CLIENT_REPR[path]
    home = os.environ.get("CARGO_HOME", os.path.expanduser("~/.cargo"))
    vendored = os.path.join(HERE, "..", "vendor", "ros2-client", "src", fname)
    srcs = [vendored] if os.path.isfile(vendored) else sorted(
        glob.glob(os.path.join(home, "registry", "src", "*", "ros2-client-*", "src", fname)))
    if not srcs:
        return None, "ros2-client source not found in vendor/ or under %s/registry/src" % home
    with open(srcs[-1], encoding="utf-8") as f:
        m = rx.search(f.read())
    if not m:
        return None, "wire form of %s not found in %s" % (path, srcs[-1])
    return [(fm.group("field"), fm.group("ty").strip()) for fm in FIELD_RE.finditer(m.group("body"))], srcs[-1]


def python_class(module, cls):
    obj = importlib.import_module(module)
    for part in cls.split("."):
        obj = getattr(obj, part)
    return obj


def python_fields(ros_type, module, cls):
    if module is None:
        return dict(STATIC_FIELDS[ros_type])
    fields = python_class(module, cls).get_fields_and_field_types()
    # `byte` is an IDL octet: one byte on the wire, as uint8.
    return {k: ("uint8" if t == "octet" else t) for k, t in fields.items()}


def short_name(ros_type):
    """`geometry_msgs/msg/Pose` -> `geometry_msgs/Pose` (the nested-field form)."""
    pkg, _kind, name = ros_type.split("/")
    return pkg + "/" + name


def strip_comments(src):
    src = re.sub(r"/\*.*?\*/", "", src, flags=re.S)
    out = []
    for line in src.splitlines():
        # keep doc comments `///` (they carry the links), drop `//` comments
        stripped = line.lstrip()
        if stripped.startswith("///"):
            out.append(line)
            continue
        idx = line.find("//")
        out.append(line if idx < 0 else line[:idx])
    return "\n".join(out)


STRUCT_RE = re.compile(
    r"///\s*\[(?P<ros>[A-Za-z0-9_]+/(?:msg|srv)/[A-Za-z0-9_]+)\]\([^)]*\)[^\n]*\n"
    r"(?:\s*(?:///[^\n]*|#\[[^\n]*\])\n)*"
    r"\s*pub struct (?P<name>[A-Za-z0-9_]+)\s*\{(?P<body>[^}]*)\}",
)
FIELD_RE = re.compile(r"pub\s+(?:r#)?(?P<field>[a-z0-9_]+)\s*:\s*(?P<ty>[^,]+),")


def parse_rust(path):
    """-> ({ros_type: [(field, rust_type)]}, {rust_struct_name: ros_type})"""
    with open(path, encoding="utf-8") as f:
        src = strip_comments(f.read())
    structs, names = {}, {}
    for m in STRUCT_RE.finditer(src):
        body = re.sub(r"#\[[^\]]*\]", "", m.group("body"))  # field attributes
        body = re.sub(r"///[^\n]*", "", body)
        fields = [(fm.group("field"), " ".join(fm.group("ty").split())) for fm in FIELD_RE.finditer(body)]
        structs[m.group("ros")] = fields
        names[m.group("name")] = m.group("ros")
    for m in REEXPORT_RE.finditer(src):
        fields, where = ros2_client_fields(m.group("path"))
        if fields is None:
            print("note: %s (re-exported %s): %s" % (m.group("ros"), m.group("path"), where), file=sys.stderr)
            fields = [("<unverified re-export>", "?")]
        structs[m.group("ros")] = fields
        names[m.group("path").split("::")[-1]] = m.group("ros")
    return structs, names


def rust_to_ros(ty, names):
    ty = ty.strip()
    m = re.fullmatch(r"Vec<(.+)>", ty)
    if m:
        return "sequence<%s>" % rust_to_ros(m.group(1), names)
    m = re.fullmatch(r"\[(.+);\s*(\d+)\]", ty)
    if m:
        return "%s[%s]" % (rust_to_ros(m.group(1), names), m.group(2))
    if ty in RUST_PRIMITIVES:
        return RUST_PRIMITIVES[ty]
    last = ty.split("::")[-1]
    if last in RUST_FOREIGN:
        return RUST_FOREIGN[last]
    if last in names:
        return short_name(names[last])
    return "<unknown rust type %s>" % ty


def print_layout(ros_type, fields):
    print(ros_type)
    if not fields:
        print("  (no fields; on the wire: uint8 %s)" % DUMMY_MEMBER)
    for name, ty in fields.items():
        print("  %s: %s" % (name, ty))


def compare(py_layouts, rs_path):
    structs, names = parse_rust(rs_path)
    problems = []
    for ros_type, py_fields in py_layouts:
        if ros_type not in structs:
            problems.append("%s: no struct in %s with a doc link [%s](...)" % (ros_type, rs_path, ros_type))
            continue
        rs_fields = structs[ros_type]
        if [f for f, _ in rs_fields] == [DUMMY_MEMBER]:
            if rs_fields[0][1] != "u8":
                problems.append("%s: %s must be u8" % (ros_type, DUMMY_MEMBER))
            rs_fields = []
        rs = [(f, rust_to_ros(t, names)) for f, t in rs_fields]
        py = list(py_fields.items())
        if rs != py:
            problems.append(
                "%s differs:\n    python: %s\n    rust:   %s" % (ros_type, py, rs)
            )
    extra = sorted(set(structs) - {t for t, _ in py_layouts})
    for ros_type in extra:
        problems.append("%s: struct in msg.rs that this script does not know" % ros_type)
    return problems, len(structs)


def golden():
    """rclpy CDR bytes of the sample messages used by msg.rs's unit tests."""
    from rclpy.serialization import serialize_message
    from builtin_interfaces.msg import Duration, Time
    from geometry_msgs.msg import Point, PoseStamped, TwistStamped
    from nav_msgs.msg import Odometry, Path
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import ColorRGBA
    from std_srvs.srv import Empty, Trigger
    from visualization_msgs.msg import Marker, UVCoordinate

    odom = Odometry()
    odom.header.stamp = Time(sec=1700000000, nanosec=123456789)
    odom.header.frame_id = "odom"
    odom.child_frame_id = "base_link"
    p = odom.pose.pose
    p.position.x, p.position.y, p.position.z = 1.5, -2.25, 0.125
    o = p.orientation
    o.x, o.y, o.z, o.w = 0.0, 0.0, 0.6, 0.8
    odom.pose.covariance = [float(i) for i in range(36)]
    t = odom.twist.twist
    t.linear.x, t.linear.y, t.linear.z = 0.5, 0.0, -0.0625
    t.angular.x, t.angular.y, t.angular.z = 0.0, 0.03125, -1.75
    odom.twist.covariance = [100.0 + i for i in range(36)]

    marker = Marker()
    marker.header.stamp = Time(sec=-5, nanosec=7)
    marker.header.frame_id = "map"
    marker.ns = "field"
    marker.id = -42
    marker.type = Marker.LINE_STRIP
    marker.action = Marker.DELETEALL
    marker.pose.position.x = 3.0
    marker.pose.orientation.w = 1.0
    marker.scale.x, marker.scale.y, marker.scale.z = 0.1, 0.2, 0.3
    marker.color = ColorRGBA(r=1.0, g=0.5, b=0.25, a=0.75)
    marker.lifetime = Duration(sec=2, nanosec=500000000)
    marker.frame_locked = True
    marker.points = [Point(x=1.0, y=2.0, z=3.0), Point(x=-1.0, y=-2.0, z=-3.0)]
    marker.colors = [ColorRGBA(r=0.0, g=1.0, b=0.0, a=1.0)]
    marker.texture_resource = "embedded://tex"
    marker.texture.header.frame_id = "cam"
    marker.texture.format = "png"
    marker.texture.data = [1, 2, 3]
    marker.uv_coordinates = [UVCoordinate(u=0.25, v=0.75)]
    marker.text = "hi"
    marker.mesh_resource = "embedded://mesh"
    marker.mesh_file.filename = "m.stl"
    marker.mesh_file.data = [9, 8, 7, 6, 5]
    marker.mesh_use_embedded_materials = True

    path = Path()
    path.header.frame_id = "map"
    for i in range(2):
        ps = PoseStamped()
        ps.header.stamp = Time(sec=i, nanosec=0)
        ps.header.frame_id = "m%d" % i
        ps.pose.position.x = float(i)
        path.poses.append(ps)

    twist = TwistStamped()
    twist.header.frame_id = "base_link"
    twist.twist.linear.x = 0.25
    twist.twist.angular.z = -0.5

    samples = [
        ("ODOMETRY", odom),
        ("MARKER", marker),
        ("PATH", path),
        ("TWIST_STAMPED", twist),
        ("CLOCK", Clock(clock=Time(sec=12, nanosec=345))),
        ("TRIGGER_RESPONSE", Trigger.Response(success=True, message="ok")),
        ("TRIGGER_REQUEST", Trigger.Request()),
        ("EMPTY_REQUEST", Empty.Request()),
    ]
    for name, msg in samples:
        data = serialize_message(msg)
        print('const %s: &str = "%s"; // %d bytes' % (name, data.hex(), len(data)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rust", default=DEFAULT_RS, help="msg.rs to compare with (default: %(default)s)")
    ap.add_argument("--print-only", action="store_true", help="print the Python layouts, compare nothing")
    ap.add_argument("--golden", action="store_true", help="print rclpy CDR test vectors and exit")
    args = ap.parse_args()

    if args.golden:
        golden()
        return 0

    layouts = []
    for ros_type, module, cls in MIRRORED:
        fields = python_fields(ros_type, module, cls)
        layouts.append((ros_type, fields))
        print_layout(ros_type, fields)
        if module is None:
            print("  (tf2_msgs is not on PyPI: fields from ros2/geometry2 TFMessage.msg)")

    if args.print_only:
        return 0
    rs_path = os.path.normpath(args.rust)
    if not os.path.exists(rs_path):
        print("\n%s not found; nothing compared" % rs_path, file=sys.stderr)
        return 1
    problems, n = compare(layouts, rs_path)
    print()
    if problems:
        for p in problems:
            print("MISMATCH " + p)
        print("%d of %d types differ from %s" % (len(problems), len(layouts), rs_path))
        return 1
    print("OK: all %d types in %s match the Python classes (field order and types)" % (len(layouts), rs_path))
    return 0


if __name__ == "__main__":
    sys.exit(main())
