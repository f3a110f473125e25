//! Static storage, the firmware way: a `const` configuration, its `const` layout, arenas
//! declared as fixed-size arrays in a `static`, a plan built in them and a step run; and the
//! footprint audit, which must account for exactly those arenas (checked at compile time too).

use std::sync::Mutex;

use fewha_core::config::Layer;
use fewha_core::footprint::{Class, BUFFERS};
use fewha_core::{Config, Footprint, Frame, Layout, Serial};
use fewha_host::storage::Storage;
use fewha_tests::configs::Rng;

/// The reference configuration the firmware runs: two LGS and one NGS (k = 4) on an 8 m
/// telescope, the `small_mcao` system.
use fewha_core::reference::CONFIG;

const LAYOUT: Layout = match Layout::new(&CONFIG) {
    Ok(layout) => layout,
    Err(_) => panic!("the reference configuration exceeds the core's capacities"),
};
const FOOTPRINT: Footprint = Footprint::of(&CONFIG, &LAYOUT);

// The static-memory budget, asserted by the compiler.
const _: () = assert!(FOOTPRINT.total_bytes() < 4 * 1024 * 1024);
// The arenas are what the layout says; the audit counts them, plus the plan descriptor.
const _: () = assert!(
    FOOTPRINT.total(Class::Plan)
        == 4 * LAYOUT.plan_f32_len()
            + 4 * LAYOUT.plan_u32_len()
            + LAYOUT.plan_u8_len()
            + core::mem::size_of::<fewha_core::Reconstructor>()
);
const _: () = assert!(FOOTPRINT.total(Class::State) == 4 * LAYOUT.state_len());
const _: () = assert!(FOOTPRINT.total(Class::Scratch) == 4 * LAYOUT.scratch_len());

/// All five arenas as fixed-size arrays sized by `const` expressions.
type ReferenceArenas = fewha_core::arenas!(LAYOUT);

static ARENAS: Mutex<ReferenceArenas> = Mutex::new(ReferenceArenas::new());

fn bits(v: &[f32]) -> Vec<u32> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// Runs `steps` frames through a reconstructor in the static arenas, returning the state
/// bits after each step.
fn run_static(frames: &[Vec<f32>]) -> Vec<Vec<u32>> {
    let mut guard = ARENAS.lock().unwrap();
    let mut reconstructor = guard.reconstructor(CONFIG).expect("the const configuration is valid");
    frames
        .iter()
        .map(|s| {
            let status = reconstructor.step(&Serial, s).unwrap();
            assert_eq!(status.frame, Frame::Good, "{status:?}");
            assert!(reconstructor.commands().iter().all(|a| a.is_finite()));
            bits(reconstructor.state().as_slice())
        })
        .collect()
}

#[test]
fn const_layout_matches_the_runtime_layout() {
    assert_eq!(CONFIG.validate(), Ok(()));
    assert_eq!(LAYOUT, Layout::new(&CONFIG).expect("layout"));
    assert_eq!(LAYOUT.state_len(), 3 * 2 * 256 + 2 * 2 * 81);
    assert_eq!(CONFIG.slope_len(), 2 * 64 + 2 * 64 + 2 * 4);
    // The static arrays hold exactly the audited bytes (the descriptor aside), up to padding.
    let arrays = FOOTPRINT.total_bytes() - std::mem::size_of::<fewha_core::Reconstructor>();
    assert!((arrays..arrays + 4).contains(&std::mem::size_of::<ReferenceArenas>()));
}

#[test]
fn static_arenas_build_a_plan_and_step() {
    let frames: Vec<Vec<f32>> = {
        let mut rng = Rng(5);
        (0..4).map(|_| rng.vector(CONFIG.slope_len())).collect()
    };
    let from_static = run_static(&frames);
    let last = from_static.last().unwrap();
    assert!(last.iter().any(|&b| b != 0), "the state moved");

    // The same frames through heap storage give the same bits.
    let mut storage = Storage::new(&CONFIG).expect("layout");
    let mut r = storage.build(CONFIG).unwrap();
    let (plan, state, scratch) = r.parts();
    for (k, s) in frames.iter().enumerate() {
        plan.step(&Serial, state, scratch, s).unwrap();
        assert_eq!(bits(state.as_slice()), from_static[k], "step {k}");
    }

    // The static arenas are reusable: a second build and run reproduce the first.
    assert_eq!(run_static(&frames), from_static);
}

#[test]
fn footprint_totals_equal_the_arena_bytes() {
    let footprint = Footprint::new(&CONFIG).unwrap();
    assert_eq!(footprint, FOOTPRINT);
    println!("{footprint}");

    let plan_bytes = 4 * LAYOUT.plan_f32_len()
        + 4 * LAYOUT.plan_u32_len()
        + LAYOUT.plan_u8_len()
        + std::mem::size_of::<fewha_core::Reconstructor>();
    assert_eq!(footprint.total(Class::Plan), plan_bytes);
    assert_eq!(footprint.total(Class::State), 4 * LAYOUT.state_len());
    assert_eq!(footprint.total(Class::Scratch), 4 * LAYOUT.scratch_len());
    assert_eq!(footprint.total_bytes(), plan_bytes + 4 * LAYOUT.state_len() + 4 * LAYOUT.scratch_len());

    // Per element type within the plan, so that no buffer is counted in the wrong arena.
    let of = |class: Class, element: &str| -> usize {
        footprint.buffers.iter().filter(|b| b.class == class && b.element == element).map(|b| b.count).sum()
    };
    assert_eq!(of(Class::Plan, "f32"), LAYOUT.plan_f32_len());
    assert_eq!(of(Class::Plan, "u32"), LAYOUT.plan_u32_len());
    assert_eq!(of(Class::Plan, "u8"), LAYOUT.plan_u8_len());
    assert_eq!(of(Class::Plan, "Reconstructor"), 1);
    assert_eq!(of(Class::State, "f32"), LAYOUT.state_len());
    assert_eq!(of(Class::Scratch, "f32"), LAYOUT.scratch_len());

    // Every entry: bytes = count x element size, a unique name starting with its class.
    let mut names = std::collections::HashSet::new();
    for b in &footprint.buffers {
        let size = match b.element {
            "f32" | "u32" => 4,
            "u8" => 1,
            "Reconstructor" => std::mem::size_of::<fewha_core::Reconstructor>(),
            other => panic!("unknown element type {other}"),
        };
        assert_eq!(b.bytes, b.count * size, "{}", b.name);
        let prefix = match b.class {
            Class::Plan => "plan.",
            Class::State => "state.",
            Class::Scratch => "scratch.",
        };
        assert!(b.name.starts_with(prefix), "{}", b.name);
        assert!(names.insert(b.name), "duplicate {}", b.name);
    }
    assert_eq!(names.len(), BUFFERS);

    // The table lists every buffer and the totals.
    let table = footprint.to_string();
    for b in &footprint.buffers {
        assert!(table.contains(b.name), "{} missing from the table", b.name);
    }
    assert!(table.contains(&footprint.total_bytes().to_string()));
}

#[test]
fn footprint_scales_with_the_configuration() {
    // Doubling the layer side quadruples the coefficient buffers of the state.
    const BIG_LAYERS: [Layer; 2] = [Layer::new(0.0, 0.6, 32, 0.5), Layer::new(4000.0, 0.4, 32, 0.5)];
    const BIG: Config<'static> = Config { layers: &BIG_LAYERS, ..CONFIG };
    let big_layout = Layout::new(&BIG).expect("layout");
    let small = Footprint::new(&CONFIG).unwrap();
    let big = Footprint::new(&BIG).unwrap();
    let coefficients = |f: &Footprint| f.buffers.iter().find(|b| b.name == "state.coefficients").unwrap().count;
    assert_eq!(coefficients(&small), 512);
    assert_eq!(coefficients(&big), 4 * 512);
    assert_eq!(big.total(Class::State), 4 * big_layout.state_len());
    assert!(big.total_bytes() > small.total_bytes());
}
