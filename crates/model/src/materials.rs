//! The one table of tissue properties, from shared/reference/eye-anatomy.md (elastic and
//! thermal tables), used by every FE writer (eyeforge-mesh), the analyses (eyeforge-analysis)
//! and the simulator's default lens (eyeforge-sim), in the consistent unit system mm, N, MPa,
//! tonne/mm³, s (so conductivity W/(m·K) = mW/(mm·K) keeps its number).
//!
//! The lens is the young lens substance at the soft end of the reference's 0.5–3 kPa
//! (Schachar 2025; Wang & Pierscionek 2017): 1 kPa for the FE decks and the simulator alike.
//! The one constant of the simulator that is not the FE lens's is named here,
//! [`MASS_SPRING_VOLUME_NU`].

use eyeforge_core::Tissue;

/// Properties written for one tissue.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Young's modulus, MPa (the linear model, or the small-strain modulus of an Ogden solid).
    pub e_mpa: f64,
    /// Poisson's ratio.
    pub nu: f64,
    /// Density, kg/m³.
    pub density_kg_m3: f64,
    /// Thermal conductivity, mW/(mm·K) = W/(m·K).
    pub conductivity: f64,
    /// Ogden N = 2 `(μ₁ MPa, α₁, μ₂ MPa, α₂)` when the tissue is hyperelastic.
    pub ogden: Option<[f64; 4]>,
    /// Where the numbers come from.
    pub source: &'static str,
}

impl Material {
    /// Density, tonne/mm³ (the decks' unit; a quotient of exact numbers, so 1.1e-9 prints so).
    pub fn density_tonne_mm3(&self) -> f64 {
        self.density_kg_m3 / 1e12
    }
    /// Density, g/cm³ (the simulator's unit).
    pub fn density_g_cm3(&self) -> f64 {
        self.density_kg_m3 / 1e3
    }
}

/// The small-strain shear modulus `μ₀ = μ₁ + μ₂`, MPa, of an Ogden N = 2 solid
/// `(μ₁, α₁, μ₂, α₂)` in the form the writers give it to the solvers: CalculiX's and Abaqus's
/// `*HYPERELASTIC, OGDEN`, `W = Σ 2μᵢ/αᵢ² (λ̄₁^αᵢ + λ̄₂^αᵢ + λ̄₃^αᵢ − 3)`, and FEBio's Ogden
/// with `cᵢ = 2μᵢ`. The iris fit (PMC4047431; μᵢ in MPa) read in Ogden's original form
/// `W = Σ μᵢ/αᵢ (…)` would instead mean `Σ μᵢαᵢ/2` = 4.15 MPa (E ≈ 12.4 MPa, four times the
/// sclera), which no iris measurement supports (porcine indentation: 2–6 kPa); the form the
/// decks use gives 0.16 MPa (E ≈ 0.48 MPa).
pub fn ogden_shear_modulus(o: [f64; 4]) -> f64 {
    o[0] + o[2]
}

/// Poisson's ratio behind the mass-spring simulator's default volume term (eyeforge-sim's
/// `Material::bulk_modulus_mpa`: `K = E / (3 (1 − 2ν))` = 3.33 E). The simulator's own
/// choice, kept so that its results stay as they are; it is not the FE lens's ν = 0.49 of
/// [`material`] (eye-anatomy.md: ≈ 0.49), with which `K` would be 16.7 E, five times as stiff
/// a volume term.
pub const MASS_SPRING_VOLUME_NU: f64 = 0.45;

/// The material of `tissue` (unknown tissues get the aqueous values).
pub fn material(tissue: &str) -> Material {
    let fluid = |k: f64, src: &'static str| Material {
        // A nearly incompressible solid with a tiny shear modulus (eye-anatomy.md: "fluid,
        // or nearly incompressible solid with a tiny shear modulus"); E = 10 Pa assumed.
        e_mpa: 1.0e-5,
        nu: 0.4999,
        density_kg_m3: 1000.0,
        conductivity: k,
        ogden: None,
        source: src,
    };
    let iris_ogden = [0.0861, 54.25, 0.0754, 48.07];
    let iris = Material {
        // E = 3 μ₀ (ν → 0.5) with μ₀ the small-strain shear modulus the solvers see.
        e_mpa: 3.0 * ogden_shear_modulus(iris_ogden),
        nu: 0.49,
        density_kg_m3: 1000.0,
        conductivity: 1.0042,
        ogden: Some(iris_ogden),
        source: "Ogden N=2 (PMC4047431), k sclera/iris 1.0042 W/mK",
    };
    match Tissue::from_name(tissue) {
        Some(Tissue::Cornea) => Material {
            e_mpa: 0.35,
            nu: 0.45,
            density_kg_m3: 1050.0,
            conductivity: 0.58,
            ogden: None,
            source: "E 0.3-0.4 MPa, nu 0.42-0.49 (Srodka 2011; PMC4133267), k 0.58 W/mK",
        },
        Some(Tissue::Sclera) => Material {
            e_mpa: 3.0,
            nu: 0.47,
            density_kg_m3: 1050.0,
            conductivity: 1.0042,
            ogden: None,
            source: "E ~3 MPa, nu 0.45-0.49 (Sigal et al. IOVS 2004), k 1.0042 W/mK",
        },
        Some(Tissue::Iris) => iris,
        Some(Tissue::CiliaryBody) => Material {
            source: "no value in the reference table: the iris's (uveal tissue) assumed",
            ..iris
        },
        Some(Tissue::Lens) => Material {
            // The young lens, at the soft end of the range (the simulator's lens too).
            e_mpa: 1.0e-3,
            nu: 0.49,
            density_kg_m3: 1100.0,
            conductivity: 0.40,
            ogden: None,
            source: "lens substance 0.5-3 kPa (young: 1 kPa), nu 0.49 (Schachar 2025; Wang & Pierscionek 2017), 1.1 g/cm3, k 0.40 W/mK",
        },
        Some(Tissue::Vitreous) => fluid(0.603, "nearly incompressible, tiny shear (E 10 Pa assumed), k 0.603 W/mK"),
        Some(Tissue::Aqueous) | None => fluid(0.58, "nearly incompressible, tiny shear (E 10 Pa assumed), k 0.58 W/mK"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The iris's linear modulus is the Ogden fit's small-strain one in the decks' form: below
    /// the sclera's, not four times it.
    #[test]
    fn the_iris_is_softer_than_the_sclera() {
        let iris = material("iris");
        let o = iris.ogden.unwrap();
        assert!((ogden_shear_modulus(o) - 0.1615).abs() < 1e-12);
        assert!((iris.e_mpa - 0.4845).abs() < 1e-9);
        assert!(iris.e_mpa < material("sclera").e_mpa);
    }
}
