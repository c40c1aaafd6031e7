//! The reference mode reproduces the published results of `demo_1.m` and `demo_2.m`.

use eyeforge_core::Grid2;
use eyeforge_levelset::reference::{self, run_demo};
use eyeforge_levelset::{DrlseParams, Potential};

fn load(name: &str) -> Grid2<f64> {
    let path = format!(
        concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/drlse-demo/{}"),
        name
    );
    let img = image::open(&path)
        .unwrap_or_else(|e| panic!("{path}: {e}"))
        .to_rgb8();
    let (w, h) = img.dimensions();
    Grid2::from_fn(h as usize, w as usize, |r, c| {
        img.get_pixel(c as u32, r as u32)[0] as f64
    })
}

/// An inclusive 1-based MATLAB range `a:b`.
type Range1 = (usize, usize);

/// 1-based inclusive MATLAB (rows, cols) ranges to a mask.
fn rects(shape: (usize, usize), rs: &[(Range1, Range1)]) -> Grid2<bool> {
    Grid2::from_fn(shape.0, shape.1, |r, c| {
        rs.iter()
            .any(|&((r0, r1), (c0, c1))| (r0 - 1..r1).contains(&r) && (c0 - 1..c1).contains(&c))
    })
}

fn inside(phi: &Grid2<f64>) -> usize {
    phi.as_slice().iter().filter(|&&v| v < 0.0).count()
}

fn gourd_params() -> DrlseParams {
    let timestep = 1.0;
    DrlseParams {
        timestep,
        mu: 0.2 / timestep,
        lambda: 5.0,
        alpha: -3.0,
        epsilon: 1.5,
        sigma: 0.8,
        c0: 2.0,
        potential: Potential::DoubleWell,
    }
}

fn twocells_params() -> DrlseParams {
    let timestep = 5.0;
    DrlseParams {
        timestep,
        mu: 0.2 / timestep,
        lambda: 5.0,
        alpha: 1.5,
        epsilon: 1.5,
        sigma: 1.5,
        c0: 2.0,
        potential: Potential::DoubleWell,
    }
}

#[test]
fn demo1_gourd_1153() {
    let img = load("gourd.bmp");
    assert_eq!(img.shape(), (59, 77)); // 77 wide, 59 high
    let init = rects(img.shape(), &[((25, 35), (20, 25)), ((25, 35), (40, 50))]);
    let phi = run_demo(&img, &init, &gourd_params(), 5, 20);
    assert_eq!(inside(&phi), 1153);
}

#[test]
fn demo2_twocells_1067() {
    let img = load("twocells.bmp");
    assert_eq!(img.shape(), (65, 83)); // 83 wide, 65 high
    let init = rects(img.shape(), &[((10, 55), (10, 75))]);
    let phi = run_demo(&img, &init, &twocells_params(), 5, 40);
    assert_eq!(inside(&phi), 1067);
}

#[test]
fn try_variants_validate() {
    let img = load("gourd.bmp");
    let init = Grid2::new(3, 3, false);
    assert!(reference::try_run_demo(&img, &init, &gourd_params(), 5, 1).is_err());
    let bad = DrlseParams {
        mu: 0.3,
        ..gourd_params()
    };
    let init = Grid2::new(img.rows(), img.cols(), false);
    assert!(reference::try_run_demo(&img, &init, &bad, 5, 1).is_err());
}
