//! The scenario's `[bed]` table (a linear delta's warped bed, issue 13):
//!
//! ```toml
//! [bed]
//! warp_rms_um = 25.0   # the bed's rms height, µm (six plane waves of 120–400 mm)
//! seed = 7             # seed of the waves
//! ```

use pkcal_core::KindInfo;
use pkcal_sim::generic::BedWarp;
use serde::Deserialize;
use toml::Spanned;

use super::Src;
use crate::FormatError;

/// The largest bed warp, µm: a bed off by millimetres is not probed but shimmed.
pub const MAX_WARP_RMS_UM: f64 = 1000.0;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BedToml {
    warp_rms_um: Spanned<f64>,
    seed: Option<Spanned<i64>>,
}

/// The `[bed]` table, checked: for a linear delta only, 0 ≤ `warp_rms_um` ≤ 1000.
pub(super) fn bed_of(
    src: &Src<'_>,
    span: core::ops::Range<usize>,
    b: &BedToml,
    info: &KindInfo,
) -> Result<BedWarp, FormatError> {
    if info.name != "linear-delta" {
        return src.bad(
            span,
            "bed",
            "[bed]",
            format!(
                "a warped bed is probed by a linear delta; this scenario's kind is {}",
                info.name
            ),
        );
    }
    let rms = *b.warp_rms_um.get_ref();
    if !(rms.is_finite() && (0.0..=MAX_WARP_RMS_UM).contains(&rms)) {
        return src.bad(
            b.warp_rms_um.span(),
            "bed.warp_rms_um",
            rms,
            format!("must be a finite rms from 0 to {MAX_WARP_RMS_UM} µm"),
        );
    }
    Ok(BedWarp {
        warp_rms_um: rms,
        seed: src.seed(&b.seed, "bed.seed", 7)?,
    })
}
