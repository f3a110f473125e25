//! The vector passes of a step (preconditioning, the fused dot products, the fused PCG
//! update, the right-hand-side update), as jobs over chunks of whole reduction blocks.
//!
//! Chunks only decide where work runs: every element's arithmetic and every block partial
//! is the same whatever the chunking, so any executor gives the same bits.

use crate::executor::{Executor, Job, Phase};
use crate::reduce::{dot_partials, BLOCK};
use crate::tables::BlockConstants;

/// Most chunks a vector pass is cut into.
pub const MAX_CHUNKS: usize = 64;

/// Chunk length for a vector of `len`: whole blocks, at least 16 of them, at most
/// `MAX_CHUNKS` chunks.
pub const fn chunk_len(len: usize) -> usize {
    let per_chunk = len.div_ceil(MAX_CHUNKS).div_ceil(BLOCK) * BLOCK;
    if per_chunk > 16 * BLOCK {
        per_chunk
    } else {
        16 * BLOCK
    }
}

/// `z = J^-1 r` over the elements from `offset` of the coefficient vector (`z` and `r`
/// hold them).
struct PreconditionJob<'b> {
    inverse: BlockConstants<'b>,
    offset: usize,
    r: &'b [f32],
    z: &'b mut [f32],
}

impl Job for PreconditionJob<'_> {
    fn run(&mut self) {
        let (offset, len) = (self.offset, self.z.len().min(self.r.len()));
        let (z, r) = (&mut self.z[..len], &self.r[..len]);
        self.inverse.for_each_row(offset..offset + len, |run, inverse| {
            for ((z, j), r) in z[run.clone()].iter_mut().zip(inverse).zip(&r[run]) {
                *z = *j * *r;
            }
        });
    }
}

/// Block partials of `a . b` and `c . d` in one pass.
struct DotJob<'b> {
    a: &'b [f32],
    b: &'b [f32],
    c: &'b [f32],
    d: &'b [f32],
    first: &'b mut [f32],
    second: &'b mut [f32],
}

impl Job for DotJob<'_> {
    fn run(&mut self) {
        dot_partials(self.a, self.b, self.first);
        dot_partials(self.c, self.d, self.second);
    }
}

/// The fused update of Algorithm 2: `p = z + beta p`, `q = s + beta q`, `c = c + alpha p`,
/// `r = r - alpha q`; in the first iteration `p = z`, `q = s`. With `inverse` given it also
/// preconditions the new residual for the next iteration, `z = J^-1 r`, element by element
/// after `z` was read (the same products as [`precondition`], one pass less over the vectors).
pub(crate) struct UpdateJob<'b> {
    z: &'b mut [f32],
    mz: &'b [f32],
    p: &'b mut [f32],
    q: &'b mut [f32],
    c: &'b mut [f32],
    r: &'b mut [f32],
    /// J^-1 and the offset of this job's elements in the coefficient vector.
    inverse: Option<(BlockConstants<'b>, usize)>,
    alpha: f32,
    beta: f32,
    first: bool,
}

impl<'b> UpdateJob<'b> {
    /// The update of one slice of the vectors (`step` is `(alpha, beta, first iteration)`),
    /// with `inverse = (J^-1, the slice's offset in the coefficient vector)` also the next
    /// `z = J^-1 r`.
    pub(crate) fn new(
        z: &'b mut [f32],
        mz: &'b [f32],
        v: Iterate<'b>,
        step: (f32, f32, bool),
        inverse: Option<(BlockConstants<'b>, usize)>,
    ) -> Self {
        let (alpha, beta, first) = step;
        UpdateJob { z, mz, p: v.p, q: v.q, c: v.c, r: v.r, inverse, alpha, beta, first }
    }

    /// The preconditioned residual this job updates (after [`Job::run`]: the next z).
    pub(crate) fn z(&mut self) -> &mut [f32] {
        self.z
    }

    /// The update's loop over the elements `run` of the slice, `inverse` their J^-1 (read
    /// with `PRECONDITION`), one instance per (first iteration, preconditioning), so that no
    /// element branches.
    #[inline(always)]
    fn lanes<const FIRST: bool, const PRECONDITION: bool>(&mut self, run: core::ops::Range<usize>, inverse: &[f32]) {
        let (alpha, beta) = (self.alpha, self.beta);
        let n = if PRECONDITION { run.len().min(inverse.len()) } else { run.len() };
        let run = run.start..run.start + n;
        let (z, mz, p, q) =
            (&mut self.z[run.clone()], &self.mz[run.clone()], &mut self.p[run.clone()], &mut self.q[run.clone()]);
        let (c, r) = (&mut self.c[run.clone()], &mut self.r[run]);
        let inverse = if PRECONDITION { &inverse[..n] } else { &[][..] };
        for i in 0..n {
            if FIRST {
                p[i] = z[i];
                q[i] = mz[i];
            } else {
                p[i] = z[i] + beta * p[i];
                q[i] = mz[i] + beta * q[i];
            }
            c[i] += alpha * p[i];
            r[i] -= alpha * q[i];
            if PRECONDITION {
                z[i] = inverse[i] * r[i];
            }
        }
    }

    /// The elements every vector of the job holds.
    fn len(&self) -> usize {
        let n = self.z.len().min(self.mz.len()).min(self.p.len()).min(self.q.len());
        n.min(self.c.len()).min(self.r.len())
    }
}

impl Job for UpdateJob<'_> {
    fn run(&mut self) {
        let len = self.len();
        match (self.first, self.inverse) {
            (true, None) => self.lanes::<true, false>(0..len, &[]),
            (false, None) => self.lanes::<false, false>(0..len, &[]),
            // J^-1 row by row, from its band's row.
            (first, Some((inverse, offset))) => inverse.for_each_row(offset..offset + len, |run, inverse| {
                if first {
                    self.lanes::<true, true>(run, inverse);
                } else {
                    self.lanes::<false, true>(run, inverse);
                }
            }),
        }
    }
}

/// The warm restart of Algorithm 1: `r = (b_new - b_old) + r`, then `b_old = b_new`.
struct RestartJob<'b> {
    b_new: &'b [f32],
    b_old: &'b mut [f32],
    r: &'b mut [f32],
}

impl Job for RestartJob<'_> {
    fn run(&mut self) {
        for ((n, o), r) in self.b_new.iter().zip(self.b_old.iter_mut()).zip(self.r.iter_mut()) {
            *r += *n - *o;
            *o = *n;
        }
    }
}

/// `z = J^-1 r`.
pub fn precondition<E: Executor>(exec: &E, inverse: BlockConstants, r: &[f32], z: &mut [f32]) {
    let n = chunk_len(z.len());
    let mut jobs: Phase<PreconditionJob, MAX_CHUNKS> = Phase::new();
    for (k, (z, r)) in z.chunks_mut(n).zip(r.chunks(n)).enumerate() {
        jobs.push(PreconditionJob { inverse, offset: k * n, r, z });
    }
    jobs.run(exec);
}

/// Block partials of `a . b` into `first` and of `c . d` into `second` (one per block).
pub fn dot_pair<E: Executor>(
    exec: &E,
    ab: (&[f32], &[f32]),
    cd: (&[f32], &[f32]),
    first: &mut [f32],
    second: &mut [f32],
) {
    let n = chunk_len(ab.0.len());
    let blocks = n / BLOCK;
    let mut jobs: Phase<DotJob, MAX_CHUNKS> = Phase::new();
    let pairs = ab.0.chunks(n).zip(ab.1.chunks(n)).zip(cd.0.chunks(n).zip(cd.1.chunks(n)));
    for (((a, b), (c, d)), (first, second)) in pairs.zip(first.chunks_mut(blocks).zip(second.chunks_mut(blocks))) {
        jobs.push(DotJob { a, b, c, d, first, second });
    }
    jobs.run(exec);
}

/// The PCG vectors updated by [`update`].
pub struct Iterate<'b> {
    /// Search direction.
    pub p: &'b mut [f32],
    /// M p.
    pub q: &'b mut [f32],
    /// Solution.
    pub c: &'b mut [f32],
    /// Residual.
    pub r: &'b mut [f32],
}

/// The fused update of Algorithm 2 (see `UpdateJob`) on its own, for the last iteration:
/// `step` is `(alpha, beta, first iteration)`. (The earlier iterations' updates, which also
/// form the next `z = J^-1 r`, run per layer inside the next iteration's first phase:
/// `system::update_and_inverse_transform`.)
pub fn update<E: Executor>(exec: &E, z: &mut [f32], mz: &[f32], v: Iterate, step: (f32, f32, bool)) {
    let (alpha, beta, first) = step;
    let n = chunk_len(z.len());
    let mut jobs: Phase<UpdateJob, MAX_CHUNKS> = Phase::new();
    let inputs = z.chunks_mut(n).zip(mz.chunks(n));
    let outputs = v.p.chunks_mut(n).zip(v.q.chunks_mut(n)).zip(v.c.chunks_mut(n).zip(v.r.chunks_mut(n)));
    for ((z, mz), ((p, q), (c, r))) in inputs.zip(outputs) {
        jobs.push(UpdateJob { z, mz, p, q, c, r, inverse: None, alpha, beta, first });
    }
    jobs.run(exec);
}

/// The warm restart `r = (b_new - b_old) + r; b_old = b_new`.
pub fn restart<E: Executor>(exec: &E, b_new: &[f32], b_old: &mut [f32], r: &mut [f32]) {
    let n = chunk_len(b_new.len());
    let mut jobs: Phase<RestartJob, MAX_CHUNKS> = Phase::new();
    for ((b_new, b_old), r) in b_new.chunks(n).zip(b_old.chunks_mut(n)).zip(r.chunks_mut(n)) {
        jobs.push(RestartJob { b_new, b_old, r });
    }
    jobs.run(exec);
}
