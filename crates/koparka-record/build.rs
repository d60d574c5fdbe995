//! Compiles koparka's messages, `proto/koparka/koparka.proto`, in Rust (protox: no `protoc` is
//! needed or run) into the two things built from it: the serialized FileDescriptorSet embedded as
//! the schema in every recording (`$OUT_DIR/koparka.fds`), and the Rust types prost-build
//! generates from that same descriptor set (`$OUT_DIR/koparka.rs`). See src/record/messages.rs.

use std::path::PathBuf;

use protox::prost::Message as _;

const INCLUDE: &str = "proto";
const PROTO: &str = "proto/koparka/koparka.proto";

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!("cargo:rerun-if-changed={PROTO}");
    let out_dir = PathBuf::from(std::env::var_os("OUT_DIR").ok_or("OUT_DIR is not set")?);

    // Source info (the comments) is kept: prost-build turns it into doc comments, and the
    // recordings' schema carries the field documentation with it.
    let fds = protox::compile([PROTO], [INCLUDE])?;
    std::fs::write(out_dir.join("koparka.fds"), fds.encode_to_vec())?;

    prost_build::Config::new().out_dir(&out_dir).compile_fds(fds)?;
    Ok(())
}
