//! # pkcal-firmware
//!
//! Interoperation with the firmwares that drive linear delta printers, as pure functions
//! on text: read a Klipper `printer.cfg` (geometry, step distances and the SAVE_CONFIG
//! calibration records), write a nominal geometry as Klipper, Marlin or RepRapFirmware
//! settings, and pre-compensate G-code for a machine whose firmware model is not the real
//! machine. No I/O.
//!
//! ```
//! let cfg = "[printer]\nkinematics: delta\ndelta_radius: 134.4\n\
//!            [stepper_a]\narm_length: 269\nposition_endstop: 295.6\nstep_distance: 0.0125\n\
//!            [stepper_b]\nstep_distance: 0.0125\n[stepper_c]\nstep_distance: 0.0125\n";
//! let printer = pkcal_firmware::parse_klipper_delta(cfg)?;
//! assert_eq!(printer.geometry.arm_length, [269.0; 3]);
//! # Ok::<(), pkcal_firmware::ConfigError>(())
//! ```
#![deny(missing_docs)]

pub mod bed_mesh;
pub mod config;
mod error;
pub mod export;
pub mod fit;
pub mod klipper;
pub mod mesh_eval;
pub mod mesh_extend;
pub mod mesh_smooth;
pub mod parity;
pub mod precompensate;

pub use bed_mesh::{BedMesh, MeshError, MeshProbe, grid_mesh, klipper_profile};
pub use error::{ConfigError, ExportError, GcodeError, GcodeErrorKind};
pub use export::{Firmware, export_machine};
pub use fit::{FirmwareFit, FitOptions, fit_firmware};
pub use klipper::{DistanceRecord, KlipperDelta, ProbeRecord, parse_klipper_delta};
pub use mesh_eval::ZMesh;
pub use mesh_extend::{Continuation, Cover, ExtendedMesh, extend_mesh};
pub use mesh_smooth::{SmoothMesh, smooth_mesh};
pub use parity::{KlipperWeights, klipper_fit_options, klipper_geometry, klipper_observations};
pub use precompensate::{Counts, Home, Options, Rewrite, Rewriter, precompensate};
