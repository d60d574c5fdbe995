//! Between the simulation's own records and the wire: `StateRecord` ⇄ `koparka.State`, `RecordedEvent` ⇄ `koparka.Event`.

use super::messages::{EVENT_IMPACT, EVENT_LIFT_OFF, EVENT_RELEASE, EVENT_TIPPING, EVENT_TOUCH_DOWN, EventMsg, StateMsg};
use crate::sim::output::support_name;
use crate::sim::{ImpactEvent, RecordedEvent, ReleaseEvent, StateRecord, SupportEvent, SupportEventKind};

/// The record and the message hold the same fields: the list, once, and the three conversions
/// it makes (a copy for the tap's sake, a move when the record is done with, and back).
macro_rules! mirror {
    ($($f:ident),* $(,)?) => {
        impl From<&StateRecord> for StateMsg {
            fn from(s: &StateRecord) -> Self {
                StateMsg { $($f: s.$f.clone()),* }
            }
        }
        impl From<StateRecord> for StateMsg {
            fn from(s: StateRecord) -> Self {
                StateMsg { $($f: s.$f),* }
            }
        }
        impl From<StateMsg> for StateRecord {
            fn from(s: StateMsg) -> Self {
                StateRecord { $($f: s.$f),* }
            }
        }
    };
}

mirror!(
    t_s,
    step,
    phase,
    q_rad,
    qd_rad_per_s,
    a_rad,
    ad_rad_per_s,
    phi_rad,
    phidot_rad_per_s,
    cylinder_length_m,
    cylinder_extension_m,
    cylinder_extension_rate_m_per_s,
    cylinder_force_n,
    edge_m,
    kinetic_j,
    gravity_j,
    spring_j,
    damper_loss_j,
    impact_loss_j,
    drive_work_j,
    contact_work_j,
    ledger_error_j,
    contact_force_n,
    holds,
    contact_point_m,
    contact_normal,
    base_q,
    base_qd,
    support_force_n,
    support_height_m,
    support_spring_j,
    support_loss_j,
    obstacle_gap_m,
);

impl From<&RecordedEvent> for EventMsg {
    fn from(e: &RecordedEvent) -> Self {
        match e {
            RecordedEvent::Impact { obstacle, event: e } => EventMsg {
                t_s: e.t_s,
                kind: EVENT_IMPACT,
                obstacle: obstacle.clone(),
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
                coordinate_rate_jump: e.coordinate_rate_jump.clone(),
                support: String::new(),
            },
            RecordedEvent::Support(e) => EventMsg {
                t_s: e.t_s,
                kind: match e.kind {
                    SupportEventKind::LiftOff => EVENT_LIFT_OFF,
                    SupportEventKind::TouchDown => EVENT_TOUCH_DOWN,
                    SupportEventKind::Tipping => EVENT_TIPPING,
                },
                support: e.support.to_string(),
                ..Default::default()
            },
            RecordedEvent::Release { obstacle, event } => EventMsg {
                t_s: event.t_s,
                kind: EVENT_RELEASE,
                obstacle: obstacle.clone(),
                obstacle_index: event.obstacle as u32,
                ..Default::default()
            },
        }
    }
}

/// The event a message records; `None` for a kind this version does not know.
pub fn recorded_event(m: EventMsg) -> Option<RecordedEvent> {
    // A malformed point or normal reads as zero rather than failing the whole recording.
    let arr3 = |v: &[f64]| match v {
        [x, y, z] => [*x, *y, *z],
        _ => [0.0; 3],
    };
    match m.kind {
        EVENT_IMPACT => Some(RecordedEvent::Impact {
            event: ImpactEvent {
                t_s: m.t_s,
                obstacle: m.obstacle_index as usize,
                point_m: arr3(&m.point_m),
                normal: arr3(&m.normal),
                gap_m: m.gap_m,
                vn_before_m_per_s: m.vn_before_m_per_s,
                vn_after_m_per_s: m.vn_after_m_per_s,
                restitution: m.restitution,
                effective_mass_kg: m.effective_mass_kg,
                impulse_n_s: m.impulse_n_s,
                energy_lost_j: m.energy_lost_j,
                kinetic_before_j: m.kinetic_before_j,
                kinetic_after_j: m.kinetic_after_j,
                qd_before: m.qd_before_rad_per_s,
                qd_after: m.qd_after_rad_per_s,
                coordinate_rate_jump: m.coordinate_rate_jump,
                holds: m.holds,
            },
            obstacle: m.obstacle,
        }),
        EVENT_RELEASE => {
            Some(RecordedEvent::Release { event: ReleaseEvent { t_s: m.t_s, obstacle: m.obstacle_index as usize }, obstacle: m.obstacle })
        }
        EVENT_LIFT_OFF | EVENT_TOUCH_DOWN | EVENT_TIPPING => {
            let kind = match m.kind {
                EVENT_LIFT_OFF => SupportEventKind::LiftOff,
                EVENT_TOUCH_DOWN => SupportEventKind::TouchDown,
                _ => SupportEventKind::Tipping,
            };
            Some(RecordedEvent::Support(SupportEvent { t_s: m.t_s, kind, support: support_name(&m.support)? }))
        }
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_state_and_events_survive_the_wire() {
        let s = StateRecord {
            t_s: 1.5,
            step: 7,
            phase: 2,
            q_rad: vec![0.1, -0.2],
            edge_m: vec![1.0, 2.0, 3.0],
            holds: 1,
            kinetic_j: 4.5,
            ..Default::default()
        };
        assert_eq!(StateRecord::from(StateMsg::from(&s)), s);
        let impact = ImpactEvent {
            t_s: 0.25,
            obstacle: 1,
            point_m: [1.0, 2.0, 3.0],
            normal: [0.0, 1.0, 0.0],
            gap_m: 1e-11,
            vn_before_m_per_s: -2.0,
            vn_after_m_per_s: 1.6,
            restitution: 0.8,
            effective_mass_kg: 300.0,
            impulse_n_s: 1080.0,
            energy_lost_j: 216.0,
            kinetic_before_j: 10.0,
            kinetic_after_j: 5.0,
            qd_before: vec![0.1, 0.2],
            qd_after: vec![0.3, 0.4],
            coordinate_rate_jump: vec![0.01, 0.02, 0.03, 0.2, 0.2],
            holds: false,
        };
        for e in [
            RecordedEvent::Impact { obstacle: "rock".into(), event: impact },
            RecordedEvent::Release { obstacle: "rock".into(), event: ReleaseEvent { t_s: 0.5, obstacle: 1 } },
            RecordedEvent::Support(SupportEvent { t_s: 0.6, kind: SupportEventKind::LiftOff, support: "rear_left" }),
            RecordedEvent::Support(SupportEvent { t_s: 0.6, kind: SupportEventKind::Tipping, support: "left" }),
        ] {
            assert_eq!(recorded_event(EventMsg::from(&e)), Some(e));
        }
        assert_eq!(recorded_event(EventMsg { kind: 99, ..Default::default() }), None, "a future kind is skipped");
    }
}
