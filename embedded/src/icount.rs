//! Instruction counts under QEMU's `-icount shift=0`, where virtual time advances exactly one
//! nanosecond per executed instruction and SysTick, clocked by the core clock, counts that
//! virtual time.
//!
//! QEMU models no cycles, so these are instructions, not cycles. A SysTick tick spans many
//! instructions, and how many differs per board: the calibration finds 80 on the lm3s6965evb
//! (QEMU clocks it at 12.5 MHz), 40 on the mps2-an386 (25 MHz) and 62.5 on the micro:bit
//! (16 MHz). So [`Counter::new`] calibrates SysTick on a loop of known length, 2·10⁷
//! instructions, and [`Counter::measure`] converts ticks at that rate and subtracts the cost
//! of measuring nothing (under one tick on every board). Counts are means over many
//! repetitions, so the tick's granularity vanishes.

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;

/// SysTick's largest reload: 24 bits.
const RELOAD: u32 = 0x00ff_ffff;
/// Iterations of the calibration loop (two instructions each).
const CALIBRATION_LOOPS: u32 = 10_000_000;

/// A calibrated instruction counter on SysTick.
pub struct Counter {
    syst: SYST,
    /// Instructions per 2^32 ticks, from the calibration.
    per_tick: u64,
    /// Ticks an empty measurement takes.
    overhead: u32,
}

impl Counter {
    /// Starts SysTick from the core clock and calibrates it.
    pub fn new(mut syst: SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.disable_interrupt();
        syst.enable_counter();
        let mut counter = Self {
            syst,
            per_tick: 0,
            overhead: 0,
        };
        let ticks = counter.ticks(|| spin(CALIBRATION_LOOPS));
        counter.per_tick = ((2 * u64::from(CALIBRATION_LOOPS)) << 32) / u64::from(ticks.max(1));
        counter.overhead = counter.ticks(|| ());
        counter
    }

    /// The count of a loop of exactly 2·10⁵ instructions (plus the few of its call): a check
    /// of the calibration that `embedded/run.sh` makes on every board.
    pub fn check(&mut self) -> u64 {
        self.measure(1, || spin(100_000))
    }

    /// SysTick ticks that `work` takes (it must take fewer than 2^24).
    fn ticks(&mut self, work: impl FnOnce()) -> u32 {
        self.syst.clear_current();
        let start = SYST::get_current();
        work();
        let end = SYST::get_current();
        start.wrapping_sub(end) & RELOAD
    }

    /// The mean instructions of one of the `repeats` operations that `work` performs.
    pub fn measure(&mut self, repeats: u32, work: impl FnOnce()) -> u64 {
        let ticks = self.ticks(work).saturating_sub(self.overhead);
        let instructions = (u64::from(ticks) * self.per_tick) >> 32;
        (instructions + u64::from(repeats) / 2) / u64::from(repeats.max(1))
    }
}

/// Exactly `2·loops` instructions (a subtract and a branch per loop), plus a few to enter.
#[inline(never)]
fn spin(loops: u32) {
    // SAFETY: the loop only decrements r0, a register declared as clobbered; it touches no
    // memory and no stack.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {0}, #1",
            "bne 2b",
            inout(reg) loops => _,
            options(nomem, nostack),
        );
    }
}
