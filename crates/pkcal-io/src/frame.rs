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
use crate::limits::{FRAME_OFFSET_MM, FRAME_ROTATION_RAD};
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
    let offset = format!("must be a finite number within ±{FRAME_OFFSET_MM} mm");
    let rotation =
        format!("must be a finite angle within ±π = ±{FRAME_ROTATION_RAD} rad (radians, not degrees)");
    for (key, v, limit, reason) in [
        ("frame.tx", &raw.frame.tx, FRAME_OFFSET_MM, &offset),
        ("frame.ty", &raw.frame.ty, FRAME_OFFSET_MM, &offset),
        (
            "frame.rotation",
            &raw.frame.rotation,
            FRAME_ROTATION_RAD,
            &rotation,
        ),
    ] {
        if !(v.get_ref().abs() <= limit) {
            return Err(value_error(
                file,
                text,
                v.span(),
                key,
                format!("{:?}", v.get_ref()),
                reason.as_str(),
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

    #[test]
    fn absurd_frames_are_refused_with_their_limit() {
        let e =
            parse_frame("f.toml", "[frame]\ntx = 1.0\nty = 2.0\nrotation = 1e308\n").expect_err("1e308 rad");
        assert!(
            matches!(&e, FormatError::Value { key, line: 4, .. } if key == "frame.rotation"),
            "{e}"
        );
        let text = e.to_string();
        assert!(
            text.contains("f.toml") && text.contains("1e308") && text.contains("3.14159"),
            "{text}"
        );
        // 28° written as degrees: refused, not read as 28 rad.
        assert!(parse_frame("f.toml", "[frame]\ntx = 0.0\nty = 0.0\nrotation = 28.0\n").is_err());
        let e = parse_frame("f.toml", "[frame]\ntx = 1e7\nty = 0.0\nrotation = 0.5\n").expect_err("10 km");
        assert!(
            matches!(&e, FormatError::Value { key, line: 2, .. } if key == "frame.tx"),
            "{e}"
        );
        // The limits themselves are frames.
        let f = Frame {
            tx: -FRAME_OFFSET_MM,
            ty: FRAME_OFFSET_MM,
            rotation: -FRAME_ROTATION_RAD,
        };
        assert_eq!(
            parse_frame("f.toml", &frame_to_toml(&f)).expect("at the limits"),
            f
        );
    }
}
