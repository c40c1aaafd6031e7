//! Production mode against analytic shapes, dense vs narrow band, thread-count independence,
//! validation and robustness.

use eyeforge_core::Grid2;
use eyeforge_levelset::{
    evolve, Control, DrlseParams, EdgePyramid, Evolution, LevelSetError, Padding, ParamError,
    Potential, ProductionParams, StopReason, Warning,
};
use proptest::prelude::*;

const N: usize = 128;
const R: f64 = 30.0;

/// A bright shape (200) on a dark background (20) with a tanh edge of width 1 px, where
/// `sd(x, y)` is a signed distance to the shape's outline (negative inside).
fn image(sd: impl Fn(f64, f64) -> f64) -> Grid2<f32> {
    Grid2::from_fn(N, N, |r, c| {
        let d = sd(c as f64, r as f64);
        (20.0 + 180.0 * 0.5 * (1.0 - d.tanh())) as f32
    })
}

fn disk_sd(cx: f64, cy: f64, radius: f64) -> impl Fn(f64, f64) -> f64 {
    move |x, y| ((x - cx).powi(2) + (y - cy).powi(2)).sqrt() - radius
}

fn circle(radius: f64) -> Grid2<bool> {
    Grid2::from_fn(N, N, |r, c| {
        disk_sd(64.0, 64.0, radius)(c as f64, r as f64) <= 0.0
    })
}

fn params(alpha: f64, narrow_band: bool) -> ProductionParams {
    ProductionParams {
        drlse: DrlseParams {
            alpha,
            ..DrlseParams::default()
        },
        max_iterations: 2000,
        narrow_band,
        ..ProductionParams::default()
    }
}

fn run(img: &Grid2<f32>, init: &Grid2<bool>, p: &ProductionParams) -> Evolution {
    let pyr = EdgePyramid::new(img, p.drlse.sigma as f32, p.coarse_to_fine, p.padding);
    evolve(&pyr, init, p, &mut |_| Control::Continue).unwrap()
}

fn inside(phi: &Grid2<f32>) -> Vec<bool> {
    phi.as_slice().iter().map(|&v| v < 0.0).collect()
}

fn assert_radius(ev: &Evolution, what: &str) {
    let a = inside(&ev.phi).iter().filter(|&&v| v).count() as f64;
    assert_eq!(a, ev.area_px);
    let r = (a / std::f64::consts::PI).sqrt();
    let rs = (ev.area_subpx / std::f64::consts::PI).sqrt();
    eprintln!(
        "{what}: radius {r:.3} (sub-pixel {rs:.3}) after {} iterations, {:?}",
        ev.iterations, ev.stop
    );
    assert!(
        (r - R).abs() <= 0.5,
        "{what}: radius {r} (area {a}), stop {:?} after {}",
        ev.stop,
        ev.iterations
    );
    assert_eq!(ev.stop, StopReason::Converged, "{what}");
    assert!(ev.warnings.is_empty(), "{what}: {:?}", ev.warnings);
}

#[test]
fn disk_shrink_and_grow_hit_radius() {
    let img = image(disk_sd(64.0, 64.0, R));
    for nb in [true, false] {
        assert_radius(
            &run(&img, &circle(45.0), &params(1.5, nb)),
            &format!("shrink nb={nb}"),
        );
        assert_radius(
            &run(&img, &circle(15.0), &params(-1.5, nb)),
            &format!("grow nb={nb}"),
        );
    }
}

#[test]
fn disk_coarse_to_fine() {
    let img = image(disk_sd(64.0, 64.0, R));
    let p = ProductionParams {
        coarse_to_fine: 1,
        ..params(1.5, true)
    };
    assert_radius(&run(&img, &circle(50.0), &p), "shrink c2f");
}

#[test]
fn ellipse_area_within_half_pixel_band() {
    let (a, b) = (45.0, 28.0);
    // Signed distance approximated by the algebraic distance scaled by the gradient norm.
    let sd = move |x: f64, y: f64| {
        let (u, v) = ((x - 64.0) / a, (y - 64.0) / b);
        let f = u * u + v * v - 1.0;
        let gx = 2.0 * u / a;
        let gy = 2.0 * v / b;
        f / (gx * gx + gy * gy).sqrt().max(1e-9)
    };
    let img = image(sd);
    let exact = std::f64::consts::PI * a * b;
    let h = ((a - b) / (a + b)).powi(2);
    let perimeter =
        std::f64::consts::PI * (a + b) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()));
    let outer = Grid2::from_fn(N, N, |r, c| sd(c as f64, r as f64) <= 12.0);
    let inner = Grid2::from_fn(N, N, |r, c| sd(c as f64, r as f64) <= -12.0);
    for (init, alpha) in [(outer, 1.5), (inner, -1.5)] {
        let ev = run(&img, &init, &params(alpha, true));
        assert_eq!(ev.stop, StopReason::Converged);
        let d = ev.area_px - exact;
        eprintln!(
            "ellipse alpha {alpha}: area {} vs πab = {exact:.1}, band ±{:.1}",
            ev.area_px,
            0.5 * perimeter
        );
        assert!(
            d.abs() <= 0.5 * perimeter,
            "alpha {alpha}: area {} vs {exact} (band ±{})",
            ev.area_px,
            0.5 * perimeter
        );
    }
}

/// Narrow band and dense evolution give the same pixel set up to 0.5 % of the area.
#[test]
fn narrow_band_matches_dense() {
    let img = image(disk_sd(60.0, 66.0, R));
    for (init, alpha) in [(circle(46.0), 1.5), (circle(12.0), -1.5)] {
        let mut pd = params(alpha, false);
        pd.max_iterations = 300;
        pd.area_tolerance = 0.0;
        let pn = ProductionParams {
            narrow_band: true,
            ..pd.clone()
        };
        let d = run(&img, &init, &pd);
        let n = run(&img, &init, &pn);
        assert_eq!(d.iterations, n.iterations);
        let diff = inside(&d.phi)
            .iter()
            .zip(inside(&n.phi))
            .filter(|(a, b)| *a != b)
            .count() as f64;
        eprintln!(
            "alpha {alpha}: dense {} px, band {} px, {diff} pixels differ",
            d.area_px, n.area_px
        );
        assert!(
            diff <= 0.005 * d.area_px,
            "alpha {alpha}: {diff} pixels differ of {}",
            d.area_px
        );
    }
}

#[test]
fn thread_count_does_not_change_bits() {
    let img = image(disk_sd(61.0, 63.0, R));
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    for nb in [true, false] {
        for pot in [Potential::DoubleWell, Potential::SingleWell] {
            let mut p = params(1.5, nb);
            p.drlse.potential = pot;
            p.max_iterations = 120;
            p.coarse_to_fine = 1;
            let a = one.install(|| run(&img, &circle(47.0), &p));
            let b = two.install(|| run(&img, &circle(47.0), &p));
            let bits = |e: &Evolution| {
                e.phi
                    .as_slice()
                    .iter()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            };
            assert_eq!(bits(&a), bits(&b), "nb={nb} {pot:?}");
            assert_eq!(a.iterations, b.iterations);
        }
    }
}

#[test]
fn observer_sees_every_check_and_can_cancel() {
    let img = image(disk_sd(64.0, 64.0, R));
    let p = ProductionParams {
        check_every: 7,
        ..params(1.5, true)
    };
    let pyr = EdgePyramid::new(&img, 1.5, 0, Padding::Replicate);
    let mut seen = Vec::new();
    let ev = evolve(&pyr, &circle(45.0), &p, &mut |pr| {
        seen.push(pr.iteration);
        assert_eq!(pr.phi.shape(), (N, N));
        if pr.iteration >= 21 {
            Control::Stop
        } else {
            Control::Continue
        }
    })
    .unwrap();
    assert_eq!(seen, vec![7, 14, 21]);
    assert_eq!(ev.stop, StopReason::Cancelled);
    assert_eq!(ev.iterations, 21);
}

#[test]
fn leak_warnings() {
    // A flat image has no edge: growing leaks to the border and past any area limit.
    let img = Grid2::new(N, N, 100.0f32);
    let p = ProductionParams {
        max_area_px: Some(8000.0),
        ..params(-3.0, true)
    };
    let ev = run(&img, &circle(10.0), &p);
    assert_eq!(ev.stop, StopReason::AreaLimit);
    assert!(
        matches!(ev.warnings.last(), Some(Warning::AreaLimit { limit_px, .. }) if *limit_px == 8000.0)
    );
    let ev = run(&img, &circle(10.0), &params(-3.0, true));
    assert!(
        ev.warnings.contains(&Warning::ReachedBorder),
        "{:?}",
        ev.warnings
    );
    // Shrinking on a flat image makes the region vanish.
    let ev = run(&img, &circle(10.0), &params(3.0, true));
    assert_eq!(ev.stop, StopReason::Vanished);
    assert_eq!(ev.warnings, vec![Warning::Vanished]);
    for w in &ev.warnings {
        assert!(w.to_string().ends_with('.') || !w.to_string().is_empty());
    }
}

#[test]
fn validation_errors() {
    let img = Grid2::new(N, N, 100.0f32);
    let pyr = EdgePyramid::new(&img, 1.5, 0, Padding::Replicate);
    let mut ok = |_: &eyeforge_levelset::Progress<'_>| Control::Continue;
    let bad = ProductionParams {
        drlse: DrlseParams {
            timestep: 10.0,
            mu: 0.03,
            ..DrlseParams::default()
        },
        ..Default::default()
    };
    match evolve(&pyr, &circle(10.0), &bad, &mut ok) {
        Err(LevelSetError::Params(ParamError::Unstable { .. })) => {}
        other => panic!("{other:?}"),
    }
    let msg = evolve(&pyr, &circle(10.0), &bad, &mut ok)
        .unwrap_err()
        .to_string();
    assert!(
        msg.contains("timestep*mu = 0.3") && msg.contains("below 0.25"),
        "{msg}"
    );
    let nan = ProductionParams {
        drlse: DrlseParams {
            epsilon: f64::NAN,
            ..DrlseParams::default()
        },
        ..Default::default()
    };
    assert!(evolve(&pyr, &circle(10.0), &nan, &mut ok)
        .unwrap_err()
        .to_string()
        .contains("epsilon"));
    let neg = ProductionParams {
        drlse: DrlseParams {
            c0: -1.0,
            ..DrlseParams::default()
        },
        ..Default::default()
    };
    assert!(evolve(&pyr, &circle(10.0), &neg, &mut ok)
        .unwrap_err()
        .to_string()
        .contains("c0 = -1"));
    let ce = ProductionParams {
        check_every: 0,
        ..Default::default()
    };
    assert!(matches!(
        evolve(&pyr, &circle(10.0), &ce, &mut ok),
        Err(LevelSetError::InvalidSetting {
            name: "check_every",
            ..
        })
    ));
    let tol = ProductionParams {
        area_tolerance: -1.0,
        ..Default::default()
    };
    assert!(evolve(&pyr, &circle(10.0), &tol, &mut ok).is_err());
    let lim = ProductionParams {
        max_area_px: Some(f64::INFINITY),
        ..Default::default()
    };
    assert!(evolve(&pyr, &circle(10.0), &lim, &mut ok).is_err());
    let p = ProductionParams::default();
    assert!(matches!(
        evolve(&pyr, &Grid2::new(5, 5, true), &p, &mut ok),
        Err(LevelSetError::ShapeMismatch { .. })
    ));
    assert_eq!(
        evolve(&pyr, &Grid2::new(N, N, false), &p, &mut ok).unwrap_err(),
        LevelSetError::EmptyInit
    );
    let tiny = EdgePyramid::new(&Grid2::new(2, 9, 1.0f32), 1.0, 3, Padding::Reflect);
    assert!(matches!(
        evolve(&tiny, &Grid2::new(2, 9, true), &p, &mut ok),
        Err(LevelSetError::TooSmall { .. })
    ));
}

#[test]
fn serde_names() {
    assert_eq!(
        serde_json::to_string(&Potential::DoubleWell).unwrap(),
        "\"double-well\""
    );
    assert_eq!(
        serde_json::to_string(&Potential::SingleWell).unwrap(),
        "\"single-well\""
    );
    assert_eq!(
        serde_json::to_string(&Padding::Replicate).unwrap(),
        "\"replicate\""
    );
    assert_eq!(
        serde_json::to_string(&StopReason::MaxIterations).unwrap(),
        "\"max_iterations\""
    );
    assert_eq!(
        serde_json::to_string(&StopReason::AreaLimit).unwrap(),
        "\"area_limit\""
    );
    let p = ProductionParams::default();
    let back: ProductionParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
    assert_eq!(back, p);
    assert!(p.narrow_band && p.padding == Padding::Replicate && p.coarse_to_fine == 0);
}

fn arb_params() -> impl Strategy<Value = ProductionParams> {
    (
        (0.1f64..10.0, 0.0f64..0.24, 0.0f64..10.0, -5.0f64..5.0),
        (0.3f64..3.0, 0.0f64..3.0, 0.3f64..4.0, any::<bool>()),
        (
            1usize..60,
            1usize..12,
            any::<bool>(),
            0usize..3,
            prop_oneof![
                Just(Padding::Zero),
                Just(Padding::Replicate),
                Just(Padding::Reflect)
            ],
        ),
    )
        .prop_map(
            |(
                (tau, k, lambda, alpha),
                (epsilon, sigma, c0, dw),
                (iters, check, nb, c2f, padding),
            )| ProductionParams {
                drlse: DrlseParams {
                    timestep: tau,
                    mu: k / tau,
                    lambda,
                    alpha,
                    epsilon,
                    sigma,
                    c0,
                    potential: if dw {
                        Potential::DoubleWell
                    } else {
                        Potential::SingleWell
                    },
                },
                max_iterations: iters,
                check_every: check,
                area_tolerance: 0.05,
                narrow_band: nb,
                coarse_to_fine: c2f,
                max_area_px: None,
                padding,
                ..ProductionParams::default()
            },
        )
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn random_parameters_and_rectangles_never_panic_or_nan(
        p in arb_params(),
        rows in 3usize..48, cols in 3usize..48,
        r0 in 0usize..48, c0 in 0usize..48, h in 1usize..48, w in 1usize..48,
        seed in any::<u64>(),
    ) {
        let mut s = seed | 1;
        let img = Grid2::from_fn(rows, cols, |_, _| {
            s ^= s << 13; s ^= s >> 7; s ^= s << 17;
            (s % 256) as f32
        });
        let init = Grid2::from_fn(rows, cols, |r, c| (r0 % rows..(r0 % rows + h).min(rows)).contains(&r) && (c0 % cols..(c0 % cols + w).min(cols)).contains(&c));
        let pyr = EdgePyramid::new(&img, p.drlse.sigma as f32, p.coarse_to_fine, p.padding);
        let ev = evolve(&pyr, &init, &p, &mut |_| Control::Continue).unwrap();
        prop_assert_eq!(ev.phi.shape(), (rows, cols));
        prop_assert!(ev.phi.as_slice().iter().all(|v| v.is_finite()));
        prop_assert!(ev.iterations <= p.max_iterations * (p.coarse_to_fine + 1));
    }
}
