//! Expectations (`[[expect]]` in a scene or a sweep): a bound on one quantity of a run's summary, checked after the run, so that CI fails when a design change overloads a cylinder.

use std::fmt;

use serde::Deserialize;
use serde_json::Value;

use super::Summary;
use koparka_model::{BASE_COORDINATES, SUPPORT_NAMES};

/// One `[[expect]]` entry: `quantity` a path into the summary JSON, and one bound.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    pub quantity: String,
    pub below: Option<f64>,
    pub above: Option<f64>,
    pub between: Option<[f64; 2]>,
}

/// A summary quantity is one of these paths: `<link>` is a link's name or index, `<i>` an index
/// from 0. Kept beside [`Summary`]'s fields: a test walks a real summary and checks the two agree.
const TOP: [&str; 3] = ["duration_s", "dt_s", "steps"];
const PER_LINK: [&str; 3] = ["phidot_min_rad_per_s", "phidot_max_rad_per_s", "cylinder_force_max_n"];
const IMPACT: [&str; 11] = [
    "t_s",
    "obstacle_index",
    "gap_m",
    "vn_before_m_per_s",
    "vn_after_m_per_s",
    "restitution",
    "effective_mass_kg",
    "impulse_n_s",
    "energy_lost_j",
    "kinetic_before_j",
    "kinetic_after_j",
];
const IMPACT_VECTOR: [&str; 2] = ["point_m", "normal"];
const IMPACT_PER_LINK: [&str; 3] = ["qd_before_rad_per_s", "qd_after_rad_per_s", "phidot_jump_rad_per_s"];
const IMPACT_PER_COORDINATE: [&str; 1] = ["coordinate_rate_jump"];
const RELEASE: [&str; 1] = ["t_s"];
const COORDINATE: [&str; 5] = ["start", "min", "max", "rate_min", "rate_max"];
const SUPPORT: [&str; 2] = ["force_max_n", "time_lifted_s"];
const SUPPORT_EVENT: [&str; 1] = ["t_s"];
const STABILITY: [&str; 3] = ["min_margin_m", "min_at_s", "tipped_at_s"];
const LINES: [&str; 4] = ["front", "rear", "left", "right"];
/// A cylinder's, by its link (the list leaves out links without one, so an index counts cylinders).
const CYLINDER: [&str; 10] = [
    "force_max_abs_n",
    "p_cap_max_pa",
    "p_rod_max_pa",
    "p_min_pa",
    "stiffness_start_n_per_m",
    "stroke_start_m",
    "stroke_min_m",
    "stroke_max_m",
    "relief_open_s",
    "relief_loss_j",
];
const STROKE_END: [&str; 1] = ["t_s"];
const ENERGY: [&str; 20] = [
    "initial_j",
    "final_j",
    "max_ledger_error_j",
    "max_ledger_error_relative",
    "kinetic_final_j",
    "spring_final_j",
    "gravity_final_j",
    "damper_loss_j",
    "impact_loss_j",
    "drive_work_j",
    "contact_work_j",
    "support_spring_final_j",
    "support_loss_j",
    "oil_final_j",
    "flow_work_j",
    "compressibility_work_j",
    "relief_loss_j",
    "leakage_loss_j",
    "makeup_loss_j",
    "friction_loss_j",
];

/// Every quantity an expectation may name, as a message lists them.
pub fn valid_quantities() -> String {
    let mut v: Vec<String> = TOP.iter().map(|s| s.to_string()).collect();
    v.extend(PER_LINK.iter().map(|s| format!("{s}.<link>")));
    v.extend(IMPACT.iter().map(|s| format!("impacts[<i>].{s}")));
    v.extend(IMPACT_VECTOR.iter().map(|s| format!("impacts[<i>].{s}[0|1|2]")));
    v.extend(IMPACT_PER_LINK.iter().map(|s| format!("impacts[<i>].{s}.<link>")));
    v.extend(IMPACT_PER_COORDINATE.iter().map(|s| format!("impacts[<i>].{s}.<coordinate>")));
    v.extend(RELEASE.iter().map(|s| format!("releases[<i>].{s}")));
    v.extend(COORDINATE.iter().map(|s| format!("coordinates.<coordinate>.{s}")));
    v.extend(SUPPORT.iter().map(|s| format!("supports.<support>.{s}")));
    v.extend(SUPPORT_EVENT.iter().map(|s| format!("support_events[<i>].{s}")));
    v.extend(CYLINDER.iter().map(|s| format!("cylinders.<link>.{s}")));
    v.extend(STROKE_END.iter().map(|s| format!("stroke_end.{s}")));
    v.extend(ENERGY.iter().map(|s| format!("energy.{s}")));
    v.extend(STABILITY.iter().map(|s| format!("stability.{s}")));
    v.push(format!("stability.start_margin_m.<{}>", LINES.join("|")));
    format!(
        "{} (<link> a link's name or index; <coordinate> {} or a link's name, or an index; <support> {} or an index; <i> an index from 0)",
        v.join(", "),
        BASE_COORDINATES.join(", "),
        SUPPORT_NAMES.join(", ")
    )
}

/// One step of a quantity's path.
#[derive(Clone, Debug, PartialEq)]
enum Step {
    Key(String),
    Index(usize),
    /// The element of an array of objects whose `name` this is (`coordinates.pitch`).
    Named(String),
}

/// `impacts[0].phidot_jump_rad_per_s.bucket` → its steps; `None` if it is not a path.
fn steps(quantity: &str) -> Option<Vec<Step>> {
    let mut out = Vec::new();
    for part in quantity.split('.') {
        let (name, mut rest) = part.find('[').map_or((part, ""), |i| (&part[..i], &part[i..]));
        if name.is_empty() && rest.is_empty() {
            return None;
        }
        if !name.is_empty() {
            out.push(match name.parse::<usize>() {
                Ok(i) => Step::Index(i),
                Err(_) => Step::Key(name.to_string()),
            });
        }
        while let Some(r) = rest.strip_prefix('[') {
            let end = r.find(']')?;
            out.push(Step::Index(r[..end].trim().parse().ok()?));
            rest = &r[end + 1..];
        }
        if !rest.is_empty() {
            return None;
        }
    }
    Some(out)
}

/// The quantity's path in the summary JSON, a link named by its name turned into its index.
fn resolve(quantity: &str, links: &[String]) -> Result<Vec<Step>, String> {
    let bad = || format!("`{quantity}` is not a summary quantity; the valid ones are {}", valid_quantities());
    let s = steps(quantity).ok_or_else(bad)?;
    let link = |step: &Step| -> Result<Step, String> {
        match step {
            Step::Index(i) if *i < links.len() => Ok(Step::Index(*i)),
            Step::Key(name) | Step::Named(name) => match links.iter().position(|l| l == name) {
                Some(i) => Ok(Step::Index(i)),
                None => {
                    Err(format!("`{quantity}`: `{name}` is not a link of this machine; give one of {}, or its index", links.join(", ")))
                }
            },
            Step::Index(i) => Err(format!("`{quantity}`: link index {i} is past the machine's {} links", links.len())),
        }
    };
    // An element of an array of named objects, by index or by one of `names`.
    let named = |step: &Step, names: &[String], what: &str| -> Result<Step, String> {
        match step {
            Step::Index(i) => Ok(Step::Index(*i)),
            Step::Key(n) if names.contains(n) => Ok(Step::Named(n.clone())),
            Step::Key(n) => Err(format!("`{quantity}`: `{n}` is not a {what}; give one of {}, or an index", names.join(", "))),
            Step::Named(n) => Ok(Step::Named(n.clone())),
        }
    };
    let coordinates: Vec<String> = BASE_COORDINATES.iter().map(|s| s.to_string()).chain(links.iter().cloned()).collect();
    let supports: Vec<String> = SUPPORT_NAMES.iter().map(|s| s.to_string()).collect();
    let key = |s: &Step, list: &[&str]| matches!(s, Step::Key(k) if list.contains(&k.as_str()));
    let index = |s: &Step| matches!(s, Step::Index(_));
    let three = |s: &Step| matches!(s, Step::Index(i) if *i < 3);
    match s.as_slice() {
        [a] if key(a, &TOP) => Ok(s),
        [a, l] if key(a, &PER_LINK) => Ok(vec![a.clone(), link(l)?]),
        [Step::Key(k), i, f] if k == "impacts" && index(i) && key(f, &IMPACT) => Ok(s),
        [Step::Key(k), i, f, c] if k == "impacts" && index(i) && key(f, &IMPACT_VECTOR) && three(c) => Ok(s),
        [Step::Key(k), i, f, l] if k == "impacts" && index(i) && key(f, &IMPACT_PER_LINK) => {
            Ok(vec![s[0].clone(), i.clone(), f.clone(), link(l)?])
        }
        [Step::Key(k), i, f, c] if k == "impacts" && index(i) && key(f, &IMPACT_PER_COORDINATE) => {
            Ok(vec![s[0].clone(), i.clone(), f.clone(), named(c, &coordinates, "coordinate")?])
        }
        [Step::Key(k), i, f] if k == "releases" && index(i) && key(f, &RELEASE) => Ok(s),
        [Step::Key(k), c, f] if k == "coordinates" && key(f, &COORDINATE) => {
            Ok(vec![s[0].clone(), named(c, &coordinates, "coordinate")?, f.clone()])
        }
        [Step::Key(k), c, f] if k == "supports" && key(f, &SUPPORT) => Ok(vec![s[0].clone(), named(c, &supports, "support")?, f.clone()]),
        [Step::Key(k), i, f] if k == "support_events" && index(i) && key(f, &SUPPORT_EVENT) => Ok(s),
        [Step::Key(k), c, f] if k == "cylinders" && key(f, &CYLINDER) => {
            let c = match c {
                Step::Index(i) => Step::Index(*i),
                other => match link(other)? {
                    Step::Index(i) => Step::Named(links[i].clone()),
                    named => named,
                },
            };
            Ok(vec![s[0].clone(), c, f.clone()])
        }
        [Step::Key(k), f] if k == "stroke_end" && key(f, &STROKE_END) => Ok(s),
        [Step::Key(k), f] if k == "energy" && key(f, &ENERGY) => Ok(s),
        [Step::Key(k), f] if k == "stability" && key(f, &STABILITY) => Ok(s),
        [Step::Key(k), Step::Key(f), l] if k == "stability" && f == "start_margin_m" && key(l, &LINES) => Ok(s),
        _ => Err(bad()),
    }
}

impl Expect {
    /// Whether the entry makes sense for a machine with these links: `Err((field, message))`.
    pub fn check(&self, links: &[String]) -> Result<(), (&'static str, String)> {
        resolve(&self.quantity, links).map_err(|m| ("quantity", m))?;
        let fix = "give one of `below = X`, `above = X` or `between = [LOW, HIGH]`";
        match (self.below, self.above, self.between) {
            (Some(x), None, None) | (None, Some(x), None) if x.is_finite() => Ok(()),
            (None, None, Some([a, b])) if a.is_finite() && b.is_finite() && a <= b => Ok(()),
            (None, None, Some(_)) => Err(("between", "`between = [LOW, HIGH]` needs two finite numbers, LOW ≤ HIGH".into())),
            (None, None, None) => Err(("quantity", format!("`{}` has no bound: {fix}", self.quantity))),
            (Some(_), None, None) | (None, Some(_), None) => {
                Err(("quantity", format!("`{}`: the bound must be a finite number", self.quantity)))
            }
            _ => Err(("quantity", format!("`{}` has more than one bound: {fix} (both ends: `between`)", self.quantity))),
        }
    }

    /// The bound as a message says it.
    pub fn bound(&self) -> String {
        match (self.below, self.above, self.between) {
            (Some(x), _, _) => format!("below {x:e}"),
            (_, Some(x), _) => format!("above {x:e}"),
            (_, _, Some([a, b])) => format!("between {a:e} and {b:e}"),
            _ => "(no bound)".into(),
        }
    }

    /// `None` when the summary meets the expectation, else why not.
    pub fn broken_by(&self, summary: &Summary) -> Option<Broken> {
        let value = match value_of(&self.quantity, summary) {
            Ok(v) => v,
            Err(why) => return Some(Broken { quantity: self.quantity.clone(), value: None, bound: self.bound(), why }),
        };
        let holds = match (self.below, self.above, self.between) {
            (Some(x), _, _) => value < x,
            (_, Some(x), _) => value > x,
            (_, _, Some([a, b])) => a <= value && value <= b,
            _ => false,
        };
        (!holds).then(|| Broken {
            quantity: self.quantity.clone(),
            value: Some(format!("{value:?}")),
            bound: self.bound(),
            why: String::new(),
        })
    }
}

/// The number at `quantity` in the summary, or why there is none (no impact, say).
pub fn value_of(quantity: &str, summary: &Summary) -> Result<f64, String> {
    let path = resolve(quantity, &summary.links)?;
    let json = serde_json::to_value(summary).map_err(|e| e.to_string())?;
    let mut node = &json;
    for (depth, step) in path.iter().enumerate() {
        let next = match (step, node) {
            (Step::Key(k), Value::Object(m)) => m.get(k),
            (Step::Index(i), Value::Array(a)) => a.get(*i),
            // Named objects by their name; an array of numbers per coordinate by the coordinate's place.
            (Step::Named(n), Value::Array(a)) if a.first().is_some_and(Value::is_object) => {
                a.iter().find(|o| o.get("name").or_else(|| o.get("link")).and_then(Value::as_str) == Some(n))
            }
            (Step::Named(n), Value::Array(a)) => summary.coordinates.iter().position(|c| &c.name == n).and_then(|i| a.get(i)),
            _ => None,
        };
        node = next.ok_or_else(|| match (&path[..], depth) {
            ([Step::Key(k), Step::Index(i), ..], 1) => format!("the run has no {k}[{i}] ({} {k})", node.as_array().map_or(0, Vec::len)),
            ([Step::Key(k), Step::Named(n), ..], 1) => format!("the run's {k} have no `{n}`"),
            _ => format!("the run's summary has no `{quantity}`"),
        })?;
    }
    node.as_f64().ok_or_else(|| format!("`{quantity}` is not a number in the run's summary"))
}

/// Expectations were broken: the error that makes `koparka run` and `koparka sweep` exit with status 3.
#[derive(Debug, thiserror::Error)]
#[error("{count} expectation{} broken in {what}", if *count == 1 { "" } else { "s" })]
pub struct BrokenExpectations {
    pub count: usize,
    /// Where: the scene, or how many runs of which sweep.
    pub what: String,
}

/// An expectation a run did not meet.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Broken {
    pub quantity: String,
    /// The run's value, as text that reads back to the same double (a sweep's journal and shard
    /// files carry it, and must say it as the run did); `None` when it has none.
    pub value: Option<String>,
    pub bound: String,
    /// Why there is no value.
    pub why: String,
}

impl fmt::Display for Broken {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.value {
            Some(v) => write!(f, "{} = {v}, expected {}", self.quantity, self.bound),
            None => write!(f, "{}: {}, expected {}", self.quantity, self.why, self.bound),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn links() -> Vec<String> {
        ["boom", "arm", "bucket"].map(String::from).to_vec()
    }

    #[test]
    fn paths_resolve_links_by_name_or_index() {
        assert_eq!(resolve("cylinder_force_max_n.bucket", &links()).unwrap(), resolve("cylinder_force_max_n[2]", &links()).unwrap());
        assert!(resolve("impacts[0].impulse_n_s", &links()).is_ok());
        assert!(resolve("impacts[3].phidot_jump_rad_per_s.arm", &links()).is_ok());
        assert!(resolve("impacts[0].point_m[2]", &links()).is_ok());
        assert!(resolve("energy.max_ledger_error_relative", &links()).is_ok());
        let e = resolve("cylinder_force_max_n.stick", &links()).unwrap_err();
        assert!(e.contains("`stick` is not a link") && e.contains("boom, arm, bucket"), "{e}");
        let e = resolve("peak_force", &links()).unwrap_err();
        assert!(e.contains("valid ones are") && e.contains("cylinder_force_max_n.<link>"), "{e}");
        assert!(resolve("impacts[x].t_s", &links()).is_err());
        assert!(resolve("impacts[0].point_m[3]", &links()).is_err());
        assert!(resolve("coordinates.pitch.max", &links()).is_ok());
        assert!(resolve("coordinates.bucket.rate_max", &links()).is_ok());
        assert!(resolve("supports.front_left.force_max_n", &links()).is_ok());
        assert!(resolve("supports[3].time_lifted_s", &links()).is_ok());
        assert!(resolve("supports.middle.force_max_n", &links()).unwrap_err().contains("front_left"));
    }

    #[test]
    fn bounds_are_one_of_three_kinds() {
        let e = |below, above, between| Expect { quantity: "steps".into(), below, above, between };
        assert!(e(Some(1.0), None, None).check(&links()).is_ok());
        assert!(e(None, None, Some([1.0, 2.0])).check(&links()).is_ok());
        assert!(e(None, None, Some([2.0, 1.0])).check(&links()).is_err());
        assert!(e(Some(1.0), Some(0.0), None).check(&links()).unwrap_err().1.contains("more than one bound"));
        assert!(e(None, None, None).check(&links()).unwrap_err().1.contains("no bound"));
        assert!(e(Some(f64::NAN), None, None).check(&links()).is_err());
    }
}
