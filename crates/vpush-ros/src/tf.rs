//! A transform buffer, as tf2 keeps one: every frame's pose in its parent over time (`/tf`) or for all time
//! (`/tf_static`); a lookup composes the chain between two frames at a stamp, interpolating each moving link
//! between the samples around the stamp (linear in translation, slerp in rotation), or taking the nearest
//! sample within a tolerance when the stamp lies outside them.

use std::collections::HashMap;

use glam::{DQuat, DVec3};

use crate::msgs::{Pose, TfMessage};
use crate::RosError;

/// A rigid transform in double precision.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    /// Rotation.
    pub rotation: DQuat,
    /// Translation, metres.
    pub translation: DVec3,
}

impl Rigid {
    const IDENTITY: Self = Self {
        rotation: DQuat::IDENTITY,
        translation: DVec3::ZERO,
    };

    fn of(pose: &Pose) -> Option<Self> {
        let [x, y, z, w] = pose.orientation;
        let q = DQuat::from_xyzw(x, y, z, w);
        let t = DVec3::from_array(pose.position);
        (q.is_finite() && t.is_finite() && q.length() > 1e-6).then(|| Self {
            rotation: q.normalize(),
            translation: t,
        })
    }

    /// `self * other` (`a_from_b * b_from_c = a_from_c`).
    pub fn then(&self, other: &Self) -> Self {
        Self {
            rotation: self.rotation * other.rotation,
            translation: self.translation + self.rotation * other.translation,
        }
    }

    /// The inverse.
    pub fn inverse(&self) -> Self {
        let r = self.rotation.conjugate();
        Self {
            rotation: r,
            translation: -(r * self.translation),
        }
    }

    /// As a ROS pose.
    pub fn pose(&self) -> Pose {
        Pose {
            position: self.translation.to_array(),
            orientation: [
                self.rotation.x,
                self.rotation.y,
                self.rotation.z,
                self.rotation.w,
            ],
        }
    }
}

/// One frame's link to its parent.
#[derive(Default)]
struct Link {
    parent: String,
    fixed: Option<Rigid>,
    /// (stamp in nanoseconds, parent_from_child), sorted by stamp once all are in.
    samples: Vec<(u64, Rigid)>,
}

/// Every frame's pose in its parent.
#[derive(Default)]
pub struct TfBuffer {
    links: HashMap<String, Link>,
    sorted: bool,
}

impl TfBuffer {
    /// An empty buffer.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds the transforms of a message (`fixed`: from `/tf_static`). A transform with a broken rotation is an
    /// error naming its frames.
    pub fn add(&mut self, message: &TfMessage, fixed: bool) -> Result<(), RosError> {
        for t in &message.transforms {
            let rigid = Rigid::of(&t.transform).ok_or_else(|| {
                RosError::Recording(format!(
                    "the transform {} -> {} has a zero or non-finite rotation or translation",
                    t.header.frame_id, t.child_frame_id
                ))
            })?;
            let link = self.links.entry(t.child_frame_id.clone()).or_default();
            link.parent = t.header.frame_id.clone();
            if fixed {
                link.fixed = Some(rigid);
            } else {
                link.samples.push((t.header.stamp.nanos(), rigid));
            }
        }
        self.sorted = false;
        Ok(())
    }

    fn sort(&mut self) {
        if !self.sorted {
            for link in self.links.values_mut() {
                link.samples.sort_by_key(|(t, _)| *t);
            }
            self.sorted = true;
        }
    }

    /// `parent_from_child` of one link at `t`.
    fn link_at(link: &Link, t: u64, tolerance: u64) -> Result<Rigid, String> {
        if let Some(f) = link.fixed {
            return Ok(f);
        }
        let s = &link.samples;
        let after = s.partition_point(|(ts, _)| *ts < t);
        match (after.checked_sub(1).and_then(|i| s.get(i)), s.get(after)) {
            (_, Some((t1, r1))) if *t1 == t => Ok(*r1),
            (Some((t0, r0)), Some((t1, r1))) => {
                let a = (t - t0) as f64 / (t1 - t0) as f64;
                Ok(Rigid {
                    rotation: r0.rotation.slerp(r1.rotation, a),
                    translation: r0.translation.lerp(r1.translation, a),
                })
            }
            (Some((t0, r0)), None) if t - t0 <= tolerance => Ok(*r0),
            (None, Some((t1, r1))) if t1 - t <= tolerance => Ok(*r1),
            (Some((t0, _)), None) => Err(format!(
                "the last transform of {} is {:.3} s before, more than the tolerance",
                link.parent,
                (t - t0) as f64 * 1e-9
            )),
            (None, Some((t1, _))) => Err(format!(
                "the first transform to {} is {:.3} s after, more than the tolerance",
                link.parent,
                (t1 - t) as f64 * 1e-9
            )),
            (None, None) => Err("the link has no transforms".into()),
        }
    }

    /// `root_from_frame` at `t`, and the root.
    fn to_root(&self, frame: &str, t: u64, tolerance: u64) -> Result<(Rigid, String), String> {
        let mut pose = Rigid::IDENTITY;
        let mut at = frame.to_string();
        for _ in 0..=self.links.len() {
            let Some(link) = self.links.get(&at) else {
                return Ok((pose, at));
            };
            pose = Self::link_at(link, t, tolerance)
                .map_err(|why| format!("{at} -> {}: {why}", link.parent))?
                .then(&pose);
            at = link.parent.clone();
        }
        Err("the frames form a cycle".into())
    }

    /// Whether `target` and `source` are in one tree whose moving links all have a transform at or after
    /// `stamp_nanos`: a lookup then interpolates rather than holding the last transform.
    pub fn covers(&mut self, target: &str, source: &str, stamp_nanos: u64) -> bool {
        self.sort();
        let chain = |frame: &str| {
            let mut at = frame.to_string();
            let mut covered = true;
            for _ in 0..=self.links.len() {
                let Some(link) = self.links.get(&at) else {
                    return Some((at, covered));
                };
                covered &= link.fixed.is_some()
                    || link.samples.last().is_some_and(|(t, _)| *t >= stamp_nanos);
                at = link.parent.clone();
            }
            None
        };
        match (chain(target), chain(source)) {
            (Some((root_a, a)), Some((root_b, b))) => root_a == root_b && a && b,
            _ => false,
        }
    }

    /// Drops the transforms before `stamp_nanos` but the last of each link, which interpolation from then on
    /// still needs: a live buffer stays bounded.
    pub fn forget_before(&mut self, stamp_nanos: u64) {
        self.sort();
        for link in self.links.values_mut() {
            let before = link.samples.partition_point(|(t, _)| *t < stamp_nanos);
            link.samples.drain(..before.saturating_sub(1));
        }
    }

    /// `target_from_source` at `stamp_nanos`.
    pub fn lookup(
        &mut self,
        target: &str,
        source: &str,
        stamp_nanos: u64,
        tolerance_nanos: u64,
    ) -> Result<Rigid, RosError> {
        self.sort();
        let error = |why: String| RosError::Transform {
            from: source.to_string(),
            to: target.to_string(),
            stamp_s: stamp_nanos as f64 * 1e-9,
            why,
        };
        let (root_from_source, root_a) = self
            .to_root(source, stamp_nanos, tolerance_nanos)
            .map_err(error)?;
        let (root_from_target, root_b) = self
            .to_root(target, stamp_nanos, tolerance_nanos)
            .map_err(error)?;
        if root_a != root_b {
            return Err(error(format!(
                "they are in different trees (roots {root_a} and {root_b})"
            )));
        }
        Ok(root_from_target.inverse().then(&root_from_source))
    }
}
