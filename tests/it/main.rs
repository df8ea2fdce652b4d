//! relic's integration tests: one binary, one module per area.

mod common;
mod test_animate;
mod test_blender;
mod test_bridge;
mod test_cli;
mod test_distance;
mod test_encoding;
mod test_fuzz;
mod test_history;
mod test_hostile;
mod test_io;
mod test_memory;
mod test_newcomer;
mod test_recon;
mod test_remote;
mod test_render;
mod test_repo;
mod test_report;
mod test_retro;
mod test_schema;
mod test_store;
mod test_tour;
mod test_txn;

/// Every file in tests/it/ must be a module above, so that none is silently skipped.
#[test]
fn no_forgotten_test_files() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/it");
    let main = std::fs::read_to_string(dir.join("main.rs")).expect("main.rs");
    for entry in std::fs::read_dir(&dir).expect("tests/it") {
        let name = entry.expect("entry").file_name().to_string_lossy().into_owned();
        if let Some(stem) = name.strip_suffix(".rs") {
            if stem != "main" {
                assert!(main.contains(&format!("mod {stem};")), "tests/it/{name} is not declared in main.rs");
            }
        }
    }
}
