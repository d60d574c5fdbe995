//! The viewer's integration tests (one binary): its state, plots and edits without a window.

mod viewer;
