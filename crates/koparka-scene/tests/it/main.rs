//! The simulation's integration tests (one binary): the paper's cases, physics invariants, actuators, the modes, the six-coordinate machine against MuJoCo, scene errors, the tree core against the planar fast path.

mod actuators;
mod hydraulic;
mod paper_cases;
mod physics;
mod scene_errors;
mod six_coordinates;
mod stepping;
mod tree_core;
