//! The published schematic eyes: their names and their surfaces and thicknesses.

use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::ModelError;

/// A published schematic eye.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SchematicEye {
    /// Gullstrand–Le Grand (Le Grand & El Hage 1980).
    Gullstrand,
    /// Navarro 1985 / Escudero-Sanz & Navarro 1999, unaccommodated.
    Navarro,
    /// Liou & Brennan 1997 (values other than the axial length unverified).
    LiouBrennan,
    /// Atchison 2006.
    Atchison,
    /// Arizona eye (Schwiegerling), accommodation A = 0.
    Arizona,
}

/// The surfaces and thicknesses of a schematic eye, mm.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SchematicParams {
    /// Anterior cornea `(R, Q)`.
    pub cornea_ant: (f64, f64),
    /// Posterior cornea `(R, Q)`.
    pub cornea_post: (f64, f64),
    /// Central corneal thickness.
    pub cct: f64,
    /// Anterior chamber depth.
    pub acd: f64,
    /// Anterior lens `(R, Q)`.
    pub lens_ant: (f64, f64),
    /// Posterior lens `(R, Q)`.
    pub lens_post: (f64, f64),
    /// Lens thickness.
    pub lt: f64,
    /// Vitreous depth.
    pub vd: f64,
}

impl SchematicParams {
    /// The table's axial length: `CCT + ACD + LT + VD` (apex to retina).
    pub fn axial_length_to_retina(&self) -> f64 {
        self.cct + self.acd + self.lt + self.vd
    }
}

impl SchematicEye {
    /// All five, in the table's order.
    pub const ALL: [SchematicEye; 5] = [
        SchematicEye::Gullstrand,
        SchematicEye::Navarro,
        SchematicEye::LiouBrennan,
        SchematicEye::Atchison,
        SchematicEye::Arizona,
    ];

    /// The name used in specs and on the command line.
    pub fn name(&self) -> &'static str {
        match self {
            SchematicEye::Gullstrand => "gullstrand",
            SchematicEye::Navarro => "navarro",
            SchematicEye::LiouBrennan => "liou-brennan",
            SchematicEye::Atchison => "atchison",
            SchematicEye::Arizona => "arizona",
        }
    }

    /// The published parameters (shared/reference/eye-anatomy.md).
    pub fn params(&self) -> SchematicParams {
        let p = |ca, cp, cct, acd, la, lp, lt, vd| SchematicParams {
            cornea_ant: ca,
            cornea_post: cp,
            cct,
            acd,
            lens_ant: la,
            lens_post: lp,
            lt,
            vd,
        };
        match self {
            SchematicEye::Gullstrand => p(
                (7.8, 0.0),
                (6.5, 0.0),
                0.55,
                3.05,
                (10.2, 0.0),
                (-6.0, 0.0),
                4.0,
                16.59655,
            ),
            SchematicEye::Navarro => p(
                (7.72, -0.26),
                (6.50, 0.0),
                0.55,
                3.05,
                (10.2, -3.1316),
                (-6.0, -1.0),
                4.0,
                16.3203,
            ),
            SchematicEye::LiouBrennan => p(
                (7.77, -0.18),
                (6.40, -0.60),
                0.50,
                3.16,
                (12.40, -0.94),
                (-8.10, 0.96),
                4.02,
                16.27,
            ),
            SchematicEye::Atchison => p(
                (7.77, -0.15),
                (6.40, -0.275),
                0.55,
                3.15,
                (11.48, -5.0),
                (-5.90, -2.0),
                3.60,
                16.28,
            ),
            SchematicEye::Arizona => p(
                (7.8, -0.25),
                (6.5, -0.25),
                0.55,
                2.97,
                (12.0, -7.518749),
                (-5.224557, -1.353971),
                3.767,
                16.713,
            ),
        }
    }
}

impl FromStr for SchematicEye {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim().to_ascii_lowercase();
        SchematicEye::ALL
            .into_iter()
            .find(|e| {
                e.name() == t
                    || (t == "gullstrand-le-grand" && *e == SchematicEye::Gullstrand)
                    || (t == "liou_brennan" && *e == SchematicEye::LiouBrennan)
            })
            .ok_or(ModelError::UnknownSchematic(s.to_string()))
    }
}
