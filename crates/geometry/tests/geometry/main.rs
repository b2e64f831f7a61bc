//! Cross-module tests of evade-geometry: scene files, the sphere model, URDF/SRDF, the
//! collision world against the dense validator, MoveIt scenes and fuzz smoke.

mod body;
mod fuzz;
mod moveit;
mod scene;
mod urdf;
mod world;

/// Path of a file under the repository's `robots/` folder.
pub fn robots(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../robots")).join(rel)
}

/// Path of a test data file.
pub fn data(rel: &str) -> std::path::PathBuf {
    std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data")).join(rel)
}
