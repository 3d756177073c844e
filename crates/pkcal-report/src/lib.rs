//! # pkcal-report
//!
//! What pkcal shows a person: figures as data ([`figure::Figure`]: series, axes, heat maps,
//! vectors), rendered to SVG or PNG with plotters ([`render`]), and the self-contained
//! HTML report ([`html`]): inline SVG and CSS, nothing fetched, printable.
#![deny(missing_docs)]

pub mod build;
pub mod figure;
pub mod html;
pub mod render;

pub use figure::{Figure, Heat, Series, SeriesStyle};
