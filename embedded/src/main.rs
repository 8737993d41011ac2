//! tinyrl's self-test as Cortex-M firmware.
//!
//! Runs [`tinyrl::selftest::run`] and prints, over semihosting, one line per part and the
//! summary — exactly the lines `tinyrl selftest --size <size>` prints on the host — then
//! `stack <bytes>`, the peak stack depth, and exits with status 0 (1 if a part failed).
//! No allocator is linked: everything lives on the stack or in the `static` below.
//!
//! The board is a cargo feature (see `build.rs`); `embedded/run.sh` builds and runs each one
//! under QEMU.
#![no_std]
#![no_main]

use core::cell::RefCell;
use cortex_m::interrupt::{self, Mutex};
use cortex_m_rt::entry;
use semihosting::{println, process};
use tinyrl::selftest::{self, Size};

/// The workload size per board, and storage for exactly that: the micro:bit has 16 KB of RAM
/// and the slowest core.
#[cfg(feature = "microbit")]
const SIZE: Size = Size::Small;
#[cfg(feature = "microbit")]
type Storage = selftest::SmallStorage;
#[cfg(not(feature = "microbit"))]
const SIZE: Size = Size::Full;
#[cfg(not(feature = "microbit"))]
type Storage = selftest::Storage;

/// The self-test's buffers (MCTS pools, weights), in `.bss` (all-zero, so they cost no
/// flash). A `Mutex` keeps the access safe; the firmware has no interrupts, so the critical
/// section costs nothing.
static STORAGE: Mutex<RefCell<Storage>> = Mutex::new(RefCell::new(Storage::new()));

#[entry]
fn main() -> ! {
    let result = interrupt::free(|cs| {
        let mut storage = STORAGE.borrow(cs).borrow_mut();
        selftest::run(SIZE, &mut storage, |part| println!("{part}"))
    });
    let code = match result {
        Ok(summary) => {
            println!("{summary}");
            0
        }
        Err(error) => {
            // Only the part's name: `error`'s `Display` would format floats, and that code
            // (about 20 KB) would outweigh the rest of the firmware. The host prints the cause.
            match error.env {
                Some(env) => println!("error part {}/{env} failed", error.part),
                None => println!("error part {} failed", error.part),
            }
            1
        }
    };
    println!("stack {}", stack::peak());
    process::exit(code)
}

/// Peak stack measurement.
///
/// cortex-m-rt's `paint-stack` feature fills the stack region (`_stack_end` up to
/// `_stack_start`, the top of RAM) with [`cortex_m_rt::STACK_PAINT_VALUE`] before `main`. The
/// stack grows down, so the lowest word that no longer holds the paint marks the deepest point
/// it reached.
mod stack {
    use cortex_m_rt::STACK_PAINT_VALUE;

    unsafe extern "C" {
        /// Lowest address of the stack region (just above `.bss`), from `link.x`.
        static _stack_end: u32;
        /// Highest address of the stack region (the initial stack pointer), from `link.x`.
        static _stack_start: u32;
    }

    /// Bytes of stack used so far at the deepest point.
    pub fn peak() -> usize {
        let bottom = (&raw const _stack_end).cast::<u32>();
        let top = (&raw const _stack_start).cast::<u32>();
        let mut word = bottom;
        while word < top {
            // SAFETY: `word` is 4-aligned and lies in `[_stack_end, _stack_start)`, RAM that
            // cortex-m-rt reserves for the stack; reading it is always defined. It is the only
            // unsafe code in the firmware, and unavoidable: no safe API reads raw RAM.
            if unsafe { word.read_volatile() } != STACK_PAINT_VALUE {
                break;
            }
            word = word.wrapping_add(1);
        }
        top as usize - word as usize
    }
}
