//! Starting cores through the Arm Power State Coordination Interface.

/// PSCI `CPU_ON` (SMC64 function id).
const CPU_ON: u64 = 0xC400_0003;

/// How the PSCI firmware is called.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Conduit {
    /// `hvc #0` (QEMU `virt` booted at EL1).
    Hvc,
    /// `smc #0` (a secure monitor, as on most boards).
    Smc,
}

/// Starts the core with MPIDR affinity `target` at the physical address `entry` with
/// `context` in its x0. 0 on success, a negative PSCI code otherwise (-2: invalid parameters,
/// for example no such core; -4: already on).
///
/// # Safety
/// `entry` must be code that sets up the new core (its stack first) before it runs Rust.
pub unsafe fn cpu_on(conduit: Conduit, target: u64, entry: u64, context: u64) -> i64 {
    let mut result = CPU_ON;
    // The call through `$instruction`: x0..x3 in, x0 out; SMCCC 1.0 leaves x1..x17
    // unpredictable.
    macro_rules! call {
        ($instruction:literal) => {
            core::arch::asm!(
                $instruction,
                inout("x0") result,
                inout("x1") target => _,
                inout("x2") entry => _,
                inout("x3") context => _,
                out("x4") _, out("x5") _, out("x6") _, out("x7") _, out("x8") _, out("x9") _,
                out("x10") _, out("x11") _, out("x12") _, out("x13") _, out("x14") _, out("x15") _,
                out("x16") _, out("x17") _,
                options(nostack)
            )
        };
    }
    // SAFETY: the PSCI call itself; the caller vouches for `entry`.
    unsafe {
        match conduit {
            Conduit::Hvc => call!("hvc #0"),
            Conduit::Smc => call!("smc #0"),
        }
    }
    result as i64
}
