//! The shipped MaterialX library against its generator (its loading, validation, code
//! generation and arithmetic are checked by `tests/python/runtime` with the MaterialX package).

use prt_runtime::mtlx::library;
use std::path::Path;

#[test]
fn shipped_library_is_the_generator_output() {
    let want = library();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("mtlx/prt_transfer.mtlx");
    if std::env::var_os("PRTBAKE_BLESS").is_some() {
        std::fs::write(&path, &want).unwrap();
    }
    let have = std::fs::read_to_string(&path).unwrap();
    assert!(
        have == want,
        "{} is stale: rerun with PRTBAKE_BLESS=1",
        path.display()
    );
}
