//! tinyrl's self-test as Cortex-M firmware.
//!
//! Runs [`tinyrl::selftest::run`] and prints, over semihosting, one line per part and the
//! summary — exactly the lines of the `Display` impls of [`selftest::Part`] and
//! [`selftest::Summary`] that `tinyrl selftest --size <size>` prints on the host, written with
//! [`Line`] because `core::fmt` would cost 1.4 KB of flash (`run.sh` checks they agree) — then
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
use tinyrl::env::EnvId;
use tinyrl::selftest::{self, Size};
use tinyrl_firmware::Line;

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

/// Appends `name` or `name/env`.
fn named<'l>(line: &'l mut Line, name: &str, env: Option<EnvId>) -> &'l mut Line {
    line.str(name);
    if let Some(env) = env {
        line.str("/").str(env.name());
    }
    line
}

#[entry]
fn main() -> ! {
    let result = interrupt::free(|cs| {
        // `try_`: no panic path (and its formatting code) for a borrow that cannot fail.
        let Ok(mut storage) = STORAGE.borrow(cs).try_borrow_mut() else {
            tinyrl_firmware::exit(1)
        };
        selftest::run(SIZE, &mut storage, |part| {
            named(Line::new().str("part "), part.name, part.env)
                .str(" ")
                .hex(part.digest)
                .print();
        })
    });
    let code = match result {
        Ok(summary) => {
            Line::new()
                .str("summary ")
                .str(summary.size.name())
                .str(" parts=")
                .int(summary.parts as i32)
                .str(" digest=")
                .hex(summary.digest)
                .print();
            0
        }
        Err(error) => {
            // Only the part's name: `error`'s `Display` would format floats, and that code
            // (about 20 KB) would outweigh the rest of the firmware. The host prints the cause.
            named(Line::new().str("error part "), error.part, error.env)
                .str(" failed")
                .print();
            1
        }
    };
    tinyrl_firmware::exit(code)
}
