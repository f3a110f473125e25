//! The reconstruction step inside the core's own tests: the reference closed-loop sequence
//! through a [`Reconstructor`] in static-style [`fewha_core::Arenas`], against the golden
//! per-step hashes that the firmware and every executor reproduce.

use fewha_core::reference::{SlopeSequence, StepLine, CONFIG, SEED, STEPS};
use fewha_core::{arenas, BadFrame, Breakdown, Layout, Reconstruct, Serial};

const LAYOUT: Layout = match Layout::new(&CONFIG) {
    Ok(layout) => layout,
    Err(_) => panic!("the reference configuration exceeds the core's capacities"),
};
type ReferenceArenas = arenas!(LAYOUT);

/// The firmware's golden lines (`step <k> <good|bad> iterations <n> commands <hex> state <hex>`).
const GOLDEN: &str = include_str!("../../tests/data/reference_steps.txt");

#[test]
fn reference_sequence_matches_the_golden_hashes() {
    let mut arenas = Box::new(ReferenceArenas::new());
    let mut reconstructor = arenas.reconstructor(CONFIG).expect("the reference configuration is valid");
    let mut sequence = SlopeSequence::new(SEED);
    let mut slopes = vec![0.0f32; CONFIG.slope_len()];
    let golden: Vec<&str> = GOLDEN.lines().collect();
    assert_eq!(golden.len(), STEPS);
    for (k, expected) in golden.iter().enumerate() {
        sequence.fill(&mut slopes);
        let status = reconstructor.step(&Serial, &slopes).expect("a valid frame");
        let line = StepLine::new(k, &status, reconstructor.state()).to_string();
        assert_eq!(&line, expected, "step {k}");
    }
}

/// Runs every job on the calling thread but reports `threads` threads, so that the core
/// splits the layers and sensors into row blocks; records the largest phase it was given
/// and the kinds of job it ran.
struct Wide {
    threads: usize,
    largest: std::cell::Cell<usize>,
    kinds: std::cell::RefCell<std::collections::BTreeSet<&'static str>>,
}

impl fewha_core::Executor for Wide {
    fn run<J: fewha_core::Job>(&self, jobs: &mut [J]) {
        self.largest.set(self.largest.get().max(jobs.len()));
        let kind = std::any::type_name::<J>();
        self.kinds.borrow_mut().insert(kind.rsplit("::").next().unwrap_or(kind).split('<').next().unwrap_or(kind));
        for job in jobs {
            job.run();
        }
    }

    fn threads(&self) -> usize {
        self.threads
    }
}

#[test]
fn row_blocks_for_many_threads_keep_the_golden_hashes() {
    let golden: Vec<&str> = GOLDEN.lines().collect();
    let mut seen = Vec::new();
    for threads in [1, 4, 16, 64] {
        let mut arenas = Box::new(ReferenceArenas::new());
        let mut reconstructor = arenas.reconstructor(CONFIG).expect("valid");
        let exec = Wide { threads, largest: 0.into(), kinds: Default::default() };
        let mut sequence = SlopeSequence::new(SEED);
        let mut slopes = vec![0.0f32; CONFIG.slope_len()];
        for (k, expected) in golden.iter().enumerate() {
            sequence.fill(&mut slopes);
            let status = reconstructor.step(&exec, &slopes).expect("a valid frame");
            let line = StepLine::new(k, &status, reconstructor.state()).to_string();
            assert_eq!(&line, expected, "{threads} threads, step {k}");
        }
        seen.push((exec.largest.get(), exec.kinds.into_inner()));
    }
    println!("largest phase and job kinds per thread count (1, 4, 16, 64): {seen:?}");
    let units = CONFIG.layers.len().max(CONFIG.wfs.len());
    let blocks = ["WavefrontRowsJob", "AdjointRowsJob", "PassJob"];
    assert!(seen[0].0 <= units && blocks.iter().all(|b| !seen[0].1.contains(b)), "one thread: whole units, {seen:?}");
    // Four threads over two layers and three sensors: every kind of row block, the
    // wavelet's finest level included.
    assert!(blocks.iter().all(|b| seen[1].1.contains(b)), "4 threads: {seen:?}");
    assert!(seen[2].0 > seen[1].0 && seen[2].0 > units, "16 threads: more blocks than 4, {seen:?}");
    assert_eq!(seen[3].0, seen[2].0, "64 threads: no more than MAX_ROW_BLOCKS per unit, {seen:?}");
}

#[test]
fn a_wrong_slope_length_is_an_error_and_changes_nothing() {
    let mut arenas = Box::new(ReferenceArenas::new());
    let mut reconstructor = arenas.reconstructor(CONFIG).expect("valid");
    let before = reconstructor.state().as_slice().to_vec();
    let short = vec![0.0f32; CONFIG.slope_len() - 1];
    let error = reconstructor.step(&Serial, &short).expect_err("a short frame is rejected");
    assert_eq!(
        error,
        fewha_core::Error::BufferLength {
            buffer: "slopes",
            expected: CONFIG.slope_len(),
            found: CONFIG.slope_len() - 1
        }
    );
    assert_eq!(reconstructor.state().as_slice(), &before[..]);
}

#[test]
fn the_reconstruct_trait_steps_like_the_reconstructor() {
    let mut a = Box::new(ReferenceArenas::new());
    let mut b = Box::new(ReferenceArenas::new());
    let mut direct = a.reconstructor(CONFIG).expect("valid");
    let mut bound_owner = b.reconstructor(CONFIG).expect("valid");
    let mut bound = bound_owner.on(&Serial);
    let mut sequence = SlopeSequence::new(SEED);
    let mut slopes = vec![0.0f32; CONFIG.slope_len()];
    for _ in 0..3 {
        sequence.fill(&mut slopes);
        let s1 = direct.step(&Serial, &slopes).expect("valid");
        let s2 = Reconstruct::step(&mut bound, &slopes).expect("valid");
        assert_eq!(s1, s2);
        assert_eq!(direct.commands(), bound.commands());
    }
    bound.reset();
    assert!(bound.commands().iter().all(|&a| a == 0.0));
}

#[test]
fn a_configuration_beyond_the_capacities_is_a_named_error() {
    let wfs = [CONFIG.wfs[0]; fewha_core::config::MAX_WFS + 1];
    let too_many = fewha_core::Config { wfs: &wfs, ..CONFIG };
    assert_eq!(
        Layout::new(&too_many),
        Err(fewha_core::Error::invalid(
            fewha_core::Field::of("wfs", "list"),
            "has more entries than the core's capacity"
        ))
    );
}

#[test]
fn bad_frames_read_as_text_numbered_from_one() {
    assert_eq!(
        BadFrame::NonFiniteSlope { wfs: 0, index: 5 }.to_string(),
        "slope 6 of sensor 1 is not finite (NaN or infinite)"
    );
    assert_eq!(BadFrame::NonFiniteCommand { index: 0 }.to_string(), "command 1 came out not finite");
    assert!(BadFrame::Breakdown(Breakdown::NonPositive { iteration: 3 }).to_string().contains("iteration 4"));
}
