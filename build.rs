//! Compiles the log's protobuf schemas (schemas/*.proto) without a `protoc` binary: protox
//! parses them in pure Rust, prost generates the Rust types, and the FileDescriptorSet (with
//! every imported file) is written beside them so that each MCAP file can embed its schemas.
//! The same way it compiles the outside formats mfea-rl writes: ONNX's official schema and the
//! scalar part of TensorBoard's event files (schemas/third_party).

use std::path::PathBuf;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let proto = "schemas/mfea_rl/v1/log.proto";
    println!("cargo:rerun-if-changed={proto}");
    let descriptors = protox::compile([proto], ["schemas"])?;
    let out = PathBuf::from(std::env::var("OUT_DIR")?);
    // Logs embed the schemas without their comments (a third of the size, seven times per
    // file); the comments live in the .proto file and the generated Rust docs.
    let mut embedded = descriptors.clone();
    embedded.file.iter_mut().for_each(|file| file.source_code_info = None);
    std::fs::write(out.join("log_descriptor_set.bin"), prost::Message::encode_to_vec(&embedded))?;
    prost_build::Config::new().compile_fds(descriptors)?;
    let outside = ["schemas/third_party/onnx/onnx.proto", "schemas/third_party/tensorboard/event.proto"];
    for proto in outside {
        println!("cargo:rerun-if-changed={proto}");
    }
    prost_build::Config::new().compile_fds(protox::compile(outside, ["schemas/third_party"])?)?;
    Ok(())
}
