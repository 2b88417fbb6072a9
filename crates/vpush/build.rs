//! Records the git revision the binary was built from, for result files, and the doc comments of the
//! configuration's settings, for `vpush config`.

use std::process::Command;

#[path = "build/config_docs.rs"]
mod config_docs;

fn git(args: &[&str]) -> Option<String> {
    let out = Command::new("git").args(args).output().ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let rev = git(&["rev-parse", "--short=12", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let dirty =
        git(&["status", "--porcelain", "--untracked-files=no"]).is_some_and(|s| !s.is_empty());
    println!(
        "cargo:rustc-env=VPUSH_GIT_REV={rev}{}",
        if dirty { "-dirty" } else { "" }
    );
    if let Some(dir) = git(&["rev-parse", "--git-dir"]) {
        println!("cargo:rerun-if-changed={dir}/HEAD");
        println!("cargo:rerun-if-changed={dir}/index");
        println!("cargo:rerun-if-changed={dir}/refs");
    }
    // Edits anywhere in the workspace change the "-dirty" flag: without these, a binary built from edited but
    // uncommitted sources kept the clean revision of the last commit.
    println!("cargo:rerun-if-changed=../../crates");
    println!("cargo:rerun-if-changed=../../Cargo.toml");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=build/config_docs.rs");
    let out = std::path::PathBuf::from(std::env::var_os("OUT_DIR").unwrap_or_default());
    let docs = config_docs::generate(std::path::Path::new("../../crates"));
    if let Err(e) = std::fs::write(out.join("config_docs.rs"), docs) {
        println!("cargo:warning=cannot write the settings' docs: {e}");
    }
}
