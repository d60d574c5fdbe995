//! The renderer's integration tests (one binary): pictures of every bundled scene, snapshots, shaders.

mod render;
mod snapshots;
