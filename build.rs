//! Compiles the log's protobuf schemas (schemas/*.proto) without a `protoc` binary: protox
//! parses them in pure Rust, prost generates the Rust types, and the FileDescriptorSet (with
//! every imported file) is written beside them so that each MCAP file can embed its schemas.
//! The same way it compiles the outside formats mfea-rl writes: ONNX's official schema and the
//! scalar part of TensorBoard's event files (schemas/third_party). It also names the commit the
//! crate is built from (`MFEA_RL_COMMIT`, for provenance files), where git can tell; a build
//! outside a checkout, or without git, names none.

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
    println!("cargo:rustc-env=MFEA_RL_COMMIT={}", commit());
    Ok(())
}

/// The checkout's commit, or empty; asks cargo to look again when the checkout's HEAD moves.
fn commit() -> String {
    let git = |args: &[&str]| {
        let output = std::process::Command::new("git").args(args).output().ok()?;
        let text = String::from_utf8(output.stdout).ok()?;
        output.status.success().then(|| text.trim().to_string())
    };
    let Some(commit) = git(&["rev-parse", "HEAD"]) else { return String::new() };
    // HEAD, the branch it names, and the packed refs: a new commit changes one of them. A path
    // that does not exist would make cargo run this script on every build, so only existing ones.
    let branch = git(&["symbolic-ref", "-q", "HEAD"]);
    for name in ["HEAD", "packed-refs"].into_iter().map(str::to_string).chain(branch) {
        if let Some(path) =
            git(&["rev-parse", "--git-path", &name]).filter(|p| std::path::Path::new(p).exists())
        {
            println!("cargo:rerun-if-changed={path}");
        }
    }
    commit
}
