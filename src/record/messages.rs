//! koparka's own protobuf messages, `/state` and `/events`, and the schema (a FileDescriptorSet) embedded for them in every recording.
//!
//! Field by field, with units (repeated fields hold one value per link, in link order):
//!
//! `koparka.State`, one per recorded sample:
//! 1 `t_s` simulation time · 2 `step` step index · 3 `phase` 0 step, 1 just before an impact,
//! 2 just after it · 4 `q_rad` joint angles · 5 `qd_rad_per_s` joint rates · 6 `a_rad` working
//! angles · 7 `ad_rad_per_s` working rates · 8 `phi_rad` deflections q − a · 9 `phidot_rad_per_s`
//! deflection rates · 10 `cylinder_length_m` L(q) · 11 `cylinder_extension_m` δ · 12
//! `cylinder_extension_rate_m_per_s` δ̇ · 13 `cylinder_force_n` axial force, + resists extension ·
//! 14 `edge_m` K (x, y) · 15 `kinetic_j` · 16 `gravity_j` · 17 `spring_j` · 18 `damper_loss_j` ·
//! 19 `impact_loss_j` · 20 `drive_work_j` · 21 `contact_work_j` · 22 `ledger_error_j` total minus
//! its initial value · 23 `contact_force_n` normal force of holding contacts · 24 `holds` number
//! of holding contacts · 25 `contact_point_m` and 26 `contact_normal` of the first hold (empty
//! when none).
//!
//! `koparka.Event`, one per impact or release:
//! 1 `t_s` · 2 `kind` 1 impact, 2 release · 3 `obstacle` name · 4 `obstacle_index` · 5 `point_m`
//! · 6 `normal` (obstacle → edge) · 7 `gap_m` at the located instant · 8 `vn_before_m_per_s` · 9
//! `vn_after_m_per_s` · 10 `restitution` used · 11 `effective_mass_kg` · 12 `impulse_n_s` · 13
//! `energy_lost_j` · 14 `kinetic_before_j` · 15 `kinetic_after_j` · 16 `qd_before_rad_per_s` · 17
//! `qd_after_rad_per_s` · 18 `phidot_jump_rad_per_s` · 19 `holds` the contact holds from here.

use prost::Message;

use crate::sim::cylinder::CylinderState;
use crate::sim::{ImpactEvent, Sample};
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

#[derive(Clone, PartialEq, Message)]
pub struct StateMsg {
    #[prost(double, tag = "1")]
    pub t_s: f64,
    #[prost(uint64, tag = "2")]
    pub step: u64,
    #[prost(uint32, tag = "3")]
    pub phase: u32,
    #[prost(double, repeated, tag = "4")]
    pub q_rad: Vec<f64>,
    #[prost(double, repeated, tag = "5")]
    pub qd_rad_per_s: Vec<f64>,
    #[prost(double, repeated, tag = "6")]
    pub a_rad: Vec<f64>,
    #[prost(double, repeated, tag = "7")]
    pub ad_rad_per_s: Vec<f64>,
    #[prost(double, repeated, tag = "8")]
    pub phi_rad: Vec<f64>,
    #[prost(double, repeated, tag = "9")]
    pub phidot_rad_per_s: Vec<f64>,
    #[prost(double, repeated, tag = "10")]
    pub cylinder_length_m: Vec<f64>,
    #[prost(double, repeated, tag = "11")]
    pub cylinder_extension_m: Vec<f64>,
    #[prost(double, repeated, tag = "12")]
    pub cylinder_extension_rate_m_per_s: Vec<f64>,
    #[prost(double, repeated, tag = "13")]
    pub cylinder_force_n: Vec<f64>,
    #[prost(double, repeated, tag = "14")]
    pub edge_m: Vec<f64>,
    #[prost(double, tag = "15")]
    pub kinetic_j: f64,
    #[prost(double, tag = "16")]
    pub gravity_j: f64,
    #[prost(double, tag = "17")]
    pub spring_j: f64,
    #[prost(double, tag = "18")]
    pub damper_loss_j: f64,
    #[prost(double, tag = "19")]
    pub impact_loss_j: f64,
    #[prost(double, tag = "20")]
    pub drive_work_j: f64,
    #[prost(double, tag = "21")]
    pub contact_work_j: f64,
    #[prost(double, tag = "22")]
    pub ledger_error_j: f64,
    #[prost(double, tag = "23")]
    pub contact_force_n: f64,
    #[prost(uint32, tag = "24")]
    pub holds: u32,
    #[prost(double, repeated, tag = "25")]
    pub contact_point_m: Vec<f64>,
    #[prost(double, repeated, tag = "26")]
    pub contact_normal: Vec<f64>,
}

impl StateMsg {
    /// A sample as recorded; `dt_s` numbers the step, `initial_total_j` is the ledger's start.
    pub fn from_sample(s: &Sample, phase: u32, dt_s: f64, initial_total_j: f64) -> Self {
        let n = s.n;
        let cyl = |f: fn(&CylinderState) -> f64| s.cylinders[..n].iter().map(f).collect::<Vec<f64>>();
        let holding = s.holds > 0;
        Self {
            t_s: s.t_s,
            step: (s.t_s / dt_s).round() as u64,
            phase,
            q_rad: s.q[..n].to_vec(),
            qd_rad_per_s: s.qd[..n].to_vec(),
            a_rad: s.a[..n].to_vec(),
            ad_rad_per_s: s.ad[..n].to_vec(),
            phi_rad: (0..n).map(|i| s.phi(i)).collect(),
            phidot_rad_per_s: (0..n).map(|i| s.phidot(i)).collect(),
            cylinder_length_m: cyl(|c| c.length_m),
            cylinder_extension_m: cyl(|c| c.delta_m),
            cylinder_extension_rate_m_per_s: cyl(|c| c.delta_rate_m_per_s),
            cylinder_force_n: cyl(|c| c.force_n),
            edge_m: s.edge_m.to_vec(),
            kinetic_j: s.ledger.kinetic_j,
            gravity_j: s.ledger.gravity_j,
            spring_j: s.ledger.spring_j,
            damper_loss_j: s.ledger.damper_loss_j,
            impact_loss_j: s.ledger.impact_loss_j,
            drive_work_j: s.ledger.drive_work_j,
            contact_work_j: s.ledger.contact_work_j,
            ledger_error_j: s.ledger.total_j() - initial_total_j,
            contact_force_n: s.contact_force_n,
            holds: s.holds as u32,
            contact_point_m: if holding { s.contact_point_m.to_vec() } else { Vec::new() },
            contact_normal: if holding { s.contact_normal.to_vec() } else { Vec::new() },
        }
    }
}

pub const PHASE_STEP: u32 = 0;
pub const PHASE_PRE_IMPACT: u32 = 1;
pub const PHASE_POST_IMPACT: u32 = 2;

#[derive(Clone, PartialEq, Message)]
pub struct EventMsg {
    #[prost(double, tag = "1")]
    pub t_s: f64,
    #[prost(uint32, tag = "2")]
    pub kind: u32,
    #[prost(string, tag = "3")]
    pub obstacle: String,
    #[prost(uint32, tag = "4")]
    pub obstacle_index: u32,
    #[prost(double, repeated, tag = "5")]
    pub point_m: Vec<f64>,
    #[prost(double, repeated, tag = "6")]
    pub normal: Vec<f64>,
    #[prost(double, tag = "7")]
    pub gap_m: f64,
    #[prost(double, tag = "8")]
    pub vn_before_m_per_s: f64,
    #[prost(double, tag = "9")]
    pub vn_after_m_per_s: f64,
    #[prost(double, tag = "10")]
    pub restitution: f64,
    #[prost(double, tag = "11")]
    pub effective_mass_kg: f64,
    #[prost(double, tag = "12")]
    pub impulse_n_s: f64,
    #[prost(double, tag = "13")]
    pub energy_lost_j: f64,
    #[prost(double, tag = "14")]
    pub kinetic_before_j: f64,
    #[prost(double, tag = "15")]
    pub kinetic_after_j: f64,
    #[prost(double, repeated, tag = "16")]
    pub qd_before_rad_per_s: Vec<f64>,
    #[prost(double, repeated, tag = "17")]
    pub qd_after_rad_per_s: Vec<f64>,
    #[prost(double, repeated, tag = "18")]
    pub phidot_jump_rad_per_s: Vec<f64>,
    #[prost(bool, tag = "19")]
    pub holds: bool,
}

pub const EVENT_IMPACT: u32 = 1;
pub const EVENT_RELEASE: u32 = 2;

impl EventMsg {
    /// An impact as recorded, with its obstacle's name.
    pub fn from_impact(e: &ImpactEvent, obstacle: &str) -> Self {
        Self {
            t_s: e.t_s,
            kind: EVENT_IMPACT,
            obstacle: obstacle.to_string(),
            obstacle_index: e.obstacle as u32,
            point_m: e.point_m.to_vec(),
            normal: e.normal.to_vec(),
            gap_m: e.gap_m,
            vn_before_m_per_s: e.vn_before_m_per_s,
            vn_after_m_per_s: e.vn_after_m_per_s,
            restitution: e.restitution,
            effective_mass_kg: e.effective_mass_kg,
            impulse_n_s: e.impulse_n_s,
            energy_lost_j: e.energy_lost_j,
            kinetic_before_j: e.kinetic_before_j,
            kinetic_after_j: e.kinetic_after_j,
            qd_before_rad_per_s: e.qd_before.clone(),
            qd_after_rad_per_s: e.qd_after.clone(),
            phidot_jump_rad_per_s: e.phidot_jump(),
            holds: e.holds,
        }
    }

    /// The impact back as the simulation reported it (a malformed point or normal reads as zero).
    pub fn to_impact(&self) -> ImpactEvent {
        let arr3 = |v: &[f64]| match v {
            [x, y, z] => [*x, *y, *z],
            _ => [0.0; 3],
        };
        ImpactEvent {
            t_s: self.t_s,
            obstacle: self.obstacle_index as usize,
            point_m: arr3(&self.point_m),
            normal: arr3(&self.normal),
            gap_m: self.gap_m,
            vn_before_m_per_s: self.vn_before_m_per_s,
            vn_after_m_per_s: self.vn_after_m_per_s,
            restitution: self.restitution,
            effective_mass_kg: self.effective_mass_kg,
            impulse_n_s: self.impulse_n_s,
            energy_lost_j: self.energy_lost_j,
            kinetic_before_j: self.kinetic_before_j,
            kinetic_after_j: self.kinetic_after_j,
            qd_before: self.qd_before_rad_per_s.clone(),
            qd_after: self.qd_after_rad_per_s.clone(),
            holds: self.holds,
        }
    }
}

pub const STATE_SCHEMA: &str = "koparka.State";
pub const EVENT_SCHEMA: &str = "koparka.Event";

/// One field of the hand-written descriptor; it must match the prost attributes above, which
/// the independent reader in `.ci/run` checks by decoding every message through it.
fn field(name: &str, number: i32, ty: Type, repeated: bool) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.to_string()),
        number: Some(number),
        label: Some(if repeated { Label::Repeated } else { Label::Optional } as i32),
        r#type: Some(ty as i32),
        json_name: Some(name.to_string()),
        ..Default::default()
    }
}

fn state_descriptor() -> DescriptorProto {
    use Type::{Double, Uint32, Uint64};
    let d = |name, n| field(name, n, Double, false);
    let r = |name, n| field(name, n, Double, true);
    DescriptorProto {
        name: Some("State".into()),
        field: vec![
            d("t_s", 1),
            field("step", 2, Uint64, false),
            field("phase", 3, Uint32, false),
            r("q_rad", 4),
            r("qd_rad_per_s", 5),
            r("a_rad", 6),
            r("ad_rad_per_s", 7),
            r("phi_rad", 8),
            r("phidot_rad_per_s", 9),
            r("cylinder_length_m", 10),
            r("cylinder_extension_m", 11),
            r("cylinder_extension_rate_m_per_s", 12),
            r("cylinder_force_n", 13),
            r("edge_m", 14),
            d("kinetic_j", 15),
            d("gravity_j", 16),
            d("spring_j", 17),
            d("damper_loss_j", 18),
            d("impact_loss_j", 19),
            d("drive_work_j", 20),
            d("contact_work_j", 21),
            d("ledger_error_j", 22),
            d("contact_force_n", 23),
            field("holds", 24, Uint32, false),
            r("contact_point_m", 25),
            r("contact_normal", 26),
        ],
        ..Default::default()
    }
}

fn event_descriptor() -> DescriptorProto {
    use Type::{Bool, Double, String, Uint32};
    let d = |name, n| field(name, n, Double, false);
    let r = |name, n| field(name, n, Double, true);
    DescriptorProto {
        name: Some("Event".into()),
        field: vec![
            d("t_s", 1),
            field("kind", 2, Uint32, false),
            field("obstacle", 3, String, false),
            field("obstacle_index", 4, Uint32, false),
            r("point_m", 5),
            r("normal", 6),
            d("gap_m", 7),
            d("vn_before_m_per_s", 8),
            d("vn_after_m_per_s", 9),
            d("restitution", 10),
            d("effective_mass_kg", 11),
            d("impulse_n_s", 12),
            d("energy_lost_j", 13),
            d("kinetic_before_j", 14),
            d("kinetic_after_j", 15),
            r("qd_before_rad_per_s", 16),
            r("qd_after_rad_per_s", 17),
            r("phidot_jump_rad_per_s", 18),
            field("holds", 19, Bool, false),
        ],
        ..Default::default()
    }
}

/// The schema data for `koparka.State` and `koparka.Event`: a serialized FileDescriptorSet,
/// as MCAP's protobuf profile wants.
pub fn descriptor_set() -> Vec<u8> {
    FileDescriptorSet {
        file: vec![FileDescriptorProto {
            name: Some("koparka.proto".into()),
            package: Some("koparka".into()),
            message_type: vec![state_descriptor(), event_descriptor()],
            syntax: Some("proto3".into()),
            ..Default::default()
        }],
    }
    .encode_to_vec()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn descriptor_numbers_every_field_once_as_prost_does() {
        let set = FileDescriptorSet::decode(descriptor_set().as_slice()).unwrap();
        let file = &set.file[0];
        for (msg, len) in file.message_type.iter().zip([26, 19]) {
            let mut numbers: Vec<i32> = msg.field.iter().map(|f| f.number()).collect();
            numbers.sort();
            assert_eq!(numbers, (1..=len).collect::<Vec<_>>(), "{}", msg.name());
        }
        // A message with every field set survives the round trip: the tags above are consistent.
        let m = StateMsg { t_s: 1.5, step: 7, phase: 2, q_rad: vec![0.1, -0.2], holds: 1, ..Default::default() };
        assert_eq!(StateMsg::decode(m.encode_to_vec().as_slice()).unwrap(), m);
    }
}
