//! The per-step code allocates nothing: a counting allocator (this test binary's global allocator,
//! counting per thread) sees no allocation while an instance steps.

use crate::support::cfg;
use mrasweep::engine::cpu::LANES_AVX512;
use mrasweep::model::Instance;
use mrasweep::model::block::gather;
use mrasweep::model::lanes::Portable;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

pub struct Counting;

thread_local! {
    static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations() -> u64 {
    ALLOCATIONS.with(|c| c.get())
}

#[test]
fn stepping_an_instance_or_a_block_allocates_nothing() {
    for sets in [
        &["sensors.u_noise_std_v=0.5", "sensors.i_noise_std_a=0.005", "trid.inj_amp_a=0.1"][..],
        &["observer.integrator=lpf", "trid.method=coupled", "controller.mode=observer_only"][..],
        &["controller.mode=vhz", "trid.method=paper_literal", "trid.literal_amp_wb=0.02"][..],
    ] {
        let c = cfg("paper", sets);
        let mut f64_inst = Instance::<f64>::new(&c, Vec::new());
        let mut f32_inst = Instance::<f32>::new(&c, Vec::new());
        let mut block = gather::<f64, LANES_AVX512, Portable>(&[&f64_inst, &f64_inst]);
        let before = allocations();
        for _ in 0..5000 {
            f64_inst.step();
            f32_inst.step();
            block.step();
        }
        assert_eq!(allocations() - before, 0, "{sets:?}: the step allocated");
        // the counter works: a Vec does allocate
        let v: Vec<u8> = Vec::with_capacity(16);
        assert!(allocations() > before, "counting allocator inactive");
        drop(v);
    }
}
