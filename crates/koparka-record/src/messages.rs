//! koparka's own protobuf messages, `/state` and `/events`, and the schema (a FileDescriptorSet)
//! embedded for them in every recording.
//!
//! The one definition is `proto/koparka/koparka.proto`, which documents every field with its unit.
//! build.rs compiles it (protox, no `protoc`) into the Rust types included here and the descriptor
//! set [`descriptor_set`] returns, so the two cannot drift apart.
//!
//! In short: `koparka.State`, one per recorded sample, holds the time, step and phase
//! (`koparka_sim::PHASE_*`), per-link joint, working and
//! deflection angles and rates, per-link cylinder length, extension, rate and force, the edge K
//! (x, y, z; two values in older recordings), the energy ledger, and the holding contacts.
//! `koparka.Event`, one per impact ([`EVENT_IMPACT`]) or release ([`EVENT_RELEASE`]), holds the
//! obstacle, contact point and normal, normal velocities, restitution, effective mass, impulse,
//! energies and the joint rates across the impact.

/// The types prost-build generates from `proto/koparka/koparka.proto` (package `koparka`).
pub mod koparka {
    include!(concat!(env!("OUT_DIR"), "/koparka.rs"));
}

/// `koparka.State` is the recorded [`StateMsg`], `koparka.Event` the [`EventMsg`].
pub use koparka::{Event as EventMsg, State as StateMsg};

/// [`EventMsg::kind`] of an impact.
pub const EVENT_IMPACT: u32 = 1;
/// [`EventMsg::kind`] of a release: a holding contact let go because it would have had to pull.
pub const EVENT_RELEASE: u32 = 2;
/// [`EventMsg::kind`] of a support's lift-off, one of the undercarriage's support events
/// (docs/model.md §8).
pub const EVENT_LIFT_OFF: u32 = 3;
/// [`EventMsg::kind`] of a support's touch-down.
pub const EVENT_TOUCH_DOWN: u32 = 4;
/// [`EventMsg::kind`] of a pair lift-off: both supports of a side, or of the front or the rear,
/// off at once. Recordings made before [`EVENT_TIPPING`] existed recorded this kind under the
/// name tipping, and it reads back as what it was.
pub const EVENT_PAIR_LIFT_OFF: u32 = 5;
/// [`EventMsg::kind`] of the machine tipping: its mass centre leaving the support polygon
/// (docs/model.md §10).
pub const EVENT_TIPPING: u32 = 6;

/// The schema name of `/state`'s messages, [`StateMsg`]'s full protobuf name: a reader decodes
/// `/state` only under this schema.
pub const STATE_SCHEMA: &str = "koparka.State";
/// The schema name of `/events`' messages, [`EventMsg`]'s full protobuf name.
pub const EVENT_SCHEMA: &str = "koparka.Event";

/// The schema data for `koparka.State` and `koparka.Event`: the serialized FileDescriptorSet
/// build.rs compiled from `proto/koparka/koparka.proto`, as MCAP's protobuf profile wants.
pub fn descriptor_set() -> Vec<u8> {
    DESCRIPTOR_SET.to_vec()
}

const DESCRIPTOR_SET: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/koparka.fds"));

#[cfg(test)]
mod tests {
    use super::*;
    use koparka_sim::PHASE_POST_IMPACT;
    use prost::Message;
    use prost_types::FileDescriptorSet;
    use prost_types::field_descriptor_proto::{Label, Type};

    #[test]
    fn descriptor_set_describes_both_messages_field_by_field() {
        let set = FileDescriptorSet::decode(descriptor_set().as_slice()).unwrap();
        let [file] = &set.file[..] else { panic!("one file, no imports: {} files", set.file.len()) };
        assert_eq!((file.package(), file.syntax()), ("koparka", "proto3"));
        for (schema, len) in [(STATE_SCHEMA, 35), (EVENT_SCHEMA, 21)] {
            let name = schema.strip_prefix("koparka.").unwrap();
            let msg = file.message_type.iter().find(|m| m.name() == name).unwrap_or_else(|| panic!("{schema} missing"));
            let mut numbers: Vec<i32> = msg.field.iter().map(|f| f.number()).collect();
            numbers.sort();
            assert_eq!(numbers, (1..=len).collect::<Vec<_>>(), "{schema}");
        }
        let state = file.message_type.iter().find(|m| m.name() == "State").unwrap();
        let edge = state.field.iter().find(|f| f.name() == "edge_m").unwrap();
        assert_eq!((edge.number(), edge.r#type(), edge.label()), (14, Type::Double, Label::Repeated));
        // A message with fields set survives the round trip through the generated type.
        let m = StateMsg {
            t_s: 1.5,
            step: 7,
            phase: PHASE_POST_IMPACT,
            q_rad: vec![0.1, -0.2],
            edge_m: vec![1.0, -2.0, 0.25],
            holds: 1,
            contact_point_m: vec![1.0, 2.0, 3.0],
            ..Default::default()
        };
        assert_eq!(StateMsg::decode(m.encode_to_vec().as_slice()).unwrap(), m);
    }
}
