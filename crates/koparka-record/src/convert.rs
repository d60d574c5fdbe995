//! Between the simulation's own records and the wire: `StateRecord` ⇄ `koparka.State`, `RecordedEvent` ⇄ `koparka.Event`.

use super::messages::{EVENT_IMPACT, EVENT_LIFT_OFF, EVENT_RELEASE, EVENT_TIPPING, EVENT_TOUCH_DOWN, EventMsg, StateMsg};
use koparka_sim::output::support_name;
use koparka_sim::{ImpactEvent, RecordedEvent, ReleaseEvent, StateRecord, SupportEvent, SupportEventKind};

/// The record and the message hold the same fields: the list, once, with each field's number in
/// `proto/koparka/koparka.proto`, and what it makes: the conversions both ways (the message's
/// decoder reads recordings back, and the tests hold the encoder to prost's) and the record's own
/// encoder, which writes recordings.
macro_rules! mirror {
    ($($f:ident = $n:literal),* $(,)?) => {
        #[cfg(test)]
        impl From<&StateRecord> for StateMsg {
            fn from(s: &StateRecord) -> Self {
                StateMsg { $($f: s.$f.clone()),* }
            }
        }
        impl From<StateMsg> for StateRecord {
            fn from(s: StateMsg) -> Self {
                StateRecord { $($f: s.$f),* }
            }
        }
        /// `s` copied into `r`, whose vectors are reused: a reader decoding state after state
        /// into one message allocates nothing once they have grown.
        pub fn record_from(r: &mut StateRecord, s: &StateMsg) {
            $(r.$f.clone_from(&s.$f);)*
        }
        /// The record as a `koparka.State` message, appended to `buf`: the bytes prost writes for
        /// [`StateMsg`] (a test holds them equal), without the message built first, the length
        /// taken in a pass of its own and a call per field, which were a quarter of the recorder.
        pub fn encode_state(s: &StateRecord, buf: &mut Vec<u8>) {
            // Room for the whole message first: no field's append then grows the buffer.
            buf.reserve(0 $(+ Wire::bound(&s.$f))*);
            $(Wire::put(&s.$f, $n, buf);)*
        }
    };
}

mirror!(
    t_s = 1,
    step = 2,
    phase = 3,
    q_rad = 4,
    qd_rad_per_s = 5,
    a_rad = 6,
    ad_rad_per_s = 7,
    phi_rad = 8,
    phidot_rad_per_s = 9,
    cylinder_length_m = 10,
    cylinder_extension_m = 11,
    cylinder_extension_rate_m_per_s = 12,
    cylinder_force_n = 13,
    edge_m = 14,
    kinetic_j = 15,
    gravity_j = 16,
    spring_j = 17,
    damper_loss_j = 18,
    impact_loss_j = 19,
    drive_work_j = 20,
    contact_work_j = 21,
    ledger_error_j = 22,
    contact_force_n = 23,
    holds = 24,
    contact_point_m = 25,
    contact_normal = 26,
    base_q = 27,
    base_qd = 28,
    support_force_n = 29,
    support_height_m = 30,
    support_spring_j = 31,
    support_loss_j = 32,
    obstacle_gap_m = 33,
);

/// A field's protobuf encoding as proto3 gives it: nothing for a default (zero, or empty), else
/// its key and value; repeated doubles packed.
trait Wire {
    fn put(&self, number: u32, buf: &mut Vec<u8>);
    /// At most how many bytes `put` appends (field numbers below 2048 take two bytes of key).
    fn bound(&self) -> usize;
}

#[inline(always)]
fn varint(mut v: u64, buf: &mut Vec<u8>) {
    while v >= 0x80 {
        buf.push((v as u8) | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

/// Wire types: varint 0, 64-bit 1, length-delimited 2.
#[inline(always)]
fn key(number: u32, wire_type: u32, buf: &mut Vec<u8>) {
    varint(u64::from(number << 3 | wire_type), buf);
}

/// A `double` field as proto3 writes it (nothing for zero). For the hand-written encoders of
/// Foxglove's messages in `record::foxglove`, as for the state's.
pub(super) fn double(number: u32, v: f64, buf: &mut Vec<u8>) {
    v.put(number, buf);
}

/// A `uint32` (or non-negative enum) field as proto3 writes it (nothing for zero).
pub(super) fn uint(number: u32, v: u32, buf: &mut Vec<u8>) {
    v.put(number, buf);
}

/// A `string` field as proto3 writes it (nothing for an empty one).
pub(super) fn string(number: u32, v: &str, buf: &mut Vec<u8>) {
    if !v.is_empty() {
        key(number, 2, buf);
        varint(v.len() as u64, buf);
        buf.extend_from_slice(v.as_bytes());
    }
}

/// A message field, present (so written even when empty, as prost writes a `Some`): its key,
/// then what `body` appends, prefixed by its length. The length is written as one byte and
/// widened afterwards in the rare body of 128 bytes or more, so each level is written once,
/// where prost measures every nested message again at each level above it.
pub(super) fn message(number: u32, buf: &mut Vec<u8>, body: impl FnOnce(&mut Vec<u8>)) {
    key(number, 2, buf);
    let at = buf.len();
    buf.push(0);
    body(buf);
    let len = buf.len() - at - 1;
    if len < 0x80 {
        buf[at] = len as u8;
    } else {
        let mut prefix = Vec::with_capacity(10);
        varint(len as u64, &mut prefix);
        buf.splice(at..at + 1, prefix);
    }
}

impl Wire for f64 {
    fn bound(&self) -> usize {
        10
    }
    #[inline(always)]
    fn put(&self, number: u32, buf: &mut Vec<u8>) {
        // −0.0 is a default too, as prost has it (`!= 0.0`).
        if *self != 0.0 {
            key(number, 1, buf);
            buf.extend_from_slice(&self.to_le_bytes());
        }
    }
}

impl Wire for u64 {
    fn bound(&self) -> usize {
        12
    }
    #[inline(always)]
    fn put(&self, number: u32, buf: &mut Vec<u8>) {
        if *self != 0 {
            key(number, 0, buf);
            varint(*self, buf);
        }
    }
}

impl Wire for u32 {
    fn bound(&self) -> usize {
        12
    }
    #[inline(always)]
    fn put(&self, number: u32, buf: &mut Vec<u8>) {
        u64::from(*self).put(number, buf);
    }
}

impl Wire for Vec<f64> {
    fn bound(&self) -> usize {
        2 + 10 + 8 * self.len()
    }
    #[inline(always)]
    fn put(&self, number: u32, buf: &mut Vec<u8>) {
        if !self.is_empty() {
            key(number, 2, buf);
            varint(8 * self.len() as u64, buf);
            // Packed doubles are little-endian: on such a machine the values' own bytes, in one copy.
            #[cfg(target_endian = "little")]
            buf.extend_from_slice(bytemuck::cast_slice(self.as_slice()));
            #[cfg(not(target_endian = "little"))]
            for v in self {
                buf.extend_from_slice(&v.to_le_bytes());
            }
        }
    }
}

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
    use prost::Message;

    /// Every field set (a value per field from its number, repeated ones of several lengths,
    /// values whose varints take several bytes), then each default in turn: `encode_state`
    /// writes what prost writes, byte for byte, and it decodes to the record.
    #[test]
    fn the_records_encoder_writes_what_prost_writes() {
        let v = |n: usize, k: f64| -> Vec<f64> { (0..n).map(|i| k * (i as f64 + 1.0) * std::f64::consts::PI).collect() };
        let full = StateRecord {
            t_s: 0.012345,
            step: 1_234_567_890_123,
            phase: 2,
            q_rad: v(3, 1.0),
            qd_rad_per_s: v(3, -2.0),
            a_rad: v(3, 3.0),
            ad_rad_per_s: v(3, 4.0),
            phi_rad: v(3, 5.0),
            phidot_rad_per_s: v(3, 6.0),
            cylinder_length_m: v(3, 7.0),
            cylinder_extension_m: v(3, 8.0),
            cylinder_extension_rate_m_per_s: v(3, 9.0),
            cylinder_force_n: v(3, 1e5),
            edge_m: v(3, 11.0),
            kinetic_j: 12.0,
            gravity_j: -13.0,
            spring_j: 14.0,
            damper_loss_j: 15.0,
            impact_loss_j: 16.0,
            drive_work_j: 17.0,
            contact_work_j: 18.0,
            ledger_error_j: 1e-13,
            contact_force_n: 20.0,
            holds: 300,
            contact_point_m: v(3, 22.0),
            contact_normal: v(3, 23.0),
            base_q: v(3, 24.0),
            base_qd: v(3, 25.0),
            support_force_n: v(4, 26.0),
            support_height_m: v(4, -27.0),
            support_spring_j: 28.0,
            support_loss_j: 29.0,
            obstacle_gap_m: vec![f64::INFINITY, -0.5, f64::MIN_POSITIVE],
        };
        let check = |r: &StateRecord| {
            let mut ours = Vec::new();
            encode_state(r, &mut ours);
            assert_eq!(ours, StateMsg::from(r).encode_to_vec());
            assert_eq!(StateRecord::from(StateMsg::decode(ours.as_slice()).unwrap()), *r);
        };
        check(&full);
        check(&StateRecord::default());
        // Each field at its default alone, so that a field left out or numbered wrong shows.
        let defaults = [
            |r: &mut StateRecord| r.t_s = 0.0,
            |r: &mut StateRecord| r.step = 0,
            |r: &mut StateRecord| r.phase = 0,
            |r: &mut StateRecord| r.q_rad.clear(),
            |r: &mut StateRecord| r.holds = 0,
            |r: &mut StateRecord| r.contact_point_m.clear(),
            |r: &mut StateRecord| r.kinetic_j = 0.0,
            |r: &mut StateRecord| r.obstacle_gap_m.clear(),
        ];
        for clear in defaults {
            let mut r = full.clone();
            clear(&mut r);
            check(&r);
        }
        // A long repeated field (its length a two-byte varint) and −0.0, which proto3 leaves out as prost does.
        let long = StateRecord { obstacle_gap_m: v(40, 0.5), kinetic_j: -0.0, ..full.clone() };
        let mut ours = Vec::new();
        encode_state(&long, &mut ours);
        assert_eq!(ours, StateMsg::from(&long).encode_to_vec());
    }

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
