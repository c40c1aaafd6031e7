//! Default material properties per tissue for the FE exports, from
//! shared/reference/eye-anatomy.md (elastic and thermal tables), in the consistent unit
//! system mm, N, MPa, tonne/mm³, s (so conductivity W/(m·K) = mW/(mm·K) keeps its number).

/// Properties written for one tissue.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// Young's modulus, MPa (the linear model, or the small-strain modulus of an Ogden solid).
    pub e_mpa: f64,
    /// Poisson's ratio.
    pub nu: f64,
    /// Density, tonne/mm³.
    pub density: f64,
    /// Thermal conductivity, mW/(mm·K) = W/(m·K).
    pub conductivity: f64,
    /// Ogden N = 2 `(μ₁ MPa, α₁, μ₂ MPa, α₂)` when the tissue is hyperelastic.
    pub ogden: Option<[f64; 4]>,
    /// Where the numbers come from.
    pub source: &'static str,
}

/// The material of `tissue` (unknown tissues get the aqueous values).
pub fn material(tissue: &str) -> Material {
    let fluid = |k: f64, src: &'static str| Material {
        // A nearly incompressible solid with a tiny shear modulus (eye-anatomy.md: "fluid,
        // or nearly incompressible solid with a tiny shear modulus"); E = 10 Pa assumed.
        e_mpa: 1.0e-5,
        nu: 0.4999,
        density: 1.0e-9,
        conductivity: k,
        ogden: None,
        source: src,
    };
    let iris = Material {
        // Small-strain shear modulus μ₀ = Σ μᵢ αᵢ / 2 of the Ogden fit; E = 3 μ₀ (ν → 0.5).
        e_mpa: 3.0 * (0.0861 * 54.25 + 0.0754 * 48.07) / 2.0,
        nu: 0.49,
        density: 1.0e-9,
        conductivity: 1.0042,
        ogden: Some([0.0861, 54.25, 0.0754, 48.07]),
        source: "Ogden N=2 (PMC4047431), k sclera/iris 1.0042 W/mK",
    };
    match tissue {
        "cornea" => Material {
            e_mpa: 0.35,
            nu: 0.45,
            density: 1.05e-9,
            conductivity: 0.58,
            ogden: None,
            source: "E 0.3-0.4 MPa, nu 0.42-0.49 (Srodka 2011; PMC4133267), k 0.58 W/mK",
        },
        "sclera" => Material {
            e_mpa: 3.0,
            nu: 0.47,
            density: 1.05e-9,
            conductivity: 1.0042,
            ogden: None,
            source: "E ~3 MPa, nu 0.45-0.49 (Sigal et al. IOVS 2004), k 1.0042 W/mK",
        },
        "iris" => iris,
        "ciliary_body" => Material {
            source: "no value in the reference table: the iris's (uveal tissue) assumed",
            ..iris
        },
        "lens" => Material {
            e_mpa: 1.5e-3,
            nu: 0.49,
            density: 1.1e-9,
            conductivity: 0.40,
            ogden: None,
            source: "lens substance 0.5-3 kPa, nu 0.49 (Schachar 2025; Wang & Pierscionek 2017), 1.1 g/cm3, k 0.40 W/mK",
        },
        "vitreous" => fluid(0.603, "nearly incompressible, tiny shear (E 10 Pa assumed), k 0.603 W/mK"),
        _ => fluid(0.58, "nearly incompressible, tiny shear (E 10 Pa assumed), k 0.58 W/mK"),
    }
}
