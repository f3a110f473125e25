//! The `fewha` command line: `simulate` (the default: the MAORY closed loop), `reconstruct`
//! (an offline solve from a slope file) and `preset` (print or list the built-in scenarios).

//!
//! The application around the fewha-host library: the command line ([`cli`]), the
//! benchmarks ([`bench`]) and the run directory's pictures ([`pictures`], drawn by
//! [`plots`]). Everything it computes, reads or writes as data is the library's.

mod bench;
mod cli;
mod pictures;
mod plots;

use std::process::ExitCode;

fn main() -> ExitCode {
    cli::main()
}
