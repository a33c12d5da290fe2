#![no_main]
// OFF (our parser), then the bake's mesh validation.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(m) = prt_io::mesh::off::parse_off(&String::from_utf8_lossy(data)) {
        prt_io_fuzz::check_mesh(m);
    }
});
