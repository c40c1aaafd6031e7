//! Segmentation accuracy on phantoms with their own spec (issue 2, §5), at a size that runs
//! fast: one phantom per style at 20 px/mm, with damage and JPEG artefacts. The full table over
//! 20 seeds is `eyeforge bench accuracy --seeds 20`.

use eyeforge_pipeline::phantom::segment_phantom;
use eyeforge_pipeline::phantom_gen::{Damage, PhantomParams, Style};

fn check(params: PhantomParams) {
    let (_, acc) = segment_phantom(&params).expect("segment phantom");
    assert_eq!(acc.len(), 5);
    for a in &acc {
        eprintln!(
            "{:?} seed {}: {:<13} Dice {:.4}  mean {:.3} px  Hausdorff {:.2} px",
            params.style, params.seed, a.name, a.dice, a.mean_boundary_px, a.hausdorff_px
        );
        let (dice, mean, haus) = match a.name.as_str() {
            "globe_outer" => (0.97, 0.75, 5.0),
            "lens" => (0.97, 0.75, 5.0),
            // Hausdorff is not a target for the inner wall (only for globe_outer and the lens).
            "globe_inner" => (0.97, 0.75, 10.0),
            "iris" | "ciliary_body" => (0.90, 0.85, 15.0),
            other => panic!("unexpected structure {other}"),
        };
        assert!(a.dice >= dice, "{}: Dice {} < {dice}", a.name, a.dice);
        assert!(
            a.mean_boundary_px <= mean,
            "{}: mean boundary {} > {mean}",
            a.name,
            a.mean_boundary_px
        );
        assert!(
            a.hausdorff_px <= haus,
            "{}: Hausdorff {} > {haus}",
            a.name,
            a.hausdorff_px
        );
    }
}

#[test]
fn histology_phantom_with_damage() {
    check(PhantomParams {
        seed: 4,
        style: Style::Histology,
        damage: Damage {
            wall_deformation: true,
            lens_cracks: true,
            ..Damage::default()
        },
        ..PhantomParams::default()
    });
}

#[test]
fn cryosection_phantom_with_jpeg_and_damage() {
    check(PhantomParams {
        seed: 5,
        style: Style::Cryosection,
        damage: Damage {
            lens_tilt: true,
            retina_fold: true,
            ..Damage::default()
        },
        jpeg_quality: Some(85),
        ..PhantomParams::default()
    });
}
