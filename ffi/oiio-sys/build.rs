//! Builds the C++17 shim against OpenImageIO (found by pkg-config) and generates bindings for the
//! shim's C header only.

use std::path::PathBuf;

fn main() {
    println!("cargo:rerun-if-changed=shim/oiio_shim.h");
    println!("cargo:rerun-if-changed=shim/oiio_shim.cpp");
    println!("cargo:rerun-if-changed=build.rs");

    // Emits the link lines for OpenImageIO (and OpenImageIO_Util) as well as the include paths.
    let oiio = pkg_config::Config::new()
        .atleast_version("2.4")
        .probe("OpenImageIO")
        .unwrap_or_else(|e| {
            panic!(
                "OpenImageIO >= 2.4 not found by pkg-config ({e}). On Debian/Ubuntu: \
                 apt-get install libopenimageio-dev pkg-config libclang-dev \
                 (the `oiio` feature needs it; the default build does not)"
            )
        });

    let mut build = cc::Build::new();
    build
        .cpp(true)
        .std("c++17")
        .file("shim/oiio_shim.cpp")
        .warnings(true);
    for inc in &oiio.include_paths {
        build.include(inc);
    }
    build.compile("prtbake_oiio_shim");

    let bindings = bindgen::Builder::default()
        .header("shim/oiio_shim.h")
        .allowlist_function("oiio_shim_.*")
        .allowlist_type("OiioShim.*")
        .use_core()
        .layout_tests(true)
        .generate()
        .expect("bindgen failed on shim/oiio_shim.h");
    let out = PathBuf::from(std::env::var("OUT_DIR").expect("OUT_DIR"));
    bindings
        .write_to_file(out.join("bindings.rs"))
        .expect("cannot write bindings.rs");
}
