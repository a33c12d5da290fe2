//! The inputs tools/fuzz found crashes with, as found (tests/fixtures/fuzz_regressions/):
//! each must now be an error naming the file, through the public readers, without a panic or an
//! abort (a stack overflow would kill this test binary).

use prt_io::IoError;
use std::path::{Path, PathBuf};

fn case(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/fixtures/fuzz_regressions")
        .join(name)
}

fn input_error(r: Result<impl std::fmt::Debug, IoError>, name: &str, fragment: &str) {
    match r {
        Err(e @ IoError::Input { .. }) => {
            let m = e.to_string();
            assert!(m.contains(name) && m.contains(fragment), "{name}: {m}");
        }
        other => panic!("{name}: expected an input error, got {other:?}"),
    }
}

#[test]
fn hdr_axis_token_with_a_multibyte_character() {
    // Was: "end byte index 1 is not a char boundary" (slicing panic in probe::hdr).
    let p = case("hdr-axis-utf8.hdr");
    input_error(
        prt_io::probe::hdr::read_hdr(&p),
        "hdr-axis-utf8.hdr",
        "bad resolution line",
    );
}

#[test]
fn ply_header_number_overflowing_u64() {
    // Was: ply-rs `ParseIntError { kind: PosOverflow }` unwrap panic.
    let p = case("ply-version-overflow.ply");
    input_error(
        prt_io::mesh::read_mesh(&p),
        "ply-version-overflow.ply",
        "more digits than any count can",
    );
}

#[test]
fn usda_prim_names_that_overflowed_openusd_stack() {
    // Was: stack overflow (abort) inside openusd 0.6.0.
    for name in ["usd-name-nul.usda", "usd-name-brace.usda"] {
        input_error(
            prt_io::usd::read_scene(&case(name), None).map(|s| s.meshes.len()),
            name,
            "is not an identifier",
        );
    }
}

#[test]
fn off_face_count_of_u64_max() {
    // Was: `toks.len() < 1 + k` overflowing to 0, then "range end index 18446744073709551615 out
    // of range" in parse_off.
    let p = case("off-face-count-overflow.off");
    input_error(
        prt_io::mesh::read_mesh(&p),
        "off-face-count-overflow.off",
        "needs at least 3 indices",
    );
}

#[test]
fn off_with_huge_finite_coordinates() {
    // Was: obvhs 0.4's CWBVH builder "index out of bounds" (its f32 surface areas overflowed).
    let p = case("off-huge-coordinates.off");
    match prt_io::mesh::read_mesh(&p) {
        Err(e @ IoError::Data { .. }) => assert!(e.to_string().contains("beyond ±1e18"), "{e}"),
        other => panic!("expected a data error, got {other:?}"),
    }
}
