//! What a sweep's figures call things: `[labels]` (a parameter's, a metric's
//! or a derived axis's name on a figure) and `[axes]` (derived axes: a value
//! computed from each point's scenario, such as the AV share in %). Neither
//! changes a run or a row, so neither is part of the sweep's fingerprint.
//!
//! ```toml
//! [labels]
//! "vehicles.count" = "Vehicles on the ring"
//! velocity_std_mps = "Velocity std (m/s)"
//!
//! [axes.av_share]
//! expr = "100 * groups.avs.size / vehicles.count"
//! label = "AV share (%)"
//! ```
//!
//! An expression is numbers, dotted paths into the point's scenario (as
//! `stopgo sweep show --run K` prints it) that hold numbers, `+ - * /`,
//! unary minus and parentheses; `groups.NAME.size` (or `groups.K.size`) is
//! the number of vehicles in that `[[groups]]` entry, and `avs.count` the number
//! of vehicles some event puts under a controller (the run's AVs: 0 where every
//! event returns vehicles to `human = true`).

use crate::scenario::Scenario;
use toml::Value;

/// A derived axis of a sweep: a name, an expression over each point's scenario, a label.
#[derive(Debug, Clone, PartialEq)]
pub struct DerivedAxis {
    /// The name `stopgo plot --x` takes.
    pub name: String,
    /// The expression as written.
    pub expr_text: String,
    /// The parsed expression.
    pub expr: Expr,
    /// The axis label on figures, where given.
    pub label: Option<String>,
    /// The axis's value at each point, in point order.
    pub values: Vec<f64>,
}

/// A binary operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Op {
    /// `+`
    Add,
    /// `-`
    Sub,
    /// `*`
    Mul,
    /// `/`
    Div,
}

/// An arithmetic expression over dotted paths.
#[derive(Debug, Clone, PartialEq)]
pub enum Expr {
    /// A number.
    Num(f64),
    /// A dotted path into the scenario.
    Path(String),
    /// Unary minus.
    Neg(Box<Expr>),
    /// A binary operation.
    Bin(Op, Box<Expr>, Box<Expr>),
}

/// A token of an expression, with the character position it starts at (from 1).
#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Num(f64),
    Path(String),
    Op(char),
}

fn tokens(s: &str) -> Result<Vec<(Tok, usize)>, String> {
    let chars: Vec<char> = s.chars().collect();
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        if c.is_whitespace() {
            i += 1;
        } else if "+-*/()".contains(c) {
            out.push((Tok::Op(c), i + 1));
            i += 1;
        } else if c.is_ascii_digit() || c == '.' {
            let start = i;
            while i < chars.len() && (chars[i].is_ascii_digit() || chars[i] == '.') {
                i += 1;
            }
            // An exponent: 1e3, 2.5E-2.
            if i < chars.len() && (chars[i] == 'e' || chars[i] == 'E') {
                let mut j = i + 1;
                if j < chars.len() && (chars[j] == '+' || chars[j] == '-') {
                    j += 1;
                }
                if j < chars.len() && chars[j].is_ascii_digit() {
                    i = j;
                    while i < chars.len() && chars[i].is_ascii_digit() {
                        i += 1;
                    }
                }
            }
            let text: String = chars[start..i].iter().collect();
            let x: f64 = text
                .parse()
                .map_err(|_| format!("`{text}` at character {} is not a number", start + 1))?;
            out.push((Tok::Num(x), start + 1));
        } else if c.is_ascii_alphabetic() || c == '_' {
            let start = i;
            while i < chars.len()
                && (chars[i].is_ascii_alphanumeric() || chars[i] == '_' || chars[i] == '.')
            {
                i += 1;
            }
            let text: String = chars[start..i].iter().collect();
            if text.ends_with('.') || text.contains("..") {
                return Err(format!(
                    "`{text}` at character {} is not a dotted path",
                    start + 1
                ));
            }
            out.push((Tok::Path(text), start + 1));
        } else {
            return Err(format!("unexpected `{c}` at character {}", i + 1));
        }
    }
    Ok(out)
}

/// A recursive-descent parser: sum := product (('+'|'-') product)*, and so on.
struct Parser {
    toks: Vec<(Tok, usize)>,
    at: usize,
    len: usize,
}

/// How deep parentheses and unary minus may nest.
const MAX_DEPTH: usize = 64;

impl Parser {
    fn peek(&self) -> Option<&Tok> {
        self.toks.get(self.at).map(|t| &t.0)
    }

    fn where_(&self) -> String {
        match self.toks.get(self.at) {
            Some((Tok::Num(x), p)) => format!("`{x}` at character {p}"),
            Some((Tok::Path(s), p)) => format!("`{s}` at character {p}"),
            Some((Tok::Op(c), p)) => format!("`{c}` at character {p}"),
            None => format!("the end (character {})", self.len + 1),
        }
    }

    fn sum(&mut self, depth: usize) -> Result<Expr, String> {
        let mut e = self.product(depth)?;
        while let Some(Tok::Op(c @ ('+' | '-'))) = self.peek().cloned() {
            self.at += 1;
            let op = if c == '+' { Op::Add } else { Op::Sub };
            e = Expr::Bin(op, Box::new(e), Box::new(self.product(depth)?));
        }
        Ok(e)
    }

    fn product(&mut self, depth: usize) -> Result<Expr, String> {
        let mut e = self.unary(depth)?;
        while let Some(Tok::Op(c @ ('*' | '/'))) = self.peek().cloned() {
            self.at += 1;
            let op = if c == '*' { Op::Mul } else { Op::Div };
            e = Expr::Bin(op, Box::new(e), Box::new(self.unary(depth)?));
        }
        Ok(e)
    }

    fn unary(&mut self, depth: usize) -> Result<Expr, String> {
        if depth > MAX_DEPTH {
            return Err(format!("nested more than {MAX_DEPTH} deep"));
        }
        match self.peek().cloned() {
            Some(Tok::Op('-')) => {
                self.at += 1;
                Ok(Expr::Neg(Box::new(self.unary(depth + 1)?)))
            }
            Some(Tok::Op('(')) => {
                self.at += 1;
                let e = self.sum(depth + 1)?;
                if self.peek() != Some(&Tok::Op(')')) {
                    return Err(format!("expected `)`, found {}", self.where_()));
                }
                self.at += 1;
                Ok(e)
            }
            Some(Tok::Num(x)) => {
                self.at += 1;
                Ok(Expr::Num(x))
            }
            Some(Tok::Path(p)) => {
                self.at += 1;
                Ok(Expr::Path(p))
            }
            _ => Err(format!(
                "expected a number, a path or `(`, found {}",
                self.where_()
            )),
        }
    }
}

impl Expr {
    /// Parses an expression; `Err` says what is wrong and where.
    pub fn parse(s: &str) -> Result<Expr, String> {
        let toks = tokens(s)?;
        let mut p = Parser {
            toks,
            at: 0,
            len: s.chars().count(),
        };
        let e = p.sum(0)?;
        if p.at < p.toks.len() {
            return Err(format!("unexpected {}", p.where_()));
        }
        Ok(e)
    }

    /// The dotted paths it reads, in order of appearance.
    pub fn paths(&self) -> Vec<&str> {
        match self {
            Expr::Num(_) => vec![],
            Expr::Path(p) => vec![p.as_str()],
            Expr::Neg(e) => e.paths(),
            Expr::Bin(_, a, b) => {
                let mut v = a.paths();
                v.extend(b.paths());
                v
            }
        }
    }

    /// Its value for a scenario (`value` is the scenario as TOML); `Err` names the path or
    /// the operation at fault. A result that is not finite is an error.
    pub fn eval(&self, value: &Value, sc: &Scenario) -> Result<f64, String> {
        let x = match self {
            Expr::Num(x) => *x,
            Expr::Path(p) => lookup(p, value, sc)?,
            Expr::Neg(e) => -e.eval(value, sc)?,
            Expr::Bin(op, a, b) => {
                let (a, b) = (a.eval(value, sc)?, b.eval(value, sc)?);
                match op {
                    Op::Add => a + b,
                    Op::Sub => a - b,
                    Op::Mul => a * b,
                    Op::Div if b == 0.0 => return Err(format!("division of {a} by zero")),
                    Op::Div => a / b,
                }
            }
        };
        if x.is_finite() {
            Ok(x)
        } else {
            Err(format!("the value is not finite ({x})"))
        }
    }
}

/// The number at a dotted path (`groups.NAME.size`: the group's size).
fn lookup(path: &str, value: &Value, sc: &Scenario) -> Result<f64, String> {
    let keys: Vec<&str> = path.split('.').collect();
    if keys == ["avs", "count"] {
        return Ok(sc.av_ids().len() as f64);
    }
    if let ["groups", g, "size"] = keys.as_slice() {
        let name = match g.parse::<usize>() {
            Ok(k) => sc.groups.get(k).map(|x| x.name.clone()).ok_or_else(|| {
                format!(
                    "`{path}`: the scenario has {} group(s), no group {k}",
                    sc.groups.len()
                )
            })?,
            Err(_) if sc.groups.iter().any(|x| x.name == *g) => g.to_string(),
            Err(_) => {
                let names: Vec<String> =
                    sc.groups.iter().map(|x| format!("`{}`", x.name)).collect();
                return Err(format!(
                    "`{path}`: no group named `{g}` (groups: {})",
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ));
            }
        };
        return Ok(sc.group_members(&name).len() as f64);
    }
    let mut v = value;
    for (k, key) in keys.iter().enumerate() {
        let next = match v {
            Value::Table(t) => t.get(*key),
            Value::Array(a) => key.parse::<usize>().ok().and_then(|i| a.get(i)),
            _ => None,
        };
        v = next
            .ok_or_else(|| format!("`{path}`: the scenario has no `{}`", keys[..=k].join(".")))?;
    }
    match v {
        Value::Integer(i) => Ok(*i as f64),
        Value::Float(x) => Ok(*x),
        other => Err(format!(
            "`{path}` is {}, not a number",
            crate::toml_path::article(other.type_str())
        )),
    }
}

/// The `[labels]` of a spec: `"key" = "label"`, each label a non-empty string.
pub fn labels(v: Option<&Value>) -> Result<Vec<(String, String)>, String> {
    let t = match v {
        None => return Ok(vec![]),
        Some(Value::Table(t)) => t,
        Some(other) => {
            return Err(format!(
                "`labels` must be a table of \"parameter or metric\" = \"label\", got {}",
                crate::toml_path::article(other.type_str())
            ))
        }
    };
    t.iter()
        .map(|(k, v)| match v {
            Value::String(s) if !s.trim().is_empty() => Ok((k.clone(), s.clone())),
            other => Err(format!(
                "labels: `{k}` must be a non-empty string, got {}",
                crate::toml_path::article(other.type_str())
            )),
        })
        .collect()
}

/// The `[axes]` of a spec, parsed (their values not yet computed).
pub fn axes(v: Option<&Value>) -> Result<Vec<DerivedAxis>, String> {
    let t = match v {
        None => return Ok(vec![]),
        Some(Value::Table(t)) => t,
        Some(other) => {
            return Err(format!(
                "`axes` must be a table of NAME = {{ expr = \"...\", label = \"...\" }}, got {}",
                crate::toml_path::article(other.type_str())
            ))
        }
    };
    let mut out = Vec::new();
    for (name, v) in t {
        let Value::Table(a) = v else {
            return Err(format!(
                "axes: `{name}` must be a table {{ expr = \"...\", label = \"...\" }}, got {}",
                crate::toml_path::article(v.type_str())
            ));
        };
        if let Some(k) = a.keys().find(|k| *k != "expr" && *k != "label") {
            return Err(format!(
                "axes: `{name}`: unknown key `{k}` (an axis has `expr` and `label`)"
            ));
        }
        let expr_text = match a.get("expr") {
            Some(Value::String(s)) => s.clone(),
            Some(other) => {
                return Err(format!(
                    "axes: `{name}`.expr must be a string, got {}",
                    crate::toml_path::article(other.type_str())
                ))
            }
            None => return Err(format!("axes: `{name}` needs `expr`")),
        };
        let label = match a.get("label") {
            None => None,
            Some(Value::String(s)) if !s.trim().is_empty() => Some(s.clone()),
            Some(other) => {
                return Err(format!(
                    "axes: `{name}`.label must be a non-empty string, got {}",
                    crate::toml_path::article(other.type_str())
                ))
            }
        };
        let expr = Expr::parse(&expr_text)
            .map_err(|m| format!("axes: `{name}`.expr `{expr_text}`: {m}"))?;
        out.push(DerivedAxis {
            name: name.clone(),
            expr_text,
            expr,
            label,
            values: vec![],
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sc() -> (Scenario, Value) {
        let mut sc = Scenario::built_in("ring-human-22").unwrap();
        sc.groups
            .push(toml::from_str("name = \"avs\"\nevery = 11").unwrap());
        let v = Value::try_from(&sc).unwrap();
        (sc, v)
    }

    fn eval(s: &str) -> Result<f64, String> {
        let (sc, v) = sc();
        Expr::parse(s)?.eval(&v, &sc)
    }

    #[test]
    fn expressions_follow_precedence_and_read_the_scenario() {
        assert_eq!(eval("1 + 2 * 3").unwrap(), 7.0);
        assert_eq!(eval("(1 + 2) * 3").unwrap(), 9.0);
        assert_eq!(eval("-2 - -3").unwrap(), 1.0);
        assert_eq!(eval("8 / 4 / 2").unwrap(), 1.0);
        assert_eq!(eval("1e2 + 2.5E-1").unwrap(), 100.25);
        assert_eq!(eval("vehicles.count").unwrap(), 22.0);
        assert_eq!(eval("groups.avs.size").unwrap(), 2.0);
        assert_eq!(eval("groups.0.size").unwrap(), 2.0);
        assert_eq!(eval("groups.0.every").unwrap(), 11.0);
        assert_eq!(eval("avs.count").unwrap(), 0.0, "no event, no AV");
        let share = eval("100 * groups.avs.size / vehicles.count").unwrap();
        assert!((share - 100.0 * 2.0 / 22.0).abs() < 1e-12);
        assert_eq!(Expr::parse("a.b * (c - 1)").unwrap().paths(), ["a.b", "c"]);
    }

    #[test]
    fn avs_count_counts_the_vehicles_events_put_under_a_controller() {
        let (mut sc, _) = sc();
        let ev = |extra: &str| -> crate::scenario::EventSpec {
            toml::from_str(&format!("t_s = 10.0\ngroup = \"avs\"\n{extra}")).unwrap()
        };
        sc.events.push(ev(
            "u_mps = 6.5\ncontroller = { kind = \"follower-stopper\" }",
        ));
        sc.events.push(ev("human = true"));
        let v = Value::try_from(&sc).unwrap();
        let n = Expr::parse("100 * avs.count / vehicles.count").unwrap();
        assert!((n.eval(&v, &sc).unwrap() - 100.0 * 2.0 / 22.0).abs() < 1e-12);
        sc.events.remove(0);
        let v = Value::try_from(&sc).unwrap();
        assert_eq!(n.eval(&v, &sc).unwrap(), 0.0, "a human event makes no AV");
    }

    #[test]
    fn bad_expressions_say_what_and_where() {
        for (s, want) in [
            ("1 +", "expected a number, a path or `(`, found the end"),
            ("(1 + 2", "expected `)`"),
            ("1 2", "unexpected `2` at character 3"),
            ("1 $ 2", "unexpected `$` at character 3"),
            ("1..2", "`1..2` at character 1 is not a number"),
            ("vehicles.", "not a dotted path"),
            ("vehicles.bogus", "the scenario has no `vehicles.bogus`"),
            ("vehicles", "`vehicles` is a table, not a number"),
            ("groups.cars.size", "no group named `cars` (groups: `avs`)"),
            ("groups.3.size", "no group 3"),
            ("1 / (vehicles.count - 22)", "division of 1 by zero"),
            ("1e308 * 10", "not finite"),
        ] {
            let e = eval(s).unwrap_err();
            assert!(e.contains(want), "{s}: {e}");
        }
        let deep = format!("{}1{}", "(".repeat(100), ")".repeat(100));
        assert!(eval(&deep).unwrap_err().contains("nested"));
    }

    #[test]
    fn labels_and_axes_tables_are_checked() {
        let t = |s: &str| -> Value { toml::from_str::<toml::Table>(s).unwrap().into() };
        let l = labels(Some(&t("a = \"A\"\n\"b.c\" = \"B\"")["a"].clone()));
        assert!(l.unwrap_err().contains("must be a table"));
        let v = t("[labels]\n\"b.c\" = \"B (m)\"\n");
        assert_eq!(
            labels(v.get("labels")).unwrap(),
            [("b.c".to_string(), "B (m)".to_string())]
        );
        let v = t("[labels]\nx = 3\n");
        assert!(labels(v.get("labels"))
            .unwrap_err()
            .contains("`x` must be a non-empty string"));
        let v = t("[axes.share]\nexpr = \"1 + \"\n");
        let e = axes(v.get("axes")).unwrap_err();
        assert!(e.starts_with("axes: `share`.expr `1 + `: expected"), "{e}");
        let v = t("[axes.share]\nexpr = \"1\"\nunit = \"%\"\n");
        assert!(axes(v.get("axes"))
            .unwrap_err()
            .contains("unknown key `unit`"));
        let v = t("[axes.share]\nlabel = \"S\"\n");
        assert!(axes(v.get("axes")).unwrap_err().contains("needs `expr`"));
        let v = t("[axes.share]\nexpr = \"2 * x\"\nlabel = \"S\"\n");
        let a = axes(v.get("axes")).unwrap();
        assert_eq!(
            (a[0].name.as_str(), a[0].label.as_deref()),
            ("share", Some("S"))
        );
    }
}
