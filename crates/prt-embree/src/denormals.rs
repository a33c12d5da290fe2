//! Flush-to-zero (FTZ) and denormals-are-zero (DAZ) for Embree's traversal.
//!
//! Embree's documentation asks every thread that calls `rtcIntersect*`/`rtcOccluded*` to set
//! both MXCSR bits: denormal arithmetic in the SIMD traversal is slow (microcode assists) and the
//! kernels are written for flushed values. MXCSR is per thread and belongs to the caller: the mode
//! also flushes denormal f32/f64 results of every other SSE operation on the thread.
//!
//! - [`EmbreeTracer`](crate::EmbreeTracer) enters a [`FlushDenormals`] scope around every query
//!   and batch (and its build): FTZ and DAZ are on while Embree and the kernel callbacks run,
//!   and the caller's MXCSR is restored when the call returns. A caller's thread is never left
//!   changed, and the bake's rayon workers have the mode whenever they trace, whatever pool runs
//!   them. When the bits are already set the scope only reads MXCSR.
//! - [`set_flush_denormals_on_this_thread`] is the explicit opt-in for code that calls Embree's
//!   raw API itself (a harness over [`EmbreeTracer::raw_scene`](crate::EmbreeTracer::raw_scene)):
//!   it sets both bits on the current thread and leaves them set.
//!
//! On targets other than x86/x86_64 these are no-ops.

/// MXCSR bit 15: flush denormal results to zero.
pub const MXCSR_FTZ: u32 = 1 << 15;
/// MXCSR bit 6: treat denormal inputs as zero.
pub const MXCSR_DAZ: u32 = 1 << 6;

/// The current thread's MXCSR (0 on other architectures).
#[inline]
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

/// Loads `v` into the current thread's MXCSR.
///
/// `v` must be an MXCSR value read on this machine with some mode bits changed (reserved bits
/// as read): [`mxcsr`] plus or minus [`MXCSR_FTZ`] and [`MXCSR_DAZ`].
#[inline]
fn set_mxcsr(v: u32) {
    #[cfg(any(target_arch = "x86_64", target_arch = "x86"))]
    {
        // SAFETY: `ldmxcsr` loads MXCSR from a live local `u32`. Every caller passes a value
        // read by `stmxcsr` with only the FTZ/DAZ mode bits changed (no reserved bit set, so no
        // #GP); it alters the floating-point mode of this thread only, which is the intent.
        unsafe {
            std::arch::asm!("ldmxcsr [{}]", in(reg) &v as *const u32, options(nostack, preserves_flags, readonly));
        }
    }
    #[cfg(not(any(target_arch = "x86_64", target_arch = "x86")))]
    {
        let _ = v;
    }
}

/// Sets FTZ and DAZ on the current thread and leaves them set: the opt-in for callers of
/// Embree's raw API (the tracer needs no call, see the module docs).
pub fn set_flush_denormals_on_this_thread() {
    set_mxcsr(mxcsr() | MXCSR_FTZ | MXCSR_DAZ);
}

/// FTZ and DAZ on the current thread for the life of this value; the MXCSR found on entry is
/// restored on drop. Not `Send`: MXCSR is per thread.
#[must_use = "the mode is restored when the scope is dropped"]
pub struct FlushDenormals {
    /// The MXCSR to restore, `None` when the bits were already set (nothing to undo).
    saved: Option<u32>,
    _not_send: std::marker::PhantomData<*const ()>,
}

impl FlushDenormals {
    /// Sets FTZ and DAZ unless both already are.
    #[inline]
    pub fn enter() -> Self {
        let old = mxcsr();
        let want = old | MXCSR_FTZ | MXCSR_DAZ;
        let saved =
            (cfg!(any(target_arch = "x86_64", target_arch = "x86")) && want != old).then(|| {
                set_mxcsr(want);
                old
            });
        FlushDenormals {
            saved,
            _not_send: std::marker::PhantomData,
        }
    }
}

impl Drop for FlushDenormals {
    #[inline]
    fn drop(&mut self) {
        if let Some(old) = self.saved {
            set_mxcsr(old);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scope_sets_both_bits_flushes_and_restores() {
        std::thread::spawn(|| {
            let before = mxcsr();
            assert_eq!(
                before & (MXCSR_FTZ | MXCSR_DAZ),
                0,
                "a fresh thread starts IEEE"
            );
            {
                let _scope = FlushDenormals::enter();
                assert_eq!(mxcsr() & (MXCSR_FTZ | MXCSR_DAZ), MXCSR_FTZ | MXCSR_DAZ);
                // DAZ: a denormal input reads as 0, so 2 * tiny is 0 rather than 2.8e-45.
                let tiny = std::hint::black_box(f32::from_bits(1));
                assert_eq!(std::hint::black_box(tiny * 2.0), 0.0);
            }
            assert_eq!(mxcsr(), before, "the caller's MXCSR is restored");
            let tiny = std::hint::black_box(f32::from_bits(1));
            assert_eq!(std::hint::black_box(tiny * 2.0), f32::from_bits(2));
            // The opt-in leaves the bits set, and a scope inside it leaves them so.
            set_flush_denormals_on_this_thread();
            drop(FlushDenormals::enter());
            assert_eq!(mxcsr() & (MXCSR_FTZ | MXCSR_DAZ), MXCSR_FTZ | MXCSR_DAZ);
        })
        .join()
        .unwrap();
    }
}
