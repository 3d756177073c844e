//! The registry of mechanism kinds: one line per kind, at the bottom of this file.
//!
//! [`AnyMachine`] holds a machine of any registered kind; [`with_machine!`](crate::with_machine)
//! runs generic code on it (const generics rule out trait objects, so dispatch is a `match`
//! over the kinds, written once by the [`registry!`] macro). Files, reports and the CLI go
//! through here and name no mechanism.

use crate::kind::{GeometryValues, Kind, KindInfo};
#[cfg(not(feature = "std"))]
use crate::prelude::*;
use crate::{InvalidModel, Mechanism};

/// A name that is not a registered kind.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown mechanism kind \"{name}\"; the known kinds are {known}")]
pub struct UnknownKind {
    /// The name given.
    pub name: String,
    /// The registered kinds, comma-separated.
    pub known: String,
}

/// The description of the kind called `name` (its name or an alias).
///
/// # Errors
/// [`UnknownKind`] listing the registered kinds.
pub fn find_kind(name: &str) -> Result<&'static KindInfo, UnknownKind> {
    KINDS
        .iter()
        .copied()
        .find(|k| k.is_named(name))
        .ok_or_else(|| UnknownKind {
            name: name.to_owned(),
            known: KINDS.iter().map(|k| k.name).collect::<Vec<_>>().join(", "),
        })
}

macro_rules! registry {
    ($d:tt; $($variant:ident => $ty:ty),+ $(,)?) => {
        /// A machine of any registered kind.
        ///
        /// Exhaustive on purpose: [`with_machine!`](crate::with_machine) is a `match` with
        /// one arm per kind, which other crates could not expand if the enum were
        /// `#[non_exhaustive]`.
        #[derive(Debug, Clone, PartialEq)]
        // A machine is built once and borrowed by every computation; boxing the large kinds
        // would hide the concrete type from the generic code that `with_machine!` calls.
        #[allow(clippy::large_enum_variant)]
        pub enum AnyMachine {
            $(
                #[doc = concat!("A [`", stringify!($ty), "`].")]
                $variant($ty),
            )+
        }

        /// The descriptions of the registered kinds, in registry order.
        pub const KINDS: &[&KindInfo] = &[$(<$ty as Kind<_, _>>::INFO),+];

        impl AnyMachine {
            /// The default machine of a kind (nominal).
            #[must_use]
            pub fn default_of(info: &KindInfo) -> Option<Self> {
                $(
                    if info.name == <$ty as Kind<_, _>>::INFO.name {
                        return Some(Self::$variant(<$ty as Kind<_, _>>::default_machine()));
                    }
                )+
                None
            }

            /// A machine of kind `info` from geometry values and error parameters.
            ///
            /// # Errors
            /// [`InvalidModel`] naming the key and value at fault.
            pub fn from_values(
                info: &KindInfo,
                geometry: &[Vec<f64>],
                params: &[f64],
            ) -> Result<Self, InvalidModel> {
                $(
                    if info.name == <$ty as Kind<_, _>>::INFO.name {
                        return Ok(Self::$variant(<$ty as Kind<_, _>>::from_values(geometry, params)?));
                    }
                )+
                Err(InvalidModel { key: "kind", value: f64::NAN, reason: format!("{} is not registered", info.name) })
            }
        }

        /// Runs `$body` with `$m` bound to the concrete machine inside an
        /// [`AnyMachine`](crate::registry::AnyMachine) (by value, reference or mutable
        /// reference, as the expression is).
        ///
        /// ```
        /// use pkcal_core::{with_machine, Mechanism, registry::AnyMachine, kind::Kind};
        /// let machine = AnyMachine::Scissor(pkcal_core::Scissor::paper_2015());
        /// let count = with_machine!(&machine, m => m.params().len());
        /// assert_eq!(count, 13);
        /// ```
        #[macro_export]
        macro_rules! with_machine {
            ($d machine:expr, $d m:ident => $d body:expr) => {
                match $d machine {
                    $($crate::registry::AnyMachine::$variant($d m) => $d body,)+
                }
            };
        }
    };
}

// The registered kinds: one line each.
registry! { $;
    Scissor => crate::scissor::Scissor,
    LinearDelta => crate::delta::LinearDelta,
    Stewart => crate::stewart::Stewart,
}

impl AnyMachine {
    /// The kind's description.
    #[must_use]
    pub fn info(&self) -> &'static KindInfo {
        with_machine!(self, m => kind_info_of(m))
    }

    /// The nominal geometry as schema values.
    #[must_use]
    pub fn geometry_values(&self) -> GeometryValues {
        with_machine!(self, m => Kind::geometry_values(m))
    }

    /// The error parameters, in the kind's order.
    #[must_use]
    pub fn params(&self) -> Vec<f64> {
        with_machine!(self, m => Mechanism::params(m))
    }

    /// The same machine with other error parameters, checked.
    ///
    /// # Errors
    /// [`InvalidModel`] for a wrong count or a non-physical value.
    pub fn try_with_params(&self, params: &[f64]) -> Result<Self, InvalidModel> {
        Self::from_values(self.info(), &self.geometry_values(), params)
    }
}

fn kind_info_of<K: Kind<N, M>, const N: usize, const M: usize>(_: &K) -> &'static KindInfo {
    K::INFO
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scissor_conforms() {
        crate::testing::conformance::<crate::Scissor, 2, 2>(7);
    }

    #[test]
    fn kinds_are_found_by_name_and_alias() {
        assert_eq!(find_kind("scissor").expect("alias").name, "scissor-2015");
        let e = find_kind("octopod").expect_err("unknown");
        assert!(e.to_string().contains("scissor-2015"), "{e}");
    }

    #[test]
    fn every_kind_round_trips_its_default_through_values() {
        for info in KINDS {
            let m = AnyMachine::default_of(info).expect("registered");
            assert_eq!(m.info().name, info.name);
            let back = AnyMachine::from_values(info, &m.geometry_values(), &m.params()).expect("valid");
            assert_eq!(back, m);
            assert_eq!(info.params.len(), m.params().len());
        }
    }
}
