//! Depth and label images of a scene from a camera pose.

mod lanes;
mod primitives;
mod raster;
mod raycast;

use glam::{Affine3A, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use vpush_map::{DepthImage, PinholeIntrinsics, LABEL_NONE};

use crate::{CameraConfig, DepthNoiseConfig, RenderBackend, Scene, SimError, LABEL_ROBOT};

/// Where rendering clips, metres in front of the camera: far below any sensor's minimum range, so that what
/// the camera cannot measure is decided by `near_m` after rendering, and what hides the scene by geometry.
pub const RENDER_NEAR_CLIP_M: f32 = 1e-3;

/// A piece of the robot in the world frame (a link of the arm), drawn with the scene and then masked, like the
/// gripper: the camera cannot measure the shelf through its own arm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RobotCapsule {
    /// One end of the axis, world frame, metres.
    pub a_m: Vec3,
    /// The other end.
    pub b_m: Vec3,
    /// Radius, metres.
    pub radius_m: f32,
}

impl RobotCapsule {
    /// Whether `point` lies inside the capsule.
    pub fn contains(&self, point: Vec3) -> bool {
        let axis = self.b_m - self.a_m;
        let t = (point - self.a_m).dot(axis) / axis.length_squared().max(f32::MIN_POSITIVE);
        let nearest = self.a_m + axis * t.clamp(0.0, 1.0);
        point.distance(nearest) < self.radius_m
    }

    /// The capsule as a solid the renderers draw: a cylinder over the axis, extended by the radius at both ends
    /// (it contains the capsule; masking a few more pixels is the safe side).
    fn primitive(&self) -> Option<primitives::Primitive> {
        let axis = self.b_m - self.a_m;
        let length = axis.length();
        if !(length.is_finite()
            && self.radius_m.is_finite()
            && self.radius_m > 0.0
            && length > 1e-6)
        {
            return None;
        }
        Some(primitives::Primitive {
            shape: crate::ObjectShape::Cylinder {
                radius_m: self.radius_m,
                height_m: length + 2.0 * self.radius_m,
            },
            position_m: 0.5 * (self.a_m + self.b_m),
            orientation: glam::Quat::from_rotation_arc(Vec3::Z, axis / length),
            label: LABEL_ROBOT,
        })
    }
}

/// What a backend draws from.
enum Geometry {
    /// World triangles of the scene, and camera-frame triangles of the gripper.
    Triangles {
        world: Vec<([Vec3; 3], u16)>,
        camera: Vec<([Vec3; 3], u16)>,
    },
    /// World shapes of the scene; the gripper's are placed per frame.
    Shapes(Vec<raycast::PlacedShape>),
}

/// Renders one scene (fixed at construction) from any camera pose.
///
/// Depth is metres along the optical axis; pixels that see nothing nearer than `far_m` read 0 with label
/// [`vpush_map::LABEL_NONE`]. The label image holds the shelf part or object label of each pixel; pixels that
/// see the robot's own gripper read 0 with label [`LABEL_ROBOT`].
pub struct Renderer {
    camera: CameraConfig,
    intrinsics: PinholeIntrinsics,
    geometry: Geometry,
    /// The gripper's boxes in the camera frame.
    gripper_in_camera: Vec<primitives::Primitive>,
}

/// A frame's working memory, kept from frame to frame on its thread ([`SCRATCH`]) so that a frame allocates
/// nothing once the first has sized it.
#[derive(Debug, Default)]
struct RenderScratch {
    /// The arm's links drawn in this frame.
    robot: Vec<primitives::Primitive>,
    /// The gripper's and the links' triangles, in the camera frame.
    moving: Vec<([Vec3; 3], u16)>,
    raster: raster::RasterScratch,
}

thread_local! {
    /// The working memory of the frames drawn on this thread, by any renderer. Per thread, not per renderer:
    /// the oracle draws its candidates on every thread, and with one pool shared by the threads (memory handed
    /// from thread to thread) its step took 1.01 to 1.04 times as long, in two runs.
    static SCRATCH: std::cell::Cell<Option<RenderScratch>> = const { std::cell::Cell::new(None) };
}

/// A frame's memory: the one this thread's last frame gave back, or a new one (where a frame on this thread
/// is still being drawn, as when the thread takes up another frame while it waits for its bands).
fn take_scratch() -> RenderScratch {
    SCRATCH.with(std::cell::Cell::take).unwrap_or_default()
}

fn give_back_scratch(scratch: RenderScratch) {
    SCRATCH.with(|kept| kept.set(Some(scratch)));
}

impl Renderer {
    /// Prepares a scene for rendering with a camera. Its numbers are validated; where the objects stand is
    /// not (loading and sampling check that, and after a push an object may overhang the board's edge).
    pub fn new(scene: &Scene, camera: &CameraConfig) -> Result<Self, SimError> {
        camera.validate()?;
        scene.validate_values()?;
        let primitives = primitives::scene_primitives(scene);
        let gripper_in_camera = primitives::gripper_primitives(camera);
        let triangles_of = |list: &[primitives::Primitive]| {
            let mut triangles = Vec::new();
            for p in list {
                primitives::triangulate(p, camera.cylinder_segments, &mut triangles);
            }
            triangles
        };
        let geometry = match camera.backend {
            RenderBackend::Raster => Geometry::Triangles {
                world: triangles_of(&primitives),
                camera: triangles_of(&gripper_in_camera),
            },
            RenderBackend::Raycast => Geometry::Shapes(raycast::placed_shapes(&primitives)),
        };
        Ok(Self {
            camera: camera.clone(),
            intrinsics: camera.intrinsics()?,
            geometry,
            gripper_in_camera,
        })
    }

    /// The camera's intrinsics.
    pub fn intrinsics(&self) -> &PinholeIntrinsics {
        &self.intrinsics
    }

    /// The camera configuration.
    pub fn camera(&self) -> &CameraConfig {
        &self.camera
    }

    /// The exact (noise-free) depth and label image from `world_from_camera`.
    pub fn render(&self, world_from_camera: &Affine3A) -> Result<DepthImage, SimError> {
        self.render_with_robot(world_from_camera, &[])
    }

    /// [`Self::render`] with the arm's links in the scene; their pixels are masked like the gripper's.
    pub fn render_with_robot(
        &self,
        world_from_camera: &Affine3A,
        robot: &[RobotCapsule],
    ) -> Result<DepthImage, SimError> {
        let k = &self.intrinsics;
        let mut image = DepthImage::blank(k.width, k.height, true)?;
        self.render_into(world_from_camera, robot, &mut image)?;
        Ok(image)
    }

    /// [`Self::render_with_robot`] into `image`, which is made the camera's size with labels if it is not
    /// already: a caller that renders many frames keeps one image and allocates nothing per frame.
    pub fn render_into(
        &self,
        world_from_camera: &Affine3A,
        robot: &[RobotCapsule],
        image: &mut DepthImage,
    ) -> Result<(), SimError> {
        if !world_from_camera.is_finite() {
            return Err(SimError::InvalidPose(
                "world_from_camera has non-finite entries".into(),
            ));
        }
        let k = &self.intrinsics;
        if image.width() != k.width || image.height() != k.height || image.labels().is_none() {
            *image = DepthImage::blank(k.width, k.height, true)?;
        }
        let (depth, labels) = image.buffers_mut();
        let labels = labels.ok_or_else(|| SimError::InvalidPose("no label buffer".into()))?;
        // Geometry is drawn from just in front of the camera, not from `near_m`: a surface closer than the
        // sensor's minimum range still hides what is behind it (it reads as no measurement below), and the
        // gripper, most of which is closer than `near_m`, masks its pixels by its geometry alone.
        let (near, far) = (RENDER_NEAR_CLIP_M, self.camera.far_m);
        // A link's capsule is a conservative envelope for collision checks; one that contains the camera is the
        // envelope of the wrist the camera is mounted on, which the real camera looks past, so it is not drawn.
        let camera_origin = Vec3::from(world_from_camera.translation);
        let mut scratch = take_scratch();
        scratch.robot.clear();
        scratch.robot.extend(
            robot
                .iter()
                .filter(|c| !c.contains(camera_origin))
                .filter_map(RobotCapsule::primitive),
        );
        match &self.geometry {
            Geometry::Triangles { world, camera } => self.draw_triangles(
                [world, camera],
                world_from_camera,
                (depth, labels),
                &mut scratch,
            ),
            Geometry::Shapes(shapes) => {
                let mut moving: Vec<_> = self
                    .gripper_in_camera
                    .iter()
                    .map(|p| p.transformed(world_from_camera))
                    .collect();
                moving.extend(scratch.robot.iter().copied());
                let moving = raycast::placed_shapes(&moving);
                raycast::raycast(
                    [shapes, &moving],
                    k,
                    near,
                    far,
                    world_from_camera,
                    depth,
                    labels,
                );
                let min_range_m = self.camera.near_m;
                for (d, l) in depth.iter_mut().zip(labels.iter_mut()) {
                    read_out(d, l, min_range_m);
                }
            }
        }
        give_back_scratch(scratch);
        Ok(())
    }

    /// The rasteriser's frame: the scene's `world` triangles, and the gripper's (`camera`, in the camera frame)
    /// with the frame's arm links of `scratch`, into `buffers` (depth, labels).
    fn draw_triangles(
        &self,
        [world, camera]: [&[([Vec3; 3], u16)]; 2],
        world_from_camera: &Affine3A,
        buffers: (&mut [f32], &mut [u16]),
        scratch: &mut RenderScratch,
    ) {
        let RenderScratch {
            robot,
            moving,
            raster,
        } = scratch;
        // The links move with the arm: triangulated per frame, in the camera frame with the gripper.
        let moving: &[([Vec3; 3], u16)] = if robot.is_empty() {
            camera
        } else {
            moving.clear();
            moving.extend_from_slice(camera);
            let camera_from_world = world_from_camera.inverse();
            for p in robot.iter() {
                primitives::triangulate(&p.transformed(&camera_from_world), 16, moving);
            }
            moving
        };
        // The rasteriser reads each band of rows out as it finishes it, while the band is in cache.
        let readout = Readout {
            far_m: self.camera.far_m,
            min_range_m: self.camera.near_m,
        };
        let view = (&self.intrinsics, RENDER_NEAR_CLIP_M, readout);
        raster::rasterise([world, moving], view, world_from_camera, buffers, raster);
    }

    /// What the sensor returns: the exact image, plus noise when the noise model is enabled. `frame_seed`
    /// seeds the noise, so a frame is reproducible.
    pub fn capture(
        &self,
        world_from_camera: &Affine3A,
        frame_seed: u64,
    ) -> Result<DepthImage, SimError> {
        self.capture_with_robot(world_from_camera, &[], frame_seed)
    }

    /// [`Self::capture`] with the arm's links in the scene.
    pub fn capture_with_robot(
        &self,
        world_from_camera: &Affine3A,
        robot: &[RobotCapsule],
        frame_seed: u64,
    ) -> Result<DepthImage, SimError> {
        let k = &self.intrinsics;
        let mut image = DepthImage::blank(k.width, k.height, true)?;
        self.capture_into(world_from_camera, robot, frame_seed, &mut image)?;
        Ok(image)
    }

    /// [`Self::capture_with_robot`] into `image` (see [`Self::render_into`]).
    pub fn capture_into(
        &self,
        world_from_camera: &Affine3A,
        robot: &[RobotCapsule],
        frame_seed: u64,
        image: &mut DepthImage,
    ) -> Result<(), SimError> {
        self.render_into(world_from_camera, robot, image)?;
        if self.camera.noise.enabled {
            apply_noise(image, &self.camera.noise, frame_seed);
        }
        Ok(())
    }
}

/// The sensor's range: a drawn depth beyond `far_m` is no measurement, and one closer than `min_range_m` too.
#[derive(Clone, Copy, Debug)]
struct Readout {
    far_m: f32,
    min_range_m: f32,
}

impl Readout {
    /// What the sensor reads from a drawn band (depths of the nearest surface, `+inf` where none): beyond the
    /// far plane is no measurement, then [`read_out`]. Eight pixels at a time where the CPU has AVX2 (`lanes`),
    /// the same values as pixel by pixel.
    fn read_band(&self, depth: &mut [f32], labels: &mut [u16], lanes: bool) {
        let done = if lanes {
            lanes::read_out_in_lanes(self, depth, labels)
        } else {
            0
        };
        for (d, l) in depth[done..].iter_mut().zip(&mut labels[done..]) {
            self.read_pixel(d, l);
        }
    }

    /// [`Self::read_band`] of one pixel.
    #[inline]
    fn read_pixel(&self, d: &mut f32, l: &mut u16) {
        if *d > self.far_m {
            *d = 0.0;
            *l = LABEL_NONE;
        }
        read_out(d, l, self.min_range_m);
    }
}

/// What the sensor reads at a pixel drawn at depth `d` (within the far plane) with label `l`: the robot cannot
/// measure the scene through its own gripper and arm, and surfaces closer than the sensor's minimum range read
/// as no measurement.
#[inline]
fn read_out(d: &mut f32, l: &mut u16, min_range_m: f32) {
    if *l == LABEL_ROBOT {
        *d = 0.0;
    } else if *d > 0.0 && *d < min_range_m {
        *d = 0.0;
        *l = LABEL_NONE;
    }
}

/// Adds depth-dependent Gaussian noise and drops pixels, from a seeded stream.
pub fn apply_noise(image: &mut DepthImage, noise: &DepthNoiseConfig, seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for d in image.depth_m_mut() {
        if !DepthImage::is_valid_depth(*d) {
            continue;
        }
        let (u1, u2): (f32, f32) = (rng.random::<f32>().max(f32::MIN_POSITIVE), rng.random());
        let drop: f32 = rng.random();
        if drop < noise.dropout_probability {
            *d = 0.0;
            continue;
        }
        // Box-Muller.
        let gaussian = (-2.0 * u1.ln()).sqrt() * (std::f32::consts::TAU * u2).cos();
        let sigma = noise.sigma_base_m + noise.sigma_per_m2 * *d * *d;
        *d = (*d + sigma * gaussian).max(0.0);
    }
}
