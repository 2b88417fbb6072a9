//! The map as files other tools read, written by every map command: `map.npz` (numpy), `surface.ply` (the
//! observed occupied surfaces as a point cloud) and `grid_map.mcap` (the map as `grid_map_msgs/GridMap` and
//! `nav_msgs/OccupancyGrid`, for Foxglove, RViz and rosbag2); and the recording of the views that made a map
//! (`vpush map --record`).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use glam::Affine3A;
use vpush_env::EpisodeEvent;
use vpush_map::{export, DepthImage, OccupancyHeightMap, PinholeIntrinsics};
use vpush_plot::map_pictures;
use vpush_push::PushProposal;
use vpush_ros::convert::{
    camera_info_of, grid_map_of, image_of, occupancy_grid_of, pose_of, DepthEncoding,
};
use vpush_ros::msgs::{Header, Marker, MarkerArray, TfMessage, Time, TransformStamped};
use vpush_ros::record::Recorder;
use vpush_ros::RosConfig;

/// The files [`write_map_formats`] writes.
pub const MAP_FORMAT_FILES: &str = "occupancy.png, height.png, map.npz, surface.ply, grid_map.mcap";

/// The optical frame of the simulated camera in recordings.
pub const CAMERA_FRAME: &str = "camera_depth_optical_frame";

/// Writes the map's pictures (occupancy, height), NPZ, PLY and grid-map MCAP into `out` (in `ros.world_frame`,
/// on `ros`'s map topics); returns the number of surface points.
pub fn write_map_formats(out: &Path, map: &OccupancyHeightMap, ros: &RosConfig) -> Result<usize> {
    map_pictures::occupancy_picture(map).save_png(&out.join("occupancy.png"))?;
    map_pictures::height_picture(map, 0.25).save_png(&out.join("height.png"))?;
    export::save_map_npz(map, &out.join("map.npz"))?;
    let points = export::save_surface_ply(map, &out.join("surface.ply"))?;
    let target = out.join("grid_map.mcap");
    // Written beside and renamed into place, so that a killed run leaves no torn recording.
    let staging = out.join(".grid_map.mcap.partial");
    let mut recorder = Recorder::create(&staging)?;
    let header = Header {
        stamp: Time::default(),
        frame_id: ros.world_frame.clone(),
    };
    recorder.write(&ros.map_topic, 0, &grid_map_of(map, header.clone()))?;
    recorder.write(&ros.occupancy_topic, 0, &occupancy_grid_of(map, header))?;
    recorder.finish()?;
    std::fs::rename(&staging, &target)
        .with_context(|| format!("cannot write {}", target.display()))?;
    Ok(points)
}

/// A recording of views as a robot's stack publishes them: per view at t = (index + 1) s, the camera's pose as
/// `/tf` (world frame to the camera's optical frame), its `CameraInfo` and its depth image (32FC1 metres) on the
/// configured topics, then the map after the view on `ros.map_topic` and `ros.occupancy_topic`. What `vpush map
/// --bag` reads back into the same map.
pub struct ViewRecording {
    recorder: Recorder,
    topics: RosConfig,
    intrinsics: PinholeIntrinsics,
    /// The file being written, beside `path` (`PATH.mcap.partial`), so that a run that fails leaves no file at
    /// `path` that looks whole; [`Self::finish`] moves it there.
    staging: PathBuf,
    path: PathBuf,
}

impl ViewRecording {
    /// Starts a recording for `path`.
    pub fn create(path: &Path, topics: &RosConfig, intrinsics: PinholeIntrinsics) -> Result<Self> {
        let staging = path.with_extension("mcap.partial");
        Ok(Self {
            recorder: Recorder::create(&staging)
                .with_context(|| format!("--record {}", path.display()))?,
            topics: topics.clone(),
            intrinsics,
            staging,
            path: path.to_path_buf(),
        })
    }

    /// Records view `index` and the map after it.
    pub fn view(
        &mut self,
        index: usize,
        world_from_camera: &Affine3A,
        image: &DepthImage,
        map: &OccupancyHeightMap,
    ) -> Result<()> {
        let nanos = (index as u64 + 1) * 1_000_000_000;
        let header = |frame: &str| Header {
            stamp: Time::from_nanos(nanos),
            frame_id: frame.to_string(),
        };
        let tf = TfMessage {
            transforms: vec![TransformStamped {
                header: header(&self.topics.world_frame),
                child_frame_id: CAMERA_FRAME.to_string(),
                transform: pose_of(world_from_camera),
            }],
        };
        let r = &mut self.recorder;
        r.write("/tf", nanos, &tf)?;
        r.write(
            &self.topics.camera_info_topic,
            nanos,
            &camera_info_of(&self.intrinsics, header(CAMERA_FRAME)),
        )?;
        r.write(
            &self.topics.depth_topic,
            nanos,
            &image_of(image, header(CAMERA_FRAME), DepthEncoding::Metres32F),
        )?;
        let world = header(&self.topics.world_frame);
        r.write(
            &self.topics.map_topic,
            nanos,
            &grid_map_of(map, world.clone()),
        )?;
        r.write(
            &self.topics.occupancy_topic,
            nanos,
            &occupancy_grid_of(map, world),
        )?;
        Ok(())
    }

    /// Records push `id` at event `index` as an arrow from where the gripper first touches to where the push
    /// ends, `height_m` above the world's z = 0, in the world frame. Each push keeps its own marker, so a
    /// viewer shows every push so far.
    pub fn push(
        &mut self,
        index: usize,
        id: usize,
        push: &PushProposal,
        height_m: f32,
    ) -> Result<()> {
        let nanos = (index as u64 + 1) * 1_000_000_000;
        let [x, y] = push.start_m;
        let [dx, dy] = push.direction();
        let at = |d: f32| {
            [
                f64::from(x + d * dx),
                f64::from(y + d * dy),
                f64::from(height_m),
            ]
        };
        let arrow = Marker {
            header: Header {
                stamp: Time::from_nanos(nanos),
                frame_id: self.topics.world_frame.clone(),
            },
            ns: "pushes".into(),
            id: i32::try_from(id).unwrap_or(i32::MAX),
            kind: Marker::ARROW,
            points: vec![at(0.0), at(push.length_m)],
            // Shaft and head diameters, head length: visible against a 30 cm board.
            scale: [0.006, 0.014, 0.015],
            color: [1.0, 0.35, 0.0, 1.0],
            text: format!("push {id}: {:.0} mm", 1000.0 * push.length_m),
            ..Marker::default()
        };
        self.recorder.write(
            &self.topics.push_topic,
            nanos,
            &MarkerArray {
                markers: vec![arrow],
            },
        )?;
        Ok(())
    }

    /// Finishes the file and moves it to its path.
    pub fn finish(self) -> Result<()> {
        self.recorder.finish()?;
        std::fs::rename(&self.staging, &self.path)
            .with_context(|| format!("cannot write {}", self.path.display()))
    }
}

/// Writes a recorded episode to `path`: every view as [`ViewRecording::view`] records it, with the map
/// integrated again from the views' images in order (what the episode did: a push changes the scene, and the
/// map only where the pipeline forgets the pushed object), and every push as an arrow where its scene change happened. The replayed map must end where the
/// episode's did, or the recording is refused.
pub fn write_episode(
    path: &Path,
    config: &crate::config::VpushConfig,
    setup: &vpush_env::Setup,
    episode: &vpush_eval::RecordedEpisode<'_>,
) -> Result<()> {
    let intrinsics = config.camera.intrinsics()?;
    let mut recording = ViewRecording::create(path, &config.ros, intrinsics)?;
    let mut map = setup.new_map()?;
    let push_height_m = map.config().board_top_z_m + config.push.pipeline.proposals.ray_height_m;
    let mut pushes = episode.pushes.iter().enumerate();
    for (index, event) in episode.events.iter().enumerate() {
        match event {
            EpisodeEvent::View { pose, image } => {
                let world_from_camera = config.camera.world_from_camera(pose)?;
                map.integrate(image, &intrinsics, &world_from_camera)?;
                recording.view(index, &world_from_camera, image, &map)?;
            }
            EpisodeEvent::Forgot { label } => {
                map.forget_label(*label);
            }
            EpisodeEvent::SceneReplaced => {
                let (id, push) = pushes
                    .next()
                    .context("more scene changes than pushes in the episode")?;
                recording.push(index, id, &push.proposal, push_height_m)?;
            }
        }
    }
    if map.entropy() != episode.entropy_final {
        anyhow::bail!(
            "the map replayed from the recorded views has h(M) {}, the episode's {}",
            map.entropy(),
            episode.entropy_final
        );
    }
    recording.finish()
}
