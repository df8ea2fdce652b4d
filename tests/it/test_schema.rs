//! The JSON Schemas in schema/ are generated from the Rust types; this fails when one is stale.
//! Regenerate with `RELIC_BLESS=1 cargo test --test it schemas_are_current`.

#[test]
fn schemas_are_current() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("schema");
    let bless = std::env::var_os("RELIC_BLESS").is_some();
    let mut stale = Vec::new();
    for (name, schema) in relic::json::schemas() {
        let text = serde_json::to_string_pretty(&schema).expect("schema") + "\n";
        let path = dir.join(name);
        if bless {
            std::fs::create_dir_all(&dir).expect("schema dir");
            std::fs::write(&path, &text).expect("write schema");
        } else if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
            stale.push(name);
        }
    }
    assert!(
        stale.is_empty(),
        "stale schemas {stale:?}: run RELIC_BLESS=1 cargo test --test it schemas_are_current"
    );
}
