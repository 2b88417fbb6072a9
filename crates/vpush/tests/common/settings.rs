// Walking the settings of a configuration as TOML: every numeric leaf by its dotted path (array entries as
// `[i]`), and the leaf at a path. Shared by the fuzz campaign (`mod common`) and the config unit test
// (`include!`, which takes no inner doc comments).

/// Dotted paths of every numeric leaf of `value` below `path`.
pub fn numeric_leaves(value: &toml::Value, path: &str, out: &mut Vec<String>) {
    match value {
        toml::Value::Integer(_) | toml::Value::Float(_) => out.push(path.to_string()),
        toml::Value::Table(t) => {
            for (k, v) in t {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                numeric_leaves(v, &p, out);
            }
        }
        toml::Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                numeric_leaves(v, &format!("{path}[{i}]"), out);
            }
        }
        _ => {}
    }
}

/// The leaf at a dotted path, if there is one.
pub fn leaf_mut<'a>(root: &'a mut toml::Value, path: &str) -> Option<&'a mut toml::Value> {
    let mut at = root;
    for part in path.split('.') {
        let (key, indices) = match part.find('[') {
            Some(i) => (&part[..i], &part[i..]),
            None => (part, ""),
        };
        at = at.as_table_mut()?.get_mut(key)?;
        for index in indices.split(['[', ']']).filter(|s| !s.is_empty()) {
            at = at.as_array_mut()?.get_mut(index.parse::<usize>().ok()?)?;
        }
    }
    Some(at)
}
