#![no_main]
// PLY through ply-rs, unguarded (a ply-rs panic is a finding), then the bake's mesh validation.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(m) = prt_io::mesh::ply::parse_ply(data) {
        prt_io_fuzz::check_mesh(m);
    }
});
