//! Compile-fail tests of the derives (`tests/ui/*.rs` against their `.stderr`) and passing
//! cases (`tests/ui/pass/*.rs`). The snapshots are rustc-version specific, so the test runs on
//! the pinned toolchain only; regenerate with `TRYBUILD=overwrite`.

#[rustversion::stable(1.95)]
#[test]
fn derive_ui() {
    let t = trybuild::TestCases::new();
    t.compile_fail("tests/ui/*.rs");
    t.pass("tests/ui/pass/*.rs");
}
