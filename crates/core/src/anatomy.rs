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

/// The impls of a name written as its text (`as_str`): `Display`, a quoted `Debug`, equality
/// with strings, `Deref<Target = str>`, and serde as a string (read back through `From<&str>`).
macro_rules! text_impls {
    ($name:ident) => {
        impl std::fmt::Display for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.as_str())
            }
        }

        impl std::fmt::Debug for $name {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                write!(f, "{:?}", self.as_str())
            }
        }

        impl PartialEq<str> for $name {
            fn eq(&self, other: &str) -> bool {
                self.as_str() == other
            }
        }

        impl PartialEq<&str> for $name {
            fn eq(&self, other: &&str) -> bool {
                self.as_str() == *other
            }
        }

        impl std::ops::Deref for $name {
            type Target = str;
            fn deref(&self) -> &str {
                self.as_str()
            }
        }

        impl Serialize for $name {
            fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
                s.serialize_str(self.as_str())
            }
        }

        impl<'de> Deserialize<'de> for $name {
            fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
                String::deserialize(d).map(|t| $name::from(t.as_str()))
            }
        }
    };
}

/// A name that is one of a known set or free text, written as its text. Equality, order and
/// hash go by the text, so maps keyed by it keep the order they had when keyed by strings,
/// and `map.get("lens")` works (`Borrow<str>`); `{:?}` shows the quoted text, as a string's
/// would, so messages read `structure "lens"`.
macro_rules! open_name {
    ($(#[$m:meta])* $name:ident of $known:ident) => {
        $(#[$m])*
        #[derive(Clone)]
        pub enum $name {
            /// One of the known names.
            Known($known),
            /// Any other name.
            Other(String),
        }

        impl $name {
            /// The name as written.
            pub fn as_str(&self) -> &str {
                match self {
                    $name::Known(s) => s.name(),
                    $name::Other(n) => n,
                }
            }

            /// The known one, when the name is one of them.
            pub fn known(&self) -> Option<$known> {
                match self {
                    $name::Known(s) => Some(*s),
                    $name::Other(_) => None,
                }
            }
        }

        impl From<&str> for $name {
            fn from(name: &str) -> Self {
                match $known::from_name(name) {
                    Some(s) => $name::Known(s),
                    None => $name::Other(name.to_string()),
                }
            }
        }

        impl From<String> for $name {
            fn from(name: String) -> Self {
                match $known::from_name(&name) {
                    Some(s) => $name::Known(s),
                    None => $name::Other(name),
                }
            }
        }

        impl From<$known> for $name {
            fn from(s: $known) -> Self {
                $name::Known(s)
            }
        }

        impl PartialEq for $name {
            fn eq(&self, other: &Self) -> bool {
                self.as_str() == other.as_str()
            }
        }

        impl Eq for $name {}

        impl PartialOrd for $name {
            fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
                Some(self.cmp(other))
            }
        }

        impl Ord for $name {
            fn cmp(&self, other: &Self) -> std::cmp::Ordering {
                self.as_str().cmp(other.as_str())
            }
        }

        impl std::hash::Hash for $name {
            fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
                self.as_str().hash(h)
            }
        }

        impl std::borrow::Borrow<str> for $name {
            fn borrow(&self) -> &str {
                self.as_str()
            }
        }

        impl PartialEq<$known> for $name {
            fn eq(&self, other: &$known) -> bool {
                self.known() == Some(*other)
            }
        }

        impl PartialEq<String> for $name {
            fn eq(&self, other: &String) -> bool {
                self.as_str() == other
            }
        }

        impl PartialEq<$name> for String {
            fn eq(&self, other: &$name) -> bool {
                self == other.as_str()
            }
        }

        impl PartialEq<$name> for &str {
            fn eq(&self, other: &$name) -> bool {
                *self == other.as_str()
            }
        }

        text_impls!($name);
    };
}

open_name! {
    /// The name of a segmented structure: one of the five the model understands, or a name
    /// the user gave an extra structure (carried through segmentation, not used by the model).
    /// It is written as its text, so a spec, `contours.json` and the API keep their spelling.
    StructureName of Structure
}

open_name! {
    /// The name of a model tissue: one of the seven, or another name a model.json carries
    /// (kept, as the mesher keeps it). Written as its text, so model.json keeps its spelling.
    TissueName of Tissue
}

/// What lies on one side of a boundary of the model's meridional section or of a mesh: a
/// tissue, the outside of the eye, the symmetry axis (`r = 0`), or (for a 3D sector mesh's
/// boundaries only) the sector's cut planes. Written as its text: a tissue's name,
/// `outside`, `axis` or `cut`, as model.json and the meshes' set names have it.
#[derive(Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    /// A tissue.
    Tissue(TissueName),
    /// Outside the eye.
    Outside,
    /// The symmetry axis.
    Axis,
    /// The cut planes of a sector mesh.
    Cut,
}

impl Side {
    /// The side as written.
    pub fn as_str(&self) -> &str {
        match self {
            Side::Tissue(t) => t.as_str(),
            Side::Outside => "outside",
            Side::Axis => "axis",
            Side::Cut => "cut",
        }
    }

    /// The tissue on this side, if it is one.
    pub fn tissue(&self) -> Option<&TissueName> {
        match self {
            Side::Tissue(t) => Some(t),
            _ => None,
        }
    }
}

impl From<&str> for Side {
    fn from(s: &str) -> Self {
        match s {
            "outside" => Side::Outside,
            "axis" => Side::Axis,
            "cut" => Side::Cut,
            t => Side::Tissue(TissueName::from(t)),
        }
    }
}

impl From<TissueName> for Side {
    fn from(t: TissueName) -> Self {
        Side::Tissue(t)
    }
}

impl From<Tissue> for Side {
    fn from(t: Tissue) -> Self {
        Side::Tissue(t.into())
    }
}

text_impls!(Side);

impl PartialEq<Tissue> for Side {
    fn eq(&self, other: &Tissue) -> bool {
        self.tissue().is_some_and(|t| t == other)
    }
}

impl PartialEq<TissueName> for Side {
    fn eq(&self, other: &TissueName) -> bool {
        self.tissue() == Some(other)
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
        let t: TissueName = serde_json::from_str("\"vitreous\"").unwrap();
        assert_eq!(t, Tissue::Vitreous);
        assert_eq!(TissueName::from("gel").known(), None);
        assert_eq!(back.known(), Some(Structure::CiliaryBody));
        // Ordered by text, as string keys were: "ciliary_body" < "cornea" < "gel" < "lens".
        let mut names: Vec<TissueName> = ["lens", "gel", "cornea", "ciliary_body"]
            .map(TissueName::from)
            .to_vec();
        names.sort();
        let sorted: Vec<&str> = names.iter().map(|n| n.as_str()).collect();
        assert_eq!(sorted, ["ciliary_body", "cornea", "gel", "lens"]);
        assert_eq!(TissueName::Other("lens".into()), TissueName::from("lens"));
        let map: std::collections::BTreeMap<TissueName, u8> =
            [(TissueName::from("iris"), 1)].into();
        assert_eq!(map.get("iris"), Some(&1));
        for text in ["outside", "axis", "cut", "lens", "gel"] {
            let side = Side::from(text);
            assert_eq!(side, text);
            assert_eq!(serde_json::to_string(&side).unwrap(), format!("\"{text}\""));
        }
        assert_eq!(Side::from("lens"), Tissue::Lens);
        assert_eq!(format!("{:?} {:?}", lens, Side::Axis), "\"lens\" \"axis\"");
        assert_eq!(Side::from("outside").tissue(), None);
        let e = "retina".parse::<Structure>().unwrap_err();
        assert!(
            e.contains("unknown structure \"retina\"") && e.contains("globe_outer"),
            "{e}"
        );
    }
}
