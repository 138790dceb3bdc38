//! Dotted paths into a scenario's TOML (`human.model.vm_mps`, `events.0.u_mps`):
//! tables by key, arrays by index.

use toml::Value;

/// Sets the value at `path` in `root`. Every table and array on the way must
/// exist; the last key of a table may be new (the scenario's own parsing then
/// refuses keys it does not know). `Err` says what is wrong with the path.
pub fn set(root: &mut Value, path: &str, value: Value) -> Result<(), String> {
    let segments: Vec<&str> = path.split('.').collect();
    if segments.iter().any(|s| s.is_empty()) {
        return Err("a path is keys and indices joined by dots, with none empty".into());
    }
    let (last, init) = segments
        .split_last()
        .expect("split gives one segment at least");
    let mut at = root;
    for (k, seg) in init.iter().enumerate() {
        let here = segments[..k].join(".");
        at = step(at, seg, &here)?;
    }
    let here = init.join(".");
    match at {
        Value::Table(t) => {
            t.insert((*last).to_string(), value);
            Ok(())
        }
        Value::Array(a) => {
            let i = index(last, a.len(), &here)?;
            a[i] = value;
            Ok(())
        }
        other => Err(format!(
            "`{here}` is {}, not a table or an array",
            article(other.type_str())
        )),
    }
}

/// The child `seg` of `at`; `here` is the path to `at`, for errors.
fn step<'a>(at: &'a mut Value, seg: &str, here: &str) -> Result<&'a mut Value, String> {
    let there = if here.is_empty() {
        seg.to_string()
    } else {
        format!("{here}.{seg}")
    };
    match at {
        Value::Table(t) => t
            .get_mut(seg)
            .ok_or_else(|| format!("the scenario has no `{there}`")),
        Value::Array(a) => {
            let i = index(seg, a.len(), here)?;
            Ok(&mut a[i])
        }
        other => Err(format!(
            "`{here}` is {}, not a table or an array",
            article(other.type_str())
        )),
    }
}

/// A type name with its article ("an integer", "a string").
pub(crate) fn article(t: &str) -> String {
    if t.starts_with(['a', 'e', 'i', 'o', 'u']) {
        format!("an {t}")
    } else {
        format!("a {t}")
    }
}

/// `seg` as an index into an array of `len` elements at `here`.
fn index(seg: &str, len: usize, here: &str) -> Result<usize, String> {
    let i: usize = seg.parse().map_err(|_| {
        format!("`{here}` is an array: index it with a number (0 to {len} - 1), not `{seg}`")
    })?;
    if i >= len {
        return Err(format!(
            "`{here}` has {len} element(s): index {i} is out of range"
        ));
    }
    Ok(i)
}

/// A field path as the scenario's errors write it (`events[0].u_mps`) in the
/// sweep's dotted form (`events.0.u_mps`).
pub fn dotted(field: &str) -> String {
    field.replace('[', ".").replace(']', "")
}

/// Whether the field `field` (dotted) lies at or under the parameter `param`.
pub fn covers(param: &str, field: &str) -> bool {
    field == param || field.starts_with(&format!("{param}."))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn root() -> Value {
        toml::from_str::<Value>(
            "a = 1\n[b]\nc = 2.0\n[[e]]\nu = 1.0\n[[e]]\nu = 2.0\n[e.inner]\nx = 1\n",
        )
        .unwrap()
    }

    #[test]
    fn sets_tables_arrays_and_new_leaf_keys() {
        let mut r = root();
        set(&mut r, "b.c", Value::Float(3.0)).unwrap();
        set(&mut r, "e.1.u", Value::Float(9.0)).unwrap();
        set(&mut r, "e.1.inner.x", Value::Integer(5)).unwrap();
        set(&mut r, "b.new", Value::Boolean(true)).unwrap();
        set(&mut r, "a", Value::Integer(7)).unwrap();
        assert_eq!(r["b"]["c"].as_float(), Some(3.0));
        assert_eq!(r["e"][1]["u"].as_float(), Some(9.0));
        assert_eq!(r["e"][0]["u"].as_float(), Some(1.0));
        assert_eq!(r["e"][1]["inner"]["x"].as_integer(), Some(5));
        assert_eq!(r["b"]["new"].as_bool(), Some(true));
        assert_eq!(r["a"].as_integer(), Some(7));
    }

    #[test]
    fn bad_paths_say_what_is_wrong() {
        let err = |p: &str| set(&mut root(), p, Value::Integer(0)).unwrap_err();
        assert!(err("x.y").contains("no `x`"), "{}", err("x.y"));
        assert!(
            err("e.2.u").contains("`e` has 2 element(s)"),
            "{}",
            err("e.2.u")
        );
        assert!(
            err("e.u").contains("index it with a number"),
            "{}",
            err("e.u")
        );
        assert!(err("a.b").contains("`a` is an integer"), "{}", err("a.b"));
        assert!(err("b..c").contains("none empty"));
        assert!(err("").contains("none empty"));
    }

    #[test]
    fn field_paths_map_to_parameters() {
        assert_eq!(dotted("events[0].u_mps"), "events.0.u_mps");
        assert!(covers("events.0", "events.0.u_mps"));
        assert!(covers("events.0.u_mps", "events.0.u_mps"));
        assert!(!covers("events.0", "events.01.u_mps"));
    }
}
