//! The values a sweep parameter takes: a list, or a range written as
//! `{ start, stop, step }` (stop included) or `{ start, stop, count }`.

use toml::Value;

/// Most values one parameter may take.
pub const MAX_VALUES: usize = 1_000_000;

/// The values of one parameter from its spec entry; `Err` says what is wrong.
pub fn values(v: &Value) -> Result<Vec<Value>, String> {
    match v {
        Value::Array(a) if a.is_empty() => Err("the list of values is empty".into()),
        Value::Array(a) => Ok(a.clone()),
        Value::Table(t) => range(t),
        other => Err(format!(
            "give a list of values or a range {{ start, stop, step }}, not {}",
            crate::toml_path::article(other.type_str())
        )),
    }
}

/// A number of a range table; `Ok(None)` where absent.
fn number(t: &toml::Table, key: &str) -> Result<Option<(f64, bool)>, String> {
    match t.get(key) {
        None => Ok(None),
        Some(Value::Integer(i)) => Ok(Some((*i as f64, true))),
        Some(Value::Float(x)) if x.is_finite() => Ok(Some((*x, false))),
        Some(Value::Float(x)) => Err(format!("range `{key}` must be finite, got {x}")),
        Some(other) => Err(format!(
            "range `{key}` must be a number, got {}",
            crate::toml_path::article(other.type_str())
        )),
    }
}

/// Decimal places of the shortest form of `x` (0 for whole numbers), at most 15.
fn decimals(x: f64) -> usize {
    let s = format!("{x}");
    s.split_once('.').map(|(_, f)| f.len()).unwrap_or(0).min(15)
}

/// The values of a range table.
fn range(t: &toml::Table) -> Result<Vec<Value>, String> {
    if let Some(k) = t
        .keys()
        .find(|k| !["start", "stop", "step", "count"].contains(&k.as_str()))
    {
        return Err(format!(
            "unknown range key `{k}` (a range is {{ start, stop, step }} or {{ start, stop, count }})"
        ));
    }
    let need = |key: &str| {
        number(t, key)?.ok_or_else(|| {
            format!("a range needs `{key}` (a range is {{ start, stop, step }} or {{ start, stop, count }})")
        })
    };
    let (start, start_int) = need("start")?;
    let (stop, stop_int) = need("stop")?;
    let step = number(t, "step")?;
    let count = match t.get("count") {
        None => None,
        Some(Value::Integer(n)) if *n >= 1 && (*n as usize) <= MAX_VALUES => Some(*n as usize),
        Some(other) => {
            return Err(format!(
                "range `count` must be a whole number from 1 to {MAX_VALUES}, got {other}"
            ))
        }
    };
    match (step, count) {
        (Some(_), Some(_)) => Err("a range takes `step` or `count`, not both".into()),
        (None, None) => Err("a range needs `step` or `count`".into()),
        (Some((step, step_int)), None) => {
            if step == 0.0 || (stop - start) * step < 0.0 {
                return Err(format!(
                    "range step {step} does not lead from {start} to {stop}"
                ));
            }
            // Stop is included when the steps reach it within a millionth of a step.
            let n = ((stop - start) / step + 1e-6).floor() + 1.0;
            if n > MAX_VALUES as f64 {
                return Err(format!("the range gives {n:.0} values, over {MAX_VALUES}"));
            }
            let n = n as usize;
            if start_int && stop_int && step_int {
                let (a, s) = (start as i64, step as i64);
                return Ok((0..n as i64).map(|k| Value::Integer(a + k * s)).collect());
            }
            let d = decimals(start).max(decimals(step));
            Ok((0..n)
                .map(|k| Value::Float(round_to(start + k as f64 * step, d)))
                .collect())
        }
        (None, Some(n)) => {
            if n == 1 {
                return Ok(vec![if start_int {
                    Value::Integer(start as i64)
                } else {
                    Value::Float(start)
                }]);
            }
            let span = stop - start;
            if start_int && stop_int && (span as i64) % (n as i64 - 1) == 0 {
                let (a, h) = (start as i64, span as i64 / (n as i64 - 1));
                return Ok((0..n as i64).map(|k| Value::Integer(a + k * h)).collect());
            }
            let h = span / (n - 1) as f64;
            let d = decimals(start).max(decimals(stop)).max(decimals(h));
            Ok((0..n)
                .map(|k| {
                    let x = if k == n - 1 {
                        stop
                    } else {
                        round_to(start + k as f64 * h, d)
                    };
                    Value::Float(x)
                })
                .collect())
        }
    }
}

/// `x` rounded to `d` decimal places (through its decimal form, so 5 + 3 × 0.1
/// is 5.3, not 5.300000000000001).
fn round_to(x: f64, d: usize) -> f64 {
    format!("{x:.d$}").parse().unwrap_or(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Vec<Value>, String> {
        let v: toml::Table = toml::from_str(&format!("v = {s}")).unwrap();
        values(&v["v"])
    }

    fn floats(s: &str) -> Vec<f64> {
        parse(s)
            .unwrap()
            .iter()
            .map(|v| v.as_float().unwrap())
            .collect()
    }

    #[test]
    fn ranges_include_stop_and_print_as_written() {
        let u = floats("{ start = 5.0, stop = 9.0, step = 0.25 }");
        assert_eq!(u.len(), 17);
        assert_eq!((u[0], u[1], u[16]), (5.0, 5.25, 9.0));
        let t = floats("{ start = 0.1, stop = 0.5, step = 0.1 }");
        assert_eq!(t, vec![0.1, 0.2, 0.3, 0.4, 0.5]);
        let down = floats("{ start = 1.0, stop = 0.0, step = -0.5 }");
        assert_eq!(down, vec![1.0, 0.5, 0.0]);
        assert_eq!(
            floats("{ start = 0.0, stop = 1.0, count = 3 }"),
            vec![0.0, 0.5, 1.0]
        );
        assert_eq!(floats("{ start = 0.0, stop = 1.0, count = 11 }")[3], 0.3);
        assert_eq!(
            parse("{ start = 20, stop = 22, count = 3 }").unwrap(),
            vec![20, 21, 22]
                .into_iter()
                .map(Value::Integer)
                .collect::<Vec<_>>()
        );
        assert_eq!(
            floats("{ start = 20, stop = 21, count = 3 }"),
            vec![20.0, 20.5, 21.0]
        );
        let ints = parse("{ start = 10, stop = 40, step = 10 }").unwrap();
        assert_eq!(
            ints,
            vec![10, 20, 30, 40]
                .into_iter()
                .map(Value::Integer)
                .collect::<Vec<_>>()
        );
        assert_eq!(parse("[1, \"a\"]").unwrap().len(), 2);
    }

    #[test]
    fn bad_values_say_why() {
        let e = |s: &str| parse(s).unwrap_err();
        assert!(e("[]").contains("empty"));
        assert!(e("3").contains("list of values"));
        assert!(e("{ start = 1.0, stop = 2.0 }").contains("`step` or `count`"));
        assert!(e("{ start = 1.0, stop = 2.0, step = -1.0 }").contains("does not lead"));
        assert!(e("{ start = 1.0, stop = 2.0, step = 0.0 }").contains("does not lead"));
        assert!(e("{ start = 1.0, stop = 2.0, step = 1.0, count = 2 }").contains("not both"));
        assert!(e("{ start = 1.0, stop = 2.0, stp = 1.0 }").contains("unknown range key `stp`"));
        assert!(e("{ start = \"a\", stop = 2.0, step = 1.0 }").contains("must be a number"));
        assert!(e("{ start = nan, stop = 2.0, step = 1.0 }").contains("finite"));
        assert!(e("{ start = 0.0, stop = 1e300, step = 1.0 }").contains("over"));
        assert!(e("{ start = 0.0, stop = 1.0, count = 0 }").contains("count"));
        assert!(e("{ stop = 1.0, step = 1.0 }").contains("needs `start`"));
    }
}
