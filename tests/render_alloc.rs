//! Contract: once warmed up, rendering a frame allocates nothing — `Renderer::render`,
//! `Renderer::render_chw` and `Image::write_chw_f32`, with and without supersampling.
//!
//! A counting global allocator tallies the allocations made on the current thread.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use rearrange::render::{Camera, Image, Renderer};

mod render_common;

struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: same contract as the caller's.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|n| n.set(n.get() + 1));
        // SAFETY: same contract as the caller's.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(|n| n.get())
}

#[test]
fn rendering_allocates_nothing_after_warm_up() {
    let states = [render_common::canonical(), render_common::cluttered()];
    for ss in [1, 2] {
        let mut r = Renderer::try_new(Camera::oblique_default(), 128, 128, ss).unwrap();
        let mut img = Image::new(128, 128);
        let mut chw = vec![0.0f32; 3 * 128 * 128];
        // Warm-up: the largest scene once through each path.
        for s in &states {
            r.render(s, &mut img);
            r.render_chw(s, &mut chw);
        }
        let before = allocations();
        for _ in 0..3 {
            for s in &states {
                r.render(s, &mut img);
                img.write_chw_f32(&mut chw);
                r.render_chw(s, &mut chw);
            }
        }
        assert_eq!(allocations() - before, 0, "supersampling {ss}");
    }
    // The counter does count (the assertion above is not vacuous).
    let before = allocations();
    let v = vec![0u8; 1000];
    std::hint::black_box(&v);
    assert!(allocations() > before);
}
