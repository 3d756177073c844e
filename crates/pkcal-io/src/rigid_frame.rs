//! The instrument frame file of the 3-D kinds (TOML), as `pkcal identify --frame` writes it:
//!
//! ```toml
//! kind = "linear-delta"   # the kind whose measurements it transforms
//! [frame]                 # p_instrument = R·p_machine + t, R = Rz(rz)·Ry(ry)·Rx(rx)
//! tx = 3.2                # mm
//! ty = -1.7               # mm
//! tz = 2.5                # mm
//! rx = 0.8                # deg, about the fixed x axis, applied first
//! ry = -0.6               # deg, about the fixed y axis
//! rz = 1.1                # deg, about the fixed z axis, applied last
//! ```
//!
//! The angles are LinuxCNC's roll-pitch-yaw order, in degrees as its pose angles are
//! (`pkcal_calib::ident::RigidFrame`). The scissor's planar frame (`[frame] tx, ty,
//! rotation`, [`crate::frame`]) is another format, refused here by name.

use pkcal_calib::ident::RigidFrame;
use pkcal_core::KindInfo;
use serde::Deserialize;
use toml::Spanned;

use crate::FormatError;
use crate::limits::FRAME_OFFSET_MM;
use crate::spans::{toml_error, value_error};

/// The largest frame angle accepted, degrees.
pub const FRAME_ANGLE_DEG: f64 = 180.0;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Table {
    tx: Option<Spanned<f64>>,
    ty: Option<Spanned<f64>>,
    tz: Option<Spanned<f64>>,
    rx: Option<Spanned<f64>>,
    ry: Option<Spanned<f64>>,
    rz: Option<Spanned<f64>>,
    /// The scissor's planar key, caught to be named.
    rotation: Option<Spanned<toml::Value>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    kind: Option<Spanned<String>>,
    frame: Spanned<Table>,
}

const KEYS: [&str; 6] = ["tx", "ty", "tz", "rx", "ry", "rz"];

/// Reads a frame file for measurements of kind `info`.
///
/// # Errors
/// [`FormatError`] naming the file, the line, the key and the value: a syntax error, a
/// missing or other `kind`, a planar (scissor) frame, a missing key, a value out of range.
pub fn parse_rigid_frame(file: &str, text: &str, info: &KindInfo) -> Result<RigidFrame, FormatError> {
    let raw: File = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
    let shape = format!(
        "a {} frame has `kind = \"{}\"` and `[frame]` tx, ty, tz (mm), rx, ry, rz (degrees)",
        info.name, info.name
    );
    check_kind(file, text, &raw, info, &shape)?;
    let table = raw.frame.get_ref();
    if let Some(r) = &table.rotation {
        return Err(value_error(
            file,
            text,
            r.span(),
            "frame.rotation",
            r.get_ref(),
            format!("a planar scissor-2015 frame (tx, ty, rotation); {shape}"),
        ));
    }
    let values = [&table.tx, &table.ty, &table.tz, &table.rx, &table.ry, &table.rz];
    let mut out = [0.0; 6];
    for (k, v) in values.into_iter().enumerate() {
        let Some(v) = v else {
            let at = raw.frame.span();
            return Err(value_error(
                file,
                text,
                at,
                format!("frame.{}", KEYS[k]),
                "(missing)",
                shape,
            ));
        };
        let (limit, unit) = if k < 3 {
            (FRAME_OFFSET_MM, "mm")
        } else {
            (FRAME_ANGLE_DEG, "degrees")
        };
        if !(v.get_ref().abs() <= limit) {
            return Err(value_error(
                file,
                text,
                v.span(),
                format!("frame.{}", KEYS[k]),
                format!("{:?}", v.get_ref()),
                format!("must be a finite number within ±{limit} {unit}"),
            ));
        }
        out[k] = *v.get_ref();
    }
    Ok(RigidFrame::from_params(&out))
}

fn check_kind(file: &str, text: &str, raw: &File, info: &KindInfo, shape: &str) -> Result<(), FormatError> {
    match &raw.kind {
        None => Err(FormatError::Syntax {
            file: file.to_owned(),
            line: 1,
            column: 1,
            message: format!("`kind`: missing; {shape} (a file without `kind` is a scissor-2015 frame)"),
        }),
        Some(k) if !info.is_named(k.get_ref()) => Err(value_error(
            file,
            text,
            k.span(),
            "kind",
            crate::escape_controls(k.get_ref()),
            format!("a frame of another kind: the machine is {}", info.name),
        )),
        Some(_) => Ok(()),
    }
}

/// Writes a frame file that [`parse_rigid_frame`] reads back exactly.
#[must_use]
pub fn rigid_frame_to_toml(info: &KindInfo, frame: &RigidFrame) -> String {
    let [tx, ty, tz, rx, ry, rz] = frame.params();
    format!(
        "kind = \"{}\"   # the kind whose measurements it transforms\n\
         [frame]   # the instrument's frame: p_instrument = R·p_machine + t, R = Rz(rz)·Ry(ry)·Rx(rx)\n\
         tx = {tx:?}   # mm\nty = {ty:?}   # mm\ntz = {tz:?}   # mm\n\
         rx = {rx:?}   # deg, about the fixed x axis, applied first\n\
         ry = {ry:?}   # deg, about the fixed y axis\n\
         rz = {rz:?}   # deg, about the fixed z axis, applied last\n",
        info.name
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::{Kind, LinearDelta, Stewart};

    fn delta() -> &'static KindInfo {
        <LinearDelta as Kind<3, 3>>::INFO
    }

    #[test]
    fn frames_round_trip_bit_for_bit() {
        let f = RigidFrame {
            translation_mm: [3.2, -0.1 - 0.2, 1e-17],
            rotation_deg: [0.8, -179.999, 1.0 / 3.0],
        };
        assert_eq!(
            parse_rigid_frame("f.toml", &rigid_frame_to_toml(delta(), &f), delta()).expect("reads"),
            f
        );
    }

    #[test]
    fn a_frame_of_the_wrong_kind_or_shape_is_refused_with_file_line_and_key() {
        let good = rigid_frame_to_toml(delta(), &RigidFrame::default());
        let stewart = <Stewart as Kind<6, 6>>::INFO;
        let e = parse_rigid_frame("f.toml", &good, stewart).expect_err("a delta's frame");
        assert!(
            matches!(&e, FormatError::Value { key, line: 1, .. } if key == "kind"),
            "{e}"
        );
        assert!(
            e.to_string().contains("stewart") && e.to_string().contains("f.toml"),
            "{e}"
        );
        let planar = "kind = \"linear-delta\"\n[frame]\ntx = 1.0\nty = 2.0\nrotation = 0.3\n";
        let e = parse_rigid_frame("f.toml", planar, delta()).expect_err("planar");
        assert!(
            matches!(&e, FormatError::Value { key, line: 5, .. } if key == "frame.rotation"),
            "{e}"
        );
        assert!(e.to_string().contains("tz"), "{e}");
        let e = parse_rigid_frame("f.toml", "[frame]\ntx = 1.0\nty = 2.0\nrotation = 0.3\n", delta())
            .expect_err("no kind");
        assert!(e.to_string().contains("`kind`: missing"), "{e}");
        let missing = good.replace("tz = 0.0", "");
        let e = parse_rigid_frame("f.toml", &missing, delta()).expect_err("no tz");
        assert!(
            matches!(&e, FormatError::Value { key, .. } if key == "frame.tz"),
            "{e}"
        );
        let e =
            parse_rigid_frame("f.toml", &good.replace("ry = 0.0", "ry = 270.0"), delta()).expect_err("270°");
        assert!(
            matches!(&e, FormatError::Value { key, line: 7, .. } if key == "frame.ry"),
            "{e}"
        );
        assert!(e.to_string().contains("180"), "{e}");
        let e = parse_rigid_frame("f.toml", &good.replace("tx = 0.0", "tx = nan"), delta()).expect_err("nan");
        assert!(
            matches!(&e, FormatError::Value { key, line: 3, .. } if key == "frame.tx"),
            "{e}"
        );
        let e = parse_rigid_frame("f.toml", &format!("{good}tw = 1.0\n"), delta()).expect_err("unknown");
        assert!(matches!(&e, FormatError::Syntax { line: 9, .. }), "{e}");
    }
}
