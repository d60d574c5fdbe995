//! The recordings' integration tests (one binary): round trips bit for bit, streams, seeks, damaged files, hostile inputs.

mod properties;
mod recording;
