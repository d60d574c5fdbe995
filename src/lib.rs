//! koparka: an excavator's boom, arm and bucket on compliant hydraulic cylinders, striking a fixed obstacle.
//!
//! Data flow: a scene file ([`scene`]) is loaded and validated into an immutable [`model::Model`];
//! [`sim`] steps it (dynamics on nalgebra, contact geometry from [`collision`] on parry, the impact
//! map and the energy ledger) and reports samples and events to an observer; [`summary`] turns a
//! finished run into the printed and JSON summary; [`record`] writes every run to MCAP and reads
//! it back as [`frame::Frame`]s, the renderer's view of one instant, which [`render`] draws
//! off-screen with wgpu to PNG. [`sweep`] runs one scene's model under many overrides on every
//! core into a results table and maps, checking [`summary::expect`]ations on every run.

pub mod cli;
pub mod collision;
pub mod figures;
pub mod frame;
pub mod geometry;
pub mod model;
pub mod plot;
pub mod record;
pub mod render;
pub mod scene;
pub mod series;
pub mod sim;
pub mod style;
pub mod summary;
pub mod sweep;
pub mod viewer;
