//! YCB grocery items as boxes and cylinders, with the dimensions and masses published with the YCB object set
//! (Calli et al., "The YCB object and model set", 2015). Where the authors' code uses a stand-in of its own (cracker
//! box, tomato soup can, chips can), that size is used.

use crate::ObjectShape;

/// One item of the catalogue, upright: z is the item's height as it stands on a shelf.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CatalogueItem {
    /// Name used in scene files.
    pub name: &'static str,
    /// Shape, upright.
    pub shape: ObjectShape,
    /// Mass, kg (real, not the reference code's x100).
    pub mass_kg: f32,
}

const fn boxed(name: &'static str, x: f32, y: f32, z: f32, mass_kg: f32) -> CatalogueItem {
    CatalogueItem {
        name,
        shape: ObjectShape::Box { size_m: [x, y, z] },
        mass_kg,
    }
}

const fn can(name: &'static str, diameter: f32, height: f32, mass_kg: f32) -> CatalogueItem {
    CatalogueItem {
        name,
        shape: ObjectShape::Cylinder {
            radius_m: 0.5 * diameter,
            height_m: height,
        },
        mass_kg,
    }
}

/// The YCB grocery items vpush samples scenes from.
pub const YCB_CATALOGUE: [CatalogueItem; 10] = [
    boxed("cracker_box", 0.16, 0.06, 0.21, 0.411),
    boxed("sugar_box", 0.089, 0.038, 0.175, 0.514),
    boxed("pudding_box", 0.110, 0.035, 0.089, 0.187),
    boxed("gelatin_box", 0.085, 0.028, 0.073, 0.097),
    boxed("potted_meat_can", 0.097, 0.050, 0.082, 0.370),
    boxed("mustard_bottle", 0.085, 0.050, 0.175, 0.603),
    boxed("bleach_cleanser", 0.098, 0.065, 0.250, 1.131),
    can("tomato_soup_can", 0.065, 0.102, 0.349),
    can("master_chef_can", 0.102, 0.139, 0.414),
    can("chips_can", 0.075, 0.233, 0.205),
];

/// Looks an item up by name.
pub fn catalogue_item(name: &str) -> Option<&'static CatalogueItem> {
    YCB_CATALOGUE.iter().find(|item| item.name == name)
}

/// What to say about a name that is not in the catalogue: the closest item's name when one is close (a typo),
/// else the list of items.
pub fn catalogue_hint(name: &str) -> String {
    let distance = |a: &str, b: &str| {
        // Levenshtein distance over bytes: names are ASCII identifiers.
        let b = b.as_bytes();
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.bytes().enumerate() {
            let mut diagonal = row[0];
            row[0] = i + 1;
            for (j, &cb) in b.iter().enumerate() {
                let substitution = diagonal + usize::from(ca != cb);
                diagonal = row[j + 1];
                row[j + 1] = substitution.min(row[j] + 1).min(row[j + 1] + 1);
            }
        }
        row[b.len()]
    };
    let closest = YCB_CATALOGUE
        .iter()
        .map(|item| (distance(name, item.name), item.name))
        .min();
    match closest {
        Some((d, item)) if d <= 3.max(name.len() / 4) => format!("did you mean '{item}'?"),
        _ => format!(
            "the catalogue: {}",
            YCB_CATALOGUE
                .iter()
                .map(|i| i.name)
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_misspelt_item_gets_the_right_name_suggested_and_nonsense_the_list() {
        assert_eq!(
            super::catalogue_hint("tomato_sup_can"),
            "did you mean 'tomato_soup_can'?"
        );
        let list = super::catalogue_hint("zzzzzzzzzzzzzzzzzzzzzzzzzzzz");
        assert!(
            list.starts_with("the catalogue: ") && list.contains("tomato_soup_can"),
            "{list}"
        );
    }

    use super::*;

    #[test]
    fn every_item_is_valid_and_fits_under_the_board_above() {
        for item in &YCB_CATALOGUE {
            assert!(item.shape.validate().is_ok(), "{}", item.name);
            assert!(item.shape.height_m() < 0.38, "{}", item.name);
            assert!(item.mass_kg > 0.05 && item.mass_kg < 2.0, "{}", item.name);
        }
        assert!(catalogue_item("chips_can").is_some());
        assert!(catalogue_item("anvil").is_none());
    }
}
