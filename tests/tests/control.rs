//! The reconstruction loop of Algorithm 1: the closed- and open-loop control laws with the
//! two-step delay and with delays of 1 and 3 frames, the pseudo-open-loop slopes through
//! the commands the slopes were measured through (a^(-1) with the two-step delay), the
//! command history, and the fitting geometry of MCAO, LTAO and MOAO.

use fewha_core::config::Dm;
use fewha_core::internals::solver::system::fitting;
use fewha_core::internals::solver::workspace::carve;
use fewha_core::internals::wavelet;
use fewha_core::{Control, GridOrigin, Plan, Serial};
use fewha_host::presets::Preset;
use fewha_host::storage::Storage;
use fewha_tests::configs::{small_ltao, small_ltao_node_on_axis, small_mcao, small_moao, Rng};
use fewha_tests::dense::{relative_error, rhs_matrix_free, widen};

/// The fitted commands a~ = F W^T c of the core's fitting phase.
fn fitted(plan: &Plan, c: &[f32]) -> Vec<f32> {
    let cfg = plan.config();
    let mut scratch = vec![0.0; plan.layout().scratch_len()];
    let (_, mut ws) = carve(cfg, plan.layout(), &mut scratch);
    fitting(plan.operators(), &Serial, c, &mut ws);
    ws.dms.iter().flat_map(|d| d.fitted.iter().copied()).collect()
}

/// The control law with the leak, bit for bit when the piston removal is off; with it on, the
/// same law minus each mirror's mean (to f32 rounding, the mean taken here in f64), and no
/// layer piston in c.
fn check_control_law(preset: Preset) {
    let control = preset.control;
    let (gain, keep) = (control.gain, 1.0 - control.leak);
    let closed = control.loop_mode == fewha_core::LoopMode::Closed;
    let cfg = preset.config();
    let mut storage = Storage::new(&cfg).expect("layout");
    let mut r = storage.build(preset.config()).expect("plan");
    let mut rng = Rng(21);
    for step in 0..6 {
        let s: Vec<f32> = rng.vector(cfg.slope_len()).iter().map(|v| v * 5.0).collect();
        let a0 = r.state().commands().to_vec();
        let am1 = r.state().measured_commands().to_vec();
        let history = r.state().previous_commands().to_vec();
        assert_eq!(history.len(), (control.delay as usize - 1) * a0.len());
        let status = r.step(&Serial, &s).expect("step");
        assert!(!status.is_bad());
        let tilde = fitted(r.plan(), r.state().coefficients());
        let law: Vec<f32> = (0..a0.len())
            .map(|i| {
                if closed {
                    keep * a0[i] + gain * (tilde[i] - am1[i])
                } else {
                    ((1.0 - gain) * keep) * a0[i] + gain * tilde[i]
                }
            })
            .collect();
        let commands = r.state().commands();
        // The history one step older: a^(-1) = a^(0), a^(-k) = a^(-k+1).
        let older: Vec<f32> = a0.iter().chain(&history).copied().take(history.len()).collect();
        assert_eq!(r.state().previous_commands(), &older[..], "a^(-1) must become a^(0)");
        if control.delay == 1 {
            assert_eq!(r.state().measured_commands(), commands, "a delay of 1 measures through a^(0)");
        }
        if !control.remove_piston {
            for i in 0..a0.len() {
                assert_eq!(commands[i].to_bits(), law[i].to_bits(), "step {step}, command {i}");
            }
            continue;
        }
        for (m, dm) in cfg.dms.iter().enumerate() {
            let range = cfg.command_offset(m)..cfg.command_offset(m) + dm.len();
            let mean = law[range.clone()].iter().map(|v| f64::from(*v)).sum::<f64>() / dm.len() as f64;
            let expected: Vec<f64> = law[range.clone()].iter().map(|v| f64::from(*v) - mean).collect();
            let e = relative_error(&widen(&commands[range.clone()]), &expected);
            assert!(e < 1e-5, "step {step}, DM {m}: commands against the law less its mean: {e:e}");
            let left = commands[range].iter().map(|v| f64::from(*v)).sum::<f64>() / dm.len() as f64;
            let scale = expected.iter().map(|v| v.abs()).fold(0.0, f64::max);
            assert!(left.abs() <= 1e-6 * scale, "step {step}, DM {m}: mean {left:e} left of {scale:e}");
        }
        for l in 0..cfg.layers.len() {
            let region = fewha_core::internals::piston::layer_region(&cfg, l);
            let c = r.state().coefficients();
            let mean: f64 = (0..region.count()).map(|k| f64::from(c[region.at(k)])).sum::<f64>();
            let size: f64 = c.iter().map(|v| f64::from(*v).abs()).fold(0.0, f64::max);
            assert!(mean.abs() <= 1e-6 * size, "step {step}, layer {l}: piston {mean:e} in c (largest {size:e})");
        }
    }
}

#[test]
fn closed_loop_control_law_with_two_step_delay() {
    for preset in [small_mcao(), small_ltao(), small_moao()] {
        check_control_law(preset.clone());
        let mut leaky = preset;
        leaky.control = leaky.control.with_piston_removal(false).with_leak(0.01);
        check_control_law(leaky);
    }
}

/// The law with the slopes measured through a^(0) (a delay of 1) and a^(-2) (3 frames), and
/// the history of 7 (the longest).
#[test]
fn closed_loop_control_law_with_other_delays() {
    for delay in [1, 3, Control::MAX_DELAY] {
        for preset in [small_mcao(), small_ltao()] {
            let mut delayed = preset;
            delayed.control = delayed.control.with_delay(delay).with_piston_removal(delay != 3);
            check_control_law(delayed);
        }
    }
}

#[test]
fn a_delay_out_of_range_is_refused_with_the_field() {
    for delay in [0, Control::MAX_DELAY + 1, u32::MAX] {
        let mut preset = small_ltao();
        preset.control = preset.control.with_delay(delay);
        let e = Storage::new(&preset.config()).err().map(|e| e.to_string()).unwrap_or_default()
            + &preset.config().validate().err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("control.delay"), "delay {delay}: {e}");
    }
}

#[test]
fn open_loop_control_law() {
    for mut preset in [small_mcao(), small_ltao(), small_moao()] {
        preset.control = Control::open(0.3);
        check_control_law(preset.clone());
        preset.control = Control::open(0.3).with_piston_removal(false).with_leak(0.02);
        check_control_law(preset);
    }
}

#[test]
fn partial_depth_layers_lose_the_mean_of_their_approximation_block() {
    // Two levels on 16 x 16 layers: a 4 x 4 approximation block whose mean is the piston.
    let mut preset = small_mcao();
    preset.basis.levels = fewha_core::config::Levels::Fixed(2);
    check_control_law(preset);
}

#[test]
fn pseudo_open_loop_slopes_use_the_commands_of_two_steps_before() {
    pseudo_open_loop_slopes_use_the_measured_commands(Control::TWO_STEP_DELAY);
}

#[test]
fn pseudo_open_loop_slopes_use_the_commands_of_delay_steps_before() {
    for delay in [1, 3, 4] {
        pseudo_open_loop_slopes_use_the_measured_commands(delay);
    }
}

/// The closed-loop right-hand side of each step is that of the slopes plus the mirrors'
/// slopes of the commands `delay` steps before.
fn pseudo_open_loop_slopes_use_the_measured_commands(delay: u32) {
    // Mirrors whose actuator grids are the layer grids without their border points: then the
    // mirror surface of commands a (bilinear, zero one pitch beyond the edge actuators) is
    // the layer phi = a embedded in a zero border, and the closed-loop right-hand side must
    // be b(s + A phi(a^(1 - delay))).
    let mut preset = small_mcao();
    preset.control = preset.control.with_delay(delay);
    preset.dms = preset.layers.iter().map(|l| Dm::new(l.height, l.size - 2, l.spacing)).collect();
    let mut storage = Storage::new(&preset.config()).expect("layout");
    let mut r = storage.build(preset.config()).expect("plan");
    let cfg = preset.config();
    let mut rng = Rng(4);
    // The commands of every step, newest last, so that the measured ones are known here.
    let mut produced = vec![vec![0.0f32; cfg.command_len()]; delay as usize];
    for step in 0..6 {
        let s: Vec<f32> = rng.vector(cfg.slope_len()).iter().map(|v| v * 5.0).collect();
        let measured = produced[produced.len() - delay as usize].clone();
        assert_eq!(r.state().measured_commands(), &measured[..], "step {step}");
        let mut through_mirrors = vec![0.0f32; cfg.coefficient_len()];
        for (l, layer) in cfg.layers.iter().enumerate() {
            let (n, na) = (layer.size as usize, layer.size as usize - 2);
            let (o, om) = (cfg.coefficient_offset(l), cfg.command_offset(l));
            for i in 0..na {
                for j in 0..na {
                    through_mirrors[o + (i + 1) * n + j + 1] = measured[om + i * na + j];
                }
            }
        }
        if step >= delay as usize {
            assert!(through_mirrors.iter().any(|v| *v != 0.0), "a^(1 - delay) must be non-zero from step {delay} on");
        }
        r.step(&Serial, &s).expect("step");
        // Slopes of the layers phi = a^(-1) used in this step, by the layer operators.
        let mut pol = s.clone();
        for (g, wfs) in cfg.wfs.iter().enumerate() {
            let nodes = wfs.nodes();
            let mut wave = vec![0.0f32; nodes * nodes];
            for (l, layer) in cfg.layers.iter().enumerate() {
                let n = layer.size as usize;
                let o = cfg.coefficient_offset(l);
                r.plan().operators().propagation(g, l).apply(&through_mirrors[o..o + n * n], &mut wave, l > 0);
            }
            let mut slopes = vec![0.0; wfs.slope_len()];
            r.plan().operators().shack_hartmann(g).apply(&wave, &mut slopes);
            let o = cfg.slope_offset(g);
            for (p, v) in pol[o..o + slopes.len()].iter_mut().zip(&slopes) {
                *p += *v;
            }
        }
        let expected = widen(&rhs_matrix_free(r.plan(), &pol));
        let e = relative_error(&widen(r.state().rhs()), &expected);
        println!("delay {delay}, step {step}: closed-loop b vs b(s + A a^(1 - delay)): relative difference {e:.2e}");
        assert!(e < 1e-5, "step {step}: {e}");
        produced.push(r.state().commands().to_vec());
    }
}

#[test]
fn fitting_follows_each_mode_geometry() {
    // Linear layers phi_l(x, y) = a_l + b_l x + c_l y; the fitted commands at actuator (x, y)
    // of a mirror at height h_m correcting direction theta are
    // sum over the fitted layers of phi_l(x + theta (h_l - h_m), y + ...).
    for preset in [small_mcao(), small_ltao(), small_ltao_node_on_axis(), small_moao()] {
        let mut storage = Storage::new(&preset.config()).expect("layout");
        let r = storage.build(preset.config()).expect("plan");
        let cfg = preset.config();
        let coefficients_of = |l: usize| [1.0 + l as f64, 0.3 - 0.2 * l as f64, -0.1 + 0.25 * l as f64];
        let mut c = vec![0.0f32; cfg.coefficient_len()];
        for (l, layer) in cfg.layers.iter().enumerate() {
            let n = layer.size as usize;
            let o = cfg.coefficient_offset(l);
            let [a, b, cc] = coefficients_of(l);
            // Centred, or (GridOrigin::NodeOnAxis) node n / 2 on the axis.
            let axis = match layer.origin {
                GridOrigin::Centred => (n as f64 - 1.0) / 2.0,
                GridOrigin::NodeOnAxis => (n / 2) as f64,
            };
            let x = |i: usize| (i as f64 - axis) * layer.spacing as f64;
            for i in 0..n {
                for j in 0..n {
                    c[o + i * n + j] = (a + b * x(j) + cc * x(i)) as f32;
                }
            }
            let mut scratch = vec![0.0; wavelet::scratch_len(n)];
            wavelet::forward_2d(cfg.basis.wavelet, cfg.levels_of(l), n, &mut c[o..o + n * n], &mut scratch);
        }
        let got = fitted(r.plan(), &c);
        for (m, dm) in cfg.dms.iter().enumerate() {
            let na = dm.actuators as usize;
            let theta = cfg.fit_direction(m);
            let x = |i: usize| (i as f64 - (na as f64 - 1.0) / 2.0) * dm.pitch as f64;
            for i in 0..na {
                for j in 0..na {
                    let mut expected = 0.0;
                    for l in cfg.fit_layers(m) {
                        let lever = cfg.layers[l].height as f64 - dm.height as f64;
                        let [a, b, cc] = coefficients_of(l);
                        expected += a + b * (x(j) + theta[0] as f64 * lever) + cc * (x(i) + theta[1] as f64 * lever);
                    }
                    let value = got[cfg.command_offset(m) + i * na + j] as f64;
                    assert!(
                        (value - expected).abs() < 1e-4 * (1.0 + expected.abs()),
                        "DM {m} ({i},{j}): {value} vs {expected}"
                    );
                }
            }
        }
    }
}

/// With its nodes on the axis, a ground layer of the mirror's pitch is fitted onto the
/// co-located actuators as the identity (the paper's L = M fit, section 4): any pattern,
/// a single node included, comes back node for node. Centred, the same layer is read half a
/// spacing off every actuator: the mean of four nodes.
#[test]
fn a_ground_layer_with_a_node_on_the_axis_is_fitted_as_the_identity() {
    for (preset, identity) in [(small_ltao_node_on_axis(), true), (small_ltao(), false)] {
        let mut storage = Storage::new(&preset.config()).expect("layout");
        let r = storage.build(preset.config()).expect("plan");
        let cfg = preset.config();
        let (layer, dm) = (&cfg.layers[0], &cfg.dms[0]);
        assert_eq!((layer.spacing, dm.height), (dm.pitch, 0.0));
        let (n, na) = (layer.size as usize, dm.actuators as usize);
        let mut rng = Rng(5);
        let grid: Vec<f32> = rng.vector(n * n);
        let mut c = vec![0.0f32; cfg.coefficient_len()];
        c[..n * n].copy_from_slice(&grid);
        let mut scratch = vec![0.0; wavelet::scratch_len(n)];
        wavelet::forward_2d(cfg.basis.wavelet, cfg.levels_of(0), n, &mut c[..n * n], &mut scratch);
        let got = fitted(r.plan(), &c);
        // Actuator (i, j) sits at ((j - (na - 1) / 2) p, ...): node j + n / 2 - (na - 1) / 2.
        let first = n / 2 - (na - 1) / 2;
        let mut worst = 0.0f64;
        for i in 0..na {
            for j in 0..na {
                let node = |di: usize, dj: usize| grid[(first + i - di) * n + first + j - dj] as f64;
                let expected =
                    if identity { node(0, 0) } else { (node(0, 0) + node(0, 1) + node(1, 0) + node(1, 1)) / 4.0 };
                worst = worst.max((got[i * na + j] as f64 - expected).abs());
            }
        }
        println!("identity {identity}: largest difference {worst:.2e}");
        assert!(worst < 1e-5, "identity {identity}: {worst}");
    }
}
