//! Output and exit through Arm semihosting (`hlt #0xf000`, QEMU `-semihosting`).

use core::fmt::{self, Write};
use core::sync::atomic::{AtomicBool, Ordering};

const SYS_WRITE0: u64 = 0x04;
const SYS_EXIT: u64 = 0x18;
const ADP_STOPPED_APPLICATION_EXIT: u64 = 0x20026;

fn call(op: u64, arg: u64) -> u64 {
    let result;
    // SAFETY: the semihosting trap; `arg` points to memory that stays valid for the call.
    unsafe { core::arch::asm!("hlt #0xf000", inout("x0") op => result, in("x1") arg, options(nostack)) };
    result
}

/// One line of at most 511 bytes, NUL-terminated for SYS_WRITE0 (longer lines are cut).
struct Line {
    buf: [u8; 512],
    len: usize,
}

impl Write for Line {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        for &b in s.as_bytes() {
            if self.len < self.buf.len() - 2 {
                self.buf[self.len] = b;
                self.len += 1;
            }
        }
        Ok(())
    }
}

/// Serialises lines from several cores.
static BUSY: AtomicBool = AtomicBool::new(false);

/// Prints `args` and a newline.
pub fn print_fmt(args: fmt::Arguments) {
    let mut line = Line { buf: [0; 512], len: 0 };
    let _ = line.write_fmt(args);
    line.buf[line.len] = b'\n';
    line.buf[line.len + 1] = 0;
    while BUSY.swap(true, Ordering::Acquire) {
        core::hint::spin_loop();
    }
    call(SYS_WRITE0, line.buf.as_ptr() as u64);
    BUSY.store(false, Ordering::Release);
}

/// `println!` over semihosting.
#[macro_export]
macro_rules! println {
    ($($arg:tt)*) => { $crate::semihosting::print_fmt(format_args!($($arg)*)) };
}

/// Ends the emulation with `code` (0: success).
pub fn exit(code: u64) -> ! {
    let block = [ADP_STOPPED_APPLICATION_EXIT, code];
    call(SYS_EXIT, block.as_ptr() as u64);
    loop {
        core::hint::spin_loop();
    }
}
