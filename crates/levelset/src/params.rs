//! DRLSE parameters (Li et al. 2010, Eq. (30)) and their validation.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The distance-regularization potential p of Li et al. 2010, Sec. II-B.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Potential {
    /// p₁(s) = ½(s − 1)², Li et al. 2010, Eq. (11): drives |∇φ| to 1 everywhere.
    SingleWell,
    /// p₂(s), Li et al. 2010, Eq. (16): minima at s = 0 and s = 1, so φ stays a signed
    /// distance near the front and becomes flat far from it.
    DoubleWell,
}

/// How an image is extended beyond its border by the Gaussian pre-smoothing.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Padding {
    /// Zeros outside (MATLAB `conv2(..., 'same')`). Creates an artificial edge all round the
    /// frame; only meaningful to compare with the reference code.
    Zero,
    /// The border pixel is repeated (`aaa|abc|ccc`).
    Replicate,
    /// Mirror about the border pixel, which is not repeated (`cb|abc|ba`).
    Reflect,
}

/// Parameters of the DRLSE edge-based model, Li et al. 2010, Eq. (30), in pixel units.
///
/// The update is φ ← φ + τ (μ R_p(φ) + λ δ_ε(φ) div(g ∇φ/|∇φ|) + α g δ_ε(φ)).
/// `Default` is the twocells demo (`demo_2.m`): τ = 5, μ = 0.2/τ = 0.04, λ = 5, α = 1.5,
/// ε = 1.5, σ = 1.5, c0 = 2, double-well potential.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DrlseParams {
    /// Time step τ.
    pub timestep: f64,
    /// μ, weight of the distance-regularization term R_p (Li et al. 2010, Eq. (7)).
    pub mu: f64,
    /// λ, weight of the weighted length term L_g (Li et al. 2010, Eq. (27)).
    pub lambda: f64,
    /// α, weight of the weighted area (balloon) term A_g (Li et al. 2010, Eq. (28)).
    /// With φ < 0 inside, α > 0 shrinks the region and α < 0 grows it.
    pub alpha: f64,
    /// ε, half-width of the smoothed Dirac δ_ε (Li et al. 2010, Eq. (31)).
    pub epsilon: f64,
    /// σ of the Gaussian pre-smoothing G_σ of the edge indicator g (Li et al. 2010, Eq. (23)), pixels.
    pub sigma: f64,
    /// c0, height of the initial binary step (Li et al. 2010, Eq. (32)).
    pub c0: f64,
    /// Which potential p defines R_p.
    pub potential: Potential,
}

impl Default for DrlseParams {
    fn default() -> Self {
        Self {
            timestep: 5.0,
            mu: 0.2 / 5.0,
            lambda: 5.0,
            alpha: 1.5,
            epsilon: 1.5,
            sigma: 1.5,
            c0: 2.0,
            potential: Potential::DoubleWell,
        }
    }
}

/// An invalid DRLSE parameter.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum ParamError {
    /// A parameter is NaN or infinite.
    #[error("parameter {name} = {value} must be finite")]
    NotFinite {
        /// The parameter's field name.
        name: &'static str,
        /// Its value.
        value: f64,
    },
    /// A parameter is outside its allowed range.
    #[error("parameter {name} = {value} must be {requirement}")]
    OutOfRange {
        /// The parameter's field name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// What it must be, e.g. "positive".
        requirement: &'static str,
    },
    /// τμ violates the CFL condition τμ < 1/4 (Li et al. 2010, Sec. IV-A).
    #[error("unstable parameters: timestep*mu = {product} must be below 0.25 (timestep = {timestep}, mu = {mu})")]
    Unstable {
        /// τμ.
        product: f64,
        /// τ.
        timestep: f64,
        /// μ.
        mu: f64,
    },
}

impl DrlseParams {
    /// Checks that every value is finite, τ > 0, μ ≥ 0, λ ≥ 0, ε > 0, σ ≥ 0, c0 > 0, and that
    /// the CFL condition of Li et al. 2010, Sec. IV-A, τμ < 1/4, holds.
    pub fn validate(&self) -> Result<(), ParamError> {
        let fields = [
            ("timestep", self.timestep),
            ("mu", self.mu),
            ("lambda", self.lambda),
            ("alpha", self.alpha),
            ("epsilon", self.epsilon),
            ("sigma", self.sigma),
            ("c0", self.c0),
        ];
        for (name, value) in fields {
            if !value.is_finite() {
                return Err(ParamError::NotFinite { name, value });
            }
        }
        let ranges: [(&'static str, f64, bool, &'static str); 6] = [
            ("timestep", self.timestep, self.timestep > 0.0, "positive"),
            ("mu", self.mu, self.mu >= 0.0, "non-negative"),
            ("lambda", self.lambda, self.lambda >= 0.0, "non-negative"),
            ("epsilon", self.epsilon, self.epsilon > 0.0, "positive"),
            ("sigma", self.sigma, self.sigma >= 0.0, "non-negative"),
            ("c0", self.c0, self.c0 > 0.0, "positive"),
        ];
        for (name, value, ok, requirement) in ranges {
            if !ok {
                return Err(ParamError::OutOfRange {
                    name,
                    value,
                    requirement,
                });
            }
        }
        let product = self.timestep * self.mu;
        if product >= 0.25 {
            return Err(ParamError::Unstable {
                product,
                timestep: self.timestep,
                mu: self.mu,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_valid_twocells() {
        let p = DrlseParams::default();
        p.validate().unwrap();
        assert_eq!(p.timestep, 5.0);
        assert_eq!(p.potential, Potential::DoubleWell);
    }

    #[test]
    fn cfl_message() {
        let p = DrlseParams {
            timestep: 1.0,
            mu: 0.3,
            ..DrlseParams::default()
        };
        let e = p.validate().unwrap_err();
        assert!(
            e.to_string()
                .starts_with("unstable parameters: timestep*mu = 0.3 must be below 0.25"),
            "{e}"
        );
    }
}
