//! Key paths in a scene: degrees → radians, `--set` overrides, and finding a key's line and column in the file.

use std::fmt;
use std::ops::Range;

use toml::de::{DeTable, DeValue};
use toml::{Table, Value};

/// One step of a key path.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Seg {
    Key(String),
    Index(usize),
}

/// A dotted key path such as `machine.links[1].mass_kg`.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct KeyPath(pub Vec<Seg>);

impl KeyPath {
    pub fn key(&self, k: &str) -> Self {
        let mut p = self.clone();
        p.0.push(Seg::Key(k.to_string()));
        p
    }

    pub fn index(&self, i: usize) -> Self {
        let mut p = self.clone();
        p.0.push(Seg::Index(i));
        p
    }

    pub fn parse(s: &str) -> Result<Self, String> {
        let mut segs = Vec::new();
        for part in s.split('.') {
            let (name, mut rest) = match part.find('[') {
                Some(i) => (&part[..i], &part[i..]),
                None => (part, ""),
            };
            if name.is_empty() && rest.is_empty() {
                return Err(format!("`{s}` has an empty key between dots"));
            }
            if let Ok(i) = name.parse::<usize>() {
                segs.push(Seg::Index(i));
            } else if !name.is_empty() {
                segs.push(Seg::Key(name.to_string()));
            }
            while let Some(stripped) = rest.strip_prefix('[') {
                let Some(end) = stripped.find(']') else {
                    return Err(format!("`{s}` has an unclosed `[`"));
                };
                let i = stripped[..end].parse::<usize>().map_err(|_| format!("`{s}`: `[{}]` is not an index", &stripped[..end]))?;
                segs.push(Seg::Index(i));
                rest = &stripped[end + 1..];
            }
            if !rest.is_empty() {
                return Err(format!("`{s}`: unexpected `{rest}`"));
            }
        }
        Ok(Self(segs))
    }

    /// Whether `other` is this path or lies inside it.
    pub fn covers(&self, other: &KeyPath) -> bool {
        other.0.len() >= self.0.len() && self.0.iter().zip(&other.0).all(|(a, b)| same_key(a, b))
    }
}

/// Keys compare equal across the `_deg` / `_rad` spelling.
fn same_key(a: &Seg, b: &Seg) -> bool {
    match (a, b) {
        (Seg::Key(a), Seg::Key(b)) => a == b || radians_name(a).as_deref() == Some(b) || radians_name(b).as_deref() == Some(a),
        _ => a == b,
    }
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Seg::Key(k) if i == 0 => write!(f, "{k}")?,
                Seg::Key(k) => write!(f, ".{k}")?,
                Seg::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

/// `q_deg` → `q_rad`, `rate_deg_per_s` → `rate_rad_per_s`; `None` for keys not in degrees.
pub fn radians_name(key: &str) -> Option<String> {
    if key.ends_with("_deg") || key.contains("_deg_") { Some(key.replacen("_deg", "_rad", 1)) } else { None }
}

/// Rewrites every `*_deg*` key as its `*_rad*` twin with the value converted; both given is an error.
pub fn degrees_to_radians(table: &mut Table, at: &KeyPath) -> Result<(), (KeyPath, String)> {
    let keys: Vec<String> = table.keys().cloned().collect();
    for key in keys {
        let here = at.key(&key);
        if let Some(rad) = radians_name(&key) {
            if table.contains_key(&rad) {
                return Err((here, format!("give `{key}` or `{rad}`, not both")));
            }
            let Some(mut value) = table.remove(&key) else {
                continue;
            };
            to_radians(&mut value).map_err(|_| (here.clone(), format!("`{key}` is in degrees: give a number or an array of numbers")))?;
            table.insert(rad, value);
        } else if let Some(v) = table.get_mut(&key) {
            recurse(v, &here)?;
        }
    }
    Ok(())
}

fn recurse(v: &mut Value, at: &KeyPath) -> Result<(), (KeyPath, String)> {
    match v {
        Value::Table(t) => degrees_to_radians(t, at),
        Value::Array(items) => {
            for (i, item) in items.iter_mut().enumerate() {
                recurse(item, &at.index(i))?;
            }
            Ok(())
        }
        _ => Ok(()),
    }
}

/// Converts a number, or every number in an array, from degrees to radians.
pub fn to_radians(v: &mut Value) -> Result<(), ()> {
    match v {
        Value::Float(x) => *x = x.to_radians(),
        Value::Integer(i) => *v = Value::Float((*i as f64).to_radians()),
        Value::Array(items) => items.iter_mut().try_for_each(to_radians)?,
        _ => return Err(()),
    }
    Ok(())
}

/// Reads a `--set` value as TOML; anything that is not valid TOML is taken as a bare string.
pub fn parse_override_value(text: &str) -> Value {
    toml::from_str::<Table>(&format!("v = {text}")).ok().and_then(|mut t| t.remove("v")).unwrap_or_else(|| Value::String(text.to_string()))
}

/// Puts `value` at `path`, creating tables on the way.
pub fn set(table: &mut Table, path: &KeyPath, value: Value) -> Result<(), String> {
    if path.0.is_empty() {
        return Err("the key is empty".into());
    }
    // Walk an owned root so tables and arrays are handled alike, then put it back.
    let mut root = Value::Table(std::mem::take(table));
    let result = set_in(&mut root, &path.0, value);
    if let Value::Table(t) = root {
        *table = t;
    }
    result
}

fn set_in(node: &mut Value, segs: &[Seg], value: Value) -> Result<(), String> {
    match (segs, node) {
        ([], _) => Err("the key is empty".into()),
        ([Seg::Key(k)], Value::Table(t)) => {
            t.insert(k.clone(), value);
            Ok(())
        }
        ([Seg::Index(i)], Value::Array(a)) => {
            let n = a.len();
            let slot = a.get_mut(*i).ok_or_else(|| format!("index {i} is past the end (the array has {n})"))?;
            *slot = value;
            Ok(())
        }
        ([seg], _) => Err(format!("cannot set {} here: the key above it is not a {}", show(seg), kind(seg))),
        ([first, rest @ ..], node) => set_in(step(node, first)?, rest, value),
    }
}

fn show(seg: &Seg) -> String {
    match seg {
        Seg::Key(k) => format!("`{k}`"),
        Seg::Index(i) => format!("[{i}]"),
    }
}

fn kind(seg: &Seg) -> &'static str {
    match seg {
        Seg::Key(_) => "table",
        Seg::Index(_) => "array",
    }
}

/// The child of `node` at `seg`, creating a table for a missing key.
fn step<'v>(node: &'v mut Value, seg: &Seg) -> Result<&'v mut Value, String> {
    match (seg, node) {
        (Seg::Key(k), Value::Table(t)) => {
            if !t.contains_key(k) {
                t.insert(k.clone(), Value::Table(Table::new()));
            }
            t.get_mut(k).ok_or_else(|| format!("no key `{k}`"))
        }
        (Seg::Index(i), Value::Array(a)) => {
            let n = a.len();
            a.get_mut(*i).ok_or_else(|| format!("index {i} is past the end (the array has {n})"))
        }
        (seg, _) => Err(format!("{} does not fit here: the key above it is not a {}", show(seg), kind(seg))),
    }
}

/// Takes the value at `path` out of `table`; `false` when there is none there. An array's
/// element is taken out of the array, so the elements after it move up.
pub fn remove(table: &mut Table, path: &KeyPath) -> bool {
    fn remove_in(node: &mut Value, segs: &[Seg]) -> bool {
        match (segs, node) {
            ([Seg::Key(k)], Value::Table(t)) => t.remove(k).is_some(),
            ([Seg::Index(i)], Value::Array(a)) if *i < a.len() => {
                a.remove(*i);
                true
            }
            ([Seg::Key(k), rest @ ..], Value::Table(t)) => t.get_mut(k).is_some_and(|v| remove_in(v, rest)),
            ([Seg::Index(i), rest @ ..], Value::Array(a)) => a.get_mut(*i).is_some_and(|v| remove_in(v, rest)),
            _ => false,
        }
    }
    let mut root = Value::Table(std::mem::take(table));
    let removed = remove_in(&mut root, &path.0);
    if let Value::Table(t) = root {
        *table = t;
    }
    removed
}

/// Byte range of the value at `path` in the original text, or of the deepest part of it that exists.
pub fn locate(text: &str, path: &KeyPath) -> Option<Range<usize>> {
    let doc = DeTable::parse(text).ok()?;
    let mut span = None;
    let mut node: Option<&DeValue> = None;
    let mut table: Option<&DeTable> = Some(doc.get_ref());
    for seg in &path.0 {
        let next = match (seg, node, table) {
            (Seg::Key(k), _, Some(t)) => {
                let found = t.iter().find(|(key, _)| same_key(&Seg::Key(key.get_ref().to_string()), &Seg::Key(k.clone())));
                found.map(|(_, v)| v)
            }
            (Seg::Index(i), Some(DeValue::Array(a)), _) => a.get(*i),
            _ => None,
        };
        let Some(v) = next else { break };
        span = Some(v.span());
        node = Some(v.get_ref());
        table = match v.get_ref() {
            DeValue::Table(t) => Some(t),
            _ => None,
        };
    }
    span
}

/// One-based line and column of a byte offset.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_parse_dots_and_indices() {
        let p = KeyPath::parse("machine.links[1].mass_kg").unwrap();
        assert_eq!(p.to_string(), "machine.links[1].mass_kg");
        assert_eq!(KeyPath::parse("machine.links.1.mass_kg").unwrap(), p);
        assert!(KeyPath::parse("a..b").is_err());
        assert!(KeyPath::parse("a[x]").is_err());
    }

    #[test]
    fn degrees_become_radians_and_both_is_an_error() {
        let mut t: Table = toml::from_str("a_deg = 180\n[b]\nrate_deg_per_s = [90, 45.0]").unwrap();
        degrees_to_radians(&mut t, &KeyPath::default()).unwrap();
        assert!((t["a_rad"].as_float().unwrap() - std::f64::consts::PI).abs() < 1e-15);
        let r = t["b"]["rate_rad_per_s"].as_array().unwrap();
        assert!((r[1].as_float().unwrap() - std::f64::consts::FRAC_PI_4).abs() < 1e-15);
        let mut both: Table = toml::from_str("x_deg = 1\nx_rad = 2").unwrap();
        let (path, msg) = degrees_to_radians(&mut both, &KeyPath::default()).unwrap_err();
        assert_eq!(path.to_string(), "x_deg");
        assert!(msg.contains("not both"));
    }

    #[test]
    fn set_creates_tables_and_rejects_bad_indices() {
        let mut t: Table = toml::from_str("[[l]]\nm = 1\n").unwrap();
        set(&mut t, &KeyPath::parse("l[0].m").unwrap(), parse_override_value("2.5")).unwrap();
        assert_eq!(t["l"][0]["m"].as_float(), Some(2.5));
        set(&mut t, &KeyPath::parse("c.strikes").unwrap(), parse_override_value("all")).unwrap();
        assert_eq!(t["c"]["strikes"].as_str(), Some("all"));
        assert!(set(&mut t, &KeyPath::parse("l[3].m").unwrap(), Value::Integer(1)).is_err());
    }

    #[test]
    fn locate_finds_values_and_degree_twins() {
        let text = "[machine]\n[[machine.links]]\nname = \"a\"\n[[machine.links]]\nname = \"b\"\nangle_deg = 3\n";
        let span = locate(text, &KeyPath::parse("machine.links[1].angle_rad").unwrap()).unwrap();
        assert_eq!(line_col(text, span.start), (6, 13));
        let span = locate(text, &KeyPath::parse("machine.links[1].missing").unwrap()).unwrap();
        assert_eq!(line_col(text, span.start).0, 4);
    }
}
