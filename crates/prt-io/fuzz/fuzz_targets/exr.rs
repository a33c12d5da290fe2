#![no_main]
// OpenEXR through the exr crate (header size limit, then a guarded decode).
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    // libfuzzer-sys aborts on every panic through its hook; a panic `guarded` reports as an
    // input error is not a finding: install the hook that silences those (once).
    prt_io::install_quiet_panic_hook();
    let r = prt_io::probe::exr::read_exr_bytes(std::path::Path::new("fuzz.exr"), data);
    prt_io_fuzz::strict(&r);
    if let Ok(img) = r {
        assert_eq!(img.pixels.len(), img.width * img.height);
    }
});
