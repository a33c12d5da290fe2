#![no_main]
// OBJ through tobj, unguarded (a tobj panic is a finding), then the bake's mesh validation.
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    if let Ok(m) = prt_io::mesh::obj::parse_obj(data) {
        prt_io_fuzz::check_mesh(m);
    }
});
