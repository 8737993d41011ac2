//! What tinyrl's firmwares share: printing, exiting with the peak stack, and (on a board)
//! counting instructions. Every example uses it so that the same file runs on a Cortex-M board
//! under QEMU (printing over semihosting) and on the host (printing to stdout), which is how
//! `embedded/run.sh` checks a board's lines against the host's.
//!
//! On a board it also supplies what a device crate would: the panic handler (it prints only
//! that there was a panic) and the interrupt vector table (one entry: no firmware here enables an
//! interrupt). Both are smaller than the defaults, which matters under a 12 KB budget.
#![no_std]

#[cfg(not(target_os = "none"))]
extern crate std;

#[cfg(target_os = "none")]
pub use semihosting::println;
#[cfg(not(target_os = "none"))]
pub use std::println;

#[cfg(target_os = "none")]
pub mod icount;

/// Ends the program with `code` (0 for success). On a board it first prints `stack <bytes>`,
/// the peak stack depth; on the host it prints nothing more.
pub fn exit(code: i32) -> ! {
    #[cfg(target_os = "none")]
    {
        Line::new().str("stack ").int(stack::peak() as i32).print();
        semihosting::process::exit(code)
    }
    #[cfg(not(target_os = "none"))]
    std::process::exit(code)
}

/// One line of output built without `core::fmt`, whose machinery (padding, integer and
/// `Display` code) costs about 1.5 KB of flash: what `grid-agent` cannot afford. Text past
/// `Line::CAPACITY` bytes is dropped.
///
/// `Line::new().str("return ").int(-7).str(" bits ").hex(0xc01c).print()` prints
/// `return -7 bits 000000000000c01c`.
pub struct Line {
    buf: [u8; Line::CAPACITY],
    len: usize,
}

impl Line {
    /// Bytes a line holds.
    pub const CAPACITY: usize = 96;

    /// An empty line.
    pub const fn new() -> Self {
        Self {
            buf: [0; Self::CAPACITY],
            len: 0,
        }
    }

    /// Appends `text`.
    pub fn str(&mut self, text: &str) -> &mut Self {
        self.bytes(text.as_bytes())
    }

    fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        for &b in bytes {
            if self.len < Self::CAPACITY {
                self.buf[self.len] = b;
                self.len += 1;
            }
        }
        self
    }

    /// Appends `n` in decimal, by subtracting powers of ten: a Cortex-M0 has no divide
    /// instruction, and the software division would cost 400 bytes.
    pub fn int(&mut self, n: i32) -> &mut Self {
        if n < 0 {
            self.str("-");
        }
        let mut rest = n.unsigned_abs();
        let mut started = false;
        for power in [
            1_000_000_000,
            100_000_000,
            10_000_000,
            1_000_000,
            100_000,
            10_000,
            1_000,
            100,
            10,
            1,
        ] {
            let mut digit = b'0';
            while rest >= power {
                rest -= power;
                digit += 1;
            }
            started |= digit != b'0' || power == 1;
            if started {
                self.bytes(&[digit]);
            }
        }
        self
    }

    /// Appends `n` as 16 lower-case hexadecimal digits (the bits of an `f64`, say).
    pub fn hex(&mut self, n: u64) -> &mut Self {
        let mut digits = [0u8; 16];
        for (i, d) in digits.iter_mut().enumerate() {
            let nibble = (n >> (60 - 4 * i)) as u8 & 0xf;
            *d = if nibble < 10 {
                b'0' + nibble
            } else {
                b'a' + nibble - 10
            };
        }
        self.bytes(&digits)
    }

    /// Appends `episode I return R bits B`: an episode's return as a whole number (every
    /// return of the gridworld and of Acrobot is one) and the bits of the `f64`, exactly as
    /// `tinyrl play` prints it.
    pub fn episode(&mut self, index: u32, total: f64) -> &mut Self {
        self.str("episode ")
            .int(index as i32)
            .str(" return ")
            .int(total as i32)
            .str(" bits ")
            .hex(total.to_bits())
    }

    /// Prints the line and a newline.
    pub fn print(&mut self) {
        self.bytes(b"\n");
        let text = &self.buf[..self.len];
        #[cfg(target_os = "none")]
        if let Ok(mut out) = semihosting::io::stdout() {
            let _ = semihosting::io::Write::write_all(&mut out, text);
        }
        #[cfg(not(target_os = "none"))]
        let _ = std::io::Write::write_all(&mut std::io::stdout(), text);
    }
}

impl Default for Line {
    fn default() -> Self {
        Self::new()
    }
}

/// Prints `panic` and exits with status 101. Neither the message nor the location is
/// printed: the location strings (whole source paths) and the formatting code that the
/// core's bounds checks would then need cost 2 KB of `grid-agent`'s flash and 4 KB of the
/// self-test's. Every example runs unchanged on the host, which prints both.
#[cfg(target_os = "none")]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    Line::new().str("panic").print();
    semihosting::process::exit(101)
}

/// The interrupt vector table: one entry (cortex-m-rt requires one), the default handler. No
/// firmware here enables an interrupt; cortex-m-rt's own table would have 240 (960 bytes).
#[cfg(target_os = "none")]
#[doc(hidden)]
#[unsafe(link_section = ".vector_table.interrupts")]
#[unsafe(no_mangle)]
pub static __INTERRUPTS: [unsafe extern "C" fn(); 1] = [{
    unsafe extern "C" {
        fn DefaultHandler();
    }
    DefaultHandler
}];

/// Peak stack measurement.
///
/// cortex-m-rt's `paint-stack` feature fills the stack region (`_stack_end` up to
/// `_stack_start`, the top of RAM) with [`cortex_m_rt::STACK_PAINT_VALUE`] before `main`. The
/// stack grows down, so the lowest word that no longer holds the paint marks the deepest point
/// it reached.
#[cfg(target_os = "none")]
pub mod stack {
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
            // cortex-m-rt reserves for the stack; reading it is always defined. No safe API
            // reads raw RAM.
            if unsafe { word.read_volatile() } != STACK_PAINT_VALUE {
                break;
            }
            word = word.wrapping_add(1);
        }
        top as usize - word as usize
    }
}
