//! CDR messages: every type round-trips, random and truncated bytes are errors and never a panic, and the
//! bytes of a known message are what ROS 2 writes.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_ros::msgs::{
    ArrayDimension, CameraInfo, Float32MultiArray, GridMap, Header, Image, Marker, MarkerArray,
    OccupancyGrid, Pose, PoseStamped, RosMessage, TfMessage, Time, TransformStamped,
};

fn header(frame: &str) -> Header {
    Header {
        stamp: Time {
            sec: 1_700_000_000,
            nanosec: 123_456_789,
        },
        frame_id: frame.into(),
    }
}

fn samples() -> (
    Image,
    CameraInfo,
    TfMessage,
    PoseStamped,
    OccupancyGrid,
    GridMap,
) {
    let image = Image {
        header: header("camera_depth_optical_frame"),
        height: 2,
        width: 3,
        encoding: "16UC1".into(),
        is_bigendian: 0,
        step: 6,
        data: (0..12).collect(),
    };
    let info = CameraInfo {
        header: header("camera_depth_optical_frame"),
        height: 2,
        width: 3,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [1.0, 0.0, 1.5, 0.0, 1.0, 1.0, 0.0, 0.0, 1.0],
        roi: [1, 2, 3, 4],
        roi_do_rectify: true,
        ..CameraInfo::default()
    };
    let tf = TfMessage {
        transforms: vec![TransformStamped {
            header: header("world"),
            child_frame_id: "tool0".into(),
            transform: Pose {
                position: [0.1, 0.2, 0.3],
                orientation: [0.0, 0.0, 0.38268343236, 0.92387953251],
            },
        }],
    };
    let pose = PoseStamped {
        header: header("world"),
        pose: Pose::default(),
    };
    let grid = OccupancyGrid {
        header: header("world"),
        resolution: 0.002,
        width: 2,
        height: 2,
        data: vec![-1, 0, 50, 100],
        ..OccupancyGrid::default()
    };
    let grid_map = GridMap {
        header: header("world"),
        resolution: 0.002,
        length_x: 0.004,
        length_y: 0.004,
        layers: vec!["occupancy".into()],
        basic_layers: vec!["occupancy".into()],
        data: vec![Float32MultiArray {
            dim: vec![ArrayDimension {
                label: "column_index".into(),
                size: 2,
                stride: 4,
            }],
            data_offset: 0,
            data: vec![f32::NAN, 0.5, 0.25, 1.0],
        }],
        ..GridMap::default()
    };
    (image, info, tf, pose, grid, grid_map)
}

fn arrows() -> MarkerArray {
    MarkerArray {
        markers: vec![Marker {
            header: header("world"),
            ns: "pushes".into(),
            id: 3,
            kind: Marker::ARROW,
            points: vec![[0.1, 0.2, 0.3], [0.15, 0.2, 0.3]],
            scale: [0.006, 0.014, 0.015],
            color: [1.0, 0.35, 0.0, 1.0],
            text: "push 3".into(),
            ..Marker::default()
        }],
    }
}

fn round_trip<M: RosMessage + PartialEq + std::fmt::Debug>(m: &M) {
    let bytes = m.to_cdr();
    assert_eq!(&M::from_cdr(&bytes).expect("decodes"), m, "{}", M::TYPE);
    // Every strict prefix of the message is an error, never a panic.
    for end in 0..bytes.len() {
        assert!(
            M::from_cdr(&bytes[..end]).is_err(),
            "{} prefix {end}",
            M::TYPE
        );
    }
}

#[test]
fn every_message_round_trips_and_its_prefixes_are_errors() {
    let (image, info, tf, pose, grid, grid_map) = samples();
    round_trip(&image);
    round_trip(&info);
    round_trip(&tf);
    round_trip(&pose);
    round_trip(&grid);
    round_trip(&arrows());
    let bytes = grid_map.to_cdr();
    let back = GridMap::from_cdr(&bytes).expect("decodes");
    assert_eq!(
        back.to_cdr(),
        bytes,
        "NaN compares unequal, so the bytes are compared"
    );
}

#[test]
fn a_tf_message_has_the_bytes_ros_2_writes() {
    let tf = TfMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp: Time { sec: 1, nanosec: 2 },
                frame_id: "a".into(),
            },
            child_frame_id: "b".into(),
            transform: Pose::default(),
        }],
    };
    let bytes = tf.to_cdr();
    let mut want: Vec<u8> = vec![0, 1, 0, 0];
    want.extend(1u32.to_le_bytes()); // one transform
    want.extend(1i32.to_le_bytes()); // sec
    want.extend(2u32.to_le_bytes()); // nanosec
    want.extend(2u32.to_le_bytes()); // "a" and its NUL
    want.extend(b"a\0");
    want.extend([0, 0]); // align to 4
    want.extend(2u32.to_le_bytes());
    want.extend(b"b\0");
    want.extend([0, 0, 0, 0, 0, 0]); // align the f64s to 8 (offset 26 -> 32)
    for v in [0.0f64, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0] {
        want.extend(v.to_le_bytes());
    }
    assert_eq!(bytes, want);
}

#[test]
fn ten_thousand_random_messages_are_errors_or_messages_never_panics() {
    let mut rng = ChaCha8Rng::seed_from_u64(20);
    let (image, info, tf, _, grid, grid_map) = samples();
    let valid = [
        image.to_cdr(),
        info.to_cdr(),
        tf.to_cdr(),
        grid.to_cdr(),
        grid_map.to_cdr(),
        arrows().to_cdr(),
    ];
    let mut decoded = 0;
    for case in 0..10_000 {
        let bytes: Vec<u8> = if case % 2 == 0 {
            let n = rng.random_range(0..600);
            let mut b: Vec<u8> = (0..n).map(|_| rng.random()).collect();
            if n >= 2 && case % 4 == 0 {
                b[0] = 0;
                b[1] = 1;
            }
            b
        } else {
            // A valid message with a few bytes flipped: lengths and counts go wrong deep inside.
            let mut b = valid[case % valid.len()].clone();
            for _ in 0..rng.random_range(1..4) {
                let i = rng.random_range(4..b.len());
                b[i] = rng.random();
            }
            b
        };
        decoded += usize::from(Image::from_cdr(&bytes).is_ok());
        decoded += usize::from(CameraInfo::from_cdr(&bytes).is_ok());
        decoded += usize::from(TfMessage::from_cdr(&bytes).is_ok());
        decoded += usize::from(OccupancyGrid::from_cdr(&bytes).is_ok());
        decoded += usize::from(GridMap::from_cdr(&bytes).is_ok());
        decoded += usize::from(PoseStamped::from_cdr(&bytes).is_ok());
        decoded += usize::from(MarkerArray::from_cdr(&bytes).is_ok());
    }
    // Both ways out were taken: corrupted messages that still parse, and bytes that are refused.
    assert!(
        decoded > 0 && decoded < 70_000,
        "{decoded} of 70000 decoded"
    );
}

#[test]
fn a_malformed_message_is_one_line_naming_its_type() {
    let e = Image::from_cdr(&[0, 1, 0, 0, 5]).unwrap_err().to_string();
    assert!(
        e.contains("sensor_msgs/msg/Image") && e.contains("byte"),
        "{e}"
    );
    assert_eq!(e.lines().count(), 1);
    let e = TfMessage::from_cdr(&[0, 3, 0, 0]).unwrap_err().to_string();
    assert!(
        e.contains("tf2_msgs/msg/TFMessage") && e.contains("encapsulation"),
        "{e}"
    );
}
