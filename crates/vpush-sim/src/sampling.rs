//! Seeded sampling of cluttered shelf scenes: 8 to 10 catalogue objects, upright, random yaw, no overlap,
//! settled by physics. The same seed gives the same scene, bit for bit.

use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use vpush_core::setting::{check, check_interval};

use crate::{
    dropped_objects, settle, CatalogueItem, PhysicsConfig, Scene, SceneObject, ShelfGeometry,
    SimError, YCB_CATALOGUE,
};

/// How scenes are drawn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SceneSamplerConfig {
    /// Fewest objects in a scene.
    pub min_objects: usize,
    /// Most objects in a scene.
    pub max_objects: usize,
    /// Range of object centres along x (the reference code's range).
    pub placement_x_m: [f32; 2],
    /// Range of object centres along y (the reference code's range).
    pub placement_y_m: [f32; 2],
    /// Every footprint stays this far inside the shelf interior.
    pub board_margin_m: f32,
    /// Objects start at least this far apart.
    pub min_gap_m: f32,
    /// Draws per object before the scene is started again.
    pub placement_tries: usize,
    /// Whole scenes drawn before giving up (a scene is redrawn when an object falls over while settling).
    pub scene_tries: usize,
    /// Catalogue items to draw from, by name; empty means the whole catalogue.
    pub items: Vec<String>,
}

impl Default for SceneSamplerConfig {
    fn default() -> Self {
        Self {
            min_objects: 8,
            max_objects: 10,
            placement_x_m: [-0.34, 0.34],
            placement_y_m: [0.78, 0.95],
            board_margin_m: 0.01,
            min_gap_m: 0.005,
            placement_tries: 200,
            scene_tries: 50,
            items: Vec::new(),
        }
    }
}

impl SceneSamplerConfig {
    /// Checks every value.
    pub fn validate(&self) -> Result<(), SimError> {
        check("scene.max_objects", self.max_objects, 1, 40)?;
        check("scene.min_objects", self.min_objects, 1, self.max_objects)?;
        check_interval("scene.placement_x_m", self.placement_x_m, -5.0, 5.0, true)?;
        check_interval("scene.placement_y_m", self.placement_y_m, -5.0, 5.0, true)?;
        check("scene.board_margin_m", self.board_margin_m, 0.0, 1.0)?;
        check("scene.min_gap_m", self.min_gap_m, 0.0, 1.0)?;
        check("scene.placement_tries", self.placement_tries, 1, 10_000)?;
        check("scene.scene_tries", self.scene_tries, 1, 100)?;
        check("scene.items", self.items.len(), 0, 1000)?;
        self.catalogue().map(|_| ())
    }

    /// Resolves the item list.
    fn catalogue(&self) -> Result<Vec<CatalogueItem>, SimError> {
        if self.items.is_empty() {
            return Ok(YCB_CATALOGUE.to_vec());
        }
        self.items
            .iter()
            .map(|name| {
                crate::catalogue_item(name).copied().ok_or_else(|| {
                    SimError::InvalidConfig(format!(
                        "scene.items: '{name}' is not a catalogue item; {}",
                        crate::catalogue_hint(name)
                    ))
                })
            })
            .collect()
    }
}

/// Draws one scene from a seed, settles it and checks it; redraws (from the same RNG stream) when an object
/// falls over or the objects do not fit.
pub fn sample_scene(
    seed: u64,
    shelf: &ShelfGeometry,
    sampler: &SceneSamplerConfig,
    physics: &PhysicsConfig,
) -> Result<Scene, SimError> {
    shelf.validate()?;
    physics.validate()?;
    sampler.validate()?;
    let catalogue = sampler.catalogue()?;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut last_problem = String::from("no attempt made");
    for _ in 0..sampler.scene_tries {
        let count = rng.random_range(sampler.min_objects..=sampler.max_objects);
        let Some(objects) = place_objects(&mut rng, count, shelf, sampler, &catalogue) else {
            last_problem = format!("could not fit {count} objects without overlap");
            continue;
        };
        let mut scene = Scene {
            seed: Some(seed),
            shelf: shelf.clone(),
            settled: false,
            objects,
        };
        let report = settle(&mut scene, physics)?;
        let dropped = dropped_objects(&scene, physics);
        if !dropped.is_empty() {
            last_problem = format!("objects {dropped:?} fell over while settling");
            continue;
        }
        if !report.at_rest {
            last_problem = "the objects did not come to rest".into();
            continue;
        }
        match scene.validate() {
            Ok(()) => return Ok(scene),
            Err(e) => last_problem = e.to_string(),
        }
    }
    Err(SimError::Sampling(format!(
        "seed {seed}: no valid scene in {} tries (last: {last_problem})",
        sampler.scene_tries
    )))
}

/// Rejection sampling of upright, non-overlapping objects resting 1 mm above the board.
fn place_objects(
    rng: &mut ChaCha8Rng,
    count: usize,
    shelf: &ShelfGeometry,
    sampler: &SceneSamplerConfig,
    catalogue: &[CatalogueItem],
) -> Option<Vec<SceneObject>> {
    let mut placed: Vec<SceneObject> = Vec::with_capacity(count);
    let m = sampler.board_margin_m;
    let [x0, x1] = shelf.interior_x_m;
    let [y0, y1] = shelf.interior_y_m;
    for _ in 0..count {
        let item = catalogue[rng.random_range(0..catalogue.len())];
        let mut fitted = None;
        for _ in 0..sampler.placement_tries {
            let x = sample_in(rng, sampler.placement_x_m);
            let y = sample_in(rng, sampler.placement_y_m);
            let yaw = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
            let position = Vec3::new(
                x,
                y,
                shelf.board_top_z_m + 0.5 * item.shape.height_m() + 0.001,
            );
            let orientation = Quat::from_rotation_z(yaw);
            let (min, max) = item.shape.world_aabb(position, orientation);
            if min.x < x0 + m || max.x > x1 - m || min.y < y0 + m || max.y > y1 - m {
                continue;
            }
            let candidate = SceneObject {
                name: item.name.to_string(),
                shape: item.shape,
                mass_kg: item.mass_kg,
                position_m: position.to_array(),
                orientation_xyzw: orientation.to_array(),
            };
            if placed
                .iter()
                .all(|other| clear_of(&candidate, other, sampler.min_gap_m))
            {
                fitted = Some(candidate);
                break;
            }
        }
        placed.push(fitted?);
    }
    Some(placed)
}

fn sample_in(rng: &mut ChaCha8Rng, range: [f32; 2]) -> f32 {
    if range[0] < range[1] {
        rng.random_range(range[0]..range[1])
    } else {
        range[0]
    }
}

fn clear_of(a: &SceneObject, b: &SceneObject, gap_m: f32) -> bool {
    let (sa, _) = a.shape.parry_shape();
    let (sb, _) = b.shape.parry_shape();
    let pa = a.shape.parry_pose(a.position(), a.orientation());
    let pb = b.shape.parry_pose(b.position(), b.orientation());
    parry3d::query::distance(&pa, sa.as_ref(), &pb, sb.as_ref()).is_ok_and(|d| d.distance >= gap_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_same_seed_gives_the_same_scene_and_another_seed_another() {
        let (shelf, sampler, physics) = (
            ShelfGeometry::default(),
            SceneSamplerConfig::default(),
            PhysicsConfig::default(),
        );
        let a = sample_scene(3, &shelf, &sampler, &physics).expect("samples");
        let b = sample_scene(3, &shelf, &sampler, &physics).expect("samples");
        let c = sample_scene(4, &shelf, &sampler, &physics).expect("samples");
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert!((8..=10).contains(&a.objects.len()));
        assert!(a.settled);
    }

    #[test]
    fn impossible_requests_are_errors() {
        let (shelf, physics) = (ShelfGeometry::default(), PhysicsConfig::default());
        let crowded = SceneSamplerConfig {
            min_objects: 40,
            max_objects: 40,
            scene_tries: 2,
            placement_tries: 20,
            ..Default::default()
        };
        assert!(matches!(
            sample_scene(0, &shelf, &crowded, &physics),
            Err(SimError::Sampling(_))
        ));
        let inverted = SceneSamplerConfig {
            min_objects: 5,
            max_objects: 2,
            ..Default::default()
        };
        assert!(matches!(
            sample_scene(0, &shelf, &inverted, &physics),
            Err(SimError::Setting(_))
        ));
        let unknown = SceneSamplerConfig {
            items: vec!["anvil".into()],
            ..Default::default()
        };
        assert!(matches!(
            sample_scene(0, &shelf, &unknown, &physics),
            Err(SimError::InvalidConfig(_))
        ));
    }
}
