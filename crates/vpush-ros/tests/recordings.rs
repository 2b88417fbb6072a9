//! Transforms, the map's messages and MCAP recordings: what goes in comes out, and bad recordings are errors
//! that name the topic or the frames.

use glam::{Affine3A, Mat3, Vec3};
use vpush_map::{DepthImage, MapConfig, OccupancyHeightMap, PinholeIntrinsics};
use vpush_ros::bag::read_depth_frames;
use vpush_ros::convert::{
    camera_info_of, grid_map_of, image_of, occupancy_grid_of, pose_of, DepthEncoding,
};
use vpush_ros::msgs::{Header, Pose, TfMessage, Time, TransformStamped};
use vpush_ros::record::Recorder;
use vpush_ros::tf::TfBuffer;
use vpush_ros::RosConfig;

fn tf(parent: &str, child: &str, nanos: u64, x: f64, yaw: f64) -> TfMessage {
    let q = glam::DQuat::from_rotation_z(yaw);
    TfMessage {
        transforms: vec![TransformStamped {
            header: Header {
                stamp: Time::from_nanos(nanos),
                frame_id: parent.into(),
            },
            child_frame_id: child.into(),
            transform: Pose {
                position: [x, 0.0, 0.0],
                orientation: [q.x, q.y, q.z, q.w],
            },
        }],
    }
}

#[test]
fn a_lookup_interpolates_between_samples_and_composes_static_links() {
    let mut buffer = TfBuffer::new();
    buffer
        .add(&tf("world", "tool0", 1_000_000_000, 0.0, 0.0), false)
        .unwrap();
    buffer
        .add(&tf("world", "tool0", 2_000_000_000, 1.0, 1.0), false)
        .unwrap();
    buffer
        .add(&tf("tool0", "camera", 0, 0.5, 0.0), true)
        .unwrap();
    let at = buffer.lookup("world", "camera", 1_500_000_000, 0).unwrap();
    let q = glam::DQuat::from_rotation_z(0.5);
    assert!((at.rotation.dot(q).abs() - 1.0).abs() < 1e-12);
    let want = glam::DVec3::new(0.5, 0.0, 0.0) + q * glam::DVec3::new(0.5, 0.0, 0.0);
    assert!((at.translation - want).length() < 1e-12, "{at:?}");
    let back = buffer.lookup("camera", "world", 1_500_000_000, 0).unwrap();
    assert!((back.then(&at).translation).length() < 1e-12);
    let late = buffer.lookup("world", "camera", 2_010_000_000, 20_000_000);
    assert!(
        late.is_ok(),
        "within the tolerance the nearest sample serves"
    );
    let e = buffer
        .lookup("world", "camera", 2_100_000_000, 20_000_000)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("camera") && e.contains("world") && e.contains("tolerance"),
        "{e}"
    );
    let e = buffer
        .lookup("world", "elsewhere", 1_500_000_000, 0)
        .unwrap_err()
        .to_string();
    assert!(e.contains("different trees"), "{e}");
}

#[test]
fn the_grid_map_follows_grid_maps_conventions() {
    let mut map = OccupancyHeightMap::new(MapConfig::default()).unwrap();
    let g = *map.grid();
    let (row, col) = (3, 10);
    let cell = g.index(row, col);
    map.observe_cell(cell, 0.05, 21);
    let header = Header {
        stamp: Time::default(),
        frame_id: "world".into(),
    };
    let msg = grid_map_of(&map, header.clone());
    assert_eq!(msg.layers, ["occupancy", "elevation", "label"]);
    let (size_x, size_y) = (g.cols, g.rows);
    assert_eq!(msg.data[0].dim[0].label, "column_index");
    assert_eq!(msg.data[0].dim[0].size as usize, size_y);
    assert_eq!(msg.data[0].dim[1].size as usize, size_x);
    // Buffer (0, 0) is the (+x, +y) corner; value (i, j) at j * size_x + i.
    let (i, j) = (size_x - 1 - col, size_y - 1 - row);
    let at = j * size_x + i;
    assert_eq!(msg.data[2].data[at], 21.0);
    let board = map.config().board_top_z_m;
    assert!((msg.data[1].data[at] - (board + 0.05)).abs() < 1e-6);
    assert_eq!(msg.data[0].data.iter().filter(|v| !v.is_nan()).count(), 1);
    let centre_x = f64::from(g.x_min_m) + 0.5 * msg.length_x;
    assert!((msg.pose.position[0] - centre_x).abs() < 1e-9);
    let grid = occupancy_grid_of(&map, header);
    assert_eq!(grid.data.iter().filter(|v| **v >= 0).count(), 1);
    assert!(grid.data[cell] > 50);
}

fn camera_pose(x: f32) -> Affine3A {
    Affine3A::from_mat3_translation(
        Mat3::from_cols(Vec3::X, -Vec3::Y, -Vec3::Z),
        Vec3::new(x, 0.9, 1.3),
    )
}

fn write_recording(path: &std::path::Path, encoding: DepthEncoding, with_tf: bool) {
    let k =
        PinholeIntrinsics::from_vertical_fov(40, 30, 1.0).expect("the test recording is written");
    let mut recorder = Recorder::create(path).expect("the test recording is written");
    for (i, x) in [0.0f32, 0.1].iter().enumerate() {
        let nanos = 1_000_000_000 * (i as u64 + 1);
        let header = |frame: &str| Header {
            stamp: Time::from_nanos(nanos),
            frame_id: frame.into(),
        };
        let depth: Vec<f32> = (0..40 * 30).map(|p| 0.3 + 0.0001 * p as f32).collect();
        let image = DepthImage::new(40, 30, depth, None).expect("the test recording is written");
        recorder
            .write(
                "/camera/depth/camera_info",
                nanos,
                &camera_info_of(&k, header("cam")),
            )
            .expect("the test recording is written");
        if with_tf {
            let t = TfMessage {
                transforms: vec![TransformStamped {
                    header: header("world"),
                    child_frame_id: "cam".into(),
                    transform: pose_of(&camera_pose(*x)),
                }],
            };
            recorder
                .write("/tf", nanos, &t)
                .expect("the test recording is written");
        }
        recorder
            .write(
                "/camera/depth/image_rect_raw",
                nanos,
                &image_of(&image, header("cam"), encoding),
            )
            .expect("the test recording is written");
    }
    recorder.finish().expect("the test recording is written");
}

fn topics() -> RosConfig {
    RosConfig::default()
}

#[test]
fn a_recording_reads_back_into_the_frames_that_were_written() {
    let dir = std::env::temp_dir().join(format!("vpush-ros-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("frames.mcap");
    write_recording(&path, DepthEncoding::Metres32F, true);
    let bytes = std::fs::read(&path).unwrap();
    let frames = read_depth_frames(&bytes, &topics()).unwrap();
    assert_eq!(frames.len(), 2);
    let k = PinholeIntrinsics::from_vertical_fov(40, 30, 1.0).unwrap();
    assert_eq!(
        frames[1].intrinsics, k,
        "the half-pixel shift of ROS's principal point undone exactly"
    );
    assert_eq!(frames[1].image.depth_m()[7], 0.3 + 0.0001 * 7.0);
    let want = camera_pose(0.1);
    assert!(
        frames[1].world_from_camera.abs_diff_eq(want, 1e-6),
        "{:?}",
        frames[1].world_from_camera
    );
    write_recording(&path, DepthEncoding::Millimetres16U, true);
    let frames = read_depth_frames(&std::fs::read(&path).unwrap(), &topics()).unwrap();
    assert!((frames[0].image.depth_m()[7] - 0.3007).abs() < 0.0005);

    // A recording without the topic, one without transforms, one cut short: errors naming what is wrong.
    let e = read_depth_frames(
        &bytes,
        &RosConfig {
            depth_topic: "/nope".into(),
            ..topics()
        },
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("/nope") && e.contains("/camera/depth/image_rect_raw"),
        "{e}"
    );
    write_recording(&path, DepthEncoding::Metres32F, false);
    let e = read_depth_frames(&std::fs::read(&path).unwrap(), &topics())
        .unwrap_err()
        .to_string();
    assert!(e.contains("cam") && e.contains("world"), "{e}");
    for cut in [bytes.len() / 2, 40, 8] {
        let e = read_depth_frames(&bytes[..cut], &topics());
        assert!(e.is_err(), "cut at {cut}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

fn depth_image(nanos: u64, frame: &str) -> vpush_ros::msgs::Image {
    let image = DepthImage::new(4, 3, vec![0.5; 12], None).expect("a 4 x 3 depth image");
    let header = Header {
        stamp: Time::from_nanos(nanos),
        frame_id: frame.into(),
    };
    image_of(&image, header, DepthEncoding::Metres32F)
}

#[test]
fn a_live_frame_waits_for_the_transform_after_its_stamp_then_interpolates() {
    let k = PinholeIntrinsics::from_vertical_fov(4, 3, 1.0).unwrap();
    let config = RosConfig {
        tf_wait_s: 0.2,
        ..topics()
    };
    let mut assembler = vpush_ros::frames::FrameAssembler::<f64>::new(&config);
    let info = camera_info_of(&k, Header::default());
    assembler
        .add_tf(&tf("world", "cam", 1_000_000_000, 0.0, 0.0), false)
        .unwrap();
    assembler
        .add_image(depth_image(1_500_000_000, "cam"), 0.0)
        .unwrap();
    assert!(
        assembler.ready(|waited| *waited).is_empty(),
        "no camera info yet, not timed out"
    );
    assembler.add_info(info);
    assert!(
        assembler.ready(|waited| *waited).is_empty(),
        "within the tolerance of the last transform, but one after the stamp may still come"
    );
    assembler
        .add_tf(&tf("world", "cam", 2_000_000_000, 1.0, 0.0), false)
        .unwrap();
    let ready = assembler.ready(|waited| *waited);
    let frame = ready[0].0.as_ref().expect("the frame is ready");
    assert!(
        (frame.world_from_camera.translation.x - 0.5).abs() < 1e-6,
        "interpolated"
    );

    // A frame no transform reaches waits `tf_wait_s`, then is an error naming its frame; the next one goes on.
    assembler
        .add_image(depth_image(2_000_000_000, "nowhere"), 0.0)
        .unwrap();
    assembler
        .add_image(depth_image(2_000_000_000, "cam"), 0.0)
        .unwrap();
    assert!(assembler.ready(|waited| *waited).is_empty());
    let ready = assembler.ready(|_| 0.3);
    assert_eq!(ready.len(), 2);
    let e = ready[0].0.as_ref().unwrap_err().to_string();
    assert!(e.contains("nowhere"), "{e}");
    assert!(ready[1].0.is_ok());
    assert_eq!(assembler.waiting(), 0);

    // A camera that outruns its transforms: the oldest frames are dropped, with an error each.
    let dropped = (0..40)
        .filter(|i| {
            assembler
                .add_image(depth_image(3_000_000_000 + i, "cam"), 0.0)
                .is_err()
        })
        .count();
    assert_eq!(dropped, 40 - 32);
}

#[test]
fn a_live_buffer_forgets_old_transforms_but_keeps_what_interpolation_needs() {
    let mut buffer = TfBuffer::new();
    for s in 0..20u64 {
        buffer
            .add(&tf("world", "cam", s * 1_000_000_000, s as f64, 0.0), false)
            .unwrap();
    }
    buffer.forget_before(15_500_000_000);
    let at = buffer.lookup("world", "cam", 15_750_000_000, 0).unwrap();
    assert!((at.translation.x - 15.75).abs() < 1e-9);
    assert!(
        buffer.lookup("world", "cam", 14_500_000_000, 0).is_err(),
        "forgotten"
    );
    assert!(buffer.covers("world", "cam", 19_000_000_000));
    assert!(!buffer.covers("world", "cam", 19_000_000_001));
    assert!(!buffer.covers("world", "elsewhere", 1));
}
