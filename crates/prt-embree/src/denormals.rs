//! Flush-to-zero (FTZ) and denormals-are-zero (DAZ) for Embree's traversal.
//!
//! Embree's documentation asks every thread that calls `rtcIntersect*`/`rtcOccluded*` to set
//! both MXCSR bits: denormal arithmetic in the SIMD traversal is slow (microcode assists) and the
//! kernels are written for flushed values. MXCSR is per thread, so this is set per worker thread:
//!
//! - [`EmbreeTracer`](crate::EmbreeTracer) calls [`ensure_thread`] before every Embree query: a
//!   thread-local flag makes that one MXCSR write per thread, the first time the thread traces.
//!   The bake's rayon workers therefore get it on their first ray, whatever pool runs them.
//! - [`set_on_rayon_pool`] sets it up front on every thread of the current rayon pool (to have
//!   it in place before timing, for example).
//!
//! The mode is left on: it also flushes denormal f32/f64 results of other SSE arithmetic on that
//! thread, which changes values below ~1e-38 (f32) or ~1e-308 (f64) only.
//! On targets other than x86/x86_64 these are no-ops.

use std::cell::Cell;

/// MXCSR bit 15: flush denormal results to zero.
pub const MXCSR_FTZ: u32 = 1 << 15;
/// MXCSR bit 6: treat denormal inputs as zero.
pub const MXCSR_DAZ: u32 = 1 << 6;

thread_local! {
    static SET: Cell<bool> = const { Cell::new(false) };
}

/// The current thread's MXCSR (0 on other architectures).
pub fn mxcsr() -> u32 {
    #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
    {
        let mut v: u32 = 0;
        // SAFETY: `stmxcsr` stores the 32-bit MXCSR to the given address, a live local `u32`;
        // it has no other effect. SSE is part of the x86_64 baseline (and required by Embree).
        unsafe {
            std::arch::asm!("stmxcsr [{}]", in(reg) &mut v as *mut u32, options(nostack, preserves_flags));
        }
        v
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "x86")))]
    {
        0
    }
}

/// Sets FTZ and DAZ on the current thread now.
pub fn set_current_thread() {
    #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
    {
        let v = mxcsr() | MXCSR_FTZ | MXCSR_DAZ;
        // SAFETY: `ldmxcsr` loads MXCSR from a live local `u32`. The value is the current MXCSR
        // with two mode bits set (no reserved bit changes, so no #GP); it alters floating-point
        // rounding of denormals on this thread only, which is the documented intent.
        unsafe {
            std::arch::asm!("ldmxcsr [{}]", in(reg) &v as *const u32, options(nostack, preserves_flags, readonly));
        }
    }
    SET.with(|s| s.set(true));
}

/// Sets FTZ and DAZ on the current thread unless this module already did.
#[inline]
pub fn ensure_thread() {
    if !SET.with(|s| s.get()) {
        set_current_thread();
    }
}

/// Sets FTZ and DAZ on every thread of the current rayon pool (and the calling thread).
pub fn set_on_rayon_pool() {
    rayon::broadcast(|_| set_current_thread());
    set_current_thread();
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sets_both_bits_and_flushes() {
        std::thread::spawn(|| {
            assert_eq!(
                mxcsr() & (MXCSR_FTZ | MXCSR_DAZ),
                0,
                "a fresh thread starts IEEE"
            );
            ensure_thread();
            assert_eq!(mxcsr() & (MXCSR_FTZ | MXCSR_DAZ), MXCSR_FTZ | MXCSR_DAZ);
            // DAZ: a denormal input reads as 0, so 2 * tiny is 0 rather than 2.8e-45.
            let tiny = std::hint::black_box(f32::from_bits(1));
            assert_eq!(std::hint::black_box(tiny * 2.0), 0.0);
        })
        .join()
        .unwrap();
    }
}
