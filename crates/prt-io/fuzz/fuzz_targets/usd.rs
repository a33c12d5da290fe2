#![no_main]
// USD through openusd 0.6.0, which reads paths only: the first byte picks the extension (usda,
// usdc, usdz), the rest is written to a temporary file. `read_scene` guards openusd with
// catch_unwind (a panic becomes an input error): what is fuzzed here is what the CLI does, plus
// hangs, aborts and memory blow-ups, which no guard catches.
use std::io::Write;

libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    // libfuzzer-sys aborts on every panic through its hook; a panic `guarded` reports as an
    // input error is not a finding: install the hook that silences those (once).
    prt_io::install_quiet_panic_hook();
    let Some((&sel, body)) = data.split_first() else { return };
    let ext = ["usda", "usdc", "usdz"][sel as usize % 3];
    let Ok(mut f) = tempfile::Builder::new().suffix(&format!(".{ext}")).tempfile() else { return };
    if f.write_all(body).is_err() {
        return;
    }
    let r = prt_io::usd::read_scene(f.path(), None);
    prt_io_fuzz::strict(&r);
    if let Ok(s) = r {
        prt_io_fuzz::check_scene(s);
    }
});
