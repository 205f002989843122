//! Compiles proto/robotsmith/v1/*.proto with protox (a protobuf compiler in Rust, so no
//! protoc needs installing) and generates the tonic clients and servers from it.

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::path::Path::new("../../proto");
    let files: Vec<std::path::PathBuf> =
        ["designer", "geometry", "render", "simulator", "orchestrator"]
            .iter()
            .map(|n| dir.join(format!("robotsmith/v1/{n}.proto")))
            .collect();
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let descriptors = protox::compile(&files, [dir])?;
    tonic_prost_build::configure().compile_fds(descriptors)?;
    Ok(())
}
