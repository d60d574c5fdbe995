//! The edit panel's values and the `--set` overrides they make, so that the command line can repeat any run made in the viewer.

use koparka_model::{CylinderLaw, Model, Strikes};

/// What the viewer lets a person change before a re-run.
#[derive(Clone, Debug, PartialEq)]
pub struct Edits {
    /// Newton's restitution `k` (`contact.restitution`).
    pub restitution: f64,
    /// Which contacts strike (`contact.strikes`): the first only, or every one.
    pub strikes: Strikes,
    /// The cylinders' law, exact or linearized (`machine.cylinder_law`).
    pub law: CylinderLaw,
    /// The integration step, s (`simulation.dt_s`).
    pub dt_s: f64,
    /// Each driven link's rates scaled by this factor (link name, factor).
    pub rate_scale: Vec<(String, f64)>,
}

impl Edits {
    /// The values a run of `model` was made with (rates unscaled).
    pub fn of(model: &Model) -> Self {
        Self {
            restitution: model.contact.restitution,
            strikes: model.contact.strikes,
            law: model.machine.cylinder_law,
            dt_s: model.sim.dt_s,
            rate_scale: model
                .machine
                .links
                .iter()
                .zip(&model.drive)
                .filter(|(_, d)| !d.keyframes.is_empty())
                .map(|(l, _)| (l.name.clone(), 1.0))
                .collect(),
        }
    }

    /// `base`'s overrides (those `model` was loaded with) followed by one `KEY=VALUE` per value
    /// that differs from `model`; a later override of a key replaces an earlier one.
    pub fn overrides(&self, model: &Model, base: &[String]) -> Vec<String> {
        let mut new: Vec<String> = Vec::new();
        if self.restitution != model.contact.restitution {
            new.push(format!("contact.restitution={}", self.restitution));
        }
        if self.strikes != model.contact.strikes {
            new.push(format!("contact.strikes={}", self.strikes.name()));
        }
        if self.law != model.machine.cylinder_law {
            new.push(format!("machine.cylinder_law={}", self.law.name()));
        }
        if self.dt_s != model.sim.dt_s {
            new.push(format!("simulation.dt_s={:e}", self.dt_s));
        }
        for (name, factor) in &self.rate_scale {
            let Some(i) = model.machine.links.iter().position(|l| &l.name == name) else {
                continue;
            };
            if *factor == 1.0 {
                continue;
            }
            let rates: Vec<String> = model.drive[i].keyframes.iter().map(|&(_, r)| format!("{}", r * factor)).collect();
            new.push(format!("drive.{name}.rate_rad_per_s=[{}]", rates.join(", ")));
        }
        let key = koparka_scene::override_key;
        let mut out: Vec<String> = base.iter().filter(|b| !new.iter().any(|n| key(n) == key(b))).cloned().collect();
        out.extend(new);
        out
    }
}

/// The command that repeats a run: `koparka run SCENE --set …`, each argument quoted for a shell where it needs to be.
pub fn command_line(scene: &std::path::Path, overrides: &[String]) -> String {
    let quote = |s: &str| {
        if s.chars().all(|c| c.is_ascii_alphanumeric() || "-_./=:+,".contains(c)) {
            s.to_string()
        } else {
            format!("'{}'", s.replace('\'', r"'\''"))
        }
    };
    let mut parts = vec!["koparka".to_string(), "run".into(), quote(&scene.display().to_string())];
    for o in overrides {
        parts.push("--set".into());
        parts.push(quote(o));
    }
    parts.join(" ")
}
