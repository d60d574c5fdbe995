//! The command line's integration tests (one binary): every command run as a user runs it, through the built `koparka`.

mod answers;
mod cli;
mod figures;
mod inputs;
mod outputs;
mod recording;
mod sweep;
mod window;
