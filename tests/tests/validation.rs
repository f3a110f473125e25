//! Every configuration and buffer error: the exact [`Error`] variant and the named [`Field`].
//!
//! Each configuration test clones a small preset, breaks one field, and checks that both
//! [`Config::validate`] and the plan constructor (through [`Storage::build`]) report exactly
//! that field. The buffer tests hand in arenas one element short (or made for another plan).

use fewha_core::config::{Dm, Layer, Levels, Regularization, Wfs, MAX_WFS};
use fewha_core::error::{Grid, Target};
use fewha_core::{Config, Error, Field, Layout, Plan, PlanStorage, Serial, State};
use fewha_host::presets::{LeastSquaresFit, Preset, PresetMode};

/// The MOAO directions of a MOAO preset.
fn moao_directions(p: &mut Preset) -> &mut Vec<[f32; 2]> {
    match &mut p.mode {
        PresetMode::Moao(directions) => directions,
        other => panic!("not MOAO: {other:?}"),
    }
}

/// The least-squares fit settings of an MCAO-fit preset.
fn least_squares(p: &mut Preset) -> &mut LeastSquaresFit {
    match &mut p.mode {
        PresetMode::McaoFit(fit) => fit,
        other => panic!("not MCAO with the least-squares fit: {other:?}"),
    }
}
use fewha_host::storage::Storage;
use fewha_tests::configs::{small_ltao, small_mcao, small_moao, Rng};

/// The error the plan constructor reports for `preset` (it must fail): sizing the arenas
/// already fails for a list beyond the core's capacities or a grid beyond the largest.
fn build_error(preset: &Preset) -> Error {
    let cfg = preset.config();
    let mut storage = match Storage::new(&cfg) {
        Ok(storage) => storage,
        Err(e) => return e,
    };
    match storage.build(cfg) {
        Ok(_) => panic!("the plan was built, but the configuration is invalid: {preset:?}"),
        Err(e) => e,
    }
}

/// Asserts that `preset` is rejected with `InvalidParameter` naming `field`, by `validate`
/// and by the plan constructor alike; returns the error.
#[track_caller]
fn expect_invalid(preset: &Preset, field: Field) -> Error {
    let cfg = preset.config();
    let validated = cfg.validate();
    match validated {
        Err(Error::InvalidParameter { field: f, reason }) => {
            assert_eq!(f, field, "validate named the wrong field (reason: {reason})");
            assert!(!reason.is_empty());
        }
        other => panic!("validate: expected InvalidParameter at {field}, got {other:?}"),
    }
    let built = build_error(preset);
    assert_eq!(Err(built), validated, "the plan constructor and validate disagree");
    // The message names the field.
    let message = built.to_string();
    assert!(message.contains(&field.to_string()), "{message:?} does not name {field}");
    built
}

#[test]
fn presets_are_valid() {
    // Without this, every rejection below could come from a broken baseline.
    for preset in [small_mcao(), small_ltao(), small_moao()] {
        let cfg = preset.config();
        assert_eq!(cfg.validate(), Ok(()));
        let mut storage = Storage::new(&cfg).expect("layout");
        assert!(storage.build(cfg).is_ok());
    }
}

// ---------------------------------------------------------------- telescope

#[test]
fn telescope_diameter_zero() {
    let mut p = small_mcao();
    p.telescope.diameter = 0.0;
    expect_invalid(&p, Field::of("telescope", "diameter"));
}

#[test]
fn telescope_diameter_nan() {
    let mut p = small_mcao();
    p.telescope.diameter = f32::NAN;
    expect_invalid(&p, Field::of("telescope", "diameter"));
}

#[test]
fn telescope_diameter_negative() {
    let mut p = small_mcao();
    p.telescope.diameter = -8.0;
    expect_invalid(&p, Field::of("telescope", "diameter"));
}

#[test]
fn telescope_diameter_infinite() {
    let mut p = small_mcao();
    p.telescope.diameter = f32::INFINITY;
    expect_invalid(&p, Field::of("telescope", "diameter"));
}

#[test]
fn telescope_obstruction_one() {
    let mut p = small_mcao();
    p.telescope.obstruction = 1.0;
    expect_invalid(&p, Field::of("telescope", "obstruction"));
}

#[test]
fn telescope_obstruction_above_one() {
    let mut p = small_mcao();
    p.telescope.obstruction = 1.5;
    expect_invalid(&p, Field::of("telescope", "obstruction"));
}

#[test]
fn telescope_obstruction_negative_or_nan() {
    let mut p = small_mcao();
    p.telescope.obstruction = -0.1;
    expect_invalid(&p, Field::of("telescope", "obstruction"));
    p.telescope.obstruction = f32::NAN;
    expect_invalid(&p, Field::of("telescope", "obstruction"));
}

#[test]
fn telescope_without_obstruction_is_valid() {
    let mut p = small_mcao();
    p.telescope.obstruction = 0.0;
    assert_eq!(p.config().validate(), Ok(()));
}

// ---------------------------------------------------------------- wfs

#[test]
fn wfs_list_empty() {
    let mut p = small_mcao();
    p.wfs.clear();
    expect_invalid(&p, Field::of("wfs", "list"));
}

#[test]
fn wfs_list_too_long() {
    let mut p = small_mcao();
    let extra = p.wfs[0];
    while p.wfs.len() <= MAX_WFS {
        p.wfs.push(extra);
    }
    assert_eq!(p.wfs.len(), MAX_WFS + 1);
    expect_invalid(&p, Field::of("wfs", "list"));
}

#[test]
fn wfs_list_at_capacity_is_valid() {
    let mut p = small_mcao();
    let extra = p.wfs[0];
    while p.wfs.len() < MAX_WFS {
        p.wfs.push(extra);
    }
    assert_eq!(p.config().validate(), Ok(()));
}

#[test]
fn wfs_subapertures_zero() {
    let mut p = small_mcao();
    p.wfs[1].subapertures = 0;
    expect_invalid(&p, Field::at("wfs", 1, "subapertures"));
}

#[test]
fn wfs_nodes_per_subaperture_zero() {
    let mut p = small_mcao();
    p.wfs[2].nodes_per_subaperture = 0;
    expect_invalid(&p, Field::at("wfs", 2, "nodes_per_subaperture"));
}

#[test]
fn wfs_fine_grid_too_large() {
    let mut p = small_mcao();
    // 2 x 4097 = 8194 fine cells per side > 8192.
    p.wfs[2].nodes_per_subaperture = 4097;
    expect_invalid(&p, Field::at("wfs", 2, "nodes_per_subaperture"));
}

#[test]
fn wfs_direction_nan() {
    let mut p = small_mcao();
    p.wfs[1].direction[1] = f32::NAN;
    expect_invalid(&p, Field::at("wfs", 1, "direction"));
}

#[test]
fn wfs_direction_infinite() {
    let mut p = small_mcao();
    p.wfs[0].direction[0] = f32::NEG_INFINITY;
    expect_invalid(&p, Field::at("wfs", 0, "direction"));
}

#[test]
fn wfs_noise_sigma_zero() {
    let mut p = small_mcao();
    p.wfs[1].noise_sigma = 0.0;
    expect_invalid(&p, Field::at("wfs", 1, "noise_sigma"));
}

#[test]
fn wfs_noise_sigma_negative() {
    let mut p = small_mcao();
    p.wfs[1].noise_sigma = -1.0;
    expect_invalid(&p, Field::at("wfs", 1, "noise_sigma"));
}

#[test]
fn wfs_noise_sigma_nan() {
    let mut p = small_mcao();
    p.wfs[1].noise_sigma = f32::NAN;
    expect_invalid(&p, Field::at("wfs", 1, "noise_sigma"));
}

#[test]
fn wfs_noise_sigma_infinite() {
    let mut p = small_mcao();
    p.wfs[2].noise_sigma = f32::INFINITY;
    expect_invalid(&p, Field::at("wfs", 2, "noise_sigma"));
}

#[test]
fn wfs_illumination_threshold_zero() {
    let mut p = small_mcao();
    p.wfs[0].illumination_threshold = 0.0;
    expect_invalid(&p, Field::at("wfs", 0, "illumination_threshold"));
}

#[test]
fn wfs_illumination_threshold_above_one() {
    let mut p = small_mcao();
    p.wfs[2].illumination_threshold = 1.01;
    expect_invalid(&p, Field::at("wfs", 2, "illumination_threshold"));
}

#[test]
fn wfs_illumination_threshold_nan() {
    let mut p = small_mcao();
    p.wfs[2].illumination_threshold = f32::NAN;
    expect_invalid(&p, Field::at("wfs", 2, "illumination_threshold"));
}

#[test]
fn wfs_illumination_threshold_one_is_valid() {
    let mut p = small_mcao();
    p.wfs[2].illumination_threshold = 1.0;
    assert_eq!(p.config().validate(), Ok(()));
}

#[test]
fn wfs_laser_below_a_layer() {
    let mut p = small_mcao();
    // The layer at 4 km is above a 3 km laser spot.
    p.wfs[1] = Wfs::laser(8, p.wfs[1].direction, 3000.0, 1.0);
    expect_invalid(&p, Field::at("wfs", 1, "guide_star.height"));
}

#[test]
fn wfs_laser_at_a_layer_height() {
    let mut p = small_mcao();
    p.wfs[0] = Wfs::laser(8, p.wfs[0].direction, 4000.0, 1.0);
    expect_invalid(&p, Field::at("wfs", 0, "guide_star.height"));
}

#[test]
fn wfs_laser_below_a_mirror() {
    let mut p = small_ltao();
    // Layers at 0 and 1 km, the only mirror at 2 km, the laser at 1.5 km.
    p.layers[1].height = 1000.0;
    p.dms[0].height = 2000.0;
    p.wfs[0] = Wfs::laser(8, p.wfs[0].direction, 1500.0, 1.0);
    expect_invalid(&p, Field::at("wfs", 0, "guide_star.height"));
}

#[test]
fn wfs_laser_height_nan() {
    let mut p = small_mcao();
    p.wfs[1] = Wfs::laser(8, p.wfs[1].direction, f32::NAN, 1.0);
    expect_invalid(&p, Field::at("wfs", 1, "guide_star.height"));
}

// ---------------------------------------------------------------- layers

#[test]
fn layers_empty() {
    let mut p = small_mcao();
    p.layers.clear();
    expect_invalid(&p, Field::of("layers", "list"));
}

#[test]
fn layer_size_not_power_of_two() {
    let mut p = small_mcao();
    p.layers[1].size = 12;
    expect_invalid(&p, Field::at("layers", 1, "size"));
}

#[test]
fn layer_size_zero() {
    let mut p = small_mcao();
    p.layers[0].size = 0;
    expect_invalid(&p, Field::at("layers", 0, "size"));
}

#[test]
fn layer_size_two() {
    let mut p = small_mcao();
    p.layers[1].size = 2;
    expect_invalid(&p, Field::at("layers", 1, "size"));
}

#[test]
fn layer_size_one() {
    let mut p = small_mcao();
    p.layers[1].size = 1;
    expect_invalid(&p, Field::at("layers", 1, "size"));
}

#[test]
fn layer_size_too_large() {
    let mut p = small_mcao();
    p.layers[1].size = 16384;
    // Only validate: the plan would need gigabytes of storage.
    match p.config().validate() {
        Err(Error::InvalidParameter { field, .. }) => assert_eq!(field, Field::at("layers", 1, "size")),
        other => panic!("expected InvalidParameter at layers[1].size, got {other:?}"),
    }
}

#[test]
fn layer_spacing_zero() {
    let mut p = small_mcao();
    p.layers[1].spacing = 0.0;
    expect_invalid(&p, Field::at("layers", 1, "spacing"));
}

#[test]
fn layer_spacing_negative() {
    let mut p = small_mcao();
    p.layers[0].spacing = -1.0;
    expect_invalid(&p, Field::at("layers", 0, "spacing"));
}

#[test]
fn layer_spacing_nan() {
    let mut p = small_mcao();
    p.layers[0].spacing = f32::NAN;
    expect_invalid(&p, Field::at("layers", 0, "spacing"));
}

#[test]
fn layer_height_negative() {
    let mut p = small_mcao();
    p.layers[1].height = -10.0;
    expect_invalid(&p, Field::at("layers", 1, "height"));
}

#[test]
fn layer_cn2_fraction_above_one() {
    let mut p = small_mcao();
    p.layers[0].cn2_fraction = 1.5;
    expect_invalid(&p, Field::at("layers", 0, "cn2_fraction"));
}

#[test]
fn layer_cn2_fraction_zero() {
    let mut p = small_mcao();
    p.layers[1].cn2_fraction = 0.0;
    expect_invalid(&p, Field::at("layers", 1, "cn2_fraction"));
}

#[test]
fn layer_cn2_fraction_negative() {
    let mut p = small_mcao();
    p.layers[1].cn2_fraction = -0.4;
    expect_invalid(&p, Field::at("layers", 1, "cn2_fraction"));
}

#[test]
fn layer_cn2_fraction_nan() {
    let mut p = small_mcao();
    p.layers[1].cn2_fraction = f32::NAN;
    expect_invalid(&p, Field::at("layers", 1, "cn2_fraction"));
}

#[test]
fn layer_fractions_do_not_sum_to_one() {
    let mut p = small_mcao();
    p.layers[0].cn2_fraction = 0.5;
    expect_invalid(&p, Field::of("layers", "cn2_fraction"));
    p.layers[0].cn2_fraction = 0.7;
    expect_invalid(&p, Field::of("layers", "cn2_fraction"));
}

#[test]
fn layer_fractions_summing_to_one_within_tolerance_are_valid() {
    let mut p = small_mcao();
    p.layers[0].cn2_fraction = 0.6005;
    assert_eq!(p.config().validate(), Ok(()));
}

// ---------------------------------------------------------------- dms

#[test]
fn dm_actuators_below_two() {
    let mut p = small_mcao();
    p.dms[1].actuators = 1;
    expect_invalid(&p, Field::at("dms", 1, "actuators"));
    p.dms[1].actuators = 0;
    expect_invalid(&p, Field::at("dms", 1, "actuators"));
}

#[test]
fn dm_pitch_nan() {
    let mut p = small_mcao();
    p.dms[0].pitch = f32::NAN;
    expect_invalid(&p, Field::at("dms", 0, "pitch"));
}

#[test]
fn dm_pitch_zero() {
    let mut p = small_mcao();
    p.dms[1].pitch = 0.0;
    expect_invalid(&p, Field::at("dms", 1, "pitch"));
}

#[test]
fn dm_height_negative() {
    let mut p = small_mcao();
    p.dms[0].height = -1.0;
    expect_invalid(&p, Field::at("dms", 0, "height"));
}

#[test]
fn dm_list_empty() {
    let mut p = small_mcao();
    p.dms.clear();
    expect_invalid(&p, Field::of("dms", "list"));
}

// ---------------------------------------------------------------- mode

#[test]
fn mcao_with_fewer_mirrors_than_layers() {
    let mut p = small_mcao();
    p.dms.pop();
    expect_invalid(&p, Field::of("dms", "list"));
}

#[test]
fn mcao_with_more_mirrors_than_layers() {
    let mut p = small_mcao();
    p.dms.push(Dm::new(8000.0, 9, 1.0));
    expect_invalid(&p, Field::of("dms", "list"));
}

#[test]
fn ltao_with_two_mirrors() {
    let mut p = small_ltao();
    p.dms.push(Dm::new(4000.0, 9, 1.0));
    expect_invalid(&p, Field::of("dms", "list"));
}

#[test]
fn ltao_direction_nan() {
    let mut p = small_ltao();
    p.mode = PresetMode::Ltao([0.0, f32::NAN]);
    expect_invalid(&p, Field::of("mode", "direction"));
}

#[test]
fn moao_direction_count_mismatch() {
    let mut p = small_moao();
    moao_directions(&mut p).push([0.0, 0.0]);
    expect_invalid(&p, Field::of("mode", "directions"));
    let mut p = small_moao();
    p.dms.push(Dm::new(0.0, 9, 1.0));
    expect_invalid(&p, Field::of("mode", "directions"));
}

#[test]
fn moao_direction_nan() {
    let mut p = small_moao();
    moao_directions(&mut p)[1][0] = f32::NAN;
    expect_invalid(&p, Field::at("mode", 1, "directions"));
}

// ---------------------------------------------------------------- solver

#[test]
fn solver_iterations_zero() {
    let mut p = small_mcao();
    p.solver.iterations = 0;
    expect_invalid(&p, Field::of("solver", "iterations"));
}

#[test]
fn solver_r0_zero() {
    let mut p = small_mcao();
    p.solver.r0 = 0.0;
    expect_invalid(&p, Field::of("solver", "r0"));
}

#[test]
fn solver_r0_negative() {
    let mut p = small_mcao();
    p.solver.r0 = -0.15;
    expect_invalid(&p, Field::of("solver", "r0"));
}

#[test]
fn solver_r0_nan() {
    let mut p = small_mcao();
    p.solver.r0 = f32::NAN;
    expect_invalid(&p, Field::of("solver", "r0"));
}

#[test]
fn solver_regularization_scale_zero() {
    let mut p = small_mcao();
    p.solver.regularization = Regularization::Physical { scale: 0.0 };
    expect_invalid(&p, Field::of("solver", "regularization.scale"));
}

#[test]
fn solver_regularization_scale_negative() {
    let mut p = small_mcao();
    p.solver.regularization = Regularization::Physical { scale: -1.0 };
    expect_invalid(&p, Field::of("solver", "regularization.scale"));
}

#[test]
fn solver_fixed_alpha_nan() {
    let mut p = small_mcao();
    p.solver.regularization = Regularization::Fixed(f32::NAN);
    expect_invalid(&p, Field::of("solver", "regularization.alpha"));
}

#[test]
fn solver_fixed_alpha_non_positive() {
    let mut p = small_mcao();
    p.solver.regularization = Regularization::Fixed(0.0);
    expect_invalid(&p, Field::of("solver", "regularization.alpha"));
    p.solver.regularization = Regularization::Fixed(-2.0);
    expect_invalid(&p, Field::of("solver", "regularization.alpha"));
}

#[test]
fn solver_fixed_alpha_positive_is_valid() {
    let mut p = small_mcao();
    p.solver.regularization = Regularization::Fixed(0.25);
    let cfg = p.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let r = storage.build(cfg).expect("a fixed alpha of 0.25 is valid");
    assert_eq!(r.plan().alpha(), 0.25);
}

/// The plan's error for a valid configuration whose alpha is not a positive finite f32.
#[track_caller]
fn expect_alpha_rejected(p: &Preset) {
    assert_eq!(p.config().validate(), Ok(()));
    match build_error(p) {
        Error::InvalidParameter { field, .. } => assert_eq!(field, Field::of("solver", "regularization")),
        other => panic!("expected InvalidParameter at solver.regularization, got {other:?}"),
    }
}

#[test]
fn solver_physical_alpha_overflowing_f32() {
    // Each parameter is valid, but an enormous r0 times a large scale puts the physical
    // alpha (~ r0^(5/3)) beyond f32: the plan names the regularisation.
    let mut p = small_mcao();
    p.solver.r0 = 1e20;
    p.solver.regularization = Regularization::Physical { scale: 1e20 };
    expect_alpha_rejected(&p);
}

#[test]
fn solver_physical_alpha_underflowing_f32() {
    // A subnormal scale is finite and positive, but alpha (the physical default, ~4.4e-9 here,
    // times 1e-40) rounds to 0 in f32: no prior at all, which the plan must not accept.
    let mut p = small_mcao();
    p.solver.regularization = Regularization::Physical { scale: 1e-40 };
    assert_eq!(p.config().validate(), Ok(()));
    let cfg = p.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    match storage.build(cfg) {
        Ok(r) => panic!("the plan was built with alpha = {:e}", r.plan().alpha()),
        Err(Error::InvalidParameter { field, .. }) => assert_eq!(field, Field::of("solver", "regularization")),
        Err(other) => panic!("expected InvalidParameter at solver.regularization, got {other:?}"),
    }
}

#[test]
fn solver_levels_zero() {
    let mut p = small_mcao();
    p.basis.levels = Levels::Fixed(0);
    expect_invalid(&p, Field::of("basis", "levels"));
}

#[test]
fn solver_levels_above_log2_n() {
    let mut p = small_mcao();
    // Layers are 16 x 16: at most 4 levels.
    p.basis.levels = Levels::Fixed(5);
    expect_invalid(&p, Field::of("basis", "levels"));
}

#[test]
fn solver_levels_above_log2_of_the_smallest_layer() {
    let mut p = small_mcao();
    // 8 x 8 of 2 m still holds every footprint; 4 levels fit layer 0 but not layer 1.
    p.layers[1].size = 8;
    p.layers[1].spacing = 2.0;
    p.basis.levels = Levels::Fixed(4);
    expect_invalid(&p, Field::of("basis", "levels"));
    p.basis.levels = Levels::Fixed(3);
    assert_eq!(p.config().validate(), Ok(()));
}

#[test]
fn solver_levels_at_log2_n_is_valid() {
    let mut p = small_mcao();
    p.basis.levels = Levels::Fixed(4);
    assert_eq!(p.config().validate(), Ok(()));
}

// ---------------------------------------------------------------- control

#[test]
fn control_gain_zero() {
    let mut p = small_mcao();
    p.control.gain = 0.0;
    expect_invalid(&p, Field::of("control", "gain"));
}

#[test]
fn control_gain_above_one() {
    let mut p = small_mcao();
    p.control.gain = 1.5;
    expect_invalid(&p, Field::of("control", "gain"));
}

#[test]
fn control_leak_out_of_range() {
    for leak in [-0.1, 1.0, f32::NAN, f32::INFINITY] {
        let mut p = small_mcao();
        p.control.leak = leak;
        expect_invalid(&p, Field::of("control", "leak"));
    }
    let mut p = small_mcao();
    p.control.leak = 0.999;
    assert_eq!(p.config().validate(), Ok(()));
}

#[test]
fn control_gain_nan() {
    let mut p = small_mcao();
    p.control.gain = f32::NAN;
    expect_invalid(&p, Field::of("control", "gain"));
}

#[test]
fn control_gain_one_is_valid() {
    let mut p = small_mcao();
    p.control.gain = 1.0;
    assert_eq!(p.config().validate(), Ok(()));
}

// ---------------------------------------------------------------- display

#[test]
fn display_names_the_field() {
    let mut p = small_mcao();
    p.wfs[1].noise_sigma = f32::NAN;
    let message = build_error(&p).to_string();
    assert!(message.contains("wfs[1].noise_sigma"), "{message}");

    let mut p = small_mcao();
    p.control.gain = 2.0;
    let message = build_error(&p).to_string();
    assert!(message.contains("control.gain"), "{message}");

    assert_eq!(Field::at("layers", 3, "size").to_string(), "layers[3].size");
    assert_eq!(Field::of("solver", "r0").to_string(), "solver.r0");
}

// ---------------------------------------------------------------- footprints

#[test]
fn layer_footprint_outside_its_grid_small_spacing() {
    let mut p = small_mcao();
    // 16 points of 0.5 m: usable half-width 3.25 m < the 4 m half-pupil of every sensor.
    p.layers[0].spacing = 0.5;
    assert_eq!(p.config().validate(), Ok(()), "validation alone cannot see footprints");
    match build_error(&p) {
        Error::FootprintOutsideGrid { source, target, extent, limit } => {
            assert_eq!(source, Grid::Layer(0));
            assert_eq!(target, Target::Wfs(0));
            assert_eq!(limit, 3.25);
            assert!(extent > limit && extent >= 4.0, "extent {extent}");
        }
        other => panic!("expected FootprintOutsideGrid, got {other:?}"),
    }
}

#[test]
fn layer_footprint_outside_its_grid_off_axis() {
    let mut p = small_mcao();
    // The NGS pushed 200" off axis: at 4 km it is shifted by 3.9 m, its footprint reaches
    // 7.9 m from the centre of layer 1 (usable half-width 6.5 m). The LGS fit.
    let r = (200.0 * fewha_host::presets::ARCSEC) as f32;
    p.wfs[2].direction = [0.0, r];
    assert_eq!(p.config().validate(), Ok(()));
    match build_error(&p) {
        Error::FootprintOutsideGrid { source, target, extent, limit } => {
            assert_eq!(source, Grid::Layer(1));
            assert_eq!(target, Target::Wfs(2));
            assert_eq!(limit, 6.5);
            assert!(extent > 7.8 && extent < 8.0, "extent {extent}");
        }
        other => panic!("expected FootprintOutsideGrid, got {other:?}"),
    }
}

#[test]
fn layer_footprint_just_inside_is_accepted() {
    let mut p = small_mcao();
    // 16 points of 0.62 m: usable half-width 4.03 m >= the LGS footprints (4 m on the
    // ground, at most 4.2 m at 4 km on a 1 m grid). Only layer 0 shrinks.
    p.layers[0].spacing = 0.62;
    let cfg = p.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    assert!(storage.build(cfg).is_ok());
}

#[test]
fn fitting_footprint_outside_its_layer() {
    let mut p = small_mcao();
    // DM 1 with 15 actuators of 1 m reaches 7 m from the centre of layer 1 (usable 6.5 m).
    p.dms[1] = Dm::new(4000.0, 15, 1.0);
    assert_eq!(p.config().validate(), Ok(()));
    match build_error(&p) {
        Error::FootprintOutsideGrid { source, target, extent, limit } => {
            assert_eq!(source, Grid::Layer(1));
            assert_eq!(target, Target::Dm(1));
            assert_eq!(extent, 7.0);
            assert_eq!(limit, 6.5);
        }
        other => panic!("expected FootprintOutsideGrid, got {other:?}"),
    }
}

#[test]
fn fitting_footprint_outside_off_axis_ltao() {
    let mut p = small_ltao();
    // The LTAO science direction far off axis: at 4 km the fitted footprint of the 9 x 9
    // mirror (4 m half-width) is shifted by 3.9 m.
    p.mode = PresetMode::Ltao([(200.0 * fewha_host::presets::ARCSEC) as f32, 0.0]);
    assert_eq!(p.config().validate(), Ok(()));
    match build_error(&p) {
        Error::FootprintOutsideGrid { source, target, .. } => {
            assert_eq!(source, Grid::Layer(1));
            assert_eq!(target, Target::Dm(0));
        }
        other => panic!("expected FootprintOutsideGrid, got {other:?}"),
    }
}

#[test]
fn footprint_error_display() {
    let mut p = small_mcao();
    p.dms[1] = Dm::new(4000.0, 15, 1.0);
    let message = build_error(&p).to_string();
    assert!(message.contains("DM 1") && message.contains("layer 1"), "{message}");
}

// ---------------------------------------------------------------- buffers

struct Arenas {
    f32s: Vec<f32>,
    u32s: Vec<u32>,
    u8s: Vec<u8>,
    state: Vec<f32>,
    scratch: Vec<f32>,
}

fn arenas(cfg: &Config) -> Arenas {
    let l = Layout::new(cfg).expect("layout");
    Arenas {
        f32s: vec![0.0; l.plan_f32_len()],
        u32s: vec![0; l.plan_u32_len()],
        u8s: vec![0; l.plan_u8_len()],
        state: vec![0.0; l.state_len()],
        scratch: vec![0.0; l.scratch_len()],
    }
}

fn plan_error(cfg: Config, a: &mut Arenas) -> Error {
    match Plan::new(cfg, PlanStorage { f32s: &mut a.f32s, u32s: &mut a.u32s, u8s: &mut a.u8s }, &mut a.scratch) {
        Ok(_) => panic!("the plan was built with a wrong buffer"),
        Err(e) => e,
    }
}

#[test]
fn plan_f32_arena_short() {
    let p = small_mcao();
    let cfg = p.config();
    let mut a = arenas(&cfg);
    let expected = a.f32s.len();
    a.f32s.pop();
    assert_eq!(plan_error(cfg, &mut a), Error::BufferLength { buffer: "plan.f32", expected, found: expected - 1 });
}

#[test]
fn plan_f32_arena_long() {
    let p = small_mcao();
    let cfg = p.config();
    let mut a = arenas(&cfg);
    let expected = a.f32s.len();
    a.f32s.push(0.0);
    assert_eq!(plan_error(cfg, &mut a), Error::BufferLength { buffer: "plan.f32", expected, found: expected + 1 });
}

#[test]
fn plan_u32_arena_short() {
    let p = small_mcao();
    let cfg = p.config();
    let mut a = arenas(&cfg);
    let expected = a.u32s.len();
    a.u32s.pop();
    assert_eq!(plan_error(cfg, &mut a), Error::BufferLength { buffer: "plan.u32", expected, found: expected - 1 });
}

#[test]
fn plan_u8_arena_short() {
    let p = small_mcao();
    let cfg = p.config();
    let mut a = arenas(&cfg);
    let expected = a.u8s.len();
    a.u8s.pop();
    assert_eq!(plan_error(cfg, &mut a), Error::BufferLength { buffer: "plan.u8", expected, found: expected - 1 });
}

#[test]
fn plan_scratch_short() {
    let p = small_mcao();
    let cfg = p.config();
    let mut a = arenas(&cfg);
    let expected = a.scratch.len();
    a.scratch.pop();
    assert_eq!(plan_error(cfg, &mut a), Error::BufferLength { buffer: "scratch", expected, found: expected - 1 });
}

#[test]
fn plan_buffer_error_display_names_the_buffer() {
    let p = small_mcao();
    let cfg = p.config();
    let mut a = arenas(&cfg);
    a.u8s.pop();
    let message = plan_error(cfg, &mut a).to_string();
    assert!(message.contains("plan.u8"), "{message}");
}

#[test]
fn state_wrong_length() {
    let p = small_mcao();
    let cfg = p.config();
    let mut a = arenas(&cfg);
    let plan =
        Plan::new(cfg, PlanStorage { f32s: &mut a.f32s, u32s: &mut a.u32s, u8s: &mut a.u8s }, &mut a.scratch).unwrap();
    let expected = a.state.len();
    let mut short = vec![0.0f32; expected - 1];
    assert_eq!(
        State::new(&plan, &mut short).err(),
        Some(Error::BufferLength { buffer: "state", expected, found: expected - 1 })
    );
    let mut long = vec![0.0f32; expected + 1];
    assert_eq!(
        State::new(&plan, &mut long).err(),
        Some(Error::BufferLength { buffer: "state", expected, found: expected + 1 })
    );
    assert!(State::new(&plan, &mut a.state).is_ok());
}

#[test]
fn step_slopes_wrong_length() {
    let p = small_mcao();
    let cfg = p.config();
    let expected = cfg.slope_len();
    let mut storage = Storage::new(&cfg).expect("layout");
    let mut r = storage.build(cfg).unwrap();
    let (plan, state, scratch) = r.parts();
    let before: Vec<u32> = state.as_slice().iter().map(|v| v.to_bits()).collect();
    for found in [expected - 1, expected + 1, 0] {
        let slopes = Rng(7).vector(found);
        assert_eq!(
            plan.step(&Serial, state, scratch, &slopes),
            Err(Error::BufferLength { buffer: "slopes", expected, found })
        );
    }
    let after: Vec<u32> = state.as_slice().iter().map(|v| v.to_bits()).collect();
    assert_eq!(before, after, "a rejected call must not touch the state");
    // The right length works.
    let slopes = Rng(7).vector(expected);
    assert!(plan.step(&Serial, state, scratch, &slopes).is_ok());
}

#[test]
fn step_scratch_wrong_length() {
    let p = small_mcao();
    let cfg = p.config();
    let expected = Layout::new(&cfg).expect("layout").scratch_len();
    let mut storage = Storage::new(&cfg).expect("layout");
    let mut r = storage.build(cfg).unwrap();
    let (plan, state, scratch) = r.parts();
    let slopes = Rng(8).vector(cfg.slope_len());
    assert_eq!(
        plan.step(&Serial, state, &mut scratch[..expected - 1], &slopes),
        Err(Error::BufferLength { buffer: "scratch", expected, found: expected - 1 })
    );
    let mut long = vec![0.0f32; expected + 1];
    assert_eq!(
        plan.step(&Serial, state, &mut long, &slopes),
        Err(Error::BufferLength { buffer: "scratch", expected, found: expected + 1 })
    );
    assert!(state.as_slice().iter().all(|v| v.to_bits() == 0));
}

#[test]
fn step_state_of_another_length() {
    // A state made for the LTAO plan (fewer commands) handed to the MCAO plan.
    let mcao = small_mcao();
    let ltao = small_ltao();
    let (cm, cl) = (mcao.config(), ltao.config());
    let expected = Layout::new(&cm).expect("layout").state_len();
    let found = Layout::new(&cl).expect("layout").state_len();
    assert_ne!(expected, found);
    let mut sm = Storage::new(&cm).expect("layout");
    let mut sl = Storage::new(&cl).expect("layout");
    let mut rm = sm.build(cm).unwrap();
    let mut rl = sl.build(cl).unwrap();
    let slopes = Rng(9).vector(cm.slope_len());
    assert_eq!(
        {
            let (plan, _, scratch) = rm.parts();
            plan.step(&Serial, rl.state_mut(), scratch, &slopes)
        },
        Err(Error::BufferLength { buffer: "state", expected, found })
    );
}

#[test]
fn step_state_of_another_plan_same_length() {
    // Same state length (3 n_c + 2 n_a = 3 * 512 + 2 * 162 = 3 * 320 + 2 * 450), other
    // regions: the step must notice that the state was made for another plan.
    let a = small_mcao();
    let mut b = small_mcao();
    b.layers[1] = Layer::new(4000.0, 0.4, 8, 2.0);
    b.dms = vec![Dm::new(0.0, 15, 0.4), Dm::new(4000.0, 15, 0.4)];
    let (ca, cb) = (a.config(), b.config());
    assert_eq!(Layout::new(&ca).expect("layout").state_len(), Layout::new(&cb).expect("layout").state_len());
    assert_ne!(Layout::new(&ca).expect("layout").state.commands, Layout::new(&cb).expect("layout").state.commands);
    assert_eq!(ca.slope_len(), cb.slope_len());
    let mut sa = Storage::new(&ca).expect("layout");
    let mut sb = Storage::new(&cb).expect("layout");
    let mut ra = sa.build(ca).unwrap();
    let mut rb = sb.build(cb).unwrap();
    let slopes = Rng(10).vector(ca.slope_len());
    assert_eq!(
        {
            let (plan, _, scratch) = ra.parts();
            plan.step(&Serial, rb.state_mut(), scratch, &slopes)
        },
        Err(Error::PlanMismatch { buffer: "state" })
    );
}

#[test]
fn wfs_without_active_subapertures() {
    // An obstruction of 0.95 leaves every 8 x 8 subaperture below the threshold.
    let mut p = small_mcao();
    p.telescope.obstruction = 0.95;
    assert!(p.config().validate().is_ok(), "a plan-time check, not a parameter range");
    match build_error(&p) {
        Error::InvalidParameter { field, .. } => assert_eq!(field, Field::at("wfs", 0, "subapertures")),
        other => panic!("expected the sensor without active subapertures to be named, got {other:?}"),
    }
}

// ---------------------------------------------------------------- elongation and L > M fit

#[test]
fn elongation_on_a_natural_guide_star() {
    let mut p = fewha_tests::configs::small_mcao_elongated();
    p.wfs[2].elongation = p.wfs[0].elongation;
    expect_invalid(&p, Field::at("wfs", 2, "elongation"));
}

#[test]
fn elongation_spot_size_zero_and_thickness_negative() {
    let mut p = fewha_tests::configs::small_mcao_elongated();
    if let Some(e) = p.wfs[1].elongation.as_mut() {
        e.spot_size = 0.0;
    }
    expect_invalid(&p, Field::at("wfs", 1, "elongation.spot_size"));
    let mut p = fewha_tests::configs::small_mcao_elongated();
    if let Some(e) = p.wfs[0].elongation.as_mut() {
        e.sodium_thickness = -1.0;
    }
    expect_invalid(&p, Field::at("wfs", 0, "elongation.sodium_thickness"));
    let mut p = fewha_tests::configs::small_mcao_elongated();
    if let Some(e) = p.wfs[0].elongation.as_mut() {
        e.launch = [f32::NAN, 0.0];
    }
    expect_invalid(&p, Field::at("wfs", 0, "elongation.launch"));
}

#[test]
fn fit_directions_weights_and_iterations() {
    use fewha_tests::configs::small_fit;
    let mut p = small_fit(4);
    least_squares(&mut p).directions.clear();
    least_squares(&mut p).weights.clear();
    expect_invalid(&p, Field::of("mode", "directions"));
    let mut p = small_fit(4);
    least_squares(&mut p).weights.pop();
    expect_invalid(&p, Field::of("mode", "weights"));
    let mut p = small_fit(4);
    least_squares(&mut p).weights = vec![0.0; 3];
    expect_invalid(&p, Field::of("mode", "weights"));
    let mut p = small_fit(4);
    least_squares(&mut p).weights[1] = -1.0;
    expect_invalid(&p, Field::at("mode", 1, "weights"));
    let mut p = small_fit(0);
    expect_invalid(&p, Field::of("mode", "iterations"));
    least_squares(&mut p).iterations = 201;
    expect_invalid(&p, Field::of("mode", "iterations"));
    let mut p = small_fit(4);
    least_squares(&mut p).directions[2] = [f32::INFINITY, 0.0];
    expect_invalid(&p, Field::at("mode", 2, "directions"));
}

#[test]
fn fit_direction_outside_a_layer() {
    // 10 arcmin at 8 km leaves the 16 m layer grid.
    let mut p = fewha_tests::configs::small_fit(4);
    least_squares(&mut p).directions[1] = [(600.0 * fewha_host::presets::ARCSEC) as f32, 0.0];
    assert!(p.config().validate().is_ok(), "a plan-time check");
    match build_error(&p) {
        Error::FootprintOutsideGrid { source, target, .. } => {
            assert_eq!(target, Target::FitDirection(1));
            assert!(matches!(source, Grid::Layer(_)));
        }
        other => panic!("expected the fit direction's footprint error, got {other:?}"),
    }
}
