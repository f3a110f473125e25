//! The catalogue of bad input and faults, and what fewha does for each (a documentation
//! module: the behaviour lives in [`crate::reconstructor`], [`crate::Config::validate`] and the
//! solver; each entry names the test that shows it).
//!
//! The rule: nothing in the real-time step panics or allocates. Every problem either returns
//! an [`Error`](crate::Error) before anything is touched, or produces a reported bad frame
//! ([`Frame::Bad`](crate::Frame)) with the mirror commands held at their last good values.
//!
//! | input or fault | result | state afterwards | test |
//! |---|---|---|---|
//! | NaN or ±inf slope on an active subaperture | `Ok`, `Bad(NonFiniteSlope { wfs, index })` (the first one, in sensor then slope order) | untouched, bit for bit | `tests/bad_input.rs` |
//! | anything (NaN, inf, huge) on an inactive subaperture | `Ok`, `Good`; the value is never read | as if it were 0 | `tests/bad_input.rs` |
//! | a whole sensor missing (all NaN) | `Bad(NonFiniteSlope)` naming its first active slope | untouched | `tests/catalogue.rs` |
//! | finite but absurdly large slopes (overflow inside the step) | `Bad(Breakdown(NonFinite))` or `Bad(NonFiniteCommand)` | warm start reset (c = r = b = fit = 0), commands held | `tests/catalogue.rs`, `tests/gpu.rs` |
//! | a frame of the wrong length, scratch or state of the wrong length | `Err(BufferLength { buffer, expected, found })` | untouched | `tests/validation.rs` |
//! | a state made for another plan | `Err(PlanMismatch { buffer: "state" })` | untouched | `tests/validation.rs` |
//! | PCG breakdown: `rho` or `mu` not finite, `rho < 0`, denominator `<= 0` or not finite | `Bad(Breakdown(NonFinite / NonPositive { iteration }))`, found before c or r are touched | warm start reset, commands held | `tests/catalogue.rs` (overflow gives `NonFinite`; M is SPD, so `NonPositive` needs corrupted plan data) |
//! | `rho = 0` (the residual is exactly zero) | `Good`: a converged solve stops early | normal | `tests/catalogue.rs` |
//! | a non-finite mirror command after the control law | `Bad(NonFiniteCommand { index })` | warm start reset, commands held | a safety net: overflowing inputs trip the PCG checks first (`tests/catalogue.rs`) |
//! | the least-squares fit's CG: `(p, q)` not positive or not finite, `(r, r)` not finite | the CG stops with its last iterate; a non-finite result becomes `NonFiniteCommand` | as above | `tests/fitting.rs` (the stop), `tests/catalogue.rs` (overflow) |
//! | gain or iterations out of range at run time ([`Plan::step_with`](crate::Plan::step_with)) | `Err(InvalidParameter)` naming `step.gain` or `step.iterations` | untouched | `tests/catalogue.rs` |
//! | any configuration parameter out of range | `Err(InvalidParameter { field, reason })` naming the field (`control.gain`, `solver.iterations`, `wfs[2].noise_sigma`, ...), from [`Config::validate`](crate::Config::validate) and [`Plan::new`](crate::Plan::new) | no plan | `tests/validation.rs` (98 cases), `tests/fuzz.rs` |
//! | a geometry whose footprint leaves a grid | `Err(FootprintOutsideGrid { source, target, extent, limit })` | no plan | `tests/validation.rs` |
//! | malformed or truncated scenario TOML, FITS or `.npy` (host) | `FileError` with the path and the reason; nothing written | — | `fewha-host/tests/files.rs`, `fewha-host/tests/cli.rs` |
//!
//! **Recovery.** After a bad frame that reset the warm start, the next good frame starts the
//! PCG cold from c = 0 (the warm restart then sets r = b exactly, since b_old = 0), and the
//! mirrors continue from their held commands through the control law; no other state needs
//! resetting. A rejected non-finite slope resets nothing: the next good frame continues warm.
//! Measured by `cargo xtask soak` (10^5 closed-loop steps, 100 injected faults, 33 resets):
//! the residual slopes the sensors see are back within 1 % of a fault-free run at most 3
//! steps after a reset (the soak fails beyond 50). The commands keep differing from the
//! fault-free run in modes no sensor sees, which the warm start carries.
//!
//! **Monitoring.** [`Plan::residual_drift`](crate::Plan::residual_drift) computes
//! `||(b - M c) - r|| / ||b||` between steps (one application of M in the scratch); it never
//! changes the loop's results. The soak measured at most 1.1e-3 over 10^5 steps.
