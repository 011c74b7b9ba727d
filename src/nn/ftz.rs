//! Flush-to-zero / denormals-are-zero for the hot loops.
//!
//! Subnormal floats are 10–100× slower on x86. Every kernel task holds an [`FtzGuard`], which
//! sets the MXCSR FTZ and DAZ bits on the current thread and restores the previous mode when
//! dropped, so code sharing the rayon pool (physics, rendering) is not affected. The mode is the
//! same on every thread, so results stay bit-identical whatever the thread count.

/// Sets FTZ + DAZ on this thread for its lifetime (no-op on other architectures).
pub struct FtzGuard {
    #[cfg(target_arch = "x86_64")]
    saved: u32,
}

#[cfg(target_arch = "x86_64")]
const FTZ_DAZ: u32 = 0x8040;

impl FtzGuard {
    #[allow(clippy::new_without_default)]
    #[inline]
    pub fn new() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            let saved = read_mxcsr();
            if saved & FTZ_DAZ != FTZ_DAZ {
                write_mxcsr(saved | FTZ_DAZ);
            }
            FtzGuard { saved }
        }
        #[cfg(not(target_arch = "x86_64"))]
        FtzGuard {}
    }
}

impl Drop for FtzGuard {
    #[inline]
    fn drop(&mut self) {
        #[cfg(target_arch = "x86_64")]
        if self.saved & FTZ_DAZ != FTZ_DAZ {
            write_mxcsr(self.saved);
        }
    }
}

/// `rayon::join` with an [`FtzGuard`] on each side: a side may be stolen by a thread that has
/// not set the mode, and DAZ changes even comparisons of subnormals, so every kernel join of the
/// crate goes through here.
pub fn join<A, B, RA, RB>(a: A, b: B) -> (RA, RB)
where
    A: FnOnce() -> RA + Send,
    B: FnOnce() -> RB + Send,
    RA: Send,
    RB: Send,
{
    rayon::join(
        || {
            let _ftz = FtzGuard::new();
            a()
        },
        || {
            let _ftz = FtzGuard::new();
            b()
        },
    )
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn read_mxcsr() -> u32 {
    let mut v: u32 = 0;
    // SAFETY: stmxcsr stores the 32-bit MXCSR register to the given, valid, writable address.
    unsafe { core::arch::asm!("stmxcsr [{}]", in(reg) &mut v, options(nostack, preserves_flags)) };
    v
}

#[cfg(target_arch = "x86_64")]
#[inline]
fn write_mxcsr(v: u32) {
    // SAFETY: ldmxcsr loads MXCSR from a valid address; only the FTZ/DAZ bits change, which
    // alter floating-point results only for subnormal numbers.
    unsafe {
        core::arch::asm!("ldmxcsr [{}]", in(reg) &v, options(nostack, preserves_flags, readonly))
    };
}
