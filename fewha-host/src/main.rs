//! The `fewha` command line: `simulate` (the default: the MAORY closed loop), `reconstruct`
//! (an offline solve from a slope file) and `preset` (print or list the built-in scenarios).

use std::process::ExitCode;

fn main() -> ExitCode {
    fewha_host::cli::main()
}
