//! `vpush map`: the main job. A scene mapped from the 3P views; pictures, depth images and a report.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Result;
use clap::Args;
use serde::Serialize;
use vpush_arm::Joints;
use vpush_env::{
    run_three_p_with, score_map, MoveOutcome, ScoredMap, TakenView, ThreePRun, TrueMap, ViewRecord,
    ViewTimings, CALIBRATION_BINS,
};
use vpush_map::{export, StateCounts, UnknownRegion};
use vpush_plot::map_pictures;

use crate::commands::map_files::{write_map_formats, ViewRecording, MAP_FORMAT_FILES};
use crate::commands::ros_flags::RosFlags;
use crate::config::VpushConfig;
use crate::output::{claim_output, write_atomically, write_config_and_report};
use crate::scenes::prepare_scene;
use crate::GIT_REV;

/// Arguments of `vpush map`.
#[derive(Debug, Args)]
pub struct MapArgs {
    /// Scene seed (also seeds the depth noise when it is enabled).
    #[arg(long, value_parser = crate::input::parse_seed, allow_hyphen_values = true, default_value_t = 0)]
    pub seed: u64,
    /// Map this scene file instead of sampling one (see `vpush scene` for the format).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// TOML configuration over the embedded defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory.
    #[arg(long, default_value = "out/map")]
    pub out: PathBuf,
    /// Print the effective configuration as TOML and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Map a robot's rosbag2 recording instead (MCAP: its directory or its `.mcap` file): depth images, camera
    /// info and transforms on the topics of `[ros]` or the topic flags.
    #[arg(long, conflicts_with = "scene")]
    pub bag: Option<PathBuf>,
    #[command(flatten)]
    pub ros: RosFlags,
    /// Record the views as a robot's stack publishes them, with the map after each, as MCAP (rosbag2's storage:
    /// Foxglove, RViz and `vpush map --bag` read it).
    #[arg(long, conflicts_with = "bag")]
    pub record: Option<PathBuf>,
}

/// What `report.json` holds. Only the `*_ms` fields change between runs with the same inputs.
#[derive(Serialize)]
struct MapReport<'a> {
    seed: u64,
    git_rev: &'static str,
    config: &'a VpushConfig,
    scene_source: &'a str,
    objects: usize,
    coverage: f32,
    entropy: f32,
    state_counts: StateCounts,
    largest_unknown_region: Option<UnknownRegion>,
    /// The map against the scene's true map, with the reliability diagram (`vpush_env::ScoredMap`).
    accuracy: ScoredMap,
    views: Vec<ViewReport<'a>>,
    /// Making the scene: sampling and settling it, or reading it (`PreparedScene::prepare_ms`).
    scene_ms: f64,
    /// From making the setup to the map after 3P: the scene, the arm's moves and the views, without the
    /// writing of the views' files, which 3P hands over as it takes each view.
    total_ms: f64,
}

/// A view as the report gives it: how the arm got there, and what it saw.
#[derive(Serialize)]
struct ViewReport<'a> {
    /// The arm reached the pose from the previous view without a collision.
    reachable: bool,
    /// The joint solution, radians, when reachable.
    joints: Option<Joints>,
    /// Why not, otherwise.
    unreachable_because: Option<String>,
    #[serde(flatten)]
    record: Option<&'a ViewRecord>,
    #[serde(flatten)]
    timings: Option<&'a ViewTimings>,
}

fn view_reports(run: &ThreePRun) -> Vec<ViewReport<'_>> {
    run.views
        .iter()
        .map(|v| {
            let (reachable, joints, why) = match &v.outcome {
                MoveOutcome::Reached { joints, .. } => (true, Some(*joints), None),
                MoveOutcome::Unreachable(why) | MoveOutcome::Collision(why) => {
                    (false, None, Some(why.clone()))
                }
            };
            ViewReport {
                reachable,
                joints,
                unreachable_because: why,
                record: v.record.as_ref(),
                timings: v.timings.as_ref(),
            }
        })
        .collect()
}

/// Occupied cells at least this high above the board belong to objects, in clusters of at least this many
/// cells (4 cm^2 at 2 mm cells): what `vpush map` and `vpush grasp` take as objects.
pub const OBJECT_MIN_HEIGHT_M: f32 = 0.01;
/// See [`OBJECT_MIN_HEIGHT_M`].
pub const OBJECT_MIN_CELLS: usize = 100;

/// Runs the main job.
pub fn run(args: &MapArgs) -> Result<()> {
    let mut config = VpushConfig::load(args.config.as_deref())?;
    config.ros = args.ros.over(&config.ros);
    config.ros.validate()?;
    if args.print_config {
        print!("{}", config.to_documented_toml()?);
        return Ok(());
    }
    if let Some(bag) = &args.bag {
        return crate::commands::map_bag::run(bag, &config, &args.out);
    }
    let t0 = Instant::now();
    let setup = config.setup()?;
    let prepared = prepare_scene(&setup, args.seed, args.scene.as_deref())?;
    // Claimed once the inputs are known to be good, so that a refused scene leaves nothing behind.
    let _claim = claim_output(&args.out)?;
    let renderer = setup.renderer(&prepared.scene)?;
    let arm = setup.arm(&prepared.scene);
    // Each view's files are written as it is taken, from 3P's one image; the job's time leaves them out.
    let mut view_files = ViewFiles::start(&args.out, &config, args.record.as_deref())?;
    let mut writing_ms = 0.0;
    let run = run_three_p_with(&setup, &renderer, &arm, args.seed, |view| {
        let t = Instant::now();
        let written = view_files.write(&view);
        writing_ms += t.elapsed().as_secs_f64() * 1e3;
        written
    })?;
    let total_ms = t0.elapsed().as_secs_f64() * 1e3 - writing_ms;
    let map = &run.map;
    let accuracy = score_map(map, &TrueMap::of_scene(&prepared.scene, setup.map())?);
    let report = MapReport {
        seed: args.seed,
        git_rev: GIT_REV,
        config: &config,
        scene_source: &prepared.source,
        objects: prepared.scene.objects.len(),
        coverage: map.coverage(),
        entropy: map.entropy(),
        state_counts: map.state_counts(),
        largest_unknown_region: map.largest_unknown_region(),
        accuracy,
        views: view_reports(&run),
        scene_ms: prepared.prepare_ms,
        total_ms,
    };

    let out = |name: &str| args.out.join(name);
    write_objects(&args.out, map, &prepared.scene.label_names())?;
    let recorded = view_files.finish()?;
    write_reliability(&out("reliability.png"), &report.accuracy, args.seed)?;
    write_atomically(&out("scene.json"), &prepared.scene.to_json())?;
    write_config_and_report(&args.out, &config, &report)?;
    write_map_formats(&args.out, map, &config.ros)?;

    let scene_name = match &args.scene {
        Some(path) => format!("scene {}", path.display()),
        None => format!("seed {}", args.seed),
    };
    println!(
        "vpush map: {scene_name}, {} objects ({}), {} x {}, {} views, git {}",
        report.objects,
        prepared.source,
        config.camera.width,
        config.camera.height,
        run.views.len(),
        GIT_REV
    );
    for (i, view) in run.views.iter().enumerate() {
        match (&view.record, &view.timings) {
            (Some(v), Some(t)) => println!(
                "  view {i}: h(M) {:.4}  coverage {:5.1} %  IG {:.4}  render {:6.2} ms  integrate {:6.2} ms",
                v.entropy,
                100.0 * v.coverage,
                v.ig,
                t.render_ms,
                t.integrate_ms
            ),
            _ => println!("  view {i}: not taken, the arm cannot get there ({:?})", view.outcome),
        }
    }
    let target = map.unknown_target_m();
    println!(
        "coverage after 3P: {:.1} %, h(M) {:.4}, largest unknown region around ({:.3}, {:.3}) m; {:.0} ms in all",
        100.0 * report.coverage,
        report.entropy,
        target[0],
        target[1],
        total_ms
    );
    let a = &report.accuracy.accuracy;
    println!(
        "against the true map: mIoU {:.3} ({:.3} over observed cells), ECE {:.3}, false-free {:.1} % of the occupied cells",
        a.miou,
        a.miou_observed,
        a.ece,
        100.0 * a.false_free_rate
    );
    println!("wrote {}: labels.png, reliability.png, depth_*.png, objects.json, {MAP_FORMAT_FILES}, scene.json, config.toml, report.json", args.out.display());
    if let Some(path) = &args.record {
        println!("recorded {recorded} views into {}", path.display());
    }
    Ok(())
}

/// The objects' boxes as picture outlines.
pub fn box_marks(objects: &[vpush_grasp::MapObject]) -> Vec<map_pictures::BoxMark> {
    objects
        .iter()
        .map(|o| map_pictures::BoxMark {
            centre_m: o.obb.centre_m,
            major_axis_rad: o.obb.major_axis_rad,
            half_extents_m: o.obb.half_extents_m,
        })
        .collect()
}

/// The objects of the map (`objects.json`: each cluster's centre, footprint, top, oriented box, observed share,
/// widths), and the label picture with their boxes outlined.
fn write_objects(
    out: &std::path::Path,
    map: &vpush_map::OccupancyHeightMap,
    names: &[(u16, String)],
) -> Result<()> {
    let objects = vpush_grasp::find_objects(map, OBJECT_MIN_HEIGHT_M, OBJECT_MIN_CELLS);
    let boxes: Vec<map_pictures::BoxMark> = objects
        .iter()
        .map(|o| map_pictures::BoxMark {
            centre_m: o.obb.centre_m,
            major_axis_rad: o.obb.major_axis_rad,
            half_extents_m: o.obb.half_extents_m,
        })
        .collect();
    map_pictures::label_picture_with_marks(map, names, &boxes, &[])
        .save_png(&out.join("labels.png"))?;
    write_atomically(
        &out.join("objects.json"),
        &serde_json::to_string_pretty(&objects)?,
    )?;
    Ok(())
}

/// The reliability diagram of the map's occupancy probabilities against the truth.
fn write_reliability(path: &std::path::Path, scored: &ScoredMap, seed: u64) -> Result<()> {
    let width = 1.0 / CALIBRATION_BINS as f64;
    let points: Vec<vpush_plot::ReliabilityPoint> = scored
        .reliability
        .iter()
        .enumerate()
        .map(|(k, bin)| vpush_plot::ReliabilityPoint {
            bin: (k as f64 * width, (k + 1) as f64 * width),
            cells: bin.cells,
            mean_probability: bin.mean_probability,
            occupied_share: bin.occupied_share,
        })
        .collect();
    let title = format!(
        "Calibration of the map of seed {seed}: ECE {:.3} over {} observed cells",
        scored.accuracy.ece, scored.accuracy.observed_cells
    );
    vpush_plot::reliability_chart(path, &title, &points)?;
    Ok(())
}

/// What `vpush map` writes of each view taken, as 3P takes it: its depth picture (titled with the view), its
/// 16-bit millimetre PNG, with `--record` the view and the map after it; and at the end the intrinsics and poses
/// that let `vpush map-depth` map the PNGs again.
struct ViewFiles<'a> {
    out: &'a std::path::Path,
    config: &'a VpushConfig,
    world_from_camera: Vec<glam::Affine3A>,
    recording: Option<ViewRecording>,
}

impl<'a> ViewFiles<'a> {
    /// Starts the recording, where one is asked for.
    fn start(
        out: &'a std::path::Path,
        config: &'a VpushConfig,
        record: Option<&std::path::Path>,
    ) -> Result<Self> {
        let recording = match record {
            Some(path) => Some(ViewRecording::create(
                path,
                &config.ros,
                config.camera.intrinsics()?,
            )?),
            None => None,
        };
        Ok(Self {
            out,
            config,
            world_from_camera: Vec::new(),
            recording,
        })
    }

    /// Writes the files of a view just taken.
    fn write(&mut self, taken: &TakenView<'_>) -> Result<()> {
        let (i, pose) = (taken.index, &taken.view.pose);
        let side = match pose.x_m {
            x if x < -0.05 => "left",
            x if x > 0.05 => "right",
            _ => "centre",
        };
        let title = format!(
            "3P view {i} ({side}): tool tip at x {:.2}, y {:.2}, z {:.2} m, yaw {:.0}, pitch {:.0} deg",
            pose.x_m, pose.y_m, pose.z_m, pose.yaw_deg, pose.pitch_deg
        );
        let camera = &self.config.camera;
        map_pictures::depth_picture(
            taken.image,
            camera.near_m,
            camera.far_m,
            &title,
            vpush_sim::LABEL_ROBOT,
        )
        .save_png(&self.out.join(format!("depth_{i}.png")))?;
        export::save_depth_png_mm(taken.image, &self.out.join(format!("depth_{i}_mm.png")))?;
        let world_from_camera = camera.world_from_camera(pose)?;
        if let Some(recording) = self.recording.as_mut() {
            recording.view(i, &world_from_camera, taken.image, taken.map)?;
        }
        self.world_from_camera.push(world_from_camera);
        Ok(())
    }

    /// Writes the cameras' file and closes the recording; returns how many views were written.
    fn finish(self) -> Result<usize> {
        crate::commands::map_depth::write_camera_files(
            self.out,
            self.config.camera.intrinsics()?,
            &self.world_from_camera,
        )?;
        if let Some(recording) = self.recording {
            recording.finish()?;
        }
        Ok(self.world_from_camera.len())
    }
}
