//! The crate graph is the pipeline: no crate depends on one below it in the layout tables, and the tables of
//! `docs/ARCHITECTURE.md` and the README list exactly the workspace's crates, in the same order.

mod common;

use std::path::Path;

/// The crates as the first column of the first table after `heading` lists them.
fn table_crates(text: &str, heading: &str) -> Vec<String> {
    let start = text.find(heading).map_or(0, |i| i + heading.len());
    text[start..]
        .lines()
        .skip_while(|l| !l.starts_with("| `vpush"))
        .take_while(|l| l.starts_with('|'))
        .filter_map(|l| l.split('`').nth(1).map(String::from))
        .collect()
}

fn manifest(root: &Path, krate: &str) -> toml::Value {
    let path = root.join("crates").join(krate).join("Cargo.toml");
    let text = std::fs::read_to_string(&path).expect("Cargo.toml");
    toml::from_str(&text).expect("valid TOML")
}

#[test]
fn no_crate_depends_on_a_later_layer_and_the_tables_list_every_crate() {
    let root = common::repo_root();
    let workspace: toml::Value = toml::from_str(
        &std::fs::read_to_string(root.join("Cargo.toml")).expect("workspace Cargo.toml"),
    )
    .expect("valid TOML");
    let members: Vec<String> = workspace["workspace"]["members"]
        .as_array()
        .expect("members")
        .iter()
        .filter_map(|m| m.as_str()?.strip_prefix("crates/").map(String::from))
        .collect();
    let architecture =
        std::fs::read_to_string(root.join("docs/ARCHITECTURE.md")).expect("ARCHITECTURE.md");
    let readme = std::fs::read_to_string(root.join("README.md")).expect("README.md");
    let layers = table_crates(&architecture, "# Architecture");
    assert_eq!(layers, members, "docs/ARCHITECTURE.md's crate table");
    assert_eq!(
        table_crates(&readme, "## Layout"),
        members,
        "the README's layout table"
    );
    for (layer, krate) in layers.iter().enumerate() {
        let manifest = manifest(&root, krate);
        for section in ["dependencies", "dev-dependencies"] {
            let Some(deps) = manifest.get(section).and_then(|d| d.as_table()) else {
                continue;
            };
            for dep in deps.keys().filter(|d| d.starts_with("vpush")) {
                let at = layers
                    .iter()
                    .position(|c| c == dep)
                    .expect("a workspace crate");
                assert!(at < layer, "{krate} [{section}] uses {dep}, a later layer");
            }
        }
    }
}
