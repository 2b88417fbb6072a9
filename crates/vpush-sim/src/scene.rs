//! A scene: the shelf and the objects on it, with their poses. Serialisable to JSON and writable by hand.

use glam::{Quat, Vec3};
use serde::{Deserialize, Serialize};

use crate::{catalogue_item, ObjectShape, ShelfGeometry, SimError, FIRST_OBJECT_LABEL};

/// Overlap (penetration depth) above which two objects are rejected as intersecting. Settled objects touch;
/// rapier leaves contacts a fraction of a millimetre deep.
pub const OVERLAP_TOLERANCE_M: f32 = 0.002;
/// How far an object may stick out of the shelf interior before the scene is rejected.
pub const CONTAINMENT_TOLERANCE_M: f32 = 0.002;

/// An object on the shelf.
///
/// In JSON, `shape` and `mass_kg` may be left out for catalogue items (they come from the catalogue by `name`);
/// `position_m` may be `[x, y]`, which stands the object upright on the board; the orientation is either
/// `orientation_xyzw` (a quaternion) or `yaw_deg` (upright, turned about z), or neither (upright, yaw 0).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "SceneObjectFile")]
pub struct SceneObject {
    /// Catalogue name or any name the user chose.
    pub name: String,
    /// Geometry in the object frame.
    pub shape: ObjectShape,
    /// Mass, kg.
    pub mass_kg: f32,
    /// World position of the shape's centre, metres.
    pub position_m: [f32; 3],
    /// World orientation as a unit quaternion `[x, y, z, w]`.
    pub orientation_xyzw: [f32; 4],
}

/// What a scene file may say about an object; turned into a [`SceneObject`] when read.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneObjectFile {
    name: String,
    shape: Option<ObjectShape>,
    mass_kg: Option<f32>,
    position_m: Vec<f32>,
    orientation_xyzw: Option<[f32; 4]>,
    yaw_deg: Option<f32>,
}

impl TryFrom<SceneObjectFile> for SceneObject {
    type Error = String;

    fn try_from(file: SceneObjectFile) -> Result<Self, String> {
        let item = catalogue_item(&file.name);
        let shape = file.shape.or(item.map(|i| i.shape)).ok_or_else(|| {
            format!(
                "object '{}' is not in the catalogue, so it needs a 'shape' ({})",
                file.name,
                crate::catalogue_hint(&file.name)
            )
        })?;
        let mass_kg = file.mass_kg.or(item.map(|i| i.mass_kg)).ok_or_else(|| {
            format!(
                "object '{}' is not in the catalogue, so it needs 'mass_kg'",
                file.name
            )
        })?;
        let orientation_xyzw = match (file.orientation_xyzw, file.yaw_deg) {
            (Some(_), Some(_)) => {
                return Err(format!(
                    "object '{}': give orientation_xyzw or yaw_deg, not both",
                    file.name
                ))
            }
            (Some(q), None) => q,
            (None, yaw) => Quat::from_rotation_z(yaw.unwrap_or(0.0).to_radians()).to_array(),
        };
        let position_m = match file.position_m.as_slice() {
            [x, y, z] => [*x, *y, *z],
            // Standing on the default board; Scene::from_json re-seats it on the scene's own board.
            [x, y] => [*x, *y, f32::NAN],
            other => {
                return Err(format!(
                    "object '{}': position_m needs 2 (x, y on the board) or 3 values, got {}",
                    file.name,
                    other.len()
                ))
            }
        };
        Ok(Self {
            name: file.name,
            shape,
            mass_kg,
            position_m,
            orientation_xyzw,
        })
    }
}

impl SceneObject {
    /// World position of the centre.
    pub fn position(&self) -> Vec3 {
        Vec3::from(self.position_m)
    }

    /// World orientation (normalised).
    pub fn orientation(&self) -> Quat {
        Quat::from_array(self.orientation_xyzw).normalize()
    }

    /// Angle between the object's z axis and world z: 0 upright, more than 45 degrees counts as dropped.
    pub fn tilt_rad(&self) -> f32 {
        (self.orientation() * Vec3::Z)
            .dot(Vec3::Z)
            .clamp(-1.0, 1.0)
            .acos()
    }
}

/// The shelf and what stands on it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// The seed the scene was sampled from, if it was sampled.
    #[serde(default)]
    pub seed: Option<u64>,
    /// The compartment.
    #[serde(default)]
    pub shelf: ShelfGeometry,
    /// Whether the poses are already at rest (sampled scenes are); unsettled scenes are settled before use.
    #[serde(default)]
    pub settled: bool,
    /// The objects; object `i` has label `FIRST_OBJECT_LABEL + i`.
    pub objects: Vec<SceneObject>,
}

impl Scene {
    /// Parses and validates a scene file.
    pub fn from_json(text: &str) -> Result<Self, SimError> {
        let mut scene: Scene =
            serde_json::from_str(text).map_err(|e| SimError::SceneFormat(e.to_string()))?;
        for object in &mut scene.objects {
            if object.position_m[2].is_nan() {
                object.position_m[2] = scene.shelf.board_top_z_m + 0.5 * object.shape.height_m();
            }
        }
        scene.validate()?;
        Ok(scene)
    }

    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        // A scene holds only numbers, strings and enums: serialisation cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Label of object `index`.
    pub fn object_label(index: usize) -> u16 {
        FIRST_OBJECT_LABEL.saturating_add(index.min(u16::MAX as usize) as u16)
    }

    /// `(label, name)` for every object, for legends.
    pub fn label_names(&self) -> Vec<(u16, String)> {
        self.objects
            .iter()
            .enumerate()
            .map(|(i, o)| (Self::object_label(i), o.name.clone()))
            .collect()
    }

    /// Checks the numbers only (shapes, masses, finite poses), not where the objects are: what a scene that
    /// physics produced (after a push an object may overhang the board's edge) must satisfy to be rendered.
    pub fn validate_values(&self) -> Result<(), SimError> {
        self.shelf.validate()?;
        if self.objects.len() > 200 {
            return Err(SimError::InvalidScene(format!(
                "{} objects is more than a shelf holds (200)",
                self.objects.len()
            )));
        }
        let describe = |i: usize| format!("object {i} ('{}')", self.objects[i].name);
        for (i, object) in self.objects.iter().enumerate() {
            object
                .shape
                .validate()
                .map_err(|e| SimError::InvalidScene(format!("{}: {e}", describe(i))))?;
            if !(object.mass_kg.is_finite() && object.mass_kg > 0.0 && object.mass_kg <= 1000.0) {
                return Err(SimError::InvalidScene(format!(
                    "{}: mass_kg must be in (0, 1000]",
                    describe(i)
                )));
            }
            let q = object.orientation_xyzw;
            let norm = q.iter().map(|v| v * v).sum::<f32>().sqrt();
            let unit_quaternion = norm.is_finite() && norm > 0.5 && norm < 2.0;
            if !(object
                .position_m
                .iter()
                .all(|v| v.is_finite() && v.abs() <= 10.0)
                && unit_quaternion)
            {
                return Err(SimError::InvalidScene(format!(
                    "{}: position must be finite, within 10 m of the origin, and orientation_xyzw a unit quaternion",
                    describe(i)
                )));
            }
        }
        Ok(())
    }

    /// Checks that the scene is physically possible: valid numbers, every object inside the compartment, no two
    /// objects intersecting. The message names the offending objects.
    pub fn validate(&self) -> Result<(), SimError> {
        self.validate_values()?;
        let describe = |i: usize| format!("object {i} ('{}')", self.objects[i].name);
        for (i, object) in self.objects.iter().enumerate() {
            let (min, max) = object
                .shape
                .world_aabb(object.position(), object.orientation());
            let t = CONTAINMENT_TOLERANCE_M;
            let [x0, x1] = self.shelf.interior_x_m;
            let [y0, y1] = self.shelf.interior_y_m;
            if min.x < x0 - t || max.x > x1 + t || min.y < y0 - t || max.y > y1 + t {
                return Err(SimError::InvalidScene(format!(
                    "{} at ({:.3}, {:.3}) reaches outside the shelf interior x [{x0:.3}, {x1:.3}], y [{y0:.3}, {y1:.3}]",
                    describe(i),
                    object.position_m[0],
                    object.position_m[1]
                )));
            }
            if min.z < self.shelf.board_top_z_m - t || max.z > self.shelf.ceiling_z_m() + t {
                return Err(SimError::InvalidScene(format!(
                    "{} spans z [{:.3}, {:.3}], outside the compartment z [{:.3}, {:.3}] (below the board or through the board above)",
                    describe(i),
                    min.z,
                    max.z,
                    self.shelf.board_top_z_m,
                    self.shelf.ceiling_z_m()
                )));
            }
        }
        if let Some((i, j, depth_m)) = self.deepest_overlap()? {
            if depth_m > OVERLAP_TOLERANCE_M {
                return Err(SimError::InvalidScene(format!(
                    "{} and {} overlap by {:.1} mm",
                    describe(i),
                    describe(j),
                    1000.0 * depth_m
                )));
            }
        }
        Ok(())
    }
}

impl Scene {
    /// The most deeply interpenetrating pair of objects and its depth in metres (positive: overlapping), or
    /// `None` when no two objects touch. Physics checks a scene with it after every push.
    pub fn deepest_overlap(&self) -> Result<Option<(usize, usize, f32)>, SimError> {
        let shapes: Vec<_> = self
            .objects
            .iter()
            .map(|o| {
                (
                    o.shape.parry_shape().0,
                    o.shape.parry_pose(o.position(), o.orientation()),
                )
            })
            .collect();
        let mut deepest: Option<(usize, usize, f32)> = None;
        for i in 0..shapes.len() {
            for j in i + 1..shapes.len() {
                let contact = parry3d::query::contact(
                    &shapes[i].1,
                    shapes[i].0.as_ref(),
                    &shapes[j].1,
                    shapes[j].0.as_ref(),
                    0.0,
                )
                .map_err(|_| SimError::InvalidScene("unsupported shape pair".into()))?;
                if let Some(c) = contact {
                    if deepest.is_none_or(|(_, _, d)| -c.dist > d) {
                        deepest = Some((i, j, -c.dist));
                    }
                }
            }
        }
        Ok(deepest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hand_written_scene_uses_the_catalogue_and_stands_objects_on_the_board() {
        let scene = Scene::from_json(
            r#"{"objects": [{"name": "cracker_box", "position_m": [0.0, 0.9], "yaw_deg": 30},
                            {"name": "chips_can", "position_m": [0.2, 0.85]}]}"#,
        )
        .expect("valid");
        assert_eq!(scene.objects.len(), 2);
        assert!((scene.objects[0].position_m[2] - (0.915 + 0.105)).abs() < 1e-6);
        assert!(!scene.settled);
        let round_trip = Scene::from_json(&scene.to_json()).expect("valid");
        assert_eq!(round_trip, scene);
    }

    #[test]
    fn overlapping_objects_are_rejected_naming_both() {
        let err = Scene::from_json(
            r#"{"objects": [{"name": "cracker_box", "position_m": [0.0, 0.9]},
                            {"name": "sugar_box", "position_m": [0.05, 0.9]}]}"#,
        )
        .expect_err("overlap");
        let message = err.to_string();
        assert!(
            message.contains("overlap")
                && message.contains("cracker_box")
                && message.contains("sugar_box"),
            "{message}"
        );
    }

    #[test]
    fn objects_outside_the_shelf_are_rejected() {
        for position in [
            "[0.38, 0.9]",
            "[0.0, 0.69]",
            "[0.0, 0.9, 1.25]",
            "[0.0, 0.9, 0.9]",
        ] {
            let text =
                format!(r#"{{"objects": [{{"name": "cracker_box", "position_m": {position}}}]}}"#);
            let err = Scene::from_json(&text).expect_err(position);
            assert!(matches!(err, SimError::InvalidScene(_)), "{err}");
        }
    }

    #[test]
    fn malformed_files_give_a_format_error_not_a_panic() {
        for text in [
            "",
            "{",
            r#"{"objects": [{"name": "anvil", "position_m": [0, 0.9]}]}"#,
            r#"{"objects": [{"name": "chips_can", "position_m": [0.9]}]}"#,
            r#"{"objects": [{"name": "chips_can", "position_m": [0, 0.9], "yaw_deg": 1, "orientation_xyzw": [0,0,0,1]}]}"#,
            r#"{"objects": [], "colour": 3}"#,
        ] {
            assert!(
                matches!(Scene::from_json(text), Err(SimError::SceneFormat(_))),
                "{text}"
            );
        }
        let nan = r#"{"objects": [{"name": "chips_can", "position_m": [0, 0.9], "mass_kg": -1}]}"#;
        assert!(matches!(
            Scene::from_json(nan),
            Err(SimError::InvalidScene(_))
        ));
    }

    #[test]
    fn an_empty_shelf_is_a_valid_scene() {
        assert!(Scene::from_json(r#"{"objects": []}"#).is_ok());
    }
}
