"""Kinematic calibration of parallel mechanisms (pkcal), from Python with NumPy arrays.

Units: mm and radians (degrees where a key ends in `_deg`); errors in µm where a name ends
in `_um`. Arrays are float64 of shape (n, N) for commands and (n, M) for poses (any
strides); a 1-D array is one row.
"""

import os
from typing import Any, Literal, Mapping, Sequence, final, overload

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "PkcalError",
    "FormatError",
    "MapFileError",
    "InvalidModelError",
    "KinematicsError",
    "CompensationError",
    "CalibrationError",
    "SimulationError",
    "kinds",
    "Machine",
    "Map",
    "fit_map",
    "Analysis",
    "analyze",
    "Identification",
    "identify",
    "simulate",
    "builtin_scenario",
    "plan",
    "measure",
]

__version__: str

_Array = npt.NDArray[np.float64]
_Mask = npt.NDArray[np.bool_]
_ArrayLike = npt.NDArray[np.float64] | Sequence[float] | Sequence[Sequence[float]]
_Source = str | os.PathLike[str]

class PkcalError(Exception):
    """Base class of every error pkcal raises (besides ValueError/TypeError for bad
    arguments and OSError for unreadable files)."""

class FormatError(PkcalError):
    """A machine, scenario or map text that cannot be parsed: file, line, column, key, value."""

class MapFileError(FormatError):
    """A map file that cannot be used: another version, edited or damaged, another machine."""

class InvalidModelError(PkcalError):
    """Geometry or error parameters that do not describe a physical machine."""

class KinematicsError(PkcalError):
    """A row that fails (outside the workspace, cannot assemble, singular)."""

    row: int | None
    """The first failing row, 0-based (None for a computation without rows)."""

class CompensationError(KinematicsError):
    """A target a map cannot compensate (outside its region under outside="refuse")."""

class CalibrationError(PkcalError):
    """A fit or identification that fails or is refused."""

class SimulationError(PkcalError):
    """A simulation that cannot run; names the path and the point."""

def kinds() -> list[str]:
    """The mechanism kinds this build knows (canonical names)."""

@final
class Machine:
    """A mechanism of a registered kind: its nominal geometry and its error parameters.

    Machine(kind, *, errors=None, **geometry). Kind "scissor-2015" (alias "scissor"):
    geometry keys link_length (mm), stroke ([min, max], mm), min_gap (mm),
    min_link_angle_deg (degrees), missing ones from the built-in paper-2015 geometry;
    errors maps parameter names to values (mm, rad or dimensionless), missing ones 0.
    """

    def __new__(cls, kind: str, *, errors: Mapping[str, float] | None = None, **geometry: float | Sequence[float]) -> Machine: ...
    @staticmethod
    def from_toml(path_or_text: _Source) -> Machine:
        """A machine from a machine file's path or its TOML text. Raises FormatError, OSError."""
    def to_toml(self) -> str:
        """The machine file (TOML); from_toml reads it back."""
    @property
    def kind(self) -> str:
        """The canonical kind name."""
    @property
    def command_axes(self) -> list[str]:
        """Names of the actuator inputs (columns of a command array), mm."""
    @property
    def pose_axes(self) -> list[str]:
        """Names of the pose coordinates (columns of a pose array), mm."""
    @property
    def param_names(self) -> list[str]:
        """Names of the error parameters, in order."""
    @property
    def params(self) -> dict[str, float]:
        """Error parameters, name → value (mm, rad or dimensionless)."""
    @property
    def geometry(self) -> dict[str, float | list[float]]:
        """The nominal geometry by machine-file key (mm; degrees for *_deg)."""
    def with_params(self, params: Mapping[str, float] | Sequence[float] | None = None, **kwargs: float) -> Machine:
        """The same nominal machine with other error parameters. Raises InvalidModelError."""
    def nominal(self) -> Machine:
        """The same machine without errors (the controller's model)."""
    @overload
    def ideal_inverse(self, poses: _ArrayLike, *, check: bool = True, errors: Literal["raise"] = "raise", out: _Array | None = None) -> _Array:
        """Nominal inverse kinematics: poses (n, M) mm → commands (n, N) mm.

        out: a float64, C-contiguous array of the result's shape ((n, N), or (N,) for one
        pose) to write into and return instead of a new array (reuse it between calls to
        save the allocation and its page faults); refused with TypeError/ValueError for
        another dtype, shape or layout, or one sharing memory with the input. On an error
        its contents are unspecified. The same `out` for every method of Machine."""
    @overload
    def ideal_inverse(self, poses: _ArrayLike, *, check: bool = True, errors: Literal["nan"], out: _Array | None = None) -> tuple[_Array, _Mask]: ...
    @overload
    def inverse(self, poses: _ArrayLike, *, check: bool = True, errors: Literal["raise"] = "raise", out: _Array | None = None) -> _Array:
        """Real inverse kinematics (Newton): poses (n, M) mm → commands (n, N) mm."""
    @overload
    def inverse(self, poses: _ArrayLike, *, check: bool = True, errors: Literal["nan"], out: _Array | None = None) -> tuple[_Array, _Mask]: ...
    @overload
    def ideal_forward(self, commands: _ArrayLike, *, check: bool = True, errors: Literal["raise"] = "raise", out: _Array | None = None) -> _Array:
        """Nominal forward kinematics: commands (n, N) mm → poses (n, M) mm."""
    @overload
    def ideal_forward(self, commands: _ArrayLike, *, check: bool = True, errors: Literal["nan"], out: _Array | None = None) -> tuple[_Array, _Mask]: ...
    @overload
    def forward(self, commands: _ArrayLike, *, check: bool = True, errors: Literal["raise"] = "raise", out: _Array | None = None) -> _Array:
        """Real forward kinematics: commands (n, N) mm → poses (n, M) mm."""
    @overload
    def forward(self, commands: _ArrayLike, *, check: bool = True, errors: Literal["nan"], out: _Array | None = None) -> tuple[_Array, _Mask]: ...
    def ideal_jacobian(self, commands: _ArrayLike, *, check: bool = True, errors: str = "raise", out: _Array | None = None) -> Any:
        """∂pose/∂command of the nominal model: (n, M, N), mm/mm."""
    def jacobian(self, commands: _ArrayLike, *, check: bool = True, errors: str = "raise", out: _Array | None = None) -> Any:
        """∂pose/∂command of the real machine: (n, M, N), mm/mm."""
    def param_jacobian(self, commands: _ArrayLike, *, check: bool = True, errors: str = "raise", out: _Array | None = None) -> Any:
        """∂pose/∂params of the real machine: (n, M, P), columns in param_names order."""
    def __eq__(self, other: object, /) -> bool: ...

@final
class Map:
    """A compensation map (forward error field over the workspace, mm) and its fit report.
    The scissor's file is the CLI's (version 1); the linear delta's is the map format
    version 2 (JSON: fitted coefficients, machine file, measurements)."""

    @staticmethod
    def load(path: _Source, machine: Machine | None = None) -> Map:
        """Reads a map file (version 1 or 2) as `pkcal compensate`. Raises MapFileError, OSError."""
    def save(self, path: _Source, *, overwrite: bool = False) -> None:
        """Writes the map file (JSON) atomically. Raises OSError if it exists (unless overwrite)."""
    def to_json(self) -> str:
        """The map file's text."""
    @property
    def version(self) -> int:
        """The map file's format version: 1 (the scissor's) or 2."""
    @overload
    def compensate(self, machine: Machine, targets: _ArrayLike, outside: Literal["refuse", "clamp", "extrapolate"] = "refuse", *, errors: Literal["raise"] = "raise") -> _Array:
        """Commands (n, N) mm that reach targets (n, M) mm. Raises CompensationError, KinematicsError, MapFileError."""
    @overload
    def compensate(self, machine: Machine, targets: _ArrayLike, outside: Literal["refuse", "clamp", "extrapolate"] = "refuse", *, errors: Literal["nan"]) -> tuple[_Array, _Mask]: ...
    @property
    def machine(self) -> Machine: ...
    @property
    def method(self) -> str:
        """Scissor: "bicubic" or "scattered" (method="rbf"); version 2: "bicubic" or "rbf"."""
    @property
    def lambda_(self) -> tuple[float, ...]:
        """Smoothing λ (dimensionless): along x and y (scissor); per axis or error component (version 2)."""
    @property
    def smoothing(self) -> str: ...
    @property
    def samples(self) -> int: ...
    @property
    def residual_rms_um(self) -> float:
        """Map vs measurements, µm rms."""
    @property
    def leave_out_rms_um(self) -> float | None:
        """Error at poses left out of a refit, µm rms (None for a version-2 map)."""
    @property
    def leave_out(self) -> str: ...
    @property
    def noise_um(self) -> float | None:
        """Noise estimated from the residuals, µm per axis (None for a loaded map)."""
    @property
    def expected_accuracy_um(self) -> float | None:
        """Expected error between measured poses, µm rms (None for a loaded map)."""
    @property
    def gaps(self) -> list[dict[str, float]]:
        """Uncovered places: x, y, radius_mm, typical_mm."""
    @property
    def region(self) -> dict[str, Any]:
        """Scissor: {"kind": "rectangle", "x", "y"} or {"kind": "hull", "vertices"}; version 2:
        {"shape": "box", "lower", "upper"} or {"shape": "hull", "vertices"}; mm."""
    @property
    def measurements(self) -> _Array:
        """(n, N + M): the command columns then the measured pose columns (mm); scissor: d1, d2, x, y."""
    @property
    def content_sha256(self) -> str: ...
    @property
    def warnings(self) -> list[str]: ...

def fit_map(
    machine: Machine,
    commands: _ArrayLike,
    measured: _ArrayLike,
    method: Literal["bicubic", "rbf", "scattered"] = "bicubic",
    smoothing: Literal["auto", "off"] | float | None = None,
    *,
    drop_outliers: bool = False,
) -> Map:
    """Fits a compensation map to commands (n, N) mm and measured poses (n, M) mm, as
    `pkcal calibrate`. Scissor: the CLI's map. Linear delta: a version-2 map of pkcal's
    N-D fields ("bicubic": a full x-y-z grid of nominal poses, ≥ 4 per axis; "rbf": any
    layout); every coordinate must be measured (no NaN). Stewart (x, y, z mm; a, b, c
    degrees): "rbf" only, a 6-D polyharmonic RBF; "bicubic" raises ValueError (a grid in
    6-D is out of reach). Raises KinematicsError, CalibrationError, ValueError."""

@final
class Analysis:
    """The identifiability of error parameters from a set of poses."""

    @property
    def names(self) -> list[str]: ...
    @property
    def singular_values(self) -> _Array: ...
    @property
    def condition_number(self) -> float: ...
    @property
    def rank(self) -> int: ...
    @property
    def unidentifiable(self) -> list[dict[str, float]]: ...
    @property
    def weakly_identifiable(self) -> list[dict[str, float]]: ...
    @property
    def base(self) -> list[str]: ...
    @property
    def advice(self) -> list[str]:
        """What to measure next (the other kinds than the scissor)."""
    @property
    def observability(self) -> dict[str, float]: ...
    def to_dict(self) -> dict[str, Any]:
        """The object `pkcal identify --analyze --json` prints."""

def analyze(
    machine: Machine,
    poses: _ArrayLike,
    params: Sequence[str] | None = None,
    *,
    fix: Sequence[str] | None = None,
    frame: bool = False,
    axes: Sequence[str] | None = None,
    sigma_um: float | None = None,
    sigma_urad: float | None = None,
) -> Analysis:
    """Identifiability of planned poses (n, M) mm (rad for angles), as `pkcal identify
    --analyze`. frame: the scissor's only. Other kinds: axes, the pose axes that will be
    measured (None: all; ["z"] for a delta's bed probe); sigma_um / sigma_urad: σ of a
    measured length (µm, default 10) / angle (µrad, default 10) coordinate."""

@final
class Identification:
    """The result of identify."""

    @property
    def machine(self) -> Machine: ...
    @property
    def names(self) -> list[str]: ...
    @property
    def values(self) -> dict[str, float]: ...
    @property
    def std_errors(self) -> dict[str, float | None]: ...
    @property
    def not_determined(self) -> list[dict[str, float]]: ...
    @property
    def correlation(self) -> _Array: ...
    @property
    def singular_values(self) -> _Array: ...
    @property
    def rank(self) -> int: ...
    @property
    def unidentifiable(self) -> list[dict[str, float]]: ...
    @property
    def analysis(self) -> Analysis: ...
    @property
    def analysis_at_start(self) -> Analysis: ...
    @property
    def not_identified(self) -> list[str]: ...
    @property
    def rms_before_um(self) -> float: ...
    @property
    def rms_after_um(self) -> float: ...
    @property
    def outlier_rows(self) -> list[int]: ...
    @property
    def evaluations(self) -> int: ...
    @property
    def frame(self) -> dict[str, float] | None:
        """The frame fitted with frame=True: scissor {tx, ty: mm, rotation: rad}; 3-D kinds
        {tx, ty, tz: mm, rx, ry, rz: degrees} (R = Rz·Ry·Rx); None without frame."""
    @property
    def frame_std_errors(self) -> dict[str, float | None] | None:
        """The frame's standard errors (units of `frame`; None where held or not determined)."""
    @property
    def gross_errors(self) -> list[dict[str, Any]]:
        """Other kinds: gross errors dropped (else down-weighted by Huber): {"row": 0-based,
        "residual": fit − measured per measured coordinate (mm, degrees), "statistic",
        "threshold" (robust σ)}. Empty for the scissor (see outlier_rows)."""
    @property
    def dropped_rows(self) -> list[int]:
        """Other kinds: rows (0-based) left out with drop_outliers=True."""
    @property
    def warnings(self) -> list[str]: ...
    @property
    def advice(self) -> list[str]:
        """What to measure next (the other kinds than the scissor)."""
    def to_dict(self) -> dict[str, Any]:
        """The object `pkcal identify --json` prints (outlier_rows for outlier_lines)."""

def identify(
    machine: Machine,
    commands: _ArrayLike,
    measured: _ArrayLike,
    params: Sequence[str] | None = None,
    loss: Literal["l2", "huber"] = "l2",
    *,
    fix: Sequence[str] | None = None,
    frame: bool = False,
    drop_outliers: bool = False,
    tie: Sequence[Sequence[str]] | None = None,
    bounds: dict[str, tuple[float, float]] | None = None,
    priors: dict[str, float] | None = None,
    sigma_um: float | None = None,
    sigma_urad: float | None = None,
) -> Identification:
    """Identifies error parameters from commands (n, N) mm and measured poses (n, M) mm
    (degrees for the Stewart's angles a, b, c), as `pkcal identify`, with the same results.
    Scissor: loss, frame ({tx, ty mm, rotation rad}), drop_outliers as the CLI. Other kinds
    (pkcal's generic engine, as `pkcal identify` runs it: the data's locks, gross errors
    refused unless drop_outliers=True leaves them out or loss="huber" down-weights them,
    both: left out, then the rest fitted under Huber's loss; the held-out check, standard
    errors scaled by the residuals' variance factor): NaN in `measured` marks a coordinate
    not measured (a delta's z probe: x, y NaN); frame=True fits the instrument's frame
    {tx, ty, tz mm; rx, ry, rz degrees} jointly (full poses; gross errors tested and
    treated as in the plain fit); tie: groups moving together; bounds: {name: (min, max)}; priors: {name: σ}
    (parameter units); sigma_um / sigma_urad: σ of a measured length (µm, default 10) /
    angle (µrad, default 10). Only the base set moves; the others are in not_identified
    with std_errors None (never 0). Raises CalibrationError (gross errors, naming the row,
    residual and threshold; a failed solve or check), ValueError (bad options)."""

def simulate(
    scenario: _Source | None = None,
    iterations: int = 1,
    noise_um: float | None = None,
    repeats: int | None = None,
    seed: int | None = None,
) -> dict[str, Any]:
    """A simulation, as `pkcal simulate --json`: the paper's (the built-in scenario, or a
    scissor scenario file; errors in µm) or, for a scenario with a `kind` (linear-delta,
    stewart, ...), the generic one: {"scenario", "kind", "method", "measured_poses",
    "readings", "calibration_failure", "sets"}, errors per pose axis in µm (degrees for
    angles) and of the position in µm. noise_um: µm per axis (on angles 1 µm counts as
    0.001°). A kind scenario takes iterations=1 only. Raises FormatError, ValueError,
    SimulationError."""

def builtin_scenario(kind: str | None = None) -> str:
    """A default scenario file (TOML), as `pkcal scenario [--kind KIND]`: the paper-2015
    scenario of the scissor, or the default scenario of `kind`. Raises ValueError."""

def plan(
    machine: Machine,
    *,
    grid: Sequence[int] | None = None,
    random: int | None = None,
    region: Sequence[float] | None = None,
    margin: float = 0.0,
    seed: int = 1,
) -> _Array:
    """Measurement poses (n, M) inside the workspace (pose axes' units: mm, degrees for
    angles), as `pkcal plan --grid | --random`. grid: (nx, ny) or, for 3-D kinds,
    (nx, ny, nz), x fastest; region: [min, max] of the leading pose axes, flat (the
    scissor: x0, x1, y0, y1 mm); margin: mm inside the workspace. Raises ValueError."""

def measure(
    machine: Machine,
    commands: _ArrayLike,
    *,
    noise_um: float = 0.0,
    repeats: int = 1,
    seed: int = 1,
) -> _Array:
    """The virtual instrument, as `pkcal measure`: readings (n·repeats, M) of the real
    machine at commands (n, N) mm, Gaussian noise of noise_um µm per pose axis (on angles
    1 µm counts as 0.001°), the readings of one command together. Raises KinematicsError
    naming the first inadmissible row, ValueError."""
