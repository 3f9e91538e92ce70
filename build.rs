//! Compiles the log's protobuf schemas (schemas/*.proto) without a `protoc` binary: protox
//! parses them in pure Rust, prost generates the Rust types, and the FileDescriptorSet (with
//! every imported file) is written beside them so that each MCAP file can embed its schemas.

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto = "schemas/mfea_rl/v1/log.proto";
    println!("cargo:rerun-if-changed={proto}");
    let descriptors = protox::compile([proto], ["schemas"])?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    std::fs::write(out.join("log_descriptor_set.bin"), prost::Message::encode_to_vec(&descriptors))?;
    prost_build::Config::new().compile_fds(descriptors)?;
    Ok(())
}
