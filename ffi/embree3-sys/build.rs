//! Generates the Embree 3 bindings with bindgen and links `libembree3`.
//!
//! Debian 12's `libembree-dev` (3.13.5) ships no pkg-config file, so the library is found on the
//! default search path unless overridden:
//! - `EMBREE_DIR`: an install prefix (`$EMBREE_DIR/include`, `$EMBREE_DIR/lib` or `lib64`);
//! - `EMBREE3_INCLUDE_DIR`, `EMBREE3_LIB_DIR`: the header and library directories (win over
//!   `EMBREE_DIR`).
//!
//! Unlike the crates.io `embree3-sys`, this never skips linking (that crate does when `CI` is set).

use std::env;
use std::path::PathBuf;

fn main() {
    for v in ["EMBREE_DIR", "EMBREE3_INCLUDE_DIR", "EMBREE3_LIB_DIR"] {
        println!("cargo:rerun-if-env-changed={v}");
    }
    println!("cargo:rerun-if-changed=wrapper.h");

    let prefix = env::var_os("EMBREE_DIR").map(PathBuf::from);
    let include = env::var_os("EMBREE3_INCLUDE_DIR")
        .map(PathBuf::from)
        .or_else(|| prefix.as_ref().map(|p| p.join("include")));
    let lib = env::var_os("EMBREE3_LIB_DIR")
        .map(PathBuf::from)
        .or_else(|| {
            prefix.as_ref().map(|p| {
                let l64 = p.join("lib64");
                if l64.is_dir() {
                    l64
                } else {
                    p.join("lib")
                }
            })
        });

    if let Some(lib) = &lib {
        println!("cargo:rustc-link-search=native={}", lib.display());
        // Exposed to dependents' build scripts as DEP_EMBREE3_LIB_DIR (the `links` key).
        println!("cargo:lib_dir={}", lib.display());
    }
    println!("cargo:rustc-link-lib=dylib=embree3");

    let mut builder = bindgen::Builder::default()
        .header("wrapper.h")
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()))
        // Only Embree's own API: rtc* functions, RTC* types and constants.
        .allowlist_function("rtc.*")
        .allowlist_type("RTC.*")
        .allowlist_var("RTC_.*")
        // Inline helpers have no symbol in libembree3: re-implemented in lib.rs.
        .blocklist_function("rtcInitIntersectContext")
        .blocklist_function("rtcInitPointQueryContext")
        // Newtype enums, not Rust enums: Embree may hand back values this header does not list
        // (a newer library, error codes), and a Rust enum holding such a value is UB.
        .default_enum_style(bindgen::EnumVariation::NewType {
            is_bitfield: false,
            is_global: false,
        })
        // Flag sets get `|` and `&`.
        .bitfield_enum("RTC.*Flags")
        .derive_default(true)
        .derive_debug(true)
        .layout_tests(true)
        .generate_comments(false);
    if let Some(inc) = &include {
        builder = builder.clang_arg(format!("-I{}", inc.display()));
    }
    let bindings = builder.generate().unwrap_or_else(|e| {
        panic!(
            "embree3-sys: bindgen failed on <embree3/rtcore.h> ({e}). Install libembree-dev and \
             libclang-dev (Debian 12), or set EMBREE_DIR / EMBREE3_INCLUDE_DIR"
        )
    });
    let out = PathBuf::from(env::var("OUT_DIR").unwrap()).join("bindings.rs");
    bindings
        .write_to_file(&out)
        .expect("embree3-sys: writing bindings.rs");
}
