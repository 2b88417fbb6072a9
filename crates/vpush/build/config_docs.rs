//! Collects the doc comments of every configuration struct's fields from the workspace's sources, so that
//! `vpush config` prints each setting with the comment its definition carries (one place says what a setting
//! means: its definition).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One documented field: its struct, name, type (the last path segment, generics unwrapped) and doc text.
pub struct FieldDoc {
    pub owner: String,
    pub field: String,
    pub ty: String,
    pub doc: String,
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut paths: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.sort();
    for path in paths {
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The innermost type name: `Option<vpush_push::PushConfig>` is `PushConfig`, `Vec<[f32; 2]>` is `[f32; 2]`.
fn type_name(ty: &str) -> String {
    let mut t = ty.trim().trim_end_matches(',').trim();
    while let (Some(open), true) = (t.find('<'), t.ends_with('>')) {
        t = &t[open + 1..t.len() - 1];
    }
    t.rsplit("::").next().unwrap_or(t).trim().to_string()
}

/// The fields of every `pub struct Name {` block of one file.
fn fields_of(text: &str, out: &mut Vec<FieldDoc>) {
    let mut owner: Option<String> = None;
    let mut doc: Vec<String> = Vec::new();
    for line in text.lines() {
        let trimmed = line.trim();
        if let Some(rest) = trimmed.strip_prefix("///") {
            doc.push(rest.trim().to_string());
            continue;
        }
        if trimmed.starts_with("#[") || trimmed.starts_with("#![") {
            continue;
        }
        if let Some(rest) = trimmed.strip_prefix("pub struct ") {
            owner = rest
                .strip_suffix('{')
                .map(|name| name.trim().split('<').next().unwrap_or("").to_string());
        } else if line.starts_with('}') {
            owner = None;
        } else if let (Some(owner), Some(rest)) = (&owner, trimmed.strip_prefix("pub ")) {
            if let Some((field, ty)) = rest.split_once(':') {
                out.push(FieldDoc {
                    owner: owner.clone(),
                    field: field.trim().to_string(),
                    ty: type_name(ty),
                    doc: doc.join(" "),
                });
            }
        }
        doc.clear();
    }
}

/// Every documented field under `crates_dir`, as Rust source for `include!`.
pub fn generate(crates_dir: &Path) -> String {
    let mut files = Vec::new();
    rust_files(crates_dir, &mut files);
    let mut fields = Vec::new();
    for file in files
        .iter()
        .filter(|f| f.components().any(|c| c.as_os_str() == "src"))
    {
        if let Ok(text) = std::fs::read_to_string(file) {
            fields_of(&text, &mut fields);
        }
    }
    let mut code = String::from(
        "/// (struct, field, type, doc) of every public field of the workspace's structs.\n",
    );
    code.push_str("pub static FIELD_DOCS: &[(&str, &str, &str, &str)] = &[\n");
    for f in fields {
        let _ = writeln!(
            code,
            "    ({:?}, {:?}, {:?}, {:?}),",
            f.owner, f.field, f.ty, f.doc
        );
    }
    code.push_str("];\n");
    code
}
