//! Dimensions of the eye the phantom is built from.

use rand::Rng;
use serde::{Deserialize, Serialize};

use crate::PhantomError;

/// Dimensions of one eye, millimetres (conic constants dimensionless).
///
/// [`Default`] is a schematic adult eye assembled from `shared/reference/eye-anatomy.md`:
/// the optical surfaces of the Navarro 1985 / Escudero-Sanz 1999 schematic eye (lens) and
/// the Arizona eye (cornea, `Q = −0.25` on both faces), the axial length 24.0 of the Arizona
/// eye, the transverse globe diameter 24.2 (Bekerman et al. 2014, CT), the corneal diameter
/// 11.7 (Rüfer et al. 2005), scleral thickness limbus 0.50 / equator 0.42 / posterior pole 0.94
/// (Vurgese, Panda-Jonas & Jonas 2012), peripheral corneal thickness ≈ 0.70 (Sanchis-Gimeno
/// 2012; Rashdan 2019), iris thickness 0.5 (IOVS 2368143), ciliary body meridional length
/// 5.5 (Duane's: 4.6–6.3) and ≈ 1 mm thick at the processes (Gray's, unverified), and a
/// choroid + retina lining of 0.3 (range 0.2–0.5, unverified).
///
/// Sign convention for radii as in schematic eyes: positive when the centre of curvature lies
/// posterior of the surface (the lens posterior radius is negative).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Anatomy {
    /// Anterior corneal apex radius of curvature (Arizona eye 7.8).
    pub cornea_anterior_radius: f64,
    /// Anterior corneal conic constant (Arizona eye −0.25).
    pub cornea_anterior_asphericity: f64,
    /// Posterior corneal apex radius (Gullstrand–Le Grand, Navarro, Arizona 6.5).
    pub cornea_posterior_radius: f64,
    /// Posterior corneal conic constant (Arizona eye −0.25).
    pub cornea_posterior_asphericity: f64,
    /// Central corneal thickness along the axis (schematic eyes 0.55).
    pub central_corneal_thickness: f64,
    /// Corneal thickness at the limbus, along the anterior surface normal (≈ 0.65–0.7).
    pub limbal_corneal_thickness: f64,
    /// Corneal (limbal, white-to-white) diameter (Rüfer et al. 11.71 ± 0.42).
    pub corneal_diameter: f64,
    /// Outer axial length, anterior corneal apex to the posterior outer sclera.
    pub axial_length: f64,
    /// Outer equatorial diameter of the globe (Bekerman et al. transverse 24.2).
    pub equatorial_diameter: f64,
    /// Scleral thickness at the limbus (Vurgese et al. 0.50 ± 0.11).
    pub sclera_thickness_limbus: f64,
    /// Scleral thickness at the equator (Vurgese et al. 0.42 ± 0.15).
    pub sclera_thickness_equator: f64,
    /// Scleral thickness at the posterior pole (Vurgese et al. 0.94 ± 0.18).
    pub sclera_thickness_posterior: f64,
    /// Thickness of the choroid + retina lining (0.2–0.5, unverified).
    pub lining_thickness: f64,
    /// Fraction of the lining taken by the choroid (the rest is retina).
    pub choroid_fraction: f64,
    /// Anterior chamber depth, posterior corneal apex to the lens anterior pole (3.05).
    pub anterior_chamber_depth: f64,
    /// Lens thickness along the axis (Navarro 4.0).
    pub lens_thickness: f64,
    /// Lens equatorial diameter (Rosen et al. 2006: ≈ 9–10).
    pub lens_diameter: f64,
    /// Lens anterior apex radius (Navarro 10.2).
    pub lens_anterior_radius: f64,
    /// Lens anterior conic constant (Navarro −3.1316).
    pub lens_anterior_asphericity: f64,
    /// Lens posterior apex radius, negative (Navarro −6.0).
    pub lens_posterior_radius: f64,
    /// Lens posterior conic constant (Navarro −1.0).
    pub lens_posterior_asphericity: f64,
    /// Maximum iris thickness, at the collarette (≈ 0.5; root and margin are thinner).
    pub iris_thickness: f64,
    /// Pupil diameter (3.0–4.7 in light, Sanchis-Gimeno 2012).
    pub pupil_diameter: f64,
    /// Thickness of the iris posterior pigment epithelium.
    pub iris_pigment_thickness: f64,
    /// Meridional length of the ciliary body, scleral spur to ora serrata (Duane's 4.6–6.3).
    pub ciliary_length: f64,
    /// Maximum ciliary body thickness, near its anterior part (≈ 1.0).
    pub ciliary_thickness: f64,
}

impl Default for Anatomy {
    fn default() -> Self {
        Self {
            cornea_anterior_radius: 7.8,
            cornea_anterior_asphericity: -0.25,
            cornea_posterior_radius: 6.5,
            cornea_posterior_asphericity: -0.25,
            central_corneal_thickness: 0.55,
            limbal_corneal_thickness: 0.70,
            corneal_diameter: 11.7,
            axial_length: 24.0,
            equatorial_diameter: 24.2,
            sclera_thickness_limbus: 0.50,
            sclera_thickness_equator: 0.42,
            sclera_thickness_posterior: 0.94,
            lining_thickness: 0.30,
            choroid_fraction: 0.45,
            anterior_chamber_depth: 3.05,
            lens_thickness: 4.0,
            lens_diameter: 9.5,
            lens_anterior_radius: 10.2,
            lens_anterior_asphericity: -3.1316,
            lens_posterior_radius: -6.0,
            lens_posterior_asphericity: -1.0,
            iris_thickness: 0.5,
            pupil_diameter: 3.5,
            iris_pigment_thickness: 0.07,
            ciliary_length: 5.5,
            ciliary_thickness: 1.0,
        }
    }
}

/// `(name, allowed range)` of every field, in declaration order.
const RANGES: [(&str, f64, f64); 26] = [
    ("cornea_anterior_radius", 6.5, 9.5),
    ("cornea_anterior_asphericity", -1.5, 0.5),
    ("cornea_posterior_radius", 5.0, 8.5),
    ("cornea_posterior_asphericity", -1.5, 0.5),
    ("central_corneal_thickness", 0.35, 0.8),
    ("limbal_corneal_thickness", 0.4, 1.1),
    ("corneal_diameter", 10.0, 13.0),
    ("axial_length", 20.0, 30.0),
    ("equatorial_diameter", 20.0, 30.0),
    ("sclera_thickness_limbus", 0.3, 1.0),
    ("sclera_thickness_equator", 0.25, 1.0),
    ("sclera_thickness_posterior", 0.5, 1.5),
    ("lining_thickness", 0.15, 0.6),
    ("choroid_fraction", 0.2, 0.8),
    ("anterior_chamber_depth", 2.0, 4.5),
    ("lens_thickness", 3.0, 5.5),
    ("lens_diameter", 8.0, 10.5),
    ("lens_anterior_radius", 6.0, 15.0),
    ("lens_anterior_asphericity", -8.0, 1.0),
    ("lens_posterior_radius", -10.0, -4.0),
    ("lens_posterior_asphericity", -4.0, 1.0),
    ("iris_thickness", 0.3, 0.8),
    ("pupil_diameter", 1.5, 7.0),
    ("iris_pigment_thickness", 0.03, 0.15),
    ("ciliary_length", 4.0, 7.0),
    ("ciliary_thickness", 0.5, 1.5),
];

impl Anatomy {
    fn values(&self) -> [f64; 26] {
        [
            self.cornea_anterior_radius,
            self.cornea_anterior_asphericity,
            self.cornea_posterior_radius,
            self.cornea_posterior_asphericity,
            self.central_corneal_thickness,
            self.limbal_corneal_thickness,
            self.corneal_diameter,
            self.axial_length,
            self.equatorial_diameter,
            self.sclera_thickness_limbus,
            self.sclera_thickness_equator,
            self.sclera_thickness_posterior,
            self.lining_thickness,
            self.choroid_fraction,
            self.anterior_chamber_depth,
            self.lens_thickness,
            self.lens_diameter,
            self.lens_anterior_radius,
            self.lens_anterior_asphericity,
            self.lens_posterior_radius,
            self.lens_posterior_asphericity,
            self.iris_thickness,
            self.pupil_diameter,
            self.iris_pigment_thickness,
            self.ciliary_length,
            self.ciliary_thickness,
        ]
    }

    /// Checks every field against its allowed range and a few cross-field rules (the full
    /// geometric consistency is checked when the section is built).
    pub fn validate(&self) -> Result<(), PhantomError> {
        for ((name, lo, hi), v) in RANGES.iter().zip(self.values()) {
            if !(v.is_finite() && v >= *lo && v <= *hi) {
                return Err(PhantomError::Anatomy(format!(
                    "anatomy.{name} = {v} is outside [{lo}, {hi}] mm"
                )));
            }
        }
        let rule = |ok: bool, msg: &str| {
            if ok {
                Ok(())
            } else {
                Err(PhantomError::Anatomy(msg.to_string()))
            }
        };
        rule(
            self.limbal_corneal_thickness >= self.central_corneal_thickness,
            "anatomy.limbal_corneal_thickness must be at least anatomy.central_corneal_thickness",
        )?;
        rule(
            self.corneal_diameter < 0.62 * self.equatorial_diameter,
            "anatomy.corneal_diameter must be below 0.62 × anatomy.equatorial_diameter",
        )?;
        rule(
            self.lens_diameter + 1.5 < self.corneal_diameter,
            "anatomy.lens_diameter must be at least 1.5 mm smaller than anatomy.corneal_diameter",
        )?;
        rule(
            self.pupil_diameter + 2.0 < self.lens_diameter,
            "anatomy.pupil_diameter must be at least 2 mm smaller than anatomy.lens_diameter",
        )?;
        rule(
            self.iris_pigment_thickness < 0.5 * self.iris_thickness,
            "anatomy.iris_pigment_thickness must be below half of anatomy.iris_thickness",
        )?;
        rule(
            self.ciliary_thickness > self.lining_thickness + 0.2,
            "anatomy.ciliary_thickness must exceed anatomy.lining_thickness by 0.2 mm",
        )?;
        let posterior =
            self.central_corneal_thickness + self.anterior_chamber_depth + self.lens_thickness;
        let inner_pole =
            self.axial_length - self.sclera_thickness_posterior - self.lining_thickness;
        rule(
            posterior + 8.0 < inner_pole,
            "anatomy.axial_length is too short for the anterior segment (vitreous depth below 8 mm)",
        )?;
        Ok(())
    }

    /// Draws a plausible individual eye around [`Anatomy::default`]: a few per cent on
    /// lengths, radii and thicknesses (axial length 22.5–25.5, with the equatorial diameter and
    /// the scleral thickness correlated to it; pupil 2.5–5). The result always passes
    /// [`Anatomy::validate`]; the full geometric check happens in [`crate::generate`], which
    /// redraws if a sample does not fit.
    pub fn sample<R: Rng + ?Sized>(rng: &mut R) -> Anatomy {
        let d = Anatomy::default();
        loop {
            let mut g = |c: f64, rel: f64| c * (1.0 + rel * (2.0 * rng.random::<f64>() - 1.0));
            let mut a = d.clone();
            let al = 22.5 + 3.0 * rng_f(&mut g);
            a.axial_length = al;
            a.equatorial_diameter = (24.2 + 0.35 * (al - 24.0)) * g(1.0, 0.02);
            a.cornea_anterior_radius = g(d.cornea_anterior_radius, 0.04);
            a.cornea_anterior_asphericity =
                d.cornea_anterior_asphericity + 0.15 * (g(1.0, 1.0) - 1.0);
            a.cornea_posterior_radius = a.cornea_anterior_radius * (6.5 / 7.8) * g(1.0, 0.03);
            a.cornea_posterior_asphericity =
                d.cornea_posterior_asphericity + 0.2 * (g(1.0, 1.0) - 1.0);
            a.central_corneal_thickness = g(0.54, 0.06);
            a.limbal_corneal_thickness = a.central_corneal_thickness + g(0.15, 0.3);
            a.corneal_diameter = g(d.corneal_diameter, 0.035);
            let t = g(1.0, 0.15);
            a.sclera_thickness_limbus = g(d.sclera_thickness_limbus, 0.1) * t;
            a.sclera_thickness_equator = g(d.sclera_thickness_equator, 0.1) * t;
            a.sclera_thickness_posterior = g(d.sclera_thickness_posterior, 0.1) * t;
            a.lining_thickness = g(d.lining_thickness, 0.15);
            a.choroid_fraction = g(d.choroid_fraction, 0.15);
            a.anterior_chamber_depth = g(d.anterior_chamber_depth, 0.08);
            a.lens_thickness = g(d.lens_thickness, 0.07);
            a.lens_diameter = g(d.lens_diameter, 0.04);
            a.lens_anterior_radius = g(d.lens_anterior_radius, 0.08);
            a.lens_anterior_asphericity = d.lens_anterior_asphericity * g(1.0, 0.15);
            a.lens_posterior_radius = g(d.lens_posterior_radius, 0.07);
            a.lens_posterior_asphericity = d.lens_posterior_asphericity * g(1.0, 0.2);
            a.iris_thickness = g(d.iris_thickness, 0.1);
            a.pupil_diameter = 2.5 + 2.5 * rng_f(&mut g);
            a.iris_pigment_thickness = g(d.iris_pigment_thickness, 0.2);
            a.ciliary_length = g(d.ciliary_length, 0.08);
            a.ciliary_thickness = g(d.ciliary_thickness, 0.1);
            if a.validate().is_ok() {
                return a;
            }
        }
    }
}

/// A uniform number in `[0, 1)` from the perturbation closure (`g(0.5, 1) ∈ [0, 1)`).
fn rng_f(g: &mut impl FnMut(f64, f64) -> f64) -> f64 {
    g(0.5, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn default_is_valid_and_samples_vary() {
        Anatomy::default().validate().unwrap();
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let a = Anatomy::sample(&mut rng);
        let b = Anatomy::sample(&mut rng);
        assert_ne!(a, b);
        for x in [a, b] {
            assert!((22.5..=25.5).contains(&x.axial_length));
            assert!((2.5..=5.0).contains(&x.pupil_diameter));
        }
    }

    #[test]
    fn out_of_range_is_named() {
        let a = Anatomy {
            lens_thickness: 9.0,
            ..Anatomy::default()
        };
        let e = a.validate().unwrap_err().to_string();
        assert!(
            e.contains("lens_thickness") && e.contains("[3, 5.5]"),
            "{e}"
        );
    }
}
