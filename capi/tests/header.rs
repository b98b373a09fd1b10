//! `include/afc.h` is what cbindgen generates from this crate's source today. Regenerate it
//! with `AFC_BLESS=1 cargo test -p afc-capi --test header`.

use std::path::Path;

#[test]
fn the_checked_in_header_is_current() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen generates the header");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let generated = String::from_utf8(generated).expect("UTF-8");
    let path = dir.join("include/afc.h");
    if std::env::var_os("AFC_BLESS").is_some() {
        std::fs::write(&path, &generated).expect("writing include/afc.h");
    }
    let checked_in = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        checked_in == generated,
        "capi/include/afc.h is not current: regenerate it with `AFC_BLESS=1 cargo test -p afc-capi --test header`"
    );
}
