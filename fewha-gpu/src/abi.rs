//! The shader interface, written once: everything the Rust side and the WGSL kernels must agree
//! on. The word offsets of the descriptor records and of the status and scalar blocks, the
//! shared constants (workgroup sizes, the reduction block, the filter layout, `NONE`), the
//! buffer bindings, the argument struct of every kernel and the kernel list itself.
//!
//! [`wgsl`] renders all of it as WGSL declarations; the committed `generated.wgsl` is that
//! text, and the shader is `generated.wgsl` followed by the hand-written `kernels.wgsl`
//! (`shader::SOURCE`). `cargo xtask codegen` rewrites the file and `cargo xtask
//! codegen --check` (a step of `cargo xtask test`) fails when it is stale; the crate's tests
//! check the same, parse the assembled shader with naga, and compare its entry points, argument
//! structs and constants with the values here, without a GPU adapter.
//!
//! This file is self-contained on purpose: it uses the standard library alone (no other module
//! of this crate, no other crate, and its tests live in `shader.rs`), because xtask compiles it
//! by path (`#[path]`) to render the header. That keeps `cargo xtask codegen` a build of xtask
//! alone, without wgpu and without this crate.
//!
//! Adding a kernel: a line in [`kernels!`](Kernel) (variant, entry point, argument struct),
//! an argument struct in the `args!` list if no existing one fits, the entry point in
//! `kernels.wgsl`, then `cargo xtask codegen`.

use std::fmt::Write;

/// Words of every dispatch's argument slot (one 64-byte uniform slot, 16 u32).
pub const ARG_WORDS: usize = 16;

/// Bindings of the one bind group every kernel uses.
pub mod binding {
    /// The plan's u32 tables and the descriptor records (`tu`).
    pub const TABLES_U32: u32 = 0;
    /// The plan's f32 tables (`tf`): interpolation weights, scales, prior, preconditioner,
    /// filters.
    pub const TABLES_F32: u32 = 1;
    /// Every vector of the step (`w`): state, scratch, inputs, PCG scalars.
    pub const WORK: u32 = 2;
    /// The step's status words (`st`).
    pub const STATUS: u32 = 3;
    /// This dispatch's arguments: a uniform slot of [`super::ARG_WORDS`] words at a dynamic
    /// offset.
    pub const ARGS: u32 = 4;
}

/// A storage buffer of the bind group, as WGSL declares it.
#[derive(Clone, Copy, Debug)]
pub struct Buffer {
    /// Its binding.
    pub binding: u32,
    /// The WGSL variable.
    pub name: &'static str,
    /// Whether the kernels only read it.
    pub read_only: bool,
    /// The WGSL element type.
    pub element: &'static str,
    /// What it holds (a comment in the WGSL).
    pub doc: &'static str,
}

/// The storage buffers, in binding order.
pub const BUFFERS: [Buffer; 4] = [
    Buffer {
        binding: binding::TABLES_U32,
        name: "tu",
        read_only: true,
        element: "u32",
        doc: "the plan's u32 tables and the descriptor records",
    },
    Buffer {
        binding: binding::TABLES_F32,
        name: "tf",
        read_only: true,
        element: "f32",
        doc: "the plan's f32 tables: interpolation weights, scales, prior, preconditioner, filters",
    },
    Buffer {
        binding: binding::WORK,
        name: "w",
        read_only: false,
        element: "f32",
        doc: "every vector of the step: state, scratch, inputs, PCG scalars",
    },
    Buffer {
        binding: binding::STATUS,
        name: "st",
        read_only: false,
        element: "atomic<u32>",
        doc: "the step's status words (ST_*)",
    },
];

/// A u32 constant shared by both languages.
#[derive(Clone, Copy, Debug)]
pub struct Shared {
    /// The WGSL name.
    pub name: &'static str,
    /// Its value.
    pub value: u32,
    /// What it is (a comment in the WGSL).
    pub doc: &'static str,
}

/// Declares the shared constants: each a `pub const` and an entry of [`SHARED`] (its doc
/// comment is the WGSL comment).
macro_rules! shared {
    ($( $(#[doc = $doc:literal])* $name:ident = $value:expr; )*) => {
        $( $(#[doc = $doc])* pub const $name: u32 = $value; )*
        /// The shared constants, as rendered.
        pub const SHARED: &[Shared] = &[$( Shared { name: stringify!($name), value: $name, doc: concat!($($doc),*) }, )*];
    };
}

shared! {
    /// No such offset or index (an absent table, no bad command).
    NONE = u32::MAX;
    /// Workgroup size of the element-wise kernels (one output element per thread).
    GROUP = 64;
    /// The reduction block (the core's `fewha_core::internals::reduce::BLOCK`, checked by a test):
    /// workgroup size of the reduction kernels.
    BLOCK = 256;
    /// `tf` offset of the high-pass filter after the low-pass one; each is padded with zeros to
    /// this many taps.
    FILTER_HI = 8;
    /// Words of the filter block (low-pass then high-pass, padded).
    FILTER_WORDS = 2 * FILTER_HI;
}

/// A block of named words (a record in `tu`, the status words, a scalar block in `w`).
#[derive(Clone, Copy, Debug)]
pub struct Record {
    /// The WGSL prefix (`PR` for `PR_SRC`, ...).
    pub prefix: &'static str,
    /// What it is (a comment in the WGSL).
    pub doc: &'static str,
    /// Words of the block (the named ones, then zero padding).
    pub words: usize,
    /// The named words, in order: (name, offset, doc).
    pub fields: &'static [(&'static str, usize, &'static str)],
}

/// Declares the blocks of named words: per block a module with one `usize` constant per word
/// (consecutive offsets, in the order written), `WORDS`, and the [`Record`] that renders it
/// (the doc comments become the WGSL comments).
macro_rules! records {
    ($(
        $(#[doc = $doc:literal])*
        $module:ident = $prefix:literal, $words:literal words {
            $( $(#[doc = $field_doc:literal])* $field:ident, )*
        }
    )*) => {
        $(
            $(#[doc = $doc])*
            pub mod $module {
                #[allow(non_camel_case_types, clippy::upper_case_acronyms, dead_code)]
                #[repr(usize)]
                enum Word { $( $field, )* }
                $( $(#[doc = $field_doc])* pub const $field: usize = Word::$field as usize; )*
                /// Words of the block (the named ones, then zero padding).
                pub const WORDS: usize = $words;
                /// The block, for rendering and checks.
                pub const RECORD: super::Record = super::Record {
                    prefix: $prefix,
                    doc: concat!($($doc),*),
                    words: WORDS,
                    fields: &[$( (stringify!($field), $field, concat!($($field_doc),*)), )*],
                };
                const _: () = assert!(RECORD.fields.len() <= WORDS, "more named words than the block has");
            }
        )*
        /// Every block of named words, in declaration order.
        pub const RECORDS: &[Record] = &[$( $module::RECORD, )*];
    };
}

records! {
    /// A pair record in `tu`: one separable interpolation P (docs/design.md §3.1) from a source grid in
    /// `w` through a scratch of the rows in use.
    pair = "PR", 16 words {
        /// `w` offset of the source grid.
        SRC,
        /// Side of the source grid (its row length).
        SRC_N,
        /// `w` offset of the x pass's scratch (rows in use x target side).
        TMP,
        /// Target side (x-axis length).
        NX,
        /// `tu` offset of the x-axis indices, and `tf` offsets of its two weights.
        XI,
        XW0,
        XW1,
        /// The same for the y axis.
        YI,
        YW0,
        YW1,
        /// Source rows in use: `ROW_LO..ROW_HI`.
        ROW_LO,
        ROW_HI,
        /// `tu` offsets of the per-source ranges of touching targets, x and y (transposed passes).
        XR,
        YR,
        /// `w` offset of the transposed pass's input.
        ADJ_IN,
    }
    /// A unit record in `tu`: a target accumulating its pairs in order.
    unit = "UR", 4 words {
        /// `w` offset of the target.
        OUT,
        /// Its side.
        SIDE,
        /// `tu` offset of its pair records' offsets, and their count.
        PAIRS,
        COUNT,
    }
    /// A layer record in `tu` (also a DM of the least-squares fit's transposed pass).
    layer = "LR", 8 words {
        /// Grid side.
        N,
        /// Wavelet levels.
        LEVELS,
        /// Offset of the layer in the coefficient (or command) layout.
        OFF,
        /// `tu` offset of its pair records' offsets, and their count.
        PAIRS,
        COUNT,
    }
    /// A WFS record in `tu`.
    wfs = "WR", 16 words {
        /// Subapertures across, cells per subaperture across, nodes across.
        NS,
        K,
        NODES,
        /// `w` offsets of the wavefront, the slopes and the adjoint (Gamma^T) output.
        WAVE,
        SLOPES,
        ADJ,
        /// `tu` offset of the illuminated cells, `tf` offset of the subaperture scales.
        ILLUM,
        SCALE,
        /// `tu` offset of the active subapertures, and their count.
        ACTIVE,
        COUNT,
        /// Bits of sigma^-2 (round spot).
        INV_VAR,
        /// 0 when the sensor sees tip-tilt; 1 when it is blind (sigma^-2 Pi, or with an
        /// elongated spot the exact MAP weight); 2 when blind with an elongated spot weighted
        /// `Pi B Pi`.
        TT,
        /// `w` offset of the sensor's measured slopes.
        MEASURED,
        /// `w` offset of the tip-tilt block partials, and blocks per half.
        PARTIALS,
        BLOCKS,
        /// `tf` offset of the 2 x 2 inverse covariances (elongated spot), `NONE` if round.
        NOISE_BLOCKS,
    }
    /// A mask-and-weight record in `tu` (least-squares fit).
    mask = "MR", 4 words {
        /// `w` offset of the buffer weighted in place.
        BUFFER,
        /// Bits of the weight.
        WEIGHT,
        /// Points of the buffer.
        POINTS,
        /// `tu` offset of the pupil mask.
        MASK,
    }
    /// The step's status words (`st`).
    status = "ST", 8 words {
        /// 1 after a PCG breakdown.
        BROKEN,
        /// The breakdown's kind: 0 non-finite, 1 non-positive.
        KIND,
        /// Iteration of the breakdown.
        AT,
        /// First non-finite command index, `NONE` if none.
        BAD_COMMAND,
        /// PCG iterations completed.
        ITERATIONS,
        /// Bits of the residual norm.
        RESIDUAL,
        /// 1 when rho = 0 stopped the PCG without error.
        CONVERGED,
        /// 1 once the least-squares fit's CG has stopped this step.
        FIT_STOP,
    }
    /// The PCG scalars in `w`.
    pcg_scalars = "SC", 4 words {
        RHO_OLD,
        ALPHA_OLD,
        ALPHA,
        BETA,
    }
    /// The least-squares fit's CG scalars in `w`.
    fit_scalars = "FS", 4 words {
        /// (r, r), and the convergence threshold CONVERGED (r0, r0).
        RR,
        THRESHOLD,
        ALPHA,
        BETA,
    }
}

/// A kernel's argument struct, as WGSL declares it.
#[derive(Clone, Copy, Debug)]
pub struct ArgsLayout {
    /// The struct (the same name in Rust and WGSL).
    pub name: &'static str,
    /// What it is (a comment in the WGSL).
    pub doc: &'static str,
    /// Its fields, in slot order (word i is field i).
    pub fields: &'static [&'static str],
}

impl ArgsLayout {
    /// The WGSL uniform variable of this struct: the name in snake case (`PcgUpdateArgs` is
    /// `pcg_update_args`).
    pub fn var(&self) -> String {
        let mut out = String::new();
        for (i, c) in self.name.chars().enumerate() {
            if c.is_ascii_uppercase() {
                if i > 0 {
                    out.push('_');
                }
                out.push(c.to_ascii_lowercase());
            } else {
                out.push(c);
            }
        }
        out
    }
}

/// Declares the argument structs: per struct a Rust struct of u32 fields with `words()` (the
/// slot: fields in order, then zeros), and its [`ArgsLayout`].
macro_rules! args {
    ($(
        $(#[doc = $doc:literal])*
        $name:ident { $( $field:ident, )* }
    )*) => {
        $(
            $(#[doc = $doc])*
            #[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
            pub struct $name { $( pub $field: u32, )* }

            impl $name {
                /// The argument slot: the fields in declaration order, then zeros.
                pub fn words(&self) -> [u32; ARG_WORDS] {
                    let fields = [$( self.$field, )*];
                    let mut words = [0; ARG_WORDS];
                    words[..fields.len()].copy_from_slice(&fields);
                    words
                }
            }

            const _: () = assert!([$( stringify!($field), )*].len() <= ARG_WORDS, "too many arguments");
        )*
        /// Every argument struct, in declaration order.
        pub const ARGS: &[ArgsLayout] = &[$(
            ArgsLayout { name: stringify!($name), doc: concat!($($doc),*), fields: &[$( stringify!($field), )*] },
        )*];
    };
}

args! {
    /// A kernel over the records listed at `list` in `tu` (`count` of them; workgroup z =
    /// record).
    RecordsArgs { list, count, }
    /// `prop_xt`: the layer records at `list`, accumulating into `w` at `out` + the layer's
    /// offset.
    PropXtArgs { list, count, out, }
    /// `sh_forward`: the WFS records at `list`; `add_measured` = 1 adds the measured slopes
    /// (pseudo-open-loop slopes).
    ShForwardArgs { list, count, add_measured, }
    /// The noise weighting: the WFS records at `list`; `second` = 1 is the second pass of an
    /// elongated sensor.
    NoiseArgs { list, count, second, }
    /// A wavelet pass: the layer records at `list`, data at `data` + offset, scratch at
    /// `scratch` + offset, level `level`, the filters at `tf[filters]`, `taps` taps.
    WaveletArgs { list, count, data, scratch, level, filters, taps, }
    /// `dst = src` (`n` elements).
    CopyArgs { n, src, dst, }
    /// `out = acc + D x` (`D` at `tf[prior]`); `out = acc` when `x` is `NONE`.
    LayerOutArgs { n, acc, x, out, prior, }
    /// `z = J^-1 r` (`J^-1` at `tf[inverse]`).
    PreconditionArgs { n, r, z, inverse, }
    /// The warm restart: `r = r + (b_new - b_old); b_old = b_new`.
    RestartArgs { n, b_new, b_old, r, }
    /// Block partials of `(a, b)` into `partials_ab` and of `(c, d)` into `partials_cd`.
    DotPairArgs { n, a, b, c, d, partials_ab, partials_cd, }
    /// The PCG scalars of iteration `iteration`: `blocks` partials of rho at `rho` and of mu at
    /// `mu`, the scalar block at `scalars`.
    PcgScalarsArgs { blocks, rho, mu, iteration, scalars, }
    /// The PCG update of the vectors; `first` = 1 on the first iteration.
    PcgUpdateArgs { n, z, mz, p, q, c, r, scalars, first, }
    /// The control law in place on `fit` (bits of `gain` and of `retain`, the factor on a^(0):
    /// `Control::retain`; `closed` = 1 in closed loop).
    ControlArgs { n, fit, a0, a1, gain, retain, closed, }
    /// Block partials (workgroup x = block) of the `side x side` region of `w` at `x` (row
    /// stride `stride`), in row-major order, into `partials`.
    PistonSumArgs { x, side, stride, partials, }
    /// The region's mean (`blocks` partials at `partials`, times the bits of `inverse_count`)
    /// subtracted from it.
    PistonRemoveArgs { x, side, stride, partials, blocks, inverse_count, }
    /// Commit a good frame: `a1 = a0, a0 = fit`.
    CommitArgs { n, fit, a0, a1, }
    /// A bad frame resets the warm start: `c = r = b = 0`.
    ResetArgs { n, c, r, b, }
    /// `||r||` from `blocks` partials at `partials`.
    ResidualNormArgs { blocks, partials, }
    /// Least-squares fit: `r = y - q; p = r`.
    FitInitArgs { n, y, q, r, p, }
    /// Least-squares fit: rr from `blocks` partials at `partials`, the threshold with the bits
    /// of `converged`, into the scalar block at `scalars`.
    FitStartArgs { blocks, partials, scalars, converged, }
    /// Least-squares fit, one-thread steps: `blocks` partials at `partials`, the scalar block at
    /// `scalars`.
    FitScalarsArgs { blocks, partials, scalars, }
    /// Least-squares fit: `x = x + alpha p; r = r - alpha q`.
    FitUpdateArgs { n, x, r, p, q, scalars, }
    /// Least-squares fit: `p = r + beta p`.
    FitDirectionArgs { n, r, p, scalars, }
}

/// One dispatch's kernel and argument slot.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Call {
    /// The kernel.
    pub kernel: Kernel,
    /// Its argument slot.
    pub args: [u32; ARG_WORDS],
}

/// Declares the kernels from one list: the [`Kernel`] enum, `Kernel::ALL`, the entry points,
/// the argument struct of each, and in [`call`] one constructor per kernel that takes that
/// struct (so a kernel cannot be given another kernel's arguments).
macro_rules! kernels {
    ($( $(#[$doc:meta])* $variant:ident = $entry:ident($args:ident), )*) => {
        /// The kernels, one per entry point of the shader.
        #[derive(Clone, Copy, Debug, PartialEq, Eq)]
        pub enum Kernel { $( $(#[$doc])* $variant, )* }

        impl Kernel {
            /// Every kernel, in declaration order (`kernel as usize` is its index here and in
            /// the reconstructor's pipelines).
            pub const ALL: &'static [Kernel] = &[$( Kernel::$variant, )*];

            /// The WGSL entry point.
            pub fn entry(self) -> &'static str {
                match self { $( Kernel::$variant => stringify!($entry), )* }
            }

            /// The name of its argument struct (Rust and WGSL).
            pub fn args(self) -> &'static str {
                match self { $( Kernel::$variant => stringify!($args), )* }
            }
        }

        /// One constructor per kernel, named as its entry point, taking the kernel's argument
        /// struct.
        pub mod call {
            use super::*;
            $(
                #[doc = concat!("A dispatch of `", stringify!($entry), "`.")]
                pub fn $entry(args: $args) -> Call {
                    Call { kernel: Kernel::$variant, args: args.words() }
                }
            )*
        }
    };
}

kernels! {
    /// x pass of P.
    PropX = prop_x(RecordsArgs),
    /// y pass of P into the units.
    PropY = prop_y(RecordsArgs),
    /// Transposed y pass.
    PropYt = prop_yt(RecordsArgs),
    /// Transposed x pass, per layer.
    PropXt = prop_xt(PropXtArgs),
    /// Gamma.
    ShForward = sh_forward(ShForwardArgs),
    /// Open loop: the measured slopes.
    CopyMeasured = copy_measured(RecordsArgs),
    /// C^-1, the selection and block sums.
    NoiseSelect = noise_select(NoiseArgs),
    /// C^-1, the tip-tilt means and sigma^-2.
    NoiseFinish = noise_finish(NoiseArgs),
    /// C^-1, the elongated spot's blocks.
    NoiseBlocks = noise_blocks(RecordsArgs),
    /// Gamma^T.
    ShAdjoint = sh_adjoint(RecordsArgs),
    /// Forward wavelet, columns.
    DwtColumns = dwt_columns(WaveletArgs),
    /// Forward wavelet, rows.
    DwtRows = dwt_rows(WaveletArgs),
    /// Transposed wavelet, rows.
    IdwtRows = idwt_rows(WaveletArgs),
    /// Transposed wavelet, columns.
    IdwtColumns = idwt_columns(WaveletArgs),
    /// A vector copy.
    Copy = copy(CopyArgs),
    /// `acc + D x`.
    LayerOut = layer_out(LayerOutArgs),
    /// J^-1.
    Precondition = precondition(PreconditionArgs),
    /// The warm restart.
    Restart = restart(RestartArgs),
    /// Two fused dot products' block partials.
    DotPair = dot_pair(DotPairArgs),
    /// The PCG scalars.
    PcgScalars = pcg_scalars(PcgScalarsArgs),
    /// The PCG vector update.
    PcgUpdate = pcg_update(PcgUpdateArgs),
    /// The control law.
    Control = control(ControlArgs),
    /// A piston's block partials.
    PistonSum = piston_sum(PistonSumArgs),
    /// A piston's removal.
    PistonRemove = piston_remove(PistonRemoveArgs),
    /// Commit a good frame.
    Commit = commit(CommitArgs),
    /// Reset the warm start after a bad frame.
    ResetWarmStart = reset_warm_start(ResetArgs),
    /// The residual norm.
    ResidualNorm = residual_norm(ResidualNormArgs),
    /// Least-squares fit: mask and weight.
    MaskWeight = mask_weight(RecordsArgs),
    /// Least-squares fit: `r = y - q; p = r`.
    FitInit = fit_init(FitInitArgs),
    /// Least-squares fit: rr and the threshold.
    FitStart = fit_start(FitStartArgs),
    /// Least-squares fit: the stopping test.
    FitCheck = fit_check(FitScalarsArgs),
    /// Least-squares fit: alpha.
    FitAlpha = fit_alpha(FitScalarsArgs),
    /// Least-squares fit: the update of x and r.
    FitUpdate = fit_update(FitUpdateArgs),
    /// Least-squares fit: beta.
    FitBeta = fit_beta(FitScalarsArgs),
    /// Least-squares fit: the new direction.
    FitDirection = fit_direction(FitDirectionArgs),
}

/// The path of the generated file, relative to the workspace root.
pub const GENERATED_PATH: &str = "fewha-gpu/src/generated.wgsl";

/// Every constant the header declares, as (WGSL name, value): the shared constants, then per
/// block its named words and `<PREFIX>_WORDS`.
pub fn constants() -> Vec<(String, u32)> {
    let mut out: Vec<(String, u32)> = SHARED.iter().map(|s| (s.name.to_string(), s.value)).collect();
    for r in RECORDS {
        out.extend(r.fields.iter().map(|&(name, at, _)| (format!("{}_{name}", r.prefix), at as u32)));
        out.push((format!("{}_WORDS", r.prefix), r.words as u32));
    }
    out
}

/// `text` as `//` comment lines of at most 100 characters (nothing for empty text).
fn comment(line: &mut impl FnMut(&str), text: &str) {
    let mut current = String::from("//");
    for word in text.split_whitespace() {
        if current.len() + 1 + word.len() > 100 && current.len() > 2 {
            line(&current);
            current = String::from("//");
        }
        current.push(' ');
        current.push_str(word);
    }
    if current.len() > 2 {
        line(&current);
    }
}

/// The WGSL header: the constants, the bindings and the argument structs with their uniform
/// variables (every argument variable at [`binding::ARGS`]; each entry point uses one).
pub fn wgsl() -> String {
    let mut s = String::new();
    let mut line = |text: &str| {
        s.push_str(text);
        s.push('\n');
    };
    line("// generated by `cargo xtask codegen` from fewha-gpu/src/abi.rs; do not edit.");
    line("// The shader is this file followed by kernels.wgsl.");
    line("");
    for c in SHARED {
        comment(&mut line, c.doc);
        line(&format!("const {}: u32 = {}u;", c.name, c.value));
    }
    for r in RECORDS {
        line("");
        comment(&mut line, &format!("{} {} words.", r.doc, r.words));
        for &(name, at, doc) in r.fields {
            comment(&mut line, doc);
            line(&format!("const {}_{name}: u32 = {at}u;", r.prefix));
        }
        line(&format!("const {}_WORDS: u32 = {}u;", r.prefix, r.words));
    }
    line("");
    for b in BUFFERS {
        comment(&mut line, b.doc);
        let access = if b.read_only { "read" } else { "read_write" };
        line(&format!("@group(0) @binding({}) var<storage, {access}> {}: array<{}>;", b.binding, b.name, b.element));
    }
    line("");
    let args = format!(
        "The arguments of a dispatch: one {ARG_WORDS}-word uniform slot at binding {}, read through the struct \
         of its kernel (each entry point uses one of these variables).",
        binding::ARGS
    );
    comment(&mut line, &args);
    for a in ARGS {
        line("");
        comment(&mut line, a.doc);
        let mut decl = format!("struct {} {{", a.name);
        for f in a.fields {
            let _ = write!(decl, " {f}: u32,");
        }
        decl.push_str(" }");
        line(&decl);
        line(&format!("@group(0) @binding({}) var<uniform> {}: {};", binding::ARGS, a.var(), a.name));
    }
    s
}
