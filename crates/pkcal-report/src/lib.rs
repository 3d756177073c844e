//! # pkcal-report
//!
//! What pkcal shows a person: figures as data ([`figure::Figure`]: series, axes, heat maps,
//! vectors), rendered to SVG or PNG with plotters ([`render`]), and the self-contained
//! HTML report ([`html`]): inline SVG and CSS, nothing fetched, printable. Kinds with a
//! z axis get slice figures ([`slices`], filled from a machine by [`sampling`]): a bed
//! error heat map, XY error vectors, orientation error.
#![deny(missing_docs)]

pub mod build;
pub mod figure;
pub mod html;
pub mod render;
pub mod sampling;
pub mod slices;

pub use figure::{Figure, Heat, Series, SeriesStyle};
pub use slices::{Layout, Slice};
