//! `fewha bench --phases`: where a step's time goes, phase by phase.
//!
//! An executor wrapper times every phase (wall clock, from publication to the last job) and
//! every job inside it, grouped by the kind of job (the core's job type: layer transforms,
//! sensor pipelines, layer accumulations, vector passes). From the two follow the figures that
//! tell kernels from scheduling: the time in jobs (the kernels' own cost, which grows when
//! threads compete for caches and memory) and the wall time beyond `in jobs / threads` (load
//! imbalance and hand-overs). The wrapper allocates its bookkeeping, so these steps are not
//! the timed ones of the benchmark; they run after them, on the same reconstructor.

use fewha_core::{Executor, Job};
use std::cell::RefCell;
use std::time::Instant;

/// The figures of one kind of phase, per step.
#[derive(Clone, Debug, serde::Serialize)]
pub struct PhaseFigures {
    /// The job type, without its crate path and lifetimes (`system::LayerJob`, ...).
    pub kind: String,
    /// Phases of this kind per step.
    pub phases_per_step: f64,
    /// Jobs per phase.
    pub jobs_per_phase: f64,
    /// Wall-clock time of these phases per step, microseconds.
    pub wall_us: f64,
    /// Time inside their jobs per step, summed over threads, microseconds.
    pub in_jobs_us: f64,
    /// Mean time of each job (by its index in the phase) per phase, microseconds: the
    /// units' own costs, which tell how evenly a phase can be split between threads.
    pub per_job_us: Vec<f64>,
}

/// Times the phases run through it on `inner`.
pub struct PhaseTimer<'e, E> {
    inner: &'e E,
    figures: RefCell<Vec<(&'static str, Totals)>>,
}

#[derive(Clone, Default)]
struct Totals {
    phases: u64,
    jobs: u64,
    wall_s: f64,
    in_jobs_s: f64,
    /// Summed over phases, by job index.
    per_job_s: Vec<f64>,
}

/// One job with its measured run time.
struct Timed<'a, J> {
    job: &'a mut J,
    seconds: f64,
}

impl<J: Job> Job for Timed<'_, J> {
    fn run(&mut self) {
        let started = Instant::now();
        self.job.run();
        self.seconds = started.elapsed().as_secs_f64();
    }
}

impl<'e, E: Executor> PhaseTimer<'e, E> {
    /// A timer around `inner`.
    pub fn new(inner: &'e E) -> Self {
        Self { inner, figures: RefCell::new(Vec::new()) }
    }

    /// Forgets what was measured (after warm-up steps).
    pub fn clear(&self) {
        self.figures.borrow_mut().clear();
    }

    /// The figures per step over `steps` steps, in order of first appearance.
    pub fn figures(&self, steps: usize) -> Vec<PhaseFigures> {
        let per_step = steps.max(1) as f64;
        self.figures
            .borrow()
            .iter()
            .map(|(kind, t)| PhaseFigures {
                kind: short_name(kind),
                phases_per_step: t.phases as f64 / per_step,
                jobs_per_phase: t.jobs as f64 / t.phases.max(1) as f64,
                wall_us: t.wall_s * 1e6 / per_step,
                in_jobs_us: t.in_jobs_s * 1e6 / per_step,
                per_job_us: t.per_job_s.iter().map(|s| s * 1e6 / t.phases.max(1) as f64).collect(),
            })
            .collect()
    }
}

impl<E: Executor> Executor for PhaseTimer<'_, E> {
    fn threads(&self) -> usize {
        self.inner.threads()
    }

    fn run<J: Job>(&self, jobs: &mut [J]) {
        let mut timed: Vec<Timed<J>> = jobs.iter_mut().map(|job| Timed { job, seconds: 0.0 }).collect();
        let started = Instant::now();
        self.inner.run(&mut timed);
        let wall_s = started.elapsed().as_secs_f64();
        let in_jobs_s: f64 = timed.iter().map(|t| t.seconds).sum();
        let kind = std::any::type_name::<J>();
        let mut figures = self.figures.borrow_mut();
        let at = match figures.iter().position(|(k, _)| *k == kind) {
            Some(at) => at,
            None => {
                figures.push((kind, Totals::default()));
                figures.len() - 1
            }
        };
        let totals = &mut figures[at].1;
        totals.phases += 1;
        totals.jobs += timed.len() as u64;
        totals.wall_s += wall_s;
        totals.in_jobs_s += in_jobs_s;
        if totals.per_job_s.len() < timed.len() {
            totals.per_job_s.resize(timed.len(), 0.0);
        }
        for (sum, job) in totals.per_job_s.iter_mut().zip(&timed) {
            *sum += job.seconds;
        }
    }
}

/// `fewha_core::solver::system::LayerJob<'_, '_, '_>` -> `system::LayerJob`.
fn short_name(full: &str) -> String {
    let path = full.split('<').next().unwrap_or(full);
    let parts: Vec<&str> = path.split("::").collect();
    parts[parts.len().saturating_sub(2)..].join("::")
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Sleep(u64);

    impl Job for Sleep {
        fn run(&mut self) {
            std::thread::sleep(std::time::Duration::from_millis(self.0));
        }
    }

    #[test]
    fn each_job_index_keeps_its_own_time() {
        let timer = PhaseTimer::new(&fewha_core::Serial);
        for _ in 0..2 {
            timer.run(&mut [Sleep(1), Sleep(6)]);
        }
        let figures = timer.figures(2);
        assert_eq!(figures.len(), 1);
        let per_job = &figures[0].per_job_us;
        assert_eq!(per_job.len(), 2);
        assert!(per_job[0] >= 1000.0 && per_job[1] >= 6000.0 && per_job[1] > per_job[0], "{per_job:?}");
    }

    #[test]
    fn job_types_print_short() {
        assert_eq!(short_name("fewha_core::solver::system::LayerJob<'_, '_, '_>"), "system::LayerJob");
        assert_eq!(short_name("Plain"), "Plain");
    }
}
