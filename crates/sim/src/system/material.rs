//! Material constants of a simulated tissue surface: the lens defaults from the tissue table
//! ([`eyeforge_model::materials`]), the stiffness rule and the checks on each constant. How
//! [`SpringSystem::from_surface`](super::SpringSystem::from_surface) turns them into masses,
//! springs and a volume term is in the parent module's docs.

use eyeforge_model::materials::MASS_SPRING_VOLUME_NU;
use serde::{Deserialize, Serialize};

use eyeforge_core::Tissue;

use super::{at_most, nonneg, positive};
use crate::SimError;

/// Density of the lens, g/cm³ (the tissue table, [`eyeforge_model::materials`]).
pub fn lens_density_g_cm3() -> f64 {
    eyeforge_model::materials::material(Tissue::Lens.name()).density_g_cm3()
}

/// Young's modulus of the lens, kPa (the tissue table).
pub fn lens_youngs_modulus_kpa() -> f64 {
    eyeforge_model::materials::material(Tissue::Lens.name()).e_mpa * 1e3
}

/// How spring stiffness is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Stiffness {
    /// From a Young's modulus in kPa by `k_edge = Σ E V_e / L²` (see the module docs).
    YoungsModulusKpa(f64),
    /// The same stiffness for every structural spring, N/mm.
    SpringNPerMm(f64),
}

/// Material constants of a simulated tissue surface (units in the field names).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    /// Density, g/cm³ (lens 1.1).
    pub density_g_cm3: f64,
    /// Structural spring stiffness.
    pub stiffness: Stiffness,
    /// Bending springs across every edge with `bending_ratio × k_edge` (0: none).
    pub bending_ratio: f64,
    /// Bulk modulus of the volume term, kPa (0: no volume term). Default: `E / (3 (1 − 2ν))`
    /// with `ν = 0.45` for a Young's modulus, i.e. 3.33 E
    /// ([`eyeforge_model::materials::MASS_SPRING_VOLUME_NU`]).
    pub bulk_modulus_kpa: Option<f64>,
    /// Shell thickness, mm, for an open surface (masses `ρ A t`, prisms in the stiffness rule).
    pub thickness_mm: Option<f64>,
    /// Mass-proportional particle damping `α`, 1/ms (`d_i = α m_i`).
    pub particle_damping_per_ms: f64,
    /// Damping ratio `ζ` of each spring's dashpot (`c = 2 ζ √(k m_red)`).
    pub spring_damping_ratio: f64,
}

impl Default for Material {
    /// The lens of the tissue table ([`eyeforge_model::materials`], which the FE decks use
    /// too): 1.1 g/cm³, `E = 1 kPa` (young lens substance, 0.5–3 kPa in eye-anatomy.md),
    /// volume term with `ν = 0.45` (the table's [`MASS_SPRING_VOLUME_NU`], not the FE lens's
    /// 0.49), no bending springs, spring damping ratio
    /// 0.05, particle damping 0.
    fn default() -> Self {
        Self {
            density_g_cm3: lens_density_g_cm3(),
            stiffness: Stiffness::YoungsModulusKpa(lens_youngs_modulus_kpa()),
            bending_ratio: 0.0,
            bulk_modulus_kpa: None,
            thickness_mm: None,
            particle_damping_per_ms: 0.0,
            spring_damping_ratio: 0.05,
        }
    }
}

impl Material {
    /// Checks every constant (finite, positive where needed, and within the bounds of any
    /// material: density in [1e-3, 1e3] g/cm³, Young's modulus at most 1e10 kPa (diamond:
    /// about 1.2e9), …).
    ///
    /// # Errors
    /// [`SimError::Invalid`] naming the field.
    pub fn validate(&self) -> Result<(), SimError> {
        positive("material.density_g_cm3", self.density_g_cm3)?;
        at_most("material.density_g_cm3", self.density_g_cm3, 1e3)?;
        if self.density_g_cm3 < 1e-3 {
            return Err(SimError::invalid(
                "material.density_g_cm3",
                format!("{:e} is less than 1e-3", self.density_g_cm3),
            ));
        }
        match self.stiffness {
            Stiffness::YoungsModulusKpa(e) => {
                positive("material.stiffness.youngs_modulus_kpa", e)?;
                at_most("material.stiffness.youngs_modulus_kpa", e, 1e10)?;
            }
            Stiffness::SpringNPerMm(k) => {
                positive("material.stiffness.spring_n_per_mm", k)?;
                at_most("material.stiffness.spring_n_per_mm", k, 1e9)?;
            }
        }
        nonneg("material.bending_ratio", self.bending_ratio)?;
        at_most("material.bending_ratio", self.bending_ratio, 1e3)?;
        if let Some(k) = self.bulk_modulus_kpa {
            nonneg("material.bulk_modulus_kpa", k)?;
            at_most("material.bulk_modulus_kpa", k, 1e11)?;
        }
        if let Some(t) = self.thickness_mm {
            positive("material.thickness_mm", t)?;
            at_most("material.thickness_mm", t, 1e3)?;
        }
        nonneg(
            "material.particle_damping_per_ms",
            self.particle_damping_per_ms,
        )?;
        at_most(
            "material.particle_damping_per_ms",
            self.particle_damping_per_ms,
            1e6,
        )?;
        nonneg("material.spring_damping_ratio", self.spring_damping_ratio)?;
        at_most(
            "material.spring_damping_ratio",
            self.spring_damping_ratio,
            1e3,
        )?;
        Ok(())
    }

    /// The bulk modulus in MPa that applies (explicit, or 3.33 E by default; 0 for given
    /// spring stiffness without an explicit value).
    pub fn bulk_modulus_mpa(&self) -> f64 {
        match (self.bulk_modulus_kpa, self.stiffness) {
            (Some(k), _) => k * 1e-3,
            (None, Stiffness::YoungsModulusKpa(e)) => {
                e * 1e-3 / (3.0 * (1.0 - 2.0 * MASS_SPRING_VOLUME_NU))
            }
            (None, Stiffness::SpringNPerMm(_)) => 0.0,
        }
    }
}

#[cfg(test)]
mod table_tests {
    /// The simulator's lens is the FE decks' lens: 1.1 g/cm³ and 1 kPa.
    #[test]
    fn the_default_lens_comes_from_the_tissue_table() {
        let m = super::Material::default();
        assert!((m.density_g_cm3 - 1.1).abs() < 1e-12);
        assert_eq!(m.stiffness, super::Stiffness::YoungsModulusKpa(1.0));
        let fe = eyeforge_model::materials::material("lens");
        assert_eq!(m.density_g_cm3, fe.density_g_cm3());
        assert_eq!(
            m.stiffness,
            super::Stiffness::YoungsModulusKpa(fe.e_mpa * 1e3)
        );
    }

    /// The volume term's bulk modulus is 3.33 E, from the table's named mass-spring ν (0.45),
    /// not the FE lens's 0.49.
    #[test]
    fn the_volume_term_uses_the_named_mass_spring_poisson_ratio() {
        use eyeforge_model::materials::{material, MASS_SPRING_VOLUME_NU};
        assert_eq!(MASS_SPRING_VOLUME_NU, 0.45);
        assert_ne!(MASS_SPRING_VOLUME_NU, material("lens").nu);
        let k = super::Material::default().bulk_modulus_mpa();
        assert!((k / 1e-3 - 1.0 / 0.3).abs() < 1e-12, "{k}");
    }
}
