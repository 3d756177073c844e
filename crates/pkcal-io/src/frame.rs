//! The instrument frame file (TOML):
//!
//! ```toml
//! [frame]
//! tx = 1200.0        # mm
//! ty = -300.0        # mm
//! rotation = 0.3     # rad, counter-clockwise, machine → instrument
//! ```

use pkcal_calib::identify::Frame;
use serde::Deserialize;
use toml::Spanned;

use crate::FormatError;
use crate::spans::{toml_error, value_error};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameTable {
    tx: Spanned<f64>,
    ty: Spanned<f64>,
    rotation: Spanned<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FrameFile {
    frame: FrameTable,
}

/// Reads a frame file.
///
/// # Errors
/// [`FormatError`] naming the line, key and value.
pub fn parse_frame(file: &str, text: &str) -> Result<Frame, FormatError> {
    let raw: FrameFile = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
    for (key, v) in [
        ("frame.tx", &raw.frame.tx),
        ("frame.ty", &raw.frame.ty),
        ("frame.rotation", &raw.frame.rotation),
    ] {
        if !v.get_ref().is_finite() {
            return Err(value_error(
                file,
                text,
                v.span(),
                key,
                v.get_ref(),
                "must be a finite number",
            ));
        }
    }
    Ok(Frame {
        tx: *raw.frame.tx.get_ref(),
        ty: *raw.frame.ty.get_ref(),
        rotation: *raw.frame.rotation.get_ref(),
    })
}

/// Writes a frame file that [`parse_frame`] reads back exactly.
#[must_use]
pub fn frame_to_toml(frame: &Frame) -> String {
    format!(
        "[frame]            # the instrument's frame: p_instrument = R(rotation) p_machine + (tx, ty)\ntx = {:?}        # mm\nty = {:?}        # mm\nrotation = {:?}  # rad\n",
        frame.tx, frame.ty, frame.rotation
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_round_trip_and_bad_values_are_named() {
        let f = Frame {
            tx: 1200.5,
            ty: -0.1 - 0.2,
            rotation: 0.3,
        };
        assert_eq!(parse_frame("f.toml", &frame_to_toml(&f)).expect("reads"), f);
        let e = parse_frame("f.toml", "[frame]\ntx = 1.0\nty = nan\nrotation = 0.0\n").expect_err("bad");
        assert!(
            matches!(&e, FormatError::Value { key, line: 3, .. } if key == "frame.ty"),
            "{e}"
        );
        assert!(parse_frame("f.toml", "[frame]\ntx = 1.0\nty = 2.0\n").is_err());
    }
}
