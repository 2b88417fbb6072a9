//! The ROS 2 messages vpush reads and writes, with their CDR encoding and their `ros2msg` definitions (what an
//! MCAP recording stores as each channel's schema, so that a reader without the packages can decode it).

use crate::cdr::{CdrReader, CdrWriter};
use crate::RosError;

/// A message type: its name, definition, and CDR form.
pub trait RosMessage: Sized {
    /// The type's name as rosbag2 writes it (`sensor_msgs/msg/Image`).
    const TYPE: &'static str;
    /// Its `ros2msg` definition with the definitions it uses appended, as MCAP schemas hold it.
    fn definition() -> String;
    /// Writes the fields.
    fn write(&self, w: &mut CdrWriter);
    /// Reads the fields.
    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError>;

    /// The message as CDR bytes.
    fn to_cdr(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        self.write(&mut w);
        w.finish()
    }

    /// A message from CDR bytes; trailing bytes are allowed (some writers pad).
    fn from_cdr(bytes: &[u8]) -> Result<Self, RosError> {
        Self::read(&mut CdrReader::new(bytes, Self::TYPE)?)
    }

    /// A message from the CDR of its fields without the encapsulation header, in the given byte order.
    fn from_cdr_body(body: &[u8], little_endian: bool) -> Result<Self, RosError> {
        Self::read(&mut CdrReader::from_body(body, little_endian, Self::TYPE))
    }
}

const SEPARATOR: &str =
    "================================================================================\n";

/// A definition followed by those of the types it uses, each under its `MSG:` line.
fn with_dependencies(main: &str, deps: &[(&str, &str)]) -> String {
    let mut out = main.to_string();
    for (name, text) in deps {
        out.push_str(SEPARATOR);
        out.push_str(&format!("MSG: {name}\n{text}"));
    }
    out
}

const TIME: (&str, &str) = ("builtin_interfaces/Time", "int32 sec\nuint32 nanosec\n");
const HEADER: (&str, &str) = (
    "std_msgs/Header",
    "builtin_interfaces/Time stamp\nstring frame_id\n",
);
const VECTOR3: (&str, &str) = ("geometry_msgs/Vector3", "float64 x\nfloat64 y\nfloat64 z\n");
const QUATERNION: (&str, &str) = (
    "geometry_msgs/Quaternion",
    "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
);
const POINT: (&str, &str) = ("geometry_msgs/Point", "float64 x\nfloat64 y\nfloat64 z\n");
const POSE: (&str, &str) = (
    "geometry_msgs/Pose",
    "Point position\nQuaternion orientation\n",
);
const TRANSFORM: (&str, &str) = (
    "geometry_msgs/Transform",
    "Vector3 translation\nQuaternion rotation\n",
);
const TRANSFORM_STAMPED: (&str, &str) = (
    "geometry_msgs/TransformStamped",
    "std_msgs/Header header\nstring child_frame_id\nTransform transform\n",
);

/// A time stamp.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds.
    pub nanosec: u32,
}

impl Time {
    /// The stamp in seconds.
    pub fn seconds(&self) -> f64 {
        f64::from(self.sec) + 1e-9 * f64::from(self.nanosec)
    }

    /// The stamp of `nanos` nanoseconds since the epoch.
    pub fn from_nanos(nanos: u64) -> Self {
        Self {
            sec: i32::try_from(nanos / 1_000_000_000).unwrap_or(i32::MAX),
            nanosec: (nanos % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch (0 before it).
    pub fn nanos(&self) -> u64 {
        u64::try_from(self.sec).unwrap_or(0) * 1_000_000_000 + u64::from(self.nanosec)
    }

    fn write(&self, w: &mut CdrWriter) {
        w.i32(self.sec);
        w.u32(self.nanosec);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        Ok(Self {
            sec: r.i32()?,
            nanosec: r.u32()?,
        })
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Header {
    /// When.
    pub stamp: Time,
    /// The frame the data is in.
    pub frame_id: String,
}

impl Header {
    fn write(&self, w: &mut CdrWriter) {
        self.stamp.write(w);
        w.string(&self.frame_id);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        Ok(Self {
            stamp: Time::read(r)?,
            frame_id: r.string()?,
        })
    }
}

/// `geometry_msgs/Pose` (also `Transform`: a translation and a rotation quaternion x, y, z, w).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Position or translation, metres.
    pub position: [f64; 3],
    /// Orientation or rotation, x, y, z, w.
    pub orientation: [f64; 4],
}

impl Default for Pose {
    fn default() -> Self {
        Self {
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

impl Pose {
    fn write(&self, w: &mut CdrWriter) {
        self.position.iter().for_each(|v| w.f64(*v));
        self.orientation.iter().for_each(|v| w.f64(*v));
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        Ok(Self {
            position: r.f64_array()?,
            orientation: r.f64_array()?,
        })
    }
}

/// `sensor_msgs/Image`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Image {
    /// Stamp and the camera's optical frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`16UC1`: millimetres, `32FC1`: metres).
    pub encoding: String,
    /// Whether the data is big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// The pixels.
    pub data: Vec<u8>,
}

impl RosMessage for Image {
    const TYPE: &'static str = "sensor_msgs/msg/Image";

    fn definition() -> String {
        with_dependencies(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
            &[HEADER, TIME],
        )
    }

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.u8(self.is_bigendian);
        w.u32(self.step);
        w.bytes(&self.data);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        Ok(Self {
            header: Header::read(r)?,
            height: r.u32()?,
            width: r.u32()?,
            encoding: r.string()?,
            is_bigendian: r.u8()?,
            step: r.u32()?,
            data: r.bytes()?,
        })
    }
}

/// `sensor_msgs/CameraInfo` (the fields vpush uses, and the rest so that it round-trips).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CameraInfo {
    /// Stamp and frame.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial` or empty.
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// The intrinsic matrix, row-major: fx 0 cx, 0 fy cy, 0 0 1.
    pub k: [f64; 9],
    /// Rectification rotation.
    pub r: [f64; 9],
    /// Projection matrix.
    pub p: [f64; 12],
    /// Binning.
    pub binning_x: u32,
    /// Binning.
    pub binning_y: u32,
    /// Region of interest: x offset, y offset, height, width.
    pub roi: [u32; 4],
    /// Whether the region is rectified.
    pub roi_do_rectify: bool,
}

impl RosMessage for CameraInfo {
    const TYPE: &'static str = "sensor_msgs/msg/CameraInfo";

    fn definition() -> String {
        with_dependencies(
            "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n",
            &[
                HEADER,
                TIME,
                (
                    "sensor_msgs/RegionOfInterest",
                    "uint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n",
                ),
            ],
        )
    }

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.distortion_model);
        w.f64_sequence(&self.d);
        self.k.iter().for_each(|v| w.f64(*v));
        self.r.iter().for_each(|v| w.f64(*v));
        self.p.iter().for_each(|v| w.f64(*v));
        w.u32(self.binning_x);
        w.u32(self.binning_y);
        self.roi.iter().for_each(|v| w.u32(*v));
        w.bool(self.roi_do_rectify);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        Ok(Self {
            header: Header::read(r)?,
            height: r.u32()?,
            width: r.u32()?,
            distortion_model: r.string()?,
            d: r.f64_sequence()?,
            k: r.f64_array()?,
            r: r.f64_array()?,
            p: r.f64_array()?,
            binning_x: r.u32()?,
            binning_y: r.u32()?,
            roi: [r.u32()?, r.u32()?, r.u32()?, r.u32()?],
            roi_do_rectify: r.bool()?,
        })
    }
}

/// `geometry_msgs/TransformStamped`: `child_frame_id`'s pose in `header.frame_id`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TransformStamped {
    /// Stamp and the parent frame.
    pub header: Header,
    /// The child frame.
    pub child_frame_id: String,
    /// `parent_from_child`.
    pub transform: Pose,
}

impl TransformStamped {
    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.string(&self.child_frame_id);
        self.transform.write(w);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        Ok(Self {
            header: Header::read(r)?,
            child_frame_id: r.string()?,
            transform: Pose::read(r)?,
        })
    }
}

/// `tf2_msgs/TFMessage`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TfMessage {
    /// The transforms.
    pub transforms: Vec<TransformStamped>,
}

impl RosMessage for TfMessage {
    const TYPE: &'static str = "tf2_msgs/msg/TFMessage";

    fn definition() -> String {
        with_dependencies(
            "geometry_msgs/TransformStamped[] transforms\n",
            &[
                TRANSFORM_STAMPED,
                HEADER,
                TIME,
                TRANSFORM,
                VECTOR3,
                QUATERNION,
            ],
        )
    }

    fn write(&self, w: &mut CdrWriter) {
        w.sequence_len(self.transforms.len());
        self.transforms.iter().for_each(|t| t.write(w));
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        // A transform takes at least 8 (stamp) + 4 + 4 (two strings) + 56 (seven f64) bytes.
        let n = r.sequence_len(72)?;
        Ok(Self {
            transforms: (0..n)
                .map(|_| TransformStamped::read(r))
                .collect::<Result<_, _>>()?,
        })
    }
}

/// `geometry_msgs/PoseStamped`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

impl RosMessage for PoseStamped {
    const TYPE: &'static str = "geometry_msgs/msg/PoseStamped";

    fn definition() -> String {
        with_dependencies(
            "std_msgs/Header header\nPose pose\n",
            &[HEADER, TIME, POSE, POINT, QUATERNION],
        )
    }

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        self.pose.write(w);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        Ok(Self {
            header: Header::read(r)?,
            pose: Pose::read(r)?,
        })
    }
}

/// `nav_msgs/OccupancyGrid`: row-major from the origin cell, 0 to 100 percent occupied, -1 unknown.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct OccupancyGrid {
    /// Stamp and frame.
    pub header: Header,
    /// When the map was made.
    pub map_load_time: Time,
    /// Cell edge, metres.
    pub resolution: f32,
    /// Cells along x.
    pub width: u32,
    /// Cells along y.
    pub height: u32,
    /// The pose of cell (0, 0)'s outer corner.
    pub origin: Pose,
    /// The cells.
    pub data: Vec<i8>,
}

impl RosMessage for OccupancyGrid {
    const TYPE: &'static str = "nav_msgs/msg/OccupancyGrid";

    fn definition() -> String {
        with_dependencies(
            "std_msgs/Header header\nMapMetaData info\nint8[] data\n",
            &[
                HEADER,
                TIME,
                (
                    "nav_msgs/MapMetaData",
                    "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\nuint32 height\ngeometry_msgs/Pose origin\n",
                ),
                POSE,
                POINT,
                QUATERNION,
            ],
        )
    }

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        self.map_load_time.write(w);
        w.f32(self.resolution);
        w.u32(self.width);
        w.u32(self.height);
        self.origin.write(w);
        w.sequence_len(self.data.len());
        self.data.iter().for_each(|v| w.i8(*v));
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        let header = Header::read(r)?;
        let map_load_time = Time::read(r)?;
        let (resolution, width, height) = (r.f32()?, r.u32()?, r.u32()?);
        let origin = Pose::read(r)?;
        let n = r.sequence_len(1)?;
        Ok(Self {
            header,
            map_load_time,
            resolution,
            width,
            height,
            origin,
            data: (0..n).map(|_| r.i8()).collect::<Result<_, _>>()?,
        })
    }
}

/// One dimension of a `std_msgs/MultiArrayLayout`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ArrayDimension {
    /// Its name (grid_map: `column_index`, `row_index`).
    pub label: String,
    /// Its size.
    pub size: u32,
    /// Elements per step along it.
    pub stride: u32,
}

/// `std_msgs/Float32MultiArray`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Float32MultiArray {
    /// The dimensions, outermost first.
    pub dim: Vec<ArrayDimension>,
    /// Padding at the start of `data`.
    pub data_offset: u32,
    /// The values.
    pub data: Vec<f32>,
}

impl Float32MultiArray {
    fn write(&self, w: &mut CdrWriter) {
        w.sequence_len(self.dim.len());
        for d in &self.dim {
            w.string(&d.label);
            w.u32(d.size);
            w.u32(d.stride);
        }
        w.u32(self.data_offset);
        w.f32_sequence(&self.data);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        let n = r.sequence_len(12)?;
        let dim = (0..n)
            .map(|_| {
                Ok(ArrayDimension {
                    label: r.string()?,
                    size: r.u32()?,
                    stride: r.u32()?,
                })
            })
            .collect::<Result<_, RosError>>()?;
        Ok(Self {
            dim,
            data_offset: r.u32()?,
            data: r.f32_sequence()?,
        })
    }
}

/// `grid_map_msgs/GridMap` (ROS 2): layers of a grid whose buffer index (0, 0) is the (+x, +y) corner, each
/// layer column-major (see [`crate::convert`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct GridMap {
    /// Stamp and frame.
    pub header: Header,
    /// Cell edge, metres.
    pub resolution: f64,
    /// Extent along x, metres.
    pub length_x: f64,
    /// Extent along y, metres.
    pub length_y: f64,
    /// The pose of the map's centre in the frame.
    pub pose: Pose,
    /// Layer names.
    pub layers: Vec<String>,
    /// Layers that must be valid for a cell to be.
    pub basic_layers: Vec<String>,
    /// One array per layer.
    pub data: Vec<Float32MultiArray>,
    /// Circular-buffer start row.
    pub outer_start_index: u16,
    /// Circular-buffer start column.
    pub inner_start_index: u16,
}

impl RosMessage for GridMap {
    const TYPE: &'static str = "grid_map_msgs/msg/GridMap";

    fn definition() -> String {
        with_dependencies(
            "std_msgs/Header header\ngrid_map_msgs/GridMapInfo info\nstring[] layers\nstring[] basic_layers\nstd_msgs/Float32MultiArray[] data\nuint16 outer_start_index\nuint16 inner_start_index\n",
            &[
                HEADER,
                TIME,
                (
                    "grid_map_msgs/GridMapInfo",
                    "float64 resolution\nfloat64 length_x\nfloat64 length_y\ngeometry_msgs/Pose pose\n",
                ),
                POSE,
                POINT,
                QUATERNION,
                (
                    "std_msgs/Float32MultiArray",
                    "MultiArrayLayout layout\nfloat32[] data\n",
                ),
                (
                    "std_msgs/MultiArrayLayout",
                    "MultiArrayDimension[] dim\nuint32 data_offset\n",
                ),
                (
                    "std_msgs/MultiArrayDimension",
                    "string label\nuint32 size\nuint32 stride\n",
                ),
            ],
        )
    }

    fn write(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.f64(self.resolution);
        w.f64(self.length_x);
        w.f64(self.length_y);
        self.pose.write(w);
        w.string_sequence(&self.layers);
        w.string_sequence(&self.basic_layers);
        w.sequence_len(self.data.len());
        self.data.iter().for_each(|d| d.write(w));
        w.u16(self.outer_start_index);
        w.u16(self.inner_start_index);
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        let header = Header::read(r)?;
        let (resolution, length_x, length_y) = (r.f64()?, r.f64()?, r.f64()?);
        let pose = Pose::read(r)?;
        let layers = r.string_sequence()?;
        let basic_layers = r.string_sequence()?;
        let n = r.sequence_len(12)?;
        let data = (0..n)
            .map(|_| Float32MultiArray::read(r))
            .collect::<Result<_, _>>()?;
        Ok(Self {
            header,
            resolution,
            length_x,
            length_y,
            pose,
            layers,
            basic_layers,
            data,
            outer_start_index: r.u16()?,
            inner_start_index: r.u16()?,
        })
    }
}

const COLOR: (&str, &str) = (
    "std_msgs/ColorRGBA",
    "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
);

/// `visualization_msgs/Marker` as ROS 2 Humble defines it: vpush draws arrows (pushes) with it; the texture,
/// UV and mesh fields are written empty and skipped when read.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Marker {
    /// Stamp and frame.
    pub header: Header,
    /// Namespace: with `id`, what a later marker replaces.
    pub ns: String,
    /// Its number within the namespace.
    pub id: i32,
    /// `ARROW` is 0.
    pub kind: i32,
    /// `ADD` is 0, `DELETE` 2, `DELETEALL` 3.
    pub action: i32,
    /// Its pose (an arrow given by points ignores it).
    pub pose: Pose,
    /// For an arrow by points: shaft diameter, head diameter, head length, metres.
    pub scale: [f64; 3],
    /// Red, green, blue, alpha in [0, 1].
    pub color: [f32; 4],
    /// How long it shows, seconds then nanoseconds; zero is for ever.
    pub lifetime: (i32, u32),
    /// Whether it moves with its frame.
    pub frame_locked: bool,
    /// An arrow's tail then head, in the header's frame.
    pub points: Vec<[f64; 3]>,
    /// A label shown with text markers.
    pub text: String,
}

impl Marker {
    /// `type` of an arrow.
    pub const ARROW: i32 = 0;

    fn write_fields(&self, w: &mut CdrWriter) {
        self.header.write(w);
        w.string(&self.ns);
        w.i32(self.id);
        w.i32(self.kind);
        w.i32(self.action);
        self.pose.write(w);
        self.scale.iter().for_each(|v| w.f64(*v));
        self.color.iter().for_each(|v| w.f32(*v));
        w.i32(self.lifetime.0);
        w.u32(self.lifetime.1);
        w.bool(self.frame_locked);
        w.sequence_len(self.points.len());
        self.points.iter().flatten().for_each(|v| w.f64(*v));
        w.sequence_len(0); // colors
        w.string(""); // texture_resource
        Header::default().write(w); // texture: sensor_msgs/CompressedImage
        w.string("");
        w.bytes(&[]);
        w.sequence_len(0); // uv_coordinates
        w.string(&self.text);
        w.string(""); // mesh_resource
        w.string(""); // mesh_file: filename, data
        w.bytes(&[]);
        w.bool(false);
    }

    fn read_fields(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        let header = Header::read(r)?;
        let (ns, id, kind, action) = (r.string()?, r.i32()?, r.i32()?, r.i32()?);
        let pose = Pose::read(r)?;
        let scale = r.f64_array::<3>()?;
        let color = [r.f32()?, r.f32()?, r.f32()?, r.f32()?];
        let lifetime = (r.i32()?, r.u32()?);
        let frame_locked = r.bool()?;
        let n = r.sequence_len(24)?;
        let points = (0..n)
            .map(|_| r.f64_array::<3>())
            .collect::<Result<_, _>>()?;
        let colors = r.sequence_len(16)?;
        (0..4 * colors).try_for_each(|_| r.f32().map(drop))?;
        r.string()?; // texture_resource
        Header::read(r)?;
        r.string()?;
        r.bytes()?;
        let uvs = r.sequence_len(8)?;
        (0..2 * uvs).try_for_each(|_| r.f32().map(drop))?;
        let text = r.string()?;
        r.string()?;
        r.string()?;
        r.bytes()?;
        r.bool()?;
        Ok(Self {
            header,
            ns,
            id,
            kind,
            action,
            pose,
            scale,
            color,
            lifetime,
            frame_locked,
            points,
            text,
        })
    }
}

/// `visualization_msgs/MarkerArray`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MarkerArray {
    /// The markers.
    pub markers: Vec<Marker>,
}

impl RosMessage for MarkerArray {
    const TYPE: &'static str = "visualization_msgs/msg/MarkerArray";

    fn definition() -> String {
        with_dependencies(
            "Marker[] markers\n",
            &[
                (
                    "visualization_msgs/Marker",
                    "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\nstd_msgs/ColorRGBA[] colors\nstring texture_resource\nsensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\nstring mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials\n",
                ),
                HEADER,
                TIME,
                POSE,
                POINT,
                QUATERNION,
                VECTOR3,
                COLOR,
                (
                    "builtin_interfaces/Duration",
                    "int32 sec\nuint32 nanosec\n",
                ),
                (
                    "sensor_msgs/CompressedImage",
                    "std_msgs/Header header\nstring format\nuint8[] data\n",
                ),
                (
                    "visualization_msgs/UVCoordinate",
                    "float32 u\nfloat32 v\n",
                ),
                (
                    "visualization_msgs/MeshFile",
                    "string filename\nuint8[] data\n",
                ),
            ],
        )
    }

    fn write(&self, w: &mut CdrWriter) {
        w.sequence_len(self.markers.len());
        self.markers.iter().for_each(|m| m.write_fields(w));
    }

    fn read(r: &mut CdrReader<'_>) -> Result<Self, RosError> {
        // A marker is at least its fixed fields: 100 bytes and more.
        let n = r.sequence_len(100)?;
        Ok(Self {
            markers: (0..n)
                .map(|_| Marker::read_fields(r))
                .collect::<Result<_, _>>()?,
        })
    }
}
