//! Properties of the operators on random geometry: adjoint identities `<A x, y> = <x, A^T y>`
//! for P, Gamma (k = 1 and k > 1), the tip-tilt projection and the noise weighting; Gamma
//! against the exact mean gradient of bilinear wavefronts (computed in f64); P exact on
//! linear functions; and M symmetric positive definite on random configurations.
#![allow(clippy::panic, clippy::unwrap_used, clippy::expect_used)]

use fewha_core::config::{Control, Dm, Layer, Levels, Mode, Solver, Telescope, Wfs};
use fewha_core::internals::operators::noise::NoiseWeighting;
use fewha_core::internals::operators::propagation::{Axis, Separable};
use fewha_core::internals::operators::shack_hartmann::ShackHartmann;
use fewha_core::internals::solver::system::apply_system;
use fewha_core::internals::solver::workspace::carve;
use fewha_core::internals::tables::interpolation::{AxisGeometry, Edge};
use fewha_core::internals::tables::pupil::illuminate;
use fewha_core::{Config, Layout, Plan, PlanStorage, Regularization, Serial, Wavelet};
use proptest::prelude::*;

fn dot64(a: &[f32], b: &[f32]) -> f64 {
    a.iter().zip(b).map(|(x, y)| *x as f64 * *y as f64).sum()
}

fn norm64(a: &[f32]) -> f64 {
    dot64(a, a).sqrt()
}

/// `|<Ax, y> - <x, A^T y>| <= tol * |Ax| |y|`.
fn assert_adjoint(ax_y: f64, x_aty: f64, scale: f64, tol: f64) {
    let gap = (ax_y - x_aty).abs();
    assert!(
        gap <= tol * scale.max(f64::MIN_POSITIVE),
        "<Ax,y> = {ax_y}, <x,A^T y> = {x_aty}, gap {gap}, scale {scale}"
    );
}

/// Owned tables of one separable interpolation.
struct Tables {
    index: [Vec<u32>; 2],
    w0: [Vec<f32>; 2],
    w1: [Vec<f32>; 2],
    source_n: usize,
}

impl Tables {
    fn build(geometry: [AxisGeometry; 2], edge: Edge) -> Option<Self> {
        let mut t = Tables {
            index: [vec![0; geometry[0].target_n], vec![0; geometry[1].target_n]],
            w0: [vec![0.0; geometry[0].target_n], vec![0.0; geometry[1].target_n]],
            w1: [vec![0.0; geometry[0].target_n], vec![0.0; geometry[1].target_n]],
            source_n: geometry[0].source_n,
        };
        for (a, geometry) in geometry.iter().enumerate() {
            geometry.build(edge, &mut t.index[a], &mut t.w0[a], &mut t.w1[a]).ok()?;
        }
        Some(t)
    }

    fn separable(&self) -> Separable<'_> {
        let axis = |a: usize| Axis { index: &self.index[a], w0: &self.w0[a], w1: &self.w1[a] };
        Separable { source_n: self.source_n, x: axis(0), y: axis(1) }
    }
}

/// The illumination, active and scale tables of one sensor, from the plan's pupil code.
fn masks(telescope: &Telescope, wfs: &Wfs) -> (Vec<u8>, Vec<u8>, Vec<f32>) {
    let (ns, nf) = (wfs.subapertures as usize, wfs.fine_cells());
    let mut illuminated = vec![0u8; nf * nf];
    let mut active = vec![0u8; ns * ns];
    let mut scale = vec![0.0f32; ns * ns];
    illuminate(telescope, wfs, None, &mut illuminated, &mut active, &mut scale);
    (illuminated, active, scale)
}

fn geometry_strategy() -> impl Strategy<Value = ([AxisGeometry; 2], bool)> {
    let sizes = (2usize..40, 0.1f64..2.0, 0.3f64..1.0, -3.0f64..3.0, -3.0f64..3.0, 4usize..48, 0.2f64..2.0);
    (sizes, any::<bool>(), any::<bool>()).prop_map(
        |((target_n, target_spacing, scale, sx, sy, source_n, source_spacing), node_on_axis, zero_outside)| {
            // A centred source grid, or a layer's with a node on the axis.
            let source_axis = if node_on_axis { (source_n / 2) as f64 } else { (source_n as f64 - 1.0) / 2.0 };
            let axis = |shift: f64| AxisGeometry {
                target_n,
                target_spacing,
                scale,
                shift,
                source_n,
                source_spacing,
                source_axis,
            };
            ([axis(sx), axis(sy)], zero_outside)
        },
    )
}

fn vector(seed: u64, n: usize) -> Vec<f32> {
    let mut state = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
    (0..n)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            ((state >> 40) as f32 / (1u64 << 24) as f32) * 2.0 - 1.0
        })
        .collect()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn propagation_adjoint((geometry, zero_outside) in geometry_strategy(), seed in any::<u64>()) {
        let edge = if zero_outside { Edge::ZeroOutside } else { Edge::Inside };
        let tables = Tables::build(geometry, edge);
        prop_assume!(tables.is_some());
        let tables = tables.unwrap();
        let p = tables.separable();
        let (ns, nt) = (geometry[0].source_n, geometry[0].target_n);
        let x = vector(seed, ns * ns);
        let y = vector(seed ^ 1, nt * nt);
        let mut tmp = vec![f32::NAN; ns * nt];
        let mut px = vec![0.0; nt * nt];
        p.apply(&x, &mut px, false);
        let mut pty = vec![0.0; ns * ns];
        p.apply_adjoint(&y, &mut tmp, &mut pty);
        assert_adjoint(dot64(&px, &y), dot64(&x, &pty), norm64(&px).max(norm64(&x)) * norm64(&y), 1e-5);
    }

    #[test]
    fn propagation_is_exact_on_linear_layers((geometry, _) in geometry_strategy(), a in -5.0f64..5.0, b in -2.0f64..2.0, c in -2.0f64..2.0) {
        let tables = Tables::build(geometry, Edge::Inside);
        prop_assume!(tables.is_some());
        let tables = tables.unwrap();
        let (ns, nt) = (geometry[0].source_n, geometry[0].target_n);
        let coordinate = |i: usize, n: usize, d: f64| (i as f64 - (n as f64 - 1.0) / 2.0) * d;
        // The source's own coordinates: index minus the index of the axis, in spacings.
        let at = |i: usize| (i as f64 - geometry[0].source_axis) * geometry[0].source_spacing;
        let src: Vec<f32> = (0..ns * ns)
            .map(|k| (a + b * at(k % ns) + c * at(k / ns)) as f32)
            .collect();
        let mut out = vec![0.0; nt * nt];
        tables.separable().apply(&src, &mut out, false);
        for i in 0..nt {
            for j in 0..nt {
                let u = geometry[0].scale * coordinate(j, nt, geometry[0].target_spacing) + geometry[0].shift;
                let v = geometry[1].scale * coordinate(i, nt, geometry[1].target_spacing) + geometry[1].shift;
                let exact = a + b * u + c * v;
                let got = out[i * nt + j] as f64;
                prop_assert!((got - exact).abs() <= 1e-4 * (1.0 + a.abs() + 20.0 * (b.abs() + c.abs())), "({i},{j}): {got} vs {exact}");
            }
        }
    }

    #[test]
    fn shack_hartmann_adjoint(d in 2.0f32..40.0, obstruction in 0.0f32..0.5, ns in 1u32..10, k in 1u32..5, threshold in 0.2f32..1.0, seed in any::<u64>()) {
        let telescope = Telescope::new(d, obstruction);
        let wfs = Wfs::natural(ns, [0.0, 0.0], 1.0).with_nodes(k).with_threshold(threshold);
        let (ns, k) = (ns as usize, k as usize);
        let nf = ns * k;
        let (illuminated, _, scale) = masks(&telescope, &wfs);
        let sh = ShackHartmann { subapertures: ns, k, illuminated: &illuminated, scale: &scale };
        let nn = nf + 1;
        let w = vector(seed, nn * nn);
        let s = vector(seed ^ 3, 2 * ns * ns);
        let mut gw = vec![0.0; 2 * ns * ns];
        sh.apply(&w, &mut gw);
        let mut gts = vec![f32::NAN; nn * nn];
        let mut rows = vec![f32::NAN; ShackHartmann::adjoint_scratch_len(nf)];
        sh.apply_adjoint(&s, &mut gts, &mut rows);
        assert_adjoint(dot64(&gw, &s), dot64(&w, &gts), norm64(&gw).max(norm64(&w)) * norm64(&s) + 1e-30, 1e-5);
    }

    #[test]
    fn shack_hartmann_is_the_exact_mean_gradient(d in 2.0f64..40.0, obstruction in 0.0f32..0.5, ns in 1u32..8, k in 1u32..6,
                                                a in -1.0f64..1.0, b in -1.0f64..1.0, c in -1.0f64..1.0, e in -1.0f64..1.0) {
        let telescope = Telescope::new(d as f32, obstruction);
        let wfs = Wfs::natural(ns, [0.0, 0.0], 1.0).with_nodes(k);
        let (ns, k) = (ns as usize, k as usize);
        let nf = ns * k;
        let (illuminated, active, scale) = masks(&telescope, &wfs);
        let sh = ShackHartmann { subapertures: ns, k, illuminated: &illuminated, scale: &scale };
        let nn = nf + 1;
        let h = d / nf as f64;
        let coordinate = |i: usize| (i as f64 - nf as f64 / 2.0) * h;
        // phi(x, y) = a + b x + c y + e x y, normalised so slopes are O(1) on any diameter.
        let (b, c, e) = (b / d, c / d, e / (d * d));
        let phi: Vec<f32> = (0..nn * nn).map(|n| {
            let (x, y) = (coordinate(n % nn), coordinate(n / nn));
            (a + b * x + c * y + e * x * y) as f32
        }).collect();
        let mut slopes = vec![0.0; 2 * ns * ns];
        sh.apply(&phi, &mut slopes);
        let sub = d / ns as f64;
        for si in 0..ns {
            for sj in 0..ns {
                // The exact mean of grad phi over the illuminated cells (equal areas): the
                // gradient (b + e y, c + e x) at the centroid, times the subaperture size.
                let (mut cx, mut cy, mut count) = (0.0, 0.0, 0usize);
                for p in 0..k {
                    for q in 0..k {
                        let (i, j) = (si * k + p, sj * k + q);
                        if illuminated[i * nf + j] != 0 {
                            cx += coordinate(j) + h / 2.0;
                            cy += coordinate(i) + h / 2.0;
                            count += 1;
                        }
                    }
                }
                let s = si * ns + sj;
                if active[s] == 0 {
                    prop_assert_eq!(slopes[s], 0.0);
                    prop_assert_eq!(slopes[ns * ns + s], 0.0);
                    continue;
                }
                let (cx, cy) = (cx / count as f64, cy / count as f64);
                let gx = (b + e * cy) * sub;
                let gy = (c + e * cx) * sub;
                let tol = 1e-5 * (1.0 + a.abs() / sub) * k as f64;
                prop_assert!((slopes[s] as f64 - gx).abs() <= tol, "sx {}: {} vs {}", s, slopes[s], gx);
                prop_assert!((slopes[ns * ns + s] as f64 - gy).abs() <= tol, "sy {}: {} vs {}", s, slopes[ns * ns + s], gy);
            }
        }
    }

    #[test]
    fn tip_tilt_projection_is_a_symmetric_idempotent_projection(n in 1usize..600, seed in any::<u64>(), density in 0.05f64..1.0) {
        let active: Vec<u8> = vector(seed ^ 9, n).iter().map(|v| u8::from(((*v as f64) + 1.0) / 2.0 < density)).collect();
        let count = active.iter().map(|a| *a as u32).sum();
        let noise = NoiseWeighting { blocks: &[], active: &active, active_count: count, inverse_variance: 1.0, tip_tilt_blind: true, projected: false };
        let mut partials = vec![0.0; 2 * n.div_ceil(fewha_core::internals::reduce::BLOCK)];
        let project = |v: &[f32], partials: &mut [f32]| {
            let mut v = v.to_vec();
            noise.select(&mut v);
            noise.project_tip_tilt(&mut v, partials);
            v
        };
        let x = vector(seed, 2 * n);
        let y = vector(seed ^ 5, 2 * n);
        let px = project(&x, &mut partials);
        let py = project(&y, &mut partials);
        assert_adjoint(dot64(&px, &y), dot64(&x, &py), norm64(&x) * norm64(&y), 1e-5);
        let ppx = project(&px, &mut partials);
        for (a, b) in px.iter().zip(&ppx) {
            prop_assert!((a - b).abs() <= 1e-5 * (1.0 + a.abs()));
        }
        // The projected slopes have zero mean over the active subapertures on each axis.
        for half in px.chunks(n) {
            let mean: f64 = half.iter().zip(&active).filter(|(_, a)| **a != 0).map(|(v, _)| *v as f64).sum::<f64>();
            prop_assert!(mean.abs() <= 1e-4 * n as f64);
        }
        // And the full weighting C^-1 is self-adjoint.
        let weigh = |v: &[f32], partials: &mut [f32]| { let mut v = v.to_vec(); noise.apply(&mut v, partials); v };
        let cx = weigh(&x, &mut partials);
        let cy = weigh(&y, &mut partials);
        assert_adjoint(dot64(&cx, &y), dot64(&x, &cy), norm64(&x) * norm64(&y), 1e-5);
    }
}

/// A random small configuration: 1-3 sensors (LGS or NGS, k 1-3), 1-2 layers of 8 or 16
/// points, MCAO, LTAO or MOAO.
fn config_strategy() -> impl Strategy<Value = (Vec<Wfs>, Vec<Layer>, Vec<Dm>, u8, Wavelet)> {
    let wfs = (1u32..6, 1u32..3, -1.0f32..1.0, -1.0f32..1.0, any::<bool>(), 0.5f32..3.0).prop_map(
        |(ns, k, tx, ty, laser, sigma)| {
            let direction = [tx * 5e-5, ty * 5e-5];
            let w = if laser { Wfs::laser(ns, direction, 90_000.0, sigma) } else { Wfs::natural(ns, direction, sigma) };
            w.with_nodes(k)
        },
    );
    let wavelet = prop::sample::select(Wavelet::ALL.to_vec());
    (prop::collection::vec(wfs, 1..4), 1usize..3, any::<bool>(), 0u8..3, wavelet).prop_map(
        |(wfs, layers, big, mode, wavelet)| {
            let n = if big { 16 } else { 8 };
            let spacing = 8.0 / (n as f32 - 6.0) * 1.2;
            let layers: Vec<Layer> =
                (0..layers).map(|l| Layer::new(l as f32 * 3000.0, 1.0 / layers as f32, n, spacing)).collect();
            let dms = match mode {
                0 => layers.iter().map(|l| Dm::new(l.height, 5, 1.0)).collect(),
                1 => vec![Dm::new(0.0, 5, 1.0)],
                _ => vec![Dm::new(0.0, 5, 1.0), Dm::new(0.0, 5, 1.0)],
            };
            (wfs, layers, dms, mode, wavelet)
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn system_is_symmetric_positive_definite((wfs, layers, dms, mode, wavelet) in config_strategy(), seed in any::<u64>()) {
        let directions = [[1e-5f32, 0.0], [0.0, -1e-5]];
        let mode = match mode { 0 => Mode::Mcao, 1 => Mode::Ltao { direction: [1e-5, 0.0] }, _ => Mode::Moao { directions: &directions } };
        let config = Config {
            telescope: Telescope::new(4.0, 0.2),
            wfs: &wfs,
            layers: &layers,
            dms: &dms,
            mode,
            basis: fewha_core::Basis { wavelet, levels: Levels::Full },
            solver: Solver { iterations: 4, regularization: Regularization::Physical { scale: 1.0 }, r0: 0.157 },
            control: Control::closed(0.5),
            subaperture_masks: None,
            noise_covariances: None,
        };
        let layout = Layout::new(&config).expect("layout");
        let (mut f, mut u, mut b) = (vec![0.0; layout.plan_f32_len()], vec![0; layout.plan_u32_len()], vec![0; layout.plan_u8_len()]);
        let mut scratch = vec![0.0; layout.scratch_len()];
        let plan = Plan::new(config, PlanStorage { f32s: &mut f, u32s: &mut u, u8s: &mut b }, &mut scratch).expect("valid configuration");
        let n = config.coefficient_len();
        let x = vector(seed, n);
        let y = vector(seed ^ 7, n);
        let apply = |v: &[f32], scratch: &mut [f32]| {
            let (_, mut ws) = carve(plan.config(), plan.layout(), scratch);
            let mut out = vec![0.0; n];
            apply_system(plan.operators(), &Serial, v, &mut out, &mut ws);
            out
        };
        let mx = apply(&x, &mut scratch);
        let my = apply(&y, &mut scratch);
        assert_adjoint(dot64(&mx, &y), dot64(&x, &my), norm64(&mx).max(norm64(&my)) * norm64(&x).max(norm64(&y)), 1e-5);
        prop_assert!(dot64(&mx, &x) > 0.0, "<Mx, x> = {} is not positive", dot64(&mx, &x));
    }
}
