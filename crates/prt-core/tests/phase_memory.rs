//! Peak memory per phase (`prt_core::bake::memory`): its own test binary, so that no other test
//! of the same process allocates or resets the high-water mark meanwhile.

use prt_core::bake::memory::{current_rss, peak_rss, PhasePeak};

#[test]
fn a_phase_that_allocates_shows_in_its_peak() {
    if peak_rss() == 0 {
        return; // no /proc (not Linux): nothing is measured, as documented
    }
    let base = current_rss();
    let phase = PhasePeak::start();
    let big = vec![1u8; 64 << 20];
    std::hint::black_box(&big);
    drop(big);
    let peak = phase.end();
    // The 64 MiB were resident during the phase: the peak holds them after the free. Linux
    // batches RSS counters per thread (a few hundred KiB), hence the 4 MiB slack.
    assert!(
        peak + (4 << 20) >= base + (64 << 20),
        "peak {peak}, base {base}"
    );
    // A new phase starts from the current resident set, not the old peak.
    let quiet = PhasePeak::start().end();
    assert!(quiet + (32 << 20) < peak, "{quiet} vs {peak}");
}
