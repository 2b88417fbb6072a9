//! `vpush ros`: the live ROS 2 node. Subscribes to the depth camera's image and info and to `/tf` and
//! `/tf_static` (`[ros]`), integrates each frame once its transforms are in, publishes the map as a grid map and
//! an occupancy grid and the planner's next camera pose, and at the end writes what `vpush map --bag` writes,
//! with the node's latencies in `report.json`.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Args;
use serde::Serialize;
use vpush_map::{OccupancyHeightMap, StateCounts};
use vpush_ros::convert::{grid_map_of, occupancy_grid_of, pose_of};
use vpush_ros::frames::{DepthFrame, FrameAssembler};
use vpush_ros::live::{Incoming, RosNode};
use vpush_ros::msgs::{Header, PoseStamped, Time};
use vpush_ros::RosConfig;
use vpush_views::{sample_candidates, Candidate, PlanContext, ViewpointPlanner};

use crate::commands::map_files::{write_map_formats, MAP_FORMAT_FILES};
use crate::commands::ros_flags::RosFlags;
use crate::config::VpushConfig;
use crate::models::{ModelDirs, ViewPlanners};
use crate::output::{claim_output, write_config_and_report};
use crate::GIT_REV;

/// Arguments of `vpush ros`.
#[derive(Debug, Args)]
pub struct RosArgs {
    /// TOML configuration over the embedded defaults (`[ros]`: topics, frames, domain, planner).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Output directory for the map and the report, written when the node stops.
    #[arg(long, default_value = "out/ros")]
    pub out: PathBuf,
    /// Stop after this many frames are integrated (default: run until `--seconds` or Ctrl-C).
    #[arg(long)]
    pub frames: Option<usize>,
    /// Stop after this many seconds.
    #[arg(long)]
    pub seconds: Option<f64>,
    /// The planner of the next view (overrides `ros.planner`; `none`: publish no next view).
    #[arg(long)]
    pub planner: Option<String>,
    /// The DDS domain (overrides `ros.domain_id`).
    #[arg(long)]
    pub domain_id: Option<u16>,
    /// Seeds the planner's candidate views.
    #[arg(long, value_parser = crate::input::parse_seed, default_value_t = 0)]
    pub seed: u64,
    #[command(flatten)]
    pub ros: RosFlags,
}

/// One integrated frame: when, and where its time went.
#[derive(Serialize)]
struct LiveFrame {
    stamp_s: f64,
    valid_pixels: usize,
    observed_cells: usize,
    /// From the frame's arrival to its map being published.
    latency_ms: f64,
    /// Of that, waiting for the transforms.
    wait_ms: f64,
    integrate_ms: f64,
    /// The map turned into its two messages and published.
    publish_ms: f64,
}

/// What `report.json` holds.
#[derive(Serialize)]
struct LiveReport<'a> {
    git_rev: &'static str,
    seed: u64,
    config: &'a VpushConfig,
    frames: usize,
    /// Frames per second between the first arrival and the last publication.
    frames_per_s: f64,
    median_latency_ms: Option<f64>,
    coverage: f32,
    entropy: f32,
    state_counts: StateCounts,
    warnings: usize,
    /// The first warnings (at most 100).
    first_warnings: Vec<String>,
    per_frame: Vec<LiveFrame>,
    /// The next views planned, each on the newest map when the planner was free.
    plans: Vec<PlanReport>,
    seconds: f64,
}

/// The planner of the next view with its fixed candidate set.
struct NextView {
    planner: Box<dyn ViewpointPlanner>,
    candidates: Vec<Candidate>,
    visited: Vec<bool>,
    current: vpush_sim::ToolTipPose,
    step: usize,
}

impl NextView {
    fn new(config: &VpushConfig, name: &str, seed: u64) -> Result<Option<Self>> {
        if name == "none" {
            return Ok(None);
        }
        let planners = ViewPlanners::for_names(
            &[name],
            ModelDirs {
                learned: None,
                paper: None,
            },
            config,
        )?;
        let mut planner = planners.make(name)?;
        planner.reset(seed);
        let setup = config.setup()?;
        // A real shelf's objects are unknown: candidates are checked against the shelf alone.
        let shelf_only = vpush_sim::Scene {
            seed: None,
            shelf: setup.shelf().clone(),
            settled: true,
            objects: Vec::new(),
        };
        let arm = setup.arm(&shelf_only);
        let eval = &config.eval;
        let candidates = sample_candidates(
            eval.candidates,
            seed,
            &setup.env().action_space,
            setup.camera(),
            &eval.gain,
            &arm,
        )?;
        let mut next = Self {
            planner,
            visited: vec![false; candidates.len()],
            candidates,
            current: vpush_env::HOME_POSE,
            step: 0,
        };
        // A planner that needs the simulator or an environment's observation fails here, not on the first frame.
        next.plan(&setup.new_map()?, config)
            .with_context(|| format!("planner '{name}' cannot plan from a map alone"))?;
        next.visited.fill(false);
        next.current = vpush_env::HOME_POSE;
        next.step = 0;
        // The trial drew from a random planner's stream: the node's first plan starts it afresh.
        next.planner.reset(seed);
        Ok(Some(next))
    }

    /// The next view from `map`: the camera's pose in the world.
    fn plan(&mut self, map: &OccupancyHeightMap, config: &VpushConfig) -> Result<glam::Affine3A> {
        let context = PlanContext {
            map,
            current: &self.current,
            camera: &config.camera,
            candidates: &self.candidates,
            visited: &self.visited,
            step: self.step,
            observation: None,
            world: None,
        };
        let planned = self.planner.plan(&context)?;
        if let Some(i) = planned.candidate {
            self.visited[i] = true;
        }
        self.current = planned.pose;
        self.step += 1;
        Ok(config.camera.world_from_camera(&planned.pose)?)
    }
}

/// Stops the loop on Ctrl-C (or SIGTERM), so the outputs are written.
fn stop_flag() -> Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    let flag = stop.clone();
    ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst))
        .context("cannot install the Ctrl-C handler")?;
    Ok(stop)
}

/// Runs the node.
pub fn run(args: &RosArgs) -> Result<()> {
    let mut config = VpushConfig::load(args.config.as_deref())?;
    config.ros = args.ros.over(&config.ros);
    if let Some(p) = &args.planner {
        config.ros.planner.clone_from(p);
    }
    if let Some(d) = args.domain_id {
        config.ros.domain_id = d;
    }
    config.ros.validate()?;
    if let Some(s) = args.seconds {
        vpush_core::setting::check("--seconds", s, 0.0, 1e9)?;
    }
    let next_view = NextView::new(&config, &config.ros.planner, args.seed)?;
    let _claim = claim_output(&args.out)?;
    let mut map = config.setup()?.new_map()?;
    let mut node = RosNode::new(&config.ros)?;
    // The empty map at once (stamp 0): a viewer shows the grid before the first frame, and a subscriber that
    // receives it knows the node has matched it.
    let empty = Header {
        stamp: Time::default(),
        frame_id: config.ros.world_frame.clone(),
    };
    node.publish_map(
        grid_map_of(&map, empty.clone()),
        occupancy_grid_of(&map, empty),
    )?;
    let stop = stop_flag()?;
    let ros = &config.ros;
    println!(
        "vpush ros: domain {}, {} + {} + /tf -> {}, {}, {} (planner {}), git {GIT_REV}",
        ros.domain_id,
        ros.depth_topic,
        ros.camera_info_topic,
        ros.map_topic,
        ros.occupancy_topic,
        ros.next_view_topic,
        ros.planner
    );
    let started = Instant::now();
    let mut live = LiveLoop::new(ros);
    let mut planner = next_view.map(|n| PlannerThread::start(n, config.clone()));
    while !stop.load(Ordering::SeqCst)
        && args.frames.is_none_or(|n| live.frames.len() < n)
        && args
            .seconds
            .is_none_or(|s| started.elapsed().as_secs_f64() < s)
    {
        let mut newest = None;
        for frame in live.receive(&mut node) {
            newest = live.integrate(frame, &mut map, &node, &config).or(newest);
        }
        if let Some(p) = planner.as_mut() {
            // The next view only matters for the latest map: it is planned beside the loop, on a copy, so a
            // slow planner never holds frames back.
            if let Some(header) = newest {
                p.request(&map, header);
            }
            live.publish_plans(p, &node);
        }
    }
    if let Some(p) = planner.as_mut() {
        p.finish();
        live.publish_plans(p, &node);
    }
    write_outputs(args, &config, &map, live, started.elapsed().as_secs_f64())
}

/// The loop's state: frames waiting for transforms, what was integrated, the warnings.
struct LiveLoop {
    assembler: FrameAssembler<Instant>,
    frames: Vec<LiveFrame>,
    first_arrival: Option<Instant>,
    last_publish: Option<Instant>,
    warnings: Vec<String>,
    warning_count: usize,
    plans: Vec<PlanReport>,
}

impl LiveLoop {
    fn new(ros: &RosConfig) -> Self {
        Self {
            assembler: FrameAssembler::new(ros),
            frames: Vec::new(),
            first_arrival: None,
            last_publish: None,
            warnings: Vec::new(),
            warning_count: 0,
            plans: Vec::new(),
        }
    }

    /// A warning on one line; the node goes on.
    fn warn(&mut self, e: impl std::fmt::Display) {
        let line = format!("{e}");
        eprintln!("vpush ros: warning: {line}");
        self.warning_count += 1;
        if self.warnings.len() < 100 {
            self.warnings.push(line);
        }
    }

    /// What has arrived, and the frames that are ready, with their arrival times.
    fn receive(&mut self, node: &mut RosNode) -> Vec<(DepthFrame, Instant)> {
        for incoming in node.receive(Duration::from_millis(20)) {
            let result = match incoming {
                Ok(Incoming::Depth(image)) => {
                    let now = Instant::now();
                    self.first_arrival.get_or_insert(now);
                    self.assembler.add_image(image, now)
                }
                Ok(Incoming::Info(info)) => {
                    self.assembler.add_info(*info);
                    Ok(())
                }
                Ok(Incoming::Tf { message, fixed }) => self.assembler.add_tf(&message, fixed),
                Err(e) => Err(e),
            };
            if let Err(e) = result {
                self.warn(e);
            }
        }
        let mut ready = Vec::new();
        for (frame, arrived) in self.assembler.ready(|t| t.elapsed().as_secs_f64()) {
            match frame {
                Ok(f) => ready.push((f, arrived)),
                Err(e) => self.warn(e),
            }
        }
        ready
    }

    /// Integrates a frame and publishes the map; the header of the map published, if it was.
    fn integrate(
        &mut self,
        (frame, arrived): (DepthFrame, Instant),
        map: &mut OccupancyHeightMap,
        node: &RosNode,
        config: &VpushConfig,
    ) -> Option<Header> {
        let t0 = Instant::now();
        let stats = match map.integrate(&frame.image, &frame.intrinsics, &frame.world_from_camera) {
            Ok(s) => s,
            Err(e) => {
                self.warn(format!("frame at {:.6} s: {e}", frame.stamp.seconds()));
                return None;
            }
        };
        let t1 = Instant::now();
        let header = Header {
            stamp: frame.stamp,
            frame_id: config.ros.world_frame.clone(),
        };
        let published = node.publish_map(
            grid_map_of(map, header.clone()),
            occupancy_grid_of(map, header.clone()),
        );
        let t2 = Instant::now();
        if let Err(e) = published {
            self.warn(e);
        }
        self.last_publish = Some(t2);
        let ms = |d: Duration| d.as_secs_f64() * 1e3;
        self.frames.push(LiveFrame {
            stamp_s: frame.stamp.seconds(),
            valid_pixels: stats.valid_pixels,
            observed_cells: stats.observed_cells,
            latency_ms: ms(t2 - arrived),
            wait_ms: ms(t0 - arrived),
            integrate_ms: ms(t1 - t0),
            publish_ms: ms(t2 - t1),
        });
        Some(header)
    }

    /// Publishes the next views the planner has finished.
    fn publish_plans(&mut self, planner: &mut PlannerThread, node: &RosNode) {
        for result in planner.results() {
            match result {
                Ok((pose, plan)) => {
                    self.plans.push(plan);
                    if let Err(e) = node.publish_next_view(pose) {
                        self.warn(e);
                    }
                }
                Err(e) => self.warn(format!("next view: {e}")),
            }
        }
    }
}

/// One plan of the next view.
#[derive(Serialize)]
struct PlanReport {
    /// The stamp of the map it was planned on.
    stamp_s: f64,
    plan_ms: f64,
}

type PlanResult = Result<(PoseStamped, PlanReport), String>;

/// The next view's planner on a thread of its own: at most one map waits for it, the newest.
struct PlannerThread {
    requests: Option<mpsc::SyncSender<(OccupancyHeightMap, Header)>>,
    results: mpsc::Receiver<PlanResult>,
    busy: bool,
    waiting: Option<(OccupancyHeightMap, Header)>,
    /// Plans received while finishing, not yet handed out.
    finished: Vec<PlanResult>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl PlannerThread {
    fn start(mut next: NextView, config: VpushConfig) -> Self {
        let (requests, inbox) = mpsc::sync_channel::<(OccupancyHeightMap, Header)>(1);
        let (outbox, results) = mpsc::channel();
        let handle = std::thread::spawn(move || {
            for (map, header) in inbox {
                let t0 = Instant::now();
                let planned = next.plan(&map, &config).map_err(|e| format!("{e:#}"));
                let plan = PlanReport {
                    stamp_s: header.stamp.seconds(),
                    plan_ms: t0.elapsed().as_secs_f64() * 1e3,
                };
                let result = planned.map(|world_from_camera| {
                    let pose = pose_of(&world_from_camera);
                    (PoseStamped { header, pose }, plan)
                });
                if outbox.send(result).is_err() {
                    return;
                }
            }
        });
        Self {
            requests: Some(requests),
            results,
            busy: false,
            waiting: None,
            finished: Vec::new(),
            handle: Some(handle),
        }
    }

    /// Asks for the next view from (a copy of) `map`; if the planner is busy, this map replaces any waiting.
    fn request(&mut self, map: &OccupancyHeightMap, header: Header) {
        self.waiting = Some((map.clone(), header));
        self.send_waiting();
    }

    fn send_waiting(&mut self) {
        if self.busy {
            return;
        }
        if let (Some(job), Some(requests)) = (self.waiting.take(), &self.requests) {
            self.busy = requests.send(job).is_ok();
        }
    }

    /// The plans finished since the last call.
    fn results(&mut self) -> Vec<PlanResult> {
        let mut done = std::mem::take(&mut self.finished);
        done.extend(self.results.try_iter());
        if !done.is_empty() {
            self.busy = false;
            self.send_waiting();
        }
        done
    }

    /// Waits for the plan of the newest map, then stops the thread.
    fn finish(&mut self) {
        while self.busy {
            let Ok(result) = self.results.recv() else {
                break;
            };
            self.finished.push(result);
            self.busy = false;
            self.send_waiting();
        }
        // Closing the channel ends the thread's loop.
        self.requests = None;
        if let Some(handle) = self.handle.take() {
            if handle.join().is_err() {
                self.finished
                    .push(Err("the planner thread panicked".into()));
            }
        }
    }
}

fn write_outputs(
    args: &RosArgs,
    config: &VpushConfig,
    map: &OccupancyHeightMap,
    live: LiveLoop,
    seconds: f64,
) -> Result<()> {
    let out = &args.out;
    write_map_formats(out, map, &config.ros)?;
    let latencies: Vec<f64> = live.frames.iter().map(|f| f.latency_ms).collect();
    let span_s = match (live.first_arrival, live.last_publish) {
        (Some(a), Some(b)) if b > a => (b - a).as_secs_f64(),
        _ => 0.0,
    };
    let report = LiveReport {
        git_rev: GIT_REV,
        seed: args.seed,
        config,
        frames: live.frames.len(),
        frames_per_s: if span_s > 0.0 {
            live.frames.len() as f64 / span_s
        } else {
            0.0
        },
        median_latency_ms: (!latencies.is_empty()).then(|| vpush_core::stats::median(&latencies)),
        coverage: map.coverage(),
        entropy: map.entropy(),
        state_counts: map.state_counts(),
        warnings: live.warning_count,
        first_warnings: live.warnings,
        per_frame: live.frames,
        plans: live.plans,
        seconds,
    };
    write_config_and_report(out, config, &report)?;
    println!(
        "vpush ros: {} frames integrated in {seconds:.1} s ({:.1} frames/s, median latency {:.1} ms), {} warnings; coverage {:.1} %, h(M) {:.4}",
        report.frames,
        report.frames_per_s,
        report.median_latency_ms.unwrap_or(f64::NAN),
        report.warnings,
        100.0 * report.coverage,
        report.entropy
    );
    println!(
        "wrote {}: {MAP_FORMAT_FILES}, config.toml, report.json",
        out.display()
    );
    Ok(())
}
