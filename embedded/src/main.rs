//! tinyrl's self-test as Cortex-M firmware.
//!
//! Runs [`tinyrl::selftest::run`] and prints, over semihosting, one line per part and the
//! summary — exactly the lines `tinyrl selftest --size <size>` prints on the host — then
//! `stack <bytes>`, the peak stack depth ([`tinyrl_firmware::exit`]), and exits with status 0
//! (1 if a part failed).
//! No allocator is linked: everything lives on the stack or in the `static` below.
//!
//! The board is a cargo feature (see `build.rs`); `embedded/run.sh` builds and runs each one
//! under QEMU.
#![no_std]
#![no_main]

use core::cell::RefCell;
use cortex_m::interrupt::{self, Mutex};
use cortex_m_rt::entry;
use tinyrl::selftest::{self, Size};
use tinyrl_firmware::println;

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
    tinyrl_firmware::exit(code)
}
