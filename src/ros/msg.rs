//! Hand-written ROS 2 (Kilted) message types for `ros2-client`.
//!
//! `ros2-client` ships no `geometry_msgs` / `nav_msgs` types, so the ones the
//! navfield nodes speak are written out here as serde structs. CDR, the wire
//! format, has no field names or tags: a struct's fields go on the wire in
//! declaration order with natural alignment, so every struct here has exactly
//! the fields of its `.msg` file, in the `.msg` order, with the same widths
//! (`float64` = `f64`, `float32` = `f32`, `bool` = one byte, `T[]` = `Vec<T>`
//! with a `u32` length, `T[N]` = `[T; N]` with no length). Fixed arrays longer
//! than 32 go through `serde_big_array::BigArray`, which serializes them as a
//! tuple, i.e. without a length; a `Vec<f64>` in their place would be wrong on
//! the wire.
//!
//! The `.msg` files mirrored are those of the PyPI Kilted wheels installed by
//! `scripts/setup_ros_python.sh` (`.venv-ros/share/<package>/msg/*.msg`), and
//! `scripts/check_msg_layout.py` compares these structs field by field with
//! rclpy's generated classes. Each struct's doc comment starts with a link
//! `[pkg/msg/Type](...)`; that script relies on it.
//!
//! Each type implements [`ros2_client::Message`] and [`RosMessageType`], which
//! carries the type's ROS name as constants and builds the
//! [`MessageTypeName`] that `Node::create_topic` wants:
//!
//! ```ignore
//! use navfield::ros::msg::{geometry_msgs::Twist, RosMessageType};
//! let topic = node.create_topic(&name, Twist::type_name(), &qos)?;
//! ```
//!
//! Services: [`std_srvs::Trigger`] and [`std_srvs::Empty`] implement
//! [`RosServiceType`], whose `Request` / `Response` types go to
//! `Node::create_server::<Req, Resp>` / `create_client` together with
//! `RosServiceType::type_name()`.

// The message structs mirror the `.msg` files linked above each one, field by field; the
// fields are documented there.
#![allow(missing_docs)]

use ros2_client::{Message, MessageTypeName, ServiceTypeName};

/// A message type with its ROS 2 name, e.g. `nav_msgs/msg/Odometry`.
pub trait RosMessageType: Message {
    /// The ROS package, e.g. `"nav_msgs"`.
    const PACKAGE: &'static str;
    /// The type inside the package, e.g. `"Odometry"`.
    const NAME: &'static str;
    /// The full ROS name, e.g. `"nav_msgs/msg/Odometry"`.
    const TYPE: &'static str;

    /// What `ros2_client::Node::create_topic` takes.
    fn type_name() -> MessageTypeName {
        MessageTypeName::new(Self::PACKAGE, Self::NAME)
    }
}

/// A service type with its ROS 2 name, e.g. `std_srvs/srv/Trigger`.
pub trait RosServiceType {
    /// The ROS package, e.g. `"std_srvs"`.
    const PACKAGE: &'static str;
    /// The service inside the package, e.g. `"Trigger"`.
    const NAME: &'static str;
    /// The full ROS name, e.g. `"std_srvs/srv/Trigger"`.
    const TYPE: &'static str;
    /// The request part.
    type Request: Message + Clone + 'static;
    /// The response part.
    type Response: Message + 'static;

    /// What `ros2_client::Node::create_server` / `create_client` take.
    fn type_name() -> ServiceTypeName {
        ServiceTypeName::new(Self::PACKAGE, Self::NAME)
    }
}

/// An action type with its ROS 2 name, e.g. `nav2_msgs/action/NavigateToPose`.
pub trait RosActionType {
    /// The ROS package, e.g. `"nav2_msgs"`.
    const PACKAGE: &'static str;
    /// The action inside the package, e.g. `"NavigateToPose"`.
    const NAME: &'static str;
    /// The goal part.
    type Goal: Message + Clone + 'static;
    /// The result part.
    type Result: Message + Clone + 'static;
    /// The feedback part.
    type Feedback: Message + 'static;

    /// The action's type name, whose DDS forms name its services and topics.
    fn type_name() -> ros2_client::ActionTypeName {
        ros2_client::ActionTypeName::new(Self::PACKAGE, Self::NAME)
    }
}

/// `impl Message` and `impl RosMessageType` for a `pkg/msg/Name` struct.
macro_rules! ros_message {
    ($ty:ty, $pkg:literal, $name:literal) => {
        impl ::ros2_client::Message for $ty {}
        impl super::RosMessageType for $ty {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
            const TYPE: &'static str = concat!($pkg, "/msg/", $name);
        }
    };
}

/// `builtin_interfaces`: `Time` (re-exported from `ros2_client`) and `Duration`.
pub mod builtin_interfaces {
    use serde::{Deserialize, Serialize};

    /// [builtin_interfaces/msg/Time](https://github.com/ros2/rcl_interfaces/blob/kilted/builtin_interfaces/msg/Time.msg)
    ///
    /// This is `ros2_client`'s own type: it holds an `i64` nanosecond count and
    /// serializes (through a private `{ sec: i32, nanosec: u32 }` form) exactly
    /// as the `.msg` says, with `nanosec` in `[0, 1e9)` also for negative
    /// times. It has no `Default` (use `Time::ZERO`) and does not implement
    /// `Message` itself, so publish it inside a message such as
    /// [`Header`](super::std_msgs::Header) or [`Clock`](super::rosgraph_msgs::Clock).
    /// [`TimeExt`] adds `from_secs_f64` / `as_secs_f64`.
    pub use ros2_client::builtin_interfaces::Time;

    use crate::sim::physics::{nanos, NS};

    /// Float-seconds conversions for [`Time`] (a foreign type, hence a trait).
    pub trait TimeExt: Sized {
        /// Seconds since the epoch (or since simulation start) to a `Time`,
        /// rounded to the nanosecond; saturating; NaN gives `Time::ZERO`.
        fn from_secs_f64(secs: f64) -> Self;
        /// Seconds as `f64` (epoch times near 2025 resolve to ~0.24 us).
        fn as_secs_f64(&self) -> f64;
    }

    impl TimeExt for Time {
        fn from_secs_f64(secs: f64) -> Self {
            Time::from_nanos(nanos(secs))
        }

        fn as_secs_f64(&self) -> f64 {
            let n = self.to_nanos();
            // split to keep the sub-second part exact
            (n.div_euclid(NS) as f64) + (n.rem_euclid(NS) as f64) * 1e-9
        }
    }

    /// [builtin_interfaces/msg/Duration](https://github.com/ros2/rcl_interfaces/blob/kilted/builtin_interfaces/msg/Duration.msg)
    ///
    /// Defined here rather than reusing `ros2_client::builtin_interfaces::Duration`,
    /// whose fields are private and which has no `PartialEq`, `Default` or
    /// `Copy` (needed to derive them on [`Marker`](super::visualization_msgs::Marker)).
    /// Like ROS, a negative duration has a negative `sec` and `nanosec` in
    /// `[0, 1e9)`: -1.5 s is `{ sec: -2, nanosec: 500_000_000 }`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
    pub struct Duration {
        pub sec: i32,
        pub nanosec: u32,
    }
    ros_message!(Duration, "builtin_interfaces", "Duration");

    impl Duration {
        pub const ZERO: Duration = Duration { sec: 0, nanosec: 0 };

        /// From a nanosecond count; saturates outside the `i32` seconds range.
        pub fn from_nanos(nanos: i64) -> Self {
            let sec = nanos.div_euclid(NS);
            let nanosec = nanos.rem_euclid(NS) as u32;
            if sec > i32::MAX as i64 {
                Duration {
                    sec: i32::MAX,
                    nanosec: (NS - 1) as u32,
                }
            } else if sec < i32::MIN as i64 {
                Duration {
                    sec: i32::MIN,
                    nanosec: 0,
                }
            } else {
                Duration {
                    sec: sec as i32,
                    nanosec,
                }
            }
        }

        /// The nanosecond count (`nanosec` >= 1e9 is folded in, as ROS does).
        pub fn to_nanos(&self) -> i64 {
            self.sec as i64 * NS + self.nanosec as i64
        }

        /// Rounded to the nanosecond; saturating; NaN gives zero.
        pub fn from_secs_f64(secs: f64) -> Self {
            Self::from_nanos(nanos(secs))
        }

        pub fn as_secs_f64(&self) -> f64 {
            self.sec as f64 + self.nanosec as f64 * 1e-9
        }
    }

    impl From<std::time::Duration> for Duration {
        /// Saturates at `i32::MAX` seconds.
        fn from(d: std::time::Duration) -> Self {
            Duration::from_nanos(i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
        }
    }

    impl From<ros2_client::builtin_interfaces::Duration> for Duration {
        fn from(d: ros2_client::builtin_interfaces::Duration) -> Self {
            Duration::from_nanos(d.to_nanos())
        }
    }

    impl From<Duration> for ros2_client::builtin_interfaces::Duration {
        fn from(d: Duration) -> Self {
            ros2_client::builtin_interfaces::Duration::from_nanos(d.to_nanos())
        }
    }
}

/// `std_msgs`: `Header`, `String`, `Float64`, `Bool`, `ColorRGBA`.
pub mod std_msgs {
    use serde::{Deserialize, Serialize};

    use super::builtin_interfaces::Time;

    /// [std_msgs/msg/Header](https://github.com/ros2/common_interfaces/blob/kilted/std_msgs/msg/Header.msg)
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct Header {
        pub stamp: Time,
        pub frame_id: std::string::String,
    }
    ros_message!(Header, "std_msgs", "Header");

    impl Header {
        pub fn new(stamp: Time, frame_id: impl Into<std::string::String>) -> Self {
            Header {
                stamp,
                frame_id: frame_id.into(),
            }
        }
    }

    impl Default for Header {
        /// Stamp zero, empty frame id (as rclpy's `Header()`).
        fn default() -> Self {
            Header {
                stamp: Time::ZERO,
                frame_id: std::string::String::new(),
            }
        }
    }

    /// [std_msgs/msg/String](https://github.com/ros2/common_interfaces/blob/kilted/std_msgs/msg/String.msg)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct String {
        pub data: std::string::String,
    }
    ros_message!(String, "std_msgs", "String");

    /// [std_msgs/msg/Float64](https://github.com/ros2/common_interfaces/blob/kilted/std_msgs/msg/Float64.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Float64 {
        pub data: f64,
    }
    ros_message!(Float64, "std_msgs", "Float64");

    /// [std_msgs/msg/Bool](https://github.com/ros2/common_interfaces/blob/kilted/std_msgs/msg/Bool.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct Bool {
        pub data: bool,
    }
    ros_message!(Bool, "std_msgs", "Bool");

    /// [std_msgs/msg/ColorRGBA](https://github.com/ros2/common_interfaces/blob/kilted/std_msgs/msg/ColorRGBA.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct ColorRGBA {
        pub r: f32,
        pub g: f32,
        pub b: f32,
        pub a: f32,
    }
    ros_message!(ColorRGBA, "std_msgs", "ColorRGBA");

    impl ColorRGBA {
        pub const fn new(r: f32, g: f32, b: f32, a: f32) -> Self {
            ColorRGBA { r, g, b, a }
        }
    }
}

/// `geometry_msgs`: points, poses, twists, transforms.
pub mod geometry_msgs {
    use serde::{Deserialize, Serialize};
    use serde_big_array::BigArray;

    use super::std_msgs::Header;

    /// [geometry_msgs/msg/Vector3](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/Vector3.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Vector3 {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }
    ros_message!(Vector3, "geometry_msgs", "Vector3");

    impl Vector3 {
        pub const ZERO: Vector3 = Vector3 {
            x: 0.0,
            y: 0.0,
            z: 0.0,
        };

        pub const fn new(x: f64, y: f64, z: f64) -> Self {
            Vector3 { x, y, z }
        }
    }

    /// [geometry_msgs/msg/Point](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/Point.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Point {
        pub x: f64,
        pub y: f64,
        pub z: f64,
    }
    ros_message!(Point, "geometry_msgs", "Point");

    impl Point {
        pub const fn new(x: f64, y: f64, z: f64) -> Self {
            Point { x, y, z }
        }
    }

    /// [geometry_msgs/msg/Quaternion](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/Quaternion.msg)
    ///
    /// `Default` is the identity `(0, 0, 0, 1)`, the `.msg` default (`w 1`).
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct Quaternion {
        pub x: f64,
        pub y: f64,
        pub z: f64,
        pub w: f64,
    }
    ros_message!(Quaternion, "geometry_msgs", "Quaternion");

    impl Default for Quaternion {
        fn default() -> Self {
            Quaternion::IDENTITY
        }
    }

    impl Quaternion {
        pub const IDENTITY: Quaternion = Quaternion {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        };

        /// Rotation by `yaw` radians about +z (REP 103: counter-clockwise seen
        /// from above). Unit length; `w >= 0` for `yaw` in `[-pi, pi]`.
        pub fn from_yaw(yaw: f64) -> Self {
            let (s, c) = (0.5 * yaw).sin_cos();
            Quaternion {
                x: 0.0,
                y: 0.0,
                z: s,
                w: c,
            }
        }

        /// Yaw (rotation about z in the z-y-x Euler convention) in `[-pi, pi]`.
        ///
        /// Correct for quaternions that are not unit length (both atan2
        /// arguments scale with |q|^2); NaN in any component gives NaN; the
        /// zero quaternion gives 0.
        pub fn yaw(&self) -> f64 {
            crate::model::unicycle::quaternion_yaw(self.x, self.y, self.z, self.w)
        }
    }

    /// [geometry_msgs/msg/Pose](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/Pose.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Pose {
        pub position: Point,
        pub orientation: Quaternion,
    }
    ros_message!(Pose, "geometry_msgs", "Pose");

    impl Pose {
        /// A pose in the plane: at `(x, y, 0)`, heading `yaw`.
        pub fn planar(x: f64, y: f64, yaw: f64) -> Self {
            Pose {
                position: Point::new(x, y, 0.0),
                orientation: Quaternion::from_yaw(yaw),
            }
        }
    }

    /// [geometry_msgs/msg/PoseStamped](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/PoseStamped.msg)
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PoseStamped {
        pub header: Header,
        pub pose: Pose,
    }
    ros_message!(PoseStamped, "geometry_msgs", "PoseStamped");

    /// [geometry_msgs/msg/PoseWithCovariance](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/PoseWithCovariance.msg)
    ///
    /// `covariance` is row-major 6x6 over (x, y, z, rot x, rot y, rot z).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct PoseWithCovariance {
        pub pose: Pose,
        #[serde(with = "BigArray")]
        pub covariance: [f64; 36],
    }
    ros_message!(PoseWithCovariance, "geometry_msgs", "PoseWithCovariance");

    impl Default for PoseWithCovariance {
        fn default() -> Self {
            PoseWithCovariance {
                pose: Pose::default(),
                covariance: [0.0; 36],
            }
        }
    }

    /// [geometry_msgs/msg/PoseWithCovarianceStamped](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/PoseWithCovarianceStamped.msg)
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct PoseWithCovarianceStamped {
        pub header: Header,
        pub pose: PoseWithCovariance,
    }
    ros_message!(
        PoseWithCovarianceStamped,
        "geometry_msgs",
        "PoseWithCovarianceStamped"
    );

    /// [geometry_msgs/msg/Twist](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/Twist.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Twist {
        pub linear: Vector3,
        pub angular: Vector3,
    }
    ros_message!(Twist, "geometry_msgs", "Twist");

    impl Twist {
        /// A planar twist: forward speed `v` (m/s) and yaw rate `omega` (rad/s).
        pub const fn planar(v: f64, omega: f64) -> Self {
            Twist {
                linear: Vector3::new(v, 0.0, 0.0),
                angular: Vector3::new(0.0, 0.0, omega),
            }
        }
    }

    /// [geometry_msgs/msg/TwistStamped](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/TwistStamped.msg)
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TwistStamped {
        pub header: Header,
        pub twist: Twist,
    }
    ros_message!(TwistStamped, "geometry_msgs", "TwistStamped");

    /// [geometry_msgs/msg/TwistWithCovariance](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/TwistWithCovariance.msg)
    ///
    /// `covariance` is row-major 6x6 over (x, y, z, rot x, rot y, rot z).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct TwistWithCovariance {
        pub twist: Twist,
        #[serde(with = "BigArray")]
        pub covariance: [f64; 36],
    }
    ros_message!(TwistWithCovariance, "geometry_msgs", "TwistWithCovariance");

    impl Default for TwistWithCovariance {
        fn default() -> Self {
            TwistWithCovariance {
                twist: Twist::default(),
                covariance: [0.0; 36],
            }
        }
    }

    /// [geometry_msgs/msg/Transform](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/Transform.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct Transform {
        pub translation: Vector3,
        pub rotation: Quaternion,
    }
    ros_message!(Transform, "geometry_msgs", "Transform");

    /// [geometry_msgs/msg/TransformStamped](https://github.com/ros2/common_interfaces/blob/kilted/geometry_msgs/msg/TransformStamped.msg)
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TransformStamped {
        pub header: Header,
        pub child_frame_id: String,
        pub transform: Transform,
    }
    ros_message!(TransformStamped, "geometry_msgs", "TransformStamped");
}

/// `nav_msgs`: `Odometry`, `Path`, `OccupancyGrid`.
pub mod nav_msgs {
    use serde::{Deserialize, Serialize};

    use super::{
        builtin_interfaces::Time,
        geometry_msgs::{Pose, PoseStamped, PoseWithCovariance, TwistWithCovariance},
        std_msgs::Header,
    };

    /// [nav_msgs/msg/MapMetaData](https://github.com/ros2/common_interfaces/blob/kilted/nav_msgs/msg/MapMetaData.msg)
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct MapMetaData {
        pub map_load_time: Time,
        pub resolution: f32,
        pub width: u32,
        pub height: u32,
        pub origin: Pose,
    }
    ros_message!(MapMetaData, "nav_msgs", "MapMetaData");

    /// [nav_msgs/msg/OccupancyGrid](https://github.com/ros2/common_interfaces/blob/kilted/nav_msgs/msg/OccupancyGrid.msg)
    ///
    /// `data` is row-major from `info.origin`, rows along +y: 0 free, 100 occupied, -1 unknown.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct OccupancyGrid {
        pub header: Header,
        pub info: MapMetaData,
        pub data: Vec<i8>,
    }
    ros_message!(OccupancyGrid, "nav_msgs", "OccupancyGrid");

    /// [nav_msgs/msg/Odometry](https://github.com/ros2/common_interfaces/blob/kilted/nav_msgs/msg/Odometry.msg)
    ///
    /// `pose` is in `header.frame_id` (REP 105: `odom`), `twist` in
    /// `child_frame_id` (`base_link`).
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Odometry {
        pub header: Header,
        pub child_frame_id: String,
        pub pose: PoseWithCovariance,
        pub twist: TwistWithCovariance,
    }
    ros_message!(Odometry, "nav_msgs", "Odometry");

    /// [nav_msgs/msg/Path](https://github.com/ros2/common_interfaces/blob/kilted/nav_msgs/msg/Path.msg)
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Path {
        pub header: Header,
        pub poses: Vec<PoseStamped>,
    }
    ros_message!(Path, "nav_msgs", "Path");
}

/// `sensor_msgs`: only `CompressedImage`, which Kilted's `Marker` embeds.
pub mod sensor_msgs {
    use serde::{Deserialize, Serialize};

    use super::std_msgs::Header;

    /// [sensor_msgs/msg/CompressedImage](https://github.com/ros2/common_interfaces/blob/kilted/sensor_msgs/msg/CompressedImage.msg)
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct CompressedImage {
        pub header: Header,
        pub format: String,
        pub data: Vec<u8>,
    }
    ros_message!(CompressedImage, "sensor_msgs", "CompressedImage");
}

/// `visualization_msgs`: `Marker`, `MarkerArray` and the parts of Kilted's `Marker`.
pub mod visualization_msgs {
    use serde::{Deserialize, Serialize};

    use super::{
        builtin_interfaces::Duration,
        geometry_msgs::{Point, Pose, Vector3},
        sensor_msgs::CompressedImage,
        std_msgs::{ColorRGBA, Header},
    };

    /// [visualization_msgs/msg/UVCoordinate](https://github.com/ros2/common_interfaces/blob/kilted/visualization_msgs/msg/UVCoordinate.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
    pub struct UVCoordinate {
        pub u: f32,
        pub v: f32,
    }
    ros_message!(UVCoordinate, "visualization_msgs", "UVCoordinate");

    /// [visualization_msgs/msg/MeshFile](https://github.com/ros2/common_interfaces/blob/kilted/visualization_msgs/msg/MeshFile.msg)
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MeshFile {
        pub filename: String,
        pub data: Vec<u8>,
    }
    ros_message!(MeshFile, "visualization_msgs", "MeshFile");

    /// [visualization_msgs/msg/Marker](https://github.com/ros2/common_interfaces/blob/kilted/visualization_msgs/msg/Marker.msg)
    ///
    /// All 19 fields of the Kilted `.msg`, including the texture and mesh
    /// fields; leave those default for plain markers. `Default` matches
    /// rclpy's `Marker()` (identity orientation, zero scale and colour: set
    /// `scale` and `color.a`, or RViz shows nothing).
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct Marker {
        pub header: Header,
        pub ns: String,
        pub id: i32,
        pub r#type: i32,
        pub action: i32,
        pub pose: Pose,
        pub scale: Vector3,
        pub color: ColorRGBA,
        pub lifetime: Duration,
        pub frame_locked: bool,
        pub points: Vec<Point>,
        pub colors: Vec<ColorRGBA>,
        pub texture_resource: String,
        pub texture: CompressedImage,
        pub uv_coordinates: Vec<UVCoordinate>,
        pub text: String,
        pub mesh_resource: String,
        pub mesh_file: MeshFile,
        pub mesh_use_embedded_materials: bool,
    }
    ros_message!(Marker, "visualization_msgs", "Marker");

    /// The constants of `Marker.msg` (values of `type` and `action`).
    impl Marker {
        pub const ARROW: i32 = 0;
        pub const CUBE: i32 = 1;
        pub const SPHERE: i32 = 2;
        pub const CYLINDER: i32 = 3;
        pub const LINE_STRIP: i32 = 4;
        pub const LINE_LIST: i32 = 5;
        pub const CUBE_LIST: i32 = 6;
        pub const SPHERE_LIST: i32 = 7;
        pub const POINTS: i32 = 8;
        pub const TEXT_VIEW_FACING: i32 = 9;
        pub const MESH_RESOURCE: i32 = 10;
        pub const TRIANGLE_LIST: i32 = 11;
        /// New in Kilted.
        pub const ARROW_STRIP: i32 = 12;

        pub const ADD: i32 = 0;
        pub const MODIFY: i32 = 0;
        pub const DELETE: i32 = 2;
        pub const DELETEALL: i32 = 3;
    }

    /// [visualization_msgs/msg/MarkerArray](https://github.com/ros2/common_interfaces/blob/kilted/visualization_msgs/msg/MarkerArray.msg)
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct MarkerArray {
        pub markers: Vec<Marker>,
    }
    ros_message!(MarkerArray, "visualization_msgs", "MarkerArray");
}

/// `rosgraph_msgs`: `Clock`, what `/clock` carries under `use_sim_time`.
pub mod rosgraph_msgs {
    use serde::{Deserialize, Serialize};

    use super::builtin_interfaces::Time;

    /// [rosgraph_msgs/msg/Clock](https://github.com/ros2/rcl_interfaces/blob/kilted/rosgraph_msgs/msg/Clock.msg)
    #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
    pub struct Clock {
        pub clock: Time,
    }
    ros_message!(Clock, "rosgraph_msgs", "Clock");

    impl Default for Clock {
        fn default() -> Self {
            Clock { clock: Time::ZERO }
        }
    }
}

/// `tf2_msgs`: `TFMessage`, the type of `/tf` and `/tf_static` (not on PyPI).
pub mod tf2_msgs {
    use serde::{Deserialize, Serialize};

    use super::geometry_msgs::TransformStamped;

    /// [tf2_msgs/msg/TFMessage](https://github.com/ros2/geometry2/blob/kilted/tf2_msgs/msg/TFMessage.msg)
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct TFMessage {
        pub transforms: Vec<TransformStamped>,
    }
    ros_message!(TFMessage, "tf2_msgs", "TFMessage");
}

/// `diagnostic_msgs`: `DiagnosticArray`, `DiagnosticStatus`, `KeyValue`.
pub mod diagnostic_msgs {
    use serde::{Deserialize, Serialize};

    use super::std_msgs::Header;

    /// [diagnostic_msgs/msg/KeyValue](https://github.com/ros2/common_interfaces/blob/kilted/diagnostic_msgs/msg/KeyValue.msg)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct KeyValue {
        pub key: String,
        pub value: String,
    }
    ros_message!(KeyValue, "diagnostic_msgs", "KeyValue");

    /// [diagnostic_msgs/msg/DiagnosticStatus](https://github.com/ros2/common_interfaces/blob/kilted/diagnostic_msgs/msg/DiagnosticStatus.msg)
    ///
    /// `level` is `OK` 0, `WARN` 1, `ERROR` 2 or `STALE` 3 (`byte`: one octet).
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct DiagnosticStatus {
        pub level: u8,
        pub name: String,
        pub message: String,
        pub hardware_id: String,
        pub values: Vec<KeyValue>,
    }
    ros_message!(DiagnosticStatus, "diagnostic_msgs", "DiagnosticStatus");

    /// [diagnostic_msgs/msg/DiagnosticArray](https://github.com/ros2/common_interfaces/blob/kilted/diagnostic_msgs/msg/DiagnosticArray.msg)
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct DiagnosticArray {
        pub header: Header,
        pub status: Vec<DiagnosticStatus>,
    }
    ros_message!(DiagnosticArray, "diagnostic_msgs", "DiagnosticArray");

    impl DiagnosticStatus {
        /// The status named `name` for `hardware_id` from a ROS-free diagnosis.
        pub fn of(name: &str, hardware_id: &str, d: &crate::diagnostics::Diagnosis) -> Self {
            DiagnosticStatus {
                level: d.level as u8,
                name: name.into(),
                message: d.message.clone(),
                hardware_id: hardware_id.into(),
                values: d
                    .values
                    .iter()
                    .map(|(key, value)| KeyValue {
                        key: key.clone(),
                        value: value.clone(),
                    })
                    .collect(),
            }
        }
    }
}

/// `nav2_msgs`: the `NavigateToPose` action (Kilted), not on PyPI.
pub mod nav2_msgs {
    use serde::{Deserialize, Serialize};

    use super::builtin_interfaces::Duration;
    use super::geometry_msgs::PoseStamped;

    /// [nav2_msgs/action/NavigateToPose](https://github.com/ros-navigation/navigation2/blob/kilted/nav2_msgs/action/NavigateToPose.action)
    /// (Kilted; later distributions add fields): the goal part.
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct NavigateToPoseGoal {
        pub pose: PoseStamped,
        pub behavior_tree: String,
    }
    impl ros2_client::Message for NavigateToPoseGoal {}

    /// The result part of [`NavigateToPose`]; `error_code` is one of
    /// [`crate::control::action::error_code`].
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct NavigateToPoseResult {
        pub error_code: u16,
        pub error_msg: String,
    }
    impl ros2_client::Message for NavigateToPoseResult {}

    /// The feedback part of [`NavigateToPose`].
    #[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
    pub struct NavigateToPoseFeedback {
        pub current_pose: PoseStamped,
        pub navigation_time: Duration,
        pub estimated_time_remaining: Duration,
        pub number_of_recoveries: i16,
        pub distance_remaining: f32,
    }
    impl ros2_client::Message for NavigateToPoseFeedback {}

    /// `nav2_msgs/action/NavigateToPose`.
    pub struct NavigateToPose;

    impl super::RosActionType for NavigateToPose {
        const PACKAGE: &'static str = "nav2_msgs";
        const NAME: &'static str = "NavigateToPose";
        type Goal = NavigateToPoseGoal;
        type Result = NavigateToPoseResult;
        type Feedback = NavigateToPoseFeedback;
    }
}

/// `action_msgs`: what `ros2_client::action` lacks.
pub mod action_msgs {
    use serde::{Deserialize, Serialize};

    pub use ros2_client::action::GoalInfo;

    /// [action_msgs/srv/CancelGoal_Request](https://github.com/ros2/rcl_interfaces/blob/kilted/action_msgs/srv/CancelGoal.srv)
    ///
    /// The request, whose field `ros2_client`'s own type keeps private.
    #[derive(Debug, Clone, Serialize, Deserialize)]
    pub struct CancelGoalRequest {
        pub goal_info: GoalInfo,
    }
    impl ros2_client::Message for CancelGoalRequest {}
}

/// `lifecycle_msgs`: the managed-node messages and services.
pub mod lifecycle_msgs {
    use serde::{Deserialize, Serialize};

    use super::RosServiceType;

    /// [lifecycle_msgs/msg/State](https://github.com/ros2/rcl_interfaces/blob/kilted/lifecycle_msgs/msg/State.msg)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct State {
        pub id: u8,
        pub label: String,
    }
    ros_message!(State, "lifecycle_msgs", "State");

    impl From<crate::lifecycle::State> for State {
        fn from(s: crate::lifecycle::State) -> Self {
            State {
                id: s.id(),
                label: s.label().into(),
            }
        }
    }

    /// [lifecycle_msgs/msg/Transition](https://github.com/ros2/rcl_interfaces/blob/kilted/lifecycle_msgs/msg/Transition.msg)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct Transition {
        pub id: u8,
        pub label: String,
    }
    ros_message!(Transition, "lifecycle_msgs", "Transition");

    /// [lifecycle_msgs/msg/TransitionDescription](https://github.com/ros2/rcl_interfaces/blob/kilted/lifecycle_msgs/msg/TransitionDescription.msg)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct TransitionDescription {
        pub transition: Transition,
        pub start_state: State,
        pub goal_state: State,
    }
    ros_message!(
        TransitionDescription,
        "lifecycle_msgs",
        "TransitionDescription"
    );

    impl From<crate::lifecycle::Transition> for TransitionDescription {
        fn from(t: crate::lifecycle::Transition) -> Self {
            TransitionDescription {
                transition: Transition {
                    id: t.id(),
                    label: t.label().into(),
                },
                start_state: t.start().into(),
                goal_state: t.via().into(),
            }
        }
    }

    /// [lifecycle_msgs/msg/TransitionEvent](https://github.com/ros2/rcl_interfaces/blob/kilted/lifecycle_msgs/msg/TransitionEvent.msg)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct TransitionEvent {
        pub timestamp: u64,
        pub transition: Transition,
        pub start_state: State,
        pub goal_state: State,
    }
    ros_message!(TransitionEvent, "lifecycle_msgs", "TransitionEvent");

    /// [lifecycle_msgs/srv/ChangeState_Request](https://github.com/ros2/rcl_interfaces/blob/kilted/lifecycle_msgs/srv/ChangeState.srv)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct ChangeStateRequest {
        pub transition: Transition,
    }
    impl ros2_client::Message for ChangeStateRequest {}

    /// [lifecycle_msgs/srv/ChangeState_Response](https://github.com/ros2/rcl_interfaces/blob/kilted/lifecycle_msgs/srv/ChangeState.srv)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct ChangeStateResponse {
        pub success: bool,
    }
    impl ros2_client::Message for ChangeStateResponse {}

    /// A request with no data: rosidl's one-byte member (see [`super::std_srvs`]).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct EmptyRequest {
        pub structure_needs_at_least_one_member: u8,
    }
    impl ros2_client::Message for EmptyRequest {}

    /// [lifecycle_msgs/srv/GetState_Response](https://github.com/ros2/rcl_interfaces/blob/kilted/lifecycle_msgs/srv/GetState.srv)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct GetStateResponse {
        pub current_state: State,
    }
    impl ros2_client::Message for GetStateResponse {}

    /// [lifecycle_msgs/srv/GetAvailableStates_Response](https://github.com/ros2/rcl_interfaces/blob/kilted/lifecycle_msgs/srv/GetAvailableStates.srv)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct GetAvailableStatesResponse {
        pub available_states: Vec<State>,
    }
    impl ros2_client::Message for GetAvailableStatesResponse {}

    /// [lifecycle_msgs/srv/GetAvailableTransitions_Response](https://github.com/ros2/rcl_interfaces/blob/kilted/lifecycle_msgs/srv/GetAvailableTransitions.srv)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct GetAvailableTransitionsResponse {
        pub available_transitions: Vec<TransitionDescription>,
    }
    impl ros2_client::Message for GetAvailableTransitionsResponse {}

    macro_rules! service {
        ($ty:ident, $name:literal, $req:ty, $resp:ty) => {
            #[doc = concat!("The service `lifecycle_msgs/srv/", $name, "`.")]
            #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
            pub struct $ty;
            impl RosServiceType for $ty {
                const PACKAGE: &'static str = "lifecycle_msgs";
                const NAME: &'static str = $name;
                const TYPE: &'static str = concat!("lifecycle_msgs/srv/", $name);
                type Request = $req;
                type Response = $resp;
            }
        };
    }
    service!(
        ChangeState,
        "ChangeState",
        ChangeStateRequest,
        ChangeStateResponse
    );
    service!(GetState, "GetState", EmptyRequest, GetStateResponse);
    service!(
        GetAvailableStates,
        "GetAvailableStates",
        EmptyRequest,
        GetAvailableStatesResponse
    );
    service!(
        GetAvailableTransitions,
        "GetAvailableTransitions",
        EmptyRequest,
        GetAvailableTransitionsResponse
    );
}

/// `std_srvs`: `Trigger` and `Empty`.
///
/// An empty message or service part cannot be an empty struct on the wire:
/// rosidl gives it one member, `uint8 structure_needs_at_least_one_member`
/// (see `share/std_srvs/srv/Empty.idl`), which Fast DDS sends as one zero byte
/// (rclpy's serialization of `Empty.Request()` is the encapsulation header
/// `00 01 00 00`, the byte `00`, then three bytes of padding). rclpy's Python
/// classes have no fields for it; the C struct does. So the empty parts here
/// carry that member; it is always 0.
pub mod std_srvs {
    use serde::{Deserialize, Serialize};

    use super::RosServiceType;

    /// [std_srvs/srv/Empty_Request](https://github.com/ros2/common_interfaces/blob/kilted/std_srvs/srv/Empty.srv)
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct EmptyRequest {
        pub structure_needs_at_least_one_member: u8,
    }
    impl ros2_client::Message for EmptyRequest {}

    /// [std_srvs/srv/Empty_Response](https://github.com/ros2/common_interfaces/blob/kilted/std_srvs/srv/Empty.srv)
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct EmptyResponse {
        pub structure_needs_at_least_one_member: u8,
    }
    impl ros2_client::Message for EmptyResponse {}

    /// The service `std_srvs/srv/Empty` (no data either way).
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct Empty;

    impl RosServiceType for Empty {
        const PACKAGE: &'static str = "std_srvs";
        const NAME: &'static str = "Empty";
        const TYPE: &'static str = "std_srvs/srv/Empty";
        type Request = EmptyRequest;
        type Response = EmptyResponse;
    }

    /// [std_srvs/srv/Trigger_Request](https://github.com/ros2/common_interfaces/blob/kilted/std_srvs/srv/Trigger.srv)
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct TriggerRequest {
        pub structure_needs_at_least_one_member: u8,
    }
    impl ros2_client::Message for TriggerRequest {}

    /// [std_srvs/srv/Trigger_Response](https://github.com/ros2/common_interfaces/blob/kilted/std_srvs/srv/Trigger.srv)
    #[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
    pub struct TriggerResponse {
        /// Whether the triggered action succeeded.
        pub success: bool,
        /// Informational, e.g. for error messages.
        pub message: String,
    }
    impl ros2_client::Message for TriggerResponse {}

    impl TriggerResponse {
        pub fn ok(message: impl Into<String>) -> Self {
            TriggerResponse {
                success: true,
                message: message.into(),
            }
        }

        pub fn failed(message: impl Into<String>) -> Self {
            TriggerResponse {
                success: false,
                message: message.into(),
            }
        }
    }

    /// The service `std_srvs/srv/Trigger`.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
    pub struct Trigger;

    impl RosServiceType for Trigger {
        const PACKAGE: &'static str = "std_srvs";
        const NAME: &'static str = "Trigger";
        const TYPE: &'static str = "std_srvs/srv/Trigger";
        type Request = TriggerRequest;
        type Response = TriggerResponse;
    }
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use rustdds::{
        serialization::{deserialize_from_cdr_with_rep_id, to_writer_with_rep_id},
        RepresentationIdentifier,
    };
    use serde::{de::DeserializeOwned, Serialize};

    use super::{
        builtin_interfaces::{Duration, Time, TimeExt},
        geometry_msgs::*,
        nav_msgs::{Odometry, Path},
        rosgraph_msgs::Clock,
        sensor_msgs::CompressedImage,
        std_msgs::{ColorRGBA, Header},
        std_srvs::{EmptyRequest, Trigger, TriggerRequest, TriggerResponse},
        tf2_msgs::TFMessage,
        visualization_msgs::{Marker, MarkerArray, MeshFile, UVCoordinate},
        RosMessageType, RosServiceType,
    };

    /// Serialize as ros2-client's publishers do: CDR little endian, payload
    /// only (the 4-byte encapsulation header is rustdds's business).
    fn cdr<T: Serialize>(value: &T) -> Vec<u8> {
        let mut buf = Vec::new();
        to_writer_with_rep_id(&mut buf, value, RepresentationIdentifier::CDR_LE).unwrap();
        buf
    }

    /// Deserialize a full rclpy serialization (encapsulation header + payload).
    fn from_rclpy<T: DeserializeOwned>(hex: &str) -> (T, usize) {
        let bytes = decode_hex(hex);
        assert_eq!(&bytes[..4], &[0, 1, 0, 0], "CDR_LE encapsulation header");
        let (value, consumed) =
            deserialize_from_cdr_with_rep_id::<T>(&bytes[4..], RepresentationIdentifier::CDR_LE)
                .unwrap();
        (value, bytes.len() - 4 - consumed)
    }

    fn decode_hex(hex: &str) -> Vec<u8> {
        (0..hex.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&hex[i..i + 2], 16).unwrap())
            .collect()
    }

    fn wrap(a: f64) -> f64 {
        (a + PI).rem_euclid(2.0 * PI) - PI
    }

    #[test]
    fn quaternion_yaw_round_trip() {
        let mut angles: Vec<f64> = (-360..=360).map(|i| i as f64 * PI / 360.0).collect();
        angles.extend([PI, -PI, 0.0, -0.0, 1e-12, -1e-12, PI - 1e-12, -PI + 1e-12]);
        for &a in &angles {
            let q = Quaternion::from_yaw(a);
            assert!((q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0).abs() < 1e-15);
            let y = q.yaw();
            assert!((-PI..=PI).contains(&y), "yaw {y} out of range");
            assert!(wrap(y - a).abs() < 1e-12, "yaw({a}) came back as {y}");
            // scale does not matter
            for s in [1e-6, 0.5, 3.7, 1e6] {
                let qs = Quaternion {
                    x: q.x * s,
                    y: q.y * s,
                    z: q.z * s,
                    w: q.w * s,
                };
                assert!(
                    wrap(qs.yaw() - a).abs() < 1e-12,
                    "scaled {s}: yaw({a}) = {}",
                    qs.yaw()
                );
            }
            // -q is the same rotation
            let qn = Quaternion {
                x: -q.x,
                y: -q.y,
                z: -q.z,
                w: -q.w,
            };
            assert!(wrap(qn.yaw() - a).abs() < 1e-12);
        }
        // +-pi stay exactly what they were (atan2 keeps the sign of the zero-ish sine)
        assert_eq!(Quaternion::from_yaw(PI).yaw(), PI);
        assert_eq!(Quaternion::from_yaw(-PI).yaw(), -PI);
        // angles outside [-pi, pi] come back wrapped
        assert!((Quaternion::from_yaw(1.5 * PI).yaw() + 0.5 * PI).abs() < 1e-12);
        assert!((Quaternion::from_yaw(-2.5 * PI).yaw() + 0.5 * PI).abs() < 1e-12);
    }

    #[test]
    fn quaternion_yaw_special_inputs() {
        assert!(Quaternion::from_yaw(f64::NAN).yaw().is_nan());
        for i in 0..4 {
            let mut c = [0.0, 0.0, 0.0, 1.0];
            c[i] = f64::NAN;
            let q = Quaternion {
                x: c[0],
                y: c[1],
                z: c[2],
                w: c[3],
            };
            assert!(q.yaw().is_nan(), "NaN in component {i}");
        }
        assert_eq!(Quaternion::IDENTITY.yaw(), 0.0);
        assert_eq!(Quaternion::default(), Quaternion::IDENTITY);
        // a yaw hidden in a rotation with roll and pitch: z-y-x Euler
        // (yaw 0.7, pitch 0.3, roll -0.4), scaled by 2
        let (y, p, r) = (0.7f64, 0.3f64, -0.4f64);
        let (sy, cy) = (y / 2.0).sin_cos();
        let (sp, cp) = (p / 2.0).sin_cos();
        let (sr, cr) = (r / 2.0).sin_cos();
        let q = Quaternion {
            x: 2.0 * (sr * cp * cy - cr * sp * sy),
            y: 2.0 * (cr * sp * cy + sr * cp * sy),
            z: 2.0 * (cr * cp * sy - sr * sp * cy),
            w: 2.0 * (cr * cp * cy + sr * sp * sy),
        };
        assert!((q.yaw() - y).abs() < 1e-12);
    }

    #[test]
    fn time_and_duration_helpers() {
        assert_eq!(Time::from_secs_f64(1.5).to_nanos(), 1_500_000_000);
        assert_eq!(Time::from_secs_f64(-1.5).to_nanos(), -1_500_000_000);
        assert_eq!(Time::from_secs_f64(f64::NAN), Time::ZERO);
        assert!((Time::new(12, 345).as_secs_f64() - 12.000000345).abs() < 1e-12);
        assert!((Time::from_nanos(-1_500_000_000).as_secs_f64() + 1.5).abs() < 1e-12);
        assert!((Time::new(1_700_000_000, 5).as_secs_f64() - 1.7e9).abs() < 1e-6);
        assert_eq!(
            Duration::from_secs_f64(-1.5),
            Duration {
                sec: -2,
                nanosec: 500_000_000
            }
        );
        assert_eq!(Duration::from_secs_f64(2.5).to_nanos(), 2_500_000_000);
        assert!((Duration::from_secs_f64(-1.5).as_secs_f64() + 1.5).abs() < 1e-12);
        assert_eq!(
            Duration::from(std::time::Duration::from_millis(1500)).to_nanos(),
            1_500_000_000
        );
        assert_eq!(Duration::from_nanos(i64::MAX).sec, i32::MAX);
        assert_eq!(Duration::from_nanos(i64::MIN).sec, i32::MIN);
        let r: ros2_client::builtin_interfaces::Duration = Duration::from_secs_f64(-0.25).into();
        assert_eq!(r.to_nanos(), -250_000_000);
        assert_eq!(Duration::from(r), Duration::from_secs_f64(-0.25));
        // ros2_client's Time goes on the wire as { int32 sec, uint32 nanosec }
        assert_eq!(cdr(&Time::new(12, 345)), [12, 0, 0, 0, 0x59, 1, 0, 0]);
        assert_eq!(
            cdr(&Time::from_nanos(-1)),
            [0xff, 0xff, 0xff, 0xff, 0xff, 0xc9, 0x9a, 0x3b]
        );
    }

    #[test]
    fn type_names() {
        assert_eq!(Odometry::TYPE, "nav_msgs/msg/Odometry");
        assert_eq!(
            Twist::type_name().dds_msg_type(),
            "geometry_msgs::msg::dds_::Twist_"
        );
        assert_eq!(TFMessage::TYPE, "tf2_msgs/msg/TFMessage");
        assert_eq!(Clock::TYPE, "rosgraph_msgs/msg/Clock");
        assert_eq!(Marker::NAME, "Marker");
        assert_eq!(Trigger::TYPE, "std_srvs/srv/Trigger");
        assert_eq!(Trigger::type_name().type_name(), "Trigger");
        assert_eq!(Trigger::type_name().package_name(), "std_srvs");
    }

    /// Byte count of a CDR (XCDR1, little endian) payload built up field by
    /// field: primitives are aligned to their own size (8 for float64),
    /// counted from the start of the payload; strings are a uint32 length
    /// (including the NUL), the bytes and a NUL; a fixed array has no length.
    struct CdrLen(usize);
    impl CdrLen {
        fn prim(&mut self, size: usize) -> &mut Self {
            self.0 = self.0.next_multiple_of(size) + size;
            self
        }
        fn f64s(&mut self, n: usize) -> &mut Self {
            for _ in 0..n {
                self.prim(8);
            }
            self
        }
        fn string(&mut self, s: &str) -> &mut Self {
            self.prim(4);
            self.0 += s.len() + 1;
            self
        }
        fn header(&mut self, frame_id: &str) -> &mut Self {
            self.prim(4).prim(4).string(frame_id)
        }
    }

    #[test]
    fn odometry_cdr_length_matches_layout() {
        let mut odom = Odometry {
            header: Header::new(Time::new(1_700_000_000, 123_456_789), "odom"),
            child_frame_id: "base_link".into(),
            ..Default::default()
        };
        odom.pose.covariance[35] = 1.0;
        let mut want = CdrLen(0);
        want.header("odom") // 8 + 4 + 5 = 17
            .string("base_link") // pad to 20, + 4 + 10 = 34
            .f64s(7) // pad to 40: pose (position 3, orientation 4) -> 96
            .f64s(36) // pose covariance, no length -> 384
            .f64s(6) // twist -> 432
            .f64s(36); // twist covariance -> 720
        assert_eq!(want.0, 720);
        let bytes = cdr(&odom);
        // A Vec<f64> covariance would add two u32 lengths (and padding): 728.
        assert_eq!(bytes.len(), want.0);
        // rclpy's own serialization of such an Odometry is 724 bytes (4 + 720).
        assert_eq!(&bytes[40..48], &0.0f64.to_le_bytes()); // position.x at offset 40
        assert_eq!(&bytes[376..384], &1.0f64.to_le_bytes()); // covariance[35]

        // other frame id lengths move the padding, not the total past 8-alignment
        let odom2 = Odometry {
            header: Header::new(Time::ZERO, "o"),
            child_frame_id: "b".into(),
            ..Default::default()
        };
        let mut want2 = CdrLen(0);
        want2.header("o").string("b").f64s(7 + 36 + 6 + 36);
        assert_eq!(cdr(&odom2).len(), want2.0);

        let back: Odometry =
            deserialize_from_cdr_with_rep_id(&bytes, RepresentationIdentifier::CDR_LE)
                .unwrap()
                .0;
        assert_eq!(back, odom);
    }

    #[test]
    fn fixed_and_empty_layouts() {
        assert_eq!(cdr(&PoseWithCovariance::default()).len(), (7 + 36) * 8);
        assert_eq!(cdr(&TwistWithCovariance::default()).len(), (6 + 36) * 8);
        // empty request parts: one uint8 on the wire
        assert_eq!(cdr(&EmptyRequest::default()), [0]);
        assert_eq!(cdr(&TriggerRequest::default()), [0]);
        assert_eq!(
            cdr(&TriggerResponse::ok("ok")),
            [1, 0, 0, 0, 3, 0, 0, 0, b'o', b'k', 0]
        );
        assert_eq!(cdr(&Clock::default()), [0; 8]);
        assert_eq!(cdr(&TFMessage::default()), [0; 4]);
        assert_eq!(cdr(&MarkerArray::default()), [0; 4]);
    }

    // rclpy 9.1.2 / Fast DDS serializations (`rclpy.serialization.serialize_message`)
    // of the samples built in `scripts/check_msg_layout.py --golden`. Fast DDS
    // leaves padding bytes unzeroed, so these are compared through
    // deserialization and length, not byte for byte.
    const ODOMETRY: &str = "0001000000f1536515cd5b07050000006f646f6d000000000a000000626173655f6c696e6b00000000000000000000000000f83f00000000000002c0000000000000c03f00000000000000000000000000000000333333333333e33f9a9999999999e93f0000000000000000000000000000f03f000000000000004000000000000008400000000000001040000000000000144000000000000018400000000000001c40000000000000204000000000000022400000000000002440000000000000264000000000000028400000000000002a400000000000002c400000000000002e4000000000000030400000000000003140000000000000324000000000000033400000000000003440000000000000354000000000000036400000000000003740000000000000384000000000000039400000000000003a400000000000003b400000000000003c400000000000003d400000000000003e400000000000003f400000000000004040000000000080404000000000000041400000000000804140000000000000e03f0000000000000000000000000000b0bf0000000000000000000000000000a03f000000000000fcbf0000000000005940000000000040594000000000008059400000000000c059400000000000005a400000000000405a400000000000805a400000000000c05a400000000000005b400000000000405b400000000000805b400000000000c05b400000000000005c400000000000405c400000000000805c400000000000c05c400000000000005d400000000000405d400000000000805d400000000000c05d400000000000005e400000000000405e400000000000805e400000000000c05e400000000000005f400000000000405f400000000000805f400000000000c05f40000000000000604000000000002060400000000000406040000000000060604000000000008060400000000000a060400000000000c060400000000000e06040"; // 724 bytes
    const MARKER: &str = "00010000fbffffff07000000040000006d617000060000006669656c6400650fd6ffffff0400000003000000000000000000084000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000f03f9a9999999999b93f9a9999999999c93f333333333333d33f0000803f0000003f0000803e0000403f020000000065cd1d0100651402000000000000000000f03f00000000000000400000000000000840000000000000f0bf00000000000000c000000000000008c001000000000000000000803f000000000000803f0f000000656d6265646465643a2f2f746578000000000000000000000400000063616d0004000000706e67000300000001020300010000000000803e0000403f030000006869002510000000656d6265646465643a2f2f6d65736800060000006d2e73746c00642605000000090807060501"; // 338 bytes
    const PATH: &str = "000100000000000000000000040000006d617000020000000000000000000000030000006d30000060a837c1000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000f03f0100000000000000030000006d3100c1000000000000f03f00000000000000000000000000000000000000000000000000000000000000000000000000000000000000000000f03f"; // 172 bytes
    const TWIST_STAMPED: &str = "0001000000000000000000000a000000626173655f6c696e6b005a97000000000000d03f0000000000000000000000000000000000000000000000000000000000000000000000000000e0bf"; // 76 bytes
    const CLOCK: &str = "000100000c00000059010000"; // 12 bytes
    const TRIGGER_RESPONSE: &str = "0001000001550000030000006f6b00"; // 15 bytes
    const TRIGGER_REQUEST: &str = "0001000000550000"; // 8 bytes
    const EMPTY_REQUEST: &str = "0001000000550000"; // 8 bytes

    /// `value` equals what rclpy sent, and re-serializes to the same length
    /// (Fast DDS pads an empty struct's payload to 4 bytes; nothing else here
    /// has trailing padding).
    fn check_against_rclpy<T>(hex: &str, value: &T)
    where
        T: Serialize + DeserializeOwned + PartialEq + std::fmt::Debug,
    {
        let (back, left_over) = from_rclpy::<T>(hex);
        assert_eq!(&back, value);
        let rust_len = cdr(value).len();
        assert!(
            left_over < 4,
            "{left_over} bytes of rclpy's payload left unread"
        );
        assert_eq!(rust_len + left_over, hex.len() / 2 - 4);
    }

    #[test]
    fn matches_rclpy_odometry() {
        let mut odom = Odometry {
            header: Header::new(Time::new(1_700_000_000, 123_456_789), "odom"),
            child_frame_id: "base_link".into(),
            ..Default::default()
        };
        odom.pose.pose = Pose {
            position: Point::new(1.5, -2.25, 0.125),
            orientation: Quaternion {
                x: 0.0,
                y: 0.0,
                z: 0.6,
                w: 0.8,
            },
        };
        odom.pose.covariance = std::array::from_fn(|i| i as f64);
        odom.twist.twist = Twist {
            linear: Vector3::new(0.5, 0.0, -0.0625),
            angular: Vector3::new(0.0, 0.03125, -1.75),
        };
        odom.twist.covariance = std::array::from_fn(|i| 100.0 + i as f64);
        check_against_rclpy(ODOMETRY, &odom);
        assert_eq!(cdr(&odom).len(), 720);
    }

    #[test]
    fn matches_rclpy_marker() {
        let marker = Marker {
            header: Header::new(Time::new(-5, 7), "map"),
            ns: "field".into(),
            id: -42,
            r#type: Marker::LINE_STRIP,
            action: Marker::DELETEALL,
            pose: Pose {
                position: Point::new(3.0, 0.0, 0.0),
                orientation: Quaternion::IDENTITY,
            },
            scale: Vector3::new(0.1, 0.2, 0.3),
            color: ColorRGBA::new(1.0, 0.5, 0.25, 0.75),
            lifetime: Duration {
                sec: 2,
                nanosec: 500_000_000,
            },
            frame_locked: true,
            points: vec![Point::new(1.0, 2.0, 3.0), Point::new(-1.0, -2.0, -3.0)],
            colors: vec![ColorRGBA::new(0.0, 1.0, 0.0, 1.0)],
            texture_resource: "embedded://tex".into(),
            texture: CompressedImage {
                header: Header::new(Time::ZERO, "cam"),
                format: "png".into(),
                data: vec![1, 2, 3],
            },
            uv_coordinates: vec![UVCoordinate { u: 0.25, v: 0.75 }],
            text: "hi".into(),
            mesh_resource: "embedded://mesh".into(),
            mesh_file: MeshFile {
                filename: "m.stl".into(),
                data: vec![9, 8, 7, 6, 5],
            },
            mesh_use_embedded_materials: true,
        };
        check_against_rclpy(MARKER, &marker);
        let array = MarkerArray {
            markers: vec![marker.clone(), Marker::default()],
        };
        let bytes = cdr(&array);
        let back: MarkerArray =
            deserialize_from_cdr_with_rep_id(&bytes, RepresentationIdentifier::CDR_LE)
                .unwrap()
                .0;
        assert_eq!(back, array);
    }

    #[test]
    fn matches_rclpy_small_messages() {
        let path = Path {
            header: Header::new(Time::ZERO, "map"),
            poses: (0..2)
                .map(|i| PoseStamped {
                    header: Header::new(Time::new(i, 0), format!("m{i}")),
                    pose: Pose {
                        position: Point::new(i as f64, 0.0, 0.0),
                        orientation: Quaternion::IDENTITY,
                    },
                })
                .collect(),
        };
        check_against_rclpy(PATH, &path);

        let twist = TwistStamped {
            header: Header::new(Time::ZERO, "base_link"),
            twist: Twist::planar(0.25, -0.5),
        };
        check_against_rclpy(TWIST_STAMPED, &twist);

        check_against_rclpy(
            CLOCK,
            &Clock {
                clock: Time::new(12, 345),
            },
        );
        check_against_rclpy(TRIGGER_RESPONSE, &TriggerResponse::ok("ok"));
        check_against_rclpy(TRIGGER_REQUEST, &TriggerRequest::default());
        check_against_rclpy(EMPTY_REQUEST, &EmptyRequest::default());
        // The service trait ties the parts together.
        let _: <Trigger as RosServiceType>::Request = TriggerRequest::default();
    }

    #[test]
    fn tf_message_round_trip() {
        let tf = TFMessage {
            transforms: vec![TransformStamped {
                header: Header::new(Time::new(3, 4), "odom"),
                child_frame_id: "base_link".into(),
                transform: Transform {
                    translation: Vector3::new(1.0, 2.0, 0.0),
                    rotation: Quaternion::from_yaw(0.5),
                },
            }],
        };
        let bytes = cdr(&tf);
        // u32 count 4, stamp -> 12, frame id (4 + 5) -> 21, pad to 24,
        // child frame id (4 + 10) -> 38, pad to 40, 7 f64 -> 96
        assert_eq!(bytes.len(), 96);
        let back: TFMessage =
            deserialize_from_cdr_with_rep_id(&bytes, RepresentationIdentifier::CDR_LE)
                .unwrap()
                .0;
        assert_eq!(back, tf);
    }
}
