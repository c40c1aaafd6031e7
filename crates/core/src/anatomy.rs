//! The domain's names as types: the structures segmented on the slice and the tissues of the
//! model (Dai et al. 2010: cornea, sclera, iris, ciliary body, lens, aqueous, vitreous).
//!
//! Each serialises as its snake_case name (`"ciliary_body"`), the spelling of the spec, the
//! contours and `model.json`, so that files keep their text. A structure a user names
//! otherwise in a spec is carried as text; [`Structure::from_name`] is `None` for it.

use serde::{Deserialize, Serialize};

macro_rules! names {
    ($(#[$m:meta])* $ty:ident { $( $(#[$vm:meta])* $v:ident = $name:literal, )* }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
        #[serde(rename_all = "snake_case")]
        pub enum $ty { $( $(#[$vm])* $v, )* }

        impl $ty {
            /// Every one, in the order the model lists them.
            pub const ALL: [$ty; [$($name),*].len()] = [$($ty::$v),*];
            /// Their names, in the same order.
            pub const NAMES: [&'static str; [$($name),*].len()] = [$($name),*];

            /// The snake_case name.
            pub const fn name(self) -> &'static str {
                match self { $( $ty::$v => $name, )* }
            }

            /// The one of this name, if any.
            pub fn from_name(name: &str) -> Option<Self> {
                match name { $( $name => Some($ty::$v), )* _ => None }
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.name())
            }
        }

        impl std::str::FromStr for $ty {
            type Err = String;
            fn from_str(s: &str) -> Result<Self, String> {
                Self::from_name(s).ok_or_else(|| {
                    format!("unknown {} {s:?} (known: {})", stringify!($ty).to_lowercase(), Self::NAMES.join(", "))
                })
            }
        }
    };
}

names! {
    /// A structure segmented on the slice: the two globe contours, the lens, the iris, the
    /// ciliary body (the segmentation targets the model understands).
    Structure {
        /// The outer surface of the globe (cornea and sclera).
        GlobeOuter = "globe_outer",
        /// The inner surface of the wall, around the cavity.
        GlobeInner = "globe_inner",
        /// The crystalline lens.
        Lens = "lens",
        /// The iris.
        Iris = "iris",
        /// The ciliary body.
        CiliaryBody = "ciliary_body",
    }
}

names! {
    /// A tissue of the model, in the order of the model's region labels.
    Tissue {
        /// The cornea.
        Cornea = "cornea",
        /// The sclera.
        Sclera = "sclera",
        /// The iris.
        Iris = "iris",
        /// The ciliary body.
        CiliaryBody = "ciliary_body",
        /// The crystalline lens.
        Lens = "lens",
        /// The aqueous humour (anterior and posterior chambers).
        Aqueous = "aqueous",
        /// The vitreous body.
        Vitreous = "vitreous",
    }
}

/// The name of a segmented structure: one of the five the model understands, or a name the
/// user gave an extra structure (carried through segmentation, not used by the model). It is
/// written as its text, so a spec, `contours.json` and the API keep their spelling.
#[derive(Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum StructureName {
    /// One of [`Structure::ALL`].
    Known(Structure),
    /// Any other name.
    Other(String),
}

impl StructureName {
    /// The name as written.
    pub fn as_str(&self) -> &str {
        match self {
            StructureName::Known(s) => s.name(),
            StructureName::Other(n) => n,
        }
    }

    /// The structure, when the name is one of the five.
    pub fn known(&self) -> Option<Structure> {
        match self {
            StructureName::Known(s) => Some(*s),
            StructureName::Other(_) => None,
        }
    }
}

impl From<&str> for StructureName {
    fn from(name: &str) -> Self {
        match Structure::from_name(name) {
            Some(s) => StructureName::Known(s),
            None => StructureName::Other(name.to_string()),
        }
    }
}

impl From<String> for StructureName {
    fn from(name: String) -> Self {
        match Structure::from_name(&name) {
            Some(s) => StructureName::Known(s),
            None => StructureName::Other(name),
        }
    }
}

impl From<Structure> for StructureName {
    fn from(s: Structure) -> Self {
        StructureName::Known(s)
    }
}

impl std::fmt::Display for StructureName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl PartialEq<Structure> for StructureName {
    fn eq(&self, other: &Structure) -> bool {
        self.known() == Some(*other)
    }
}

impl PartialEq<str> for StructureName {
    fn eq(&self, other: &str) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<&str> for StructureName {
    fn eq(&self, other: &&str) -> bool {
        self.as_str() == *other
    }
}

impl PartialEq<String> for StructureName {
    fn eq(&self, other: &String) -> bool {
        self.as_str() == other
    }
}

impl PartialEq<StructureName> for String {
    fn eq(&self, other: &StructureName) -> bool {
        self == other.as_str()
    }
}

impl PartialEq<StructureName> for &str {
    fn eq(&self, other: &StructureName) -> bool {
        *self == other.as_str()
    }
}

impl std::ops::Deref for StructureName {
    type Target = str;
    fn deref(&self) -> &str {
        self.as_str()
    }
}

impl Serialize for StructureName {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl<'de> Deserialize<'de> for StructureName {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d).map(StructureName::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_as_text_and_json() {
        for t in Tissue::ALL {
            assert_eq!(Tissue::from_name(t.name()), Some(t));
            assert_eq!(serde_json::to_string(&t).unwrap(), format!("\"{t}\""));
            assert_eq!(t.name().parse::<Tissue>(), Ok(t));
        }
        for s in Structure::ALL {
            assert_eq!(Structure::from_name(s.name()), Some(s));
            assert_eq!(serde_json::to_string(&s).unwrap(), format!("\"{s}\""));
        }
        assert_eq!(Tissue::CiliaryBody.name(), "ciliary_body");
        assert_eq!(Structure::from_name("retina"), None);
        let lens = StructureName::from("lens");
        assert_eq!(lens, Structure::Lens);
        assert_eq!(lens, "lens");
        let extra = StructureName::from("retina".to_string());
        assert_eq!(extra, StructureName::Other("retina".into()));
        assert_eq!(serde_json::to_string(&extra).unwrap(), "\"retina\"");
        let back: StructureName = serde_json::from_str("\"ciliary_body\"").unwrap();
        assert_eq!(back.known(), Some(Structure::CiliaryBody));
        let e = "retina".parse::<Structure>().unwrap_err();
        assert!(
            e.contains("unknown structure \"retina\"") && e.contains("globe_outer"),
            "{e}"
        );
    }
}
