//! `bench/bench.schema.json` is the schema generated from bench.json's type: a field added to
//! `bench::bench_file::Bench` and not to the committed schema fails here. To update it:
//! `BENCH_BLESS=1 cargo test -p bench --test schema`.

#[test]
fn the_committed_schema_is_the_generated_one() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/bench.schema.json");
    let generated = bench::bench_file::schema();
    if std::env::var_os("BENCH_BLESS").is_some() {
        std::fs::write(path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(path).unwrap_or_default();
    assert!(
        committed == generated,
        "bench/bench.schema.json is stale: BENCH_BLESS=1 cargo test -p bench --test schema"
    );
    // It is a schema of the file's shape: the sections bench.json has.
    let schema: serde_json::Value = serde_json::from_str(&committed).unwrap();
    for key in ["machine", "settings", "pairings", "side_by_side", "ratios", "goals", "runs"] {
        assert!(schema["properties"].get(key).is_some(), "{key}");
    }
    assert_eq!(schema["additionalProperties"], false, "unknown keys are refused, as the reader refuses them");
}
