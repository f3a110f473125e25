//! The static-memory audit: every buffer of a configuration by name, element type, count and
//! bytes, split into plan, state and scratch, with totals. A `const fn`, so a firmware can
//! assert its budget at compile time.

use crate::config::Config;
use crate::layout::{Layout, Region};
use crate::plan::Plan;
use core::fmt;

/// What a buffer is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    /// Built once, immutable.
    Plan,
    /// Carried between steps.
    State,
    /// Reused by every step.
    Scratch,
}

/// One buffer (or the sum of one kind of per-unit buffers).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Buffer {
    /// Name, `class.what`.
    pub name: &'static str,
    /// Plan, state or scratch.
    pub class: Class,
    /// Element type.
    pub element: &'static str,
    /// Elements.
    pub count: usize,
    /// Bytes.
    pub bytes: usize,
}

/// Number of entries of a [`Footprint`].
pub const BUFFERS: usize = 32;

/// Every buffer of a configuration.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Footprint {
    /// The buffers, plan first, then state, then scratch.
    pub buffers: [Buffer; BUFFERS],
}

const fn sum(regions: &[Region]) -> usize {
    let mut total = 0;
    let mut i = 0;
    while i < regions.len() {
        total += regions[i].len;
        i += 1;
    }
    total
}

const fn f32s(name: &'static str, class: Class, count: usize) -> Buffer {
    Buffer { name, class, element: "f32", count, bytes: 4 * count }
}

impl Footprint {
    /// The footprint of a configuration.
    pub const fn new(cfg: &Config) -> Footprint {
        let l = Layout::new(cfg);
        use Class::{Plan as P, Scratch as W, State as S};
        Footprint {
            buffers: [
                Buffer {
                    name: "plan.descriptor",
                    class: P,
                    element: "Plan",
                    count: 1,
                    bytes: core::mem::size_of::<Plan>(),
                },
                Buffer {
                    name: "plan.interpolation_index",
                    class: P,
                    element: "u32",
                    count: l.entries,
                    bytes: 4 * l.entries,
                },
                f32s("plan.interpolation_weights", P, 2 * l.entries),
                f32s("plan.subaperture_scale", P, sum(&l.subaperture_scale)),
                f32s("plan.noise_blocks", P, sum(&l.noise_blocks)),
                f32s("plan.alpha_prior", P, l.prior.len),
                f32s("plan.inverse_preconditioner", P, l.preconditioner.len),
                Buffer {
                    name: "plan.active_mask",
                    class: P,
                    element: "u8",
                    count: sum(&l.active),
                    bytes: sum(&l.active),
                },
                Buffer {
                    name: "plan.illuminated_mask",
                    class: P,
                    element: "u8",
                    count: sum(&l.illuminated),
                    bytes: sum(&l.illuminated),
                },
                Buffer {
                    name: "plan.fit_pupil_mask",
                    class: P,
                    element: "u8",
                    count: l.eval_mask.len,
                    bytes: l.eval_mask.len,
                },
                f32s("state.coefficients", S, l.coefficients.len),
                f32s("state.residual", S, l.residual.len),
                f32s("state.rhs", S, l.rhs.len),
                f32s("state.commands", S, l.commands.len),
                f32s("state.previous_commands", S, l.previous_commands.len),
                f32s("state.fit_commands", S, l.fit_commands.len),
                f32s("scratch.pcg_z", W, l.pcg_z.len),
                f32s("scratch.pcg_mz", W, l.pcg_mz.len),
                f32s("scratch.pcg_p", W, l.pcg_p.len),
                f32s("scratch.pcg_q", W, l.pcg_q.len),
                f32s("scratch.layer_grids", W, l.layer_grids.len),
                f32s("scratch.dot_partials", W, l.partials.len),
                f32s("scratch.layer_accumulators", W, sum(&l.layer_accumulator)),
                f32s("scratch.layer_wavelet", W, sum(&l.layer_wavelet) + sum(&l.layer_interp)),
                f32s("scratch.wfs_wavefronts", W, sum(&l.wfs_wavefront) + sum(&l.wfs_adjoint)),
                f32s("scratch.wfs_slopes", W, sum(&l.wfs_slopes)),
                f32s("scratch.wfs_interpolation", W, sum(&l.wfs_interp)),
                f32s("scratch.wfs_partials", W, sum(&l.wfs_partials)),
                f32s("scratch.wfs_cell_rows", W, sum(&l.wfs_cells)),
                f32s("scratch.dm_fitting", W, sum(&l.dm_fit) + sum(&l.dm_interp)),
                f32s("scratch.fit_pupil_grids", W, sum(&l.eval_target) + sum(&l.eval_wave) + sum(&l.eval_interp)),
                f32s(
                    "scratch.fit_cg",
                    W,
                    sum(&l.dm_adjoint_interp) + l.fit_r.len + l.fit_p.len + l.fit_q.len + l.fit_y.len,
                ),
            ],
        }
    }

    /// Total bytes of one class.
    pub const fn total(&self, class: Class) -> usize {
        let mut total = 0;
        let mut i = 0;
        while i < BUFFERS {
            let b = &self.buffers[i];
            if b.class as u8 == class as u8 {
                total += b.bytes;
            }
            i += 1;
        }
        total
    }

    /// Total bytes of everything.
    pub const fn total_bytes(&self) -> usize {
        self.total(Class::Plan) + self.total(Class::State) + self.total(Class::Scratch)
    }
}

impl fmt::Display for Footprint {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "{:<34} {:>5} {:>10} {:>12}", "buffer", "type", "count", "bytes")?;
        for class in [Class::Plan, Class::State, Class::Scratch] {
            for b in self.buffers.iter().filter(|b| b.class == class) {
                writeln!(f, "{:<34} {:>5} {:>10} {:>12}", b.name, b.element, b.count, b.bytes)?;
            }
            writeln!(f, "{:<34} {:>5} {:>10} {:>12}", "  total", "", "", self.total(class))?;
        }
        write!(f, "{:<34} {:>5} {:>10} {:>12}", "all", "", "", self.total_bytes())
    }
}
