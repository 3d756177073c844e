//! What std's prelude gives and `core`'s does not, for a build without `std`: the `alloc`
//! types and macros, and the float methods of [`crate::math`]. A module that needs them
//! says `#[cfg(not(feature = "std"))] use crate::prelude::*;` (with `std` the std prelude
//! provides the same names, so the std build is unchanged).

pub(crate) use crate::math::Float;
pub(crate) use alloc::borrow::ToOwned;
pub(crate) use alloc::format;
pub(crate) use alloc::string::{String, ToString};
pub(crate) use alloc::vec;
pub(crate) use alloc::vec::Vec;
