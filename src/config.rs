//! Case configuration: the one place where SI input is read, checked and turned into the
//! nondimensional numbers that the solvers use.
//!
//! A case is written as TOML (see `examples/cases/two_particles.toml` and the README) and read into
//! [`CaseConfig`], a plain serde structure in SI units. [`Case::new`] validates it once and derives
//! the [`Scales`] and the grid size; every solver takes a `&Case` and never re-checks its input.
//!
//! Nondimensionalisation (see `docs/method.md`): lengths in units of the smallest particle radius
//! `a`, potentials in `E_ref a`, permittivities in `eps_f = eps0 eps_r,f`, forces per unit length
//! in `eps_f E_ref^2 a`, torques per unit length in `eps_f E_ref^2 a^2`, velocities in
//! `eps_f E_ref^2 a / mu`, times in `mu / (eps_f E_ref^2)`. `E_ref` is the case file's field
//! amplitude, but at least 1 V/m (a vanishing amplitude would make the time scale infinite), fixed for the life of a simulation even when the amplitude
//! changes later; the electric solution is linear in the amplitude, so forces are scaled by
//! `(E0/E_ref)^2` rather than recomputed.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// Vacuum permittivity (F/m), CODATA 2018.
pub const VACUUM_PERMITTIVITY: f64 = 8.8541878128e-12;

/// Smallest particle radius accepted, in grid cells: below this the interface is not resolved.
pub const MIN_CELLS_PER_RADIUS: f64 = 4.0;

/// Largest field amplitude accepted (V/m, peak): far above the breakdown field of any liquid.
pub const MAX_FIELD_AMPLITUDE: f64 = 1e10;

/// Lowest frequency accepted (Hz). The model is quasi-static AC; `sigma / omega` must stay finite.
pub const MIN_FREQUENCY: f64 = 1e-3;

/// Highest frequency accepted (Hz): beyond, the quasi-static (electro-quasistatic) model fails.
pub const MAX_FREQUENCY: f64 = 1e13;

/// Largest grid accepted (cells). About 2 GiB of solver workspace at ~250 bytes per cell.
pub const MAX_CELLS: usize = 8 * 1024 * 1024;

/// A case as written in a TOML file, SI units. Build one in code or with [`CaseConfig::from_toml_str`],
/// then validate it with [`Case::new`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseConfig {
    /// The rectangular box and its grid.
    pub domain: DomainConfig,
    /// The suspending fluid.
    pub fluid: FluidConfig,
    /// The applied AC field at the start of the run.
    pub field: FieldConfig,
    /// The particles (at least one).
    pub particles: Vec<ParticleConfig>,
    /// Physical model options.
    #[serde(default)]
    pub model: ModelConfig,
    /// Run length and output, for `acdep run`.
    #[serde(default)]
    pub run: RunConfig,
    /// Solver tolerances and step control.
    #[serde(default)]
    pub solver: SolverConfig,
}

/// Domain `[-W/2, W/2] x [-H/2, H/2]`; electrodes at `y = +-H/2`, insulating walls at `x = +-W/2`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainConfig {
    /// Width W (m), along x.
    pub width: f64,
    /// Height H (m), along y, the field direction.
    pub height: f64,
    /// Grid spacing as a fraction of the smallest radius: h = a_min / cells_per_radius.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cells_per_radius: Option<f64>,
    /// Number of cells along x (instead of `cells_per_radius`, together with `ny`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub nx: Option<usize>,
    /// Number of cells along y.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ny: Option<usize>,
}

/// The suspending fluid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FluidConfig {
    /// Relative permittivity (-).
    pub relative_permittivity: f64,
    /// Electric conductivity (S/m).
    pub conductivity: f64,
    /// Dynamic viscosity (Pa s).
    pub viscosity: f64,
}

/// The applied field: peak amplitude and frequency.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FieldConfig {
    /// Peak amplitude E0 (V/m) of the applied uniform field, along y.
    pub amplitude: f64,
    /// Frequency f (Hz), omega = 2 pi f.
    pub frequency: f64,
}

/// One rigid circular particle.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticleConfig {
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
    /// Radius (m).
    pub radius: f64,
    /// Relative permittivity (-).
    pub relative_permittivity: f64,
    /// Electric conductivity (S/m).
    pub conductivity: f64,
    /// Initial orientation (rad), counter-clockwise.
    #[serde(default)]
    pub angle: f64,
}

/// Which models compute the forces and the mobility.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fidelity {
    /// The paper's method: sharp-interface electric solve, Maxwell stress, immersed-boundary Stokes.
    #[default]
    Dns,
    /// Point-dipole DEP forces and isolated-particle Stokes drag, no hydrodynamic interaction.
    Dipole,
    /// The same physics as `"dns"`, exact for circles: multipole expansions with the electrode
    /// box's images for the potential, Goursat multipoles with wall images and a box correction
    /// for the Stokes resistance (`docs/spectral-electric.md`, `docs/spectral-flow.md`). No grid:
    /// the `domain` grid keys, if given, only set the resolution of field outputs.
    Spectral,
}

impl Fidelity {
    /// The name as case files spell it (`[model] fidelity`).
    pub fn name(&self) -> &'static str {
        match self {
            Fidelity::Dns => "dns",
            Fidelity::Dipole => "dipole",
            Fidelity::Spectral => "spectral",
        }
    }
}

/// Most particles of a `dipole_interactions = "box"` case (its coupling workspaces are fixed).
pub const MAX_BOX_INTERACTION_PARTICLES: usize = 16;

/// How the `"dipole"` fidelity treats the electrode box (`[model] dipole_interactions`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DipoleInteractions {
    /// The early-stage model of the paper's Table 1: free-space point-dipole pair forces and the
    /// isolated-particle drag in the box, no hydrodynamic interaction.
    #[default]
    Isolated,
    /// The same point dipoles with their images in the electrode box (electrode attraction and
    /// wall-modified pair forces) and the first-reflection hydrodynamic interaction through the
    /// box's flow: agrees with `"dns"` far from contact (`docs/dynamics.md`, "dns against dipole").
    Box,
}

/// Default contact range, as a fraction of the smallest particle radius (`[model] contact_range`).
pub const DEFAULT_CONTACT_RANGE_RADII: f64 = 0.25;

/// Default contact strength in units of the DEP force scale `eps_f E0^2 a`
/// (`[model] contact_strength`).
pub const DEFAULT_CONTACT_STRENGTH: f64 = 8.0;

/// Largest contact strength accepted: beyond it the contact force would dwarf every other load
/// by more than the precision of the 3N algebra.
pub const MAX_CONTACT_STRENGTH: f64 = 1e6;

/// Smallest contact range that a `"dns"` grid accepts, in grid cells (checked by
/// [`crate::fidelity::dns::DnsModel::new`]). Particles in contact settle
/// at a gap of about three quarters of the range; below two cells that gap is below one and a
/// half, where the grid no longer resolves the electric field between the particles (measured:
/// the DEP attraction of a close like pair is 40 % low at 1.6 cells and changes sign at 1.2
/// cells) nor the pressure flow in the gap (`docs/dynamics.md`, "Contact model").
pub const MIN_CONTACT_RANGE_CELLS: f64 = 2.0;

/// Physical model options.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// `"dns"` (default), `"dipole"` or `"spectral"`.
    #[serde(default)]
    pub fidelity: Fidelity,
    /// `"isolated"` (default) or `"box"`; only with `fidelity = "dipole"`.
    #[serde(default)]
    pub dipole_interactions: DipoleInteractions,
    /// Range of the short-range contact repulsion (m): it acts when a surface gap (particle to
    /// particle or to a wall) is below this. A model of what keeps real surfaces apart, surface
    /// roughness or the overlap of the electric double layers (tens to hundreds of nm for um
    /// particles; `docs/dynamics.md`). At most the smallest radius; with `fidelity = "dns"` at
    /// least [`MIN_CONTACT_RANGE_CELLS`] grid cells (checked when a simulation is built).
    /// Default: [`DEFAULT_CONTACT_RANGE_RADII`] x the smallest radius, whatever the grid.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_range: Option<f64>,
    /// Strength of the contact repulsion at zero gap (dimensionless, in units of the DEP force
    /// scale `eps_f E0^2 a`, so that the balance with the DEP attraction does not depend on the
    /// amplitude), in (0, [`MAX_CONTACT_STRENGTH`]]. It must exceed the DEP attraction of the
    /// particles in contact (about 0.5 for a close pair with |K| near 0.8) for the repulsion to
    /// hold them apart. Default [`DEFAULT_CONTACT_STRENGTH`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_strength: Option<f64>,
}

impl ModelConfig {
    /// The contact range (m) of a case whose smallest particle radius is `a_min` (m).
    pub fn contact_range_or_default(&self, a_min: f64) -> f64 {
        self.contact_range
            .unwrap_or(DEFAULT_CONTACT_RANGE_RADII * a_min)
    }

    /// The contact strength (units of the DEP force scale).
    pub fn contact_strength_or_default(&self) -> f64 {
        self.contact_strength.unwrap_or(DEFAULT_CONTACT_STRENGTH)
    }
}

/// Run length and output of `acdep run`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// Simulated time (s).
    #[serde(default = "default_duration")]
    pub duration: f64,
    /// Interval between trajectory rows (s).
    #[serde(default = "default_output_interval")]
    pub output_interval: f64,
}

fn default_duration() -> f64 {
    0.5
}
fn default_output_interval() -> f64 {
    5e-3
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            duration: default_duration(),
            output_interval: default_output_interval(),
        }
    }
}

/// Solver tolerances and time-step control. All optional.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverConfig {
    /// Relative residual at which the electric solve stops. Default 1e-10 (1e-8 before issue
    /// 16): with warm starts (the default) the error a solve stops at carries over to the next
    /// step, and at 1e-10 it stays below that of a cold solve at 1e-8, for 2-3 iterations per
    /// step instead of a cold solve's 5 (`docs/dynamics.md`, "Warm starts").
    #[serde(default = "default_electric_tolerance")]
    pub electric_tolerance: f64,
    /// Relative residual at which the Stokes solve stops.
    #[serde(default = "default_tolerance")]
    pub stokes_tolerance: f64,
    /// Iteration cap of either solver.
    #[serde(default = "default_max_iterations")]
    pub max_iterations: usize,
    /// Largest displacement of any particle in one internal step, in grid spacings. Default 0.4
    /// (0.1 before issue 16): the `"dns"` default case's time from 45 to 85 degrees changes by
    /// 0.015 % from 0.1 to 0.4 (`docs/dynamics.md`, "Adaptive step").
    #[serde(default = "default_max_displacement")]
    pub max_displacement_cells: f64,
    /// Largest displacement in one internal step as a fraction of that particle's smallest gap.
    #[serde(default = "default_max_gap_fraction")]
    pub max_gap_fraction: f64,
    /// Largest internal step (s); none by default.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_step: Option<f64>,
    /// `"dns"`: start each electric solve from the last solution (plus the dipole predictor of
    /// the move) instead of from zero: on by default. The loads then depend on the path at the
    /// level of the solver tolerance, and that error accumulates (`docs/dynamics.md`, "Warm
    /// starts": the measured mirror defect); the last potential is part of the saved state, so
    /// a restore continues bit-identically.
    #[serde(default = "default_true", skip_serializing_if = "is_true")]
    pub electric_warm_start: bool,
    /// `"dns"`: start each Stokes solve of a resistance column from that column's last solution
    /// instead of from zero (`docs/dynamics.md`, "Warm starts"). The guesses are then part of the
    /// saved state (`3 N` fields of velocities and pressure). Off by default.
    #[serde(default, skip_serializing_if = "is_false")]
    pub stokes_warm_start: bool,
    /// Reuse the grand resistance matrix while every particle is within this distance (in
    /// particle radii, >= 0) of where it was computed; 0 recomputes it at every evaluation.
    /// Default: the fidelity's (`"dns"`: 0.1; others: 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resistance_reuse_distance: Option<f64>,
    /// ... and within this fraction (>= 0) of its smallest gap at that time (the resistance varies
    /// on the scale of the gap near contact). Default: the fidelity's (`"dns"`: 0.25; others: 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub resistance_reuse_gap_fraction: Option<f64>,
    /// How the resistance matrix is estimated between two computations: extrapolated along the
    /// trajectory from the last computations by a polynomial of order 2 (`"quadratic"`, the
    /// default), 1 (`"linear"`) or 0 (`"frozen"`: the last computed matrix, the behaviour before
    /// issue 16). The error is of order `p + 1` in the reuse distance. `docs/dynamics.md`,
    /// "Resistance update".
    #[serde(default, skip_serializing_if = "ResistanceUpdate::is_default")]
    pub resistance_update: ResistanceUpdate,
    /// How the mobility phase turns the loads into velocities: through the grand resistance
    /// matrix, computed, reused and extrapolated (`"resistance"`), or by the fidelity's own
    /// solve for the velocities, with one right-hand side and without forming the matrix
    /// (`"direct"`, `"spectral"` only: O(N^2) per evaluation where forming R is O(N^3); the
    /// resistance is still formed for a configuration with active contacts, whose implicit step
    /// needs it); `"auto"` (the default) is `"direct"` for `"spectral"` and `"resistance"`
    /// otherwise. `docs/dynamics.md`, "Mobility".
    #[serde(default, skip_serializing_if = "MobilitySolve::is_default")]
    pub mobility: MobilitySolve,
    /// `"spectral"`: target relative error of the DEP loads and of the resistance matrix; the
    /// expansion order of every particle is chosen from it and its gaps (in
    /// [`MIN_SPECTRAL_TOLERANCE`, `MAX_SPECTRAL_TOLERANCE`]).
    #[serde(default = "default_spectral_tolerance")]
    pub spectral_tolerance: f64,
    /// `"spectral"`: the largest expansion order of a particle (in [`MIN_SPECTRAL_ORDER`,
    /// `MAX_SPECTRAL_ORDER`]); it binds only very near contact (gaps below about 0.01 radii at
    /// the default tolerance), where the achieved error is then reported by the solvers.
    #[serde(default = "default_spectral_max_order")]
    pub spectral_max_order: usize,
}

/// How the stepper estimates the grand resistance matrix between two computations
/// (`[solver] resistance_update`, eq. R1 of `docs/dynamics.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ResistanceUpdate {
    /// The last computed matrix, unchanged until the next computation: first order.
    Frozen,
    /// Linear extrapolation along the secant of the last two computations: second order.
    Linear,
    /// Quadratic extrapolation through the last three computations: third order.
    #[default]
    Quadratic,
}

impl ResistanceUpdate {
    fn is_default(&self) -> bool {
        *self == ResistanceUpdate::default()
    }
}

/// How the mobility phase solves `R V = F` (`[solver] mobility`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum MobilitySolve {
    /// The fidelity's faster choice: `Direct` for `"spectral"` (measured faster from 2 particles
    /// on, 2.3x at 64: `docs/dynamics.md`, "Mobility"), `Resistance` for the others.
    #[default]
    Auto,
    /// Through the grand resistance matrix (computed, reused and extrapolated, then factorised).
    Resistance,
    /// By the fidelity's mobility solve for the velocities, without forming the matrix.
    Direct,
}

impl MobilitySolve {
    fn is_default(&self) -> bool {
        *self == MobilitySolve::default()
    }

    /// Whether the velocities of `fidelity` come from its direct mobility solve.
    pub fn is_direct_for(&self, fidelity: Fidelity) -> bool {
        match self {
            MobilitySolve::Auto => fidelity == Fidelity::Spectral,
            MobilitySolve::Resistance => false,
            MobilitySolve::Direct => true,
        }
    }
}

fn is_false(v: &bool) -> bool {
    !*v
}

fn is_true(v: &bool) -> bool {
    *v
}

fn default_true() -> bool {
    true
}

fn default_tolerance() -> f64 {
    1e-8
}
fn default_electric_tolerance() -> f64 {
    1e-10
}
fn default_max_iterations() -> usize {
    500
}
fn default_max_displacement() -> f64 {
    0.4
}
fn default_max_gap_fraction() -> f64 {
    0.2
}
fn default_spectral_tolerance() -> f64 {
    1e-6
}
fn default_spectral_max_order() -> usize {
    64
}

/// Range of `solver.spectral_tolerance`: below 1e-12 rounding dominates the expansions' error,
/// above 1e-2 the truncation rule leaves its range of validity.
pub const MIN_SPECTRAL_TOLERANCE: f64 = 1e-12;
/// See [`MIN_SPECTRAL_TOLERANCE`].
pub const MAX_SPECTRAL_TOLERANCE: f64 = 1e-2;
/// Range of `solver.spectral_max_order` (the solvers' tables are sized for the largest).
pub const MIN_SPECTRAL_ORDER: usize = 4;
/// See [`MIN_SPECTRAL_ORDER`].
pub const MAX_SPECTRAL_ORDER: usize = 128;

impl Default for SolverConfig {
    fn default() -> Self {
        SolverConfig {
            electric_tolerance: default_electric_tolerance(),
            stokes_tolerance: default_tolerance(),
            max_iterations: default_max_iterations(),
            max_displacement_cells: default_max_displacement(),
            max_gap_fraction: default_max_gap_fraction(),
            max_step: None,
            electric_warm_start: true,
            stokes_warm_start: false,
            resistance_reuse_distance: None,
            resistance_reuse_gap_fraction: None,
            resistance_update: ResistanceUpdate::Quadratic,
            mobility: MobilitySolve::Auto,
            spectral_tolerance: default_spectral_tolerance(),
            spectral_max_order: default_spectral_max_order(),
        }
    }
}

/// The built-in default case (also `examples/cases/two_particles.toml`): a dissimilar pair of
/// 5 um polystyrene-like particles in water, 15 um apart at 45 degrees to the field.
pub const DEFAULT_CASE_TOML: &str = include_str!("../examples/cases/two_particles.toml");

impl CaseConfig {
    /// Parses a TOML case. Unknown keys are rejected (they are nearly always typos). The result is
    /// not yet validated: pass it to [`Case::new`].
    pub fn from_toml_str(text: &str) -> Result<Self> {
        toml::from_str(text).map_err(|e| Error::config("", e.to_string().trim_end().to_string()))
    }

    /// Reads and parses a TOML case file.
    pub fn from_file(path: impl AsRef<std::path::Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::Io(format!("cannot read case file {}: {e}", path.display())))?;
        Self::from_toml_str(&text)
    }

    /// The built-in default two-particle case.
    pub fn default_case() -> Self {
        Self::from_toml_str(DEFAULT_CASE_TOML).expect("the built-in default case parses")
    }

    /// Writes the case as TOML.
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).expect("a case config always serialises")
    }
}

/// Characteristic scales that make the internal problem nondimensional (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scales {
    /// Length scale a (m): the smallest particle radius.
    pub length: f64,
    /// Fluid permittivity eps_f = eps0 eps_r,f (F/m).
    pub permittivity: f64,
    /// Reference field amplitude E_ref (V/m).
    pub field: f64,
    /// Fluid viscosity mu (Pa s).
    pub viscosity: f64,
}

impl Scales {
    /// Force per unit length scale eps_f E_ref^2 a (N/m).
    pub fn force(&self) -> f64 {
        self.permittivity * self.field * self.field * self.length
    }
    /// Torque per unit length scale eps_f E_ref^2 a^2 (N).
    pub fn torque(&self) -> f64 {
        self.force() * self.length
    }
    /// Velocity scale eps_f E_ref^2 a / mu (m/s).
    pub fn velocity(&self) -> f64 {
        self.force() / self.viscosity
    }
    /// Time scale mu / (eps_f E_ref^2) (s).
    pub fn time(&self) -> f64 {
        self.length / self.velocity()
    }
}

/// A validated case: the configuration, its scales and its grid size. Construct with [`Case::new`].
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    config: CaseConfig,
    scales: Scales,
    nx: usize,
    ny: usize,
}

fn positive(key: &str, value: f64, unit: &str) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::config(
            key,
            format!("{value} is not accepted: must be a finite number > 0 ({unit})"),
        ))
    }
}

fn non_negative(key: &str, value: f64, unit: &str) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::config(
            key,
            format!("{value} is not accepted: must be a finite number >= 0 ({unit})"),
        ))
    }
}

fn finite(key: &str, value: f64, unit: &str) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::config(
            key,
            format!("{value} is not accepted: must be finite ({unit})"),
        ))
    }
}

/// Upper bounds of material values: beyond them (metals reach 6e7 S/m) sums and ratios of complex
/// permittivities would overflow.
const MAX_CONDUCTIVITY: f64 = 1e8;
const MAX_RELATIVE_PERMITTIVITY: f64 = 1e6;

fn at_most(key: &str, value: f64, limit: f64, unit: &str) -> Result<()> {
    if value <= limit {
        Ok(())
    } else {
        Err(Error::config(
            key,
            format!("{value:e} is not accepted: must be at most {limit:e} ({unit})"),
        ))
    }
}

/// Checks a field amplitude and frequency (used at start-up and whenever the field changes).
///
/// Besides sign and finiteness, both values must lie in a physical range
/// ([`MAX_FIELD_AMPLITUDE`], [`MIN_FREQUENCY`]..[`MAX_FREQUENCY`]): far outside it the squared
/// amplitude or `sigma / omega` overflow and the loads would no longer be finite numbers.
pub fn validate_field(field: &FieldConfig) -> Result<()> {
    non_negative("field.amplitude", field.amplitude, "V/m, peak")?;
    if field.amplitude > MAX_FIELD_AMPLITUDE {
        return Err(Error::config(
            "field.amplitude",
            format!(
                "{:e} V/m is not accepted: must lie in [0, {MAX_FIELD_AMPLITUDE:e}] V/m (peak)",
                field.amplitude
            ),
        ));
    }
    positive("field.frequency", field.frequency, "Hz")?;
    if !(MIN_FREQUENCY..=MAX_FREQUENCY).contains(&field.frequency) {
        return Err(Error::config(
            "field.frequency",
            format!(
                "{:e} Hz is not accepted: must lie in [{MIN_FREQUENCY:e}, {MAX_FREQUENCY:e}] Hz",
                field.frequency
            ),
        ));
    }
    Ok(())
}

/// Checks `[model] contact_range` and `contact_strength` for a case of smallest radius `a_min` (m).
/// Whether a `"dns"` grid resolves the range is checked when its model is built
/// ([`crate::fidelity::dns::DnsModel::new`]): the electric and flow solvers alone do not need it.
fn validate_contact(model: &ModelConfig, a_min: f64) -> Result<()> {
    if let Some(range) = model.contact_range {
        positive("model.contact_range", range, "m")?;
        if range > a_min {
            return Err(Error::config(
                "model.contact_range",
                format!(
                    "{range:e} m is not accepted: must lie in (0, {a_min:e}] m (at most the \
                     smallest particle radius; physical values are tens to hundreds of nm)"
                ),
            ));
        }
    }
    if let Some(strength) = model.contact_strength {
        positive(
            "model.contact_strength",
            strength,
            "units of the DEP force scale eps_f E0^2 a",
        )?;
        at_most(
            "model.contact_strength",
            strength,
            MAX_CONTACT_STRENGTH,
            "units of the DEP force scale eps_f E0^2 a",
        )?;
    }
    Ok(())
}

impl Case {
    /// Validates a configuration once: every value in range, particles inside the box and apart,
    /// the grid resolving every particle with at least [`MIN_CELLS_PER_RADIUS`] cells and fitting
    /// in [`MAX_CELLS`].
    pub fn new(config: CaseConfig) -> Result<Self> {
        let d = &config.domain;
        positive("domain.width", d.width, "m")?;
        positive("domain.height", d.height, "m")?;
        let f = &config.fluid;
        positive(
            "fluid.relative_permittivity",
            f.relative_permittivity,
            "dimensionless",
        )?;
        non_negative("fluid.conductivity", f.conductivity, "S/m")?;
        at_most(
            "fluid.conductivity",
            f.conductivity,
            MAX_CONDUCTIVITY,
            "S/m",
        )?;
        at_most(
            "fluid.relative_permittivity",
            f.relative_permittivity,
            MAX_RELATIVE_PERMITTIVITY,
            "dimensionless",
        )?;
        positive("fluid.viscosity", f.viscosity, "Pa s")?;
        validate_field(&config.field)?;
        if config.model.dipole_interactions != DipoleInteractions::Isolated
            && config.model.fidelity != Fidelity::Dipole
        {
            return Err(Error::config(
                "model.dipole_interactions",
                "applies to fidelity = \"dipole\" only (the \"dns\" model resolves the box and \
                 the interactions itself): remove it or set fidelity = \"dipole\"",
            ));
        }
        if config.model.dipole_interactions == DipoleInteractions::Box
            && config.particles.len() > MAX_BOX_INTERACTION_PARTICLES
        {
            return Err(Error::config(
                "model.dipole_interactions",
                format!(
                    "\"box\" takes at most {MAX_BOX_INTERACTION_PARTICLES} particles, the case has {}",
                    config.particles.len()
                ),
            ));
        }
        if config.particles.is_empty() {
            return Err(Error::config(
                "particles",
                "at least one [[particles]] entry is required",
            ));
        }
        for (n, p) in config.particles.iter().enumerate() {
            let key = |k: &str| format!("particles[{n}].{k}");
            finite(&key("x"), p.x, "m")?;
            finite(&key("y"), p.y, "m")?;
            positive(&key("radius"), p.radius, "m")?;
            positive(
                &key("relative_permittivity"),
                p.relative_permittivity,
                "dimensionless",
            )?;
            non_negative(&key("conductivity"), p.conductivity, "S/m")?;
            at_most(
                &key("conductivity"),
                p.conductivity,
                MAX_CONDUCTIVITY,
                "S/m",
            )?;
            at_most(
                &key("relative_permittivity"),
                p.relative_permittivity,
                MAX_RELATIVE_PERMITTIVITY,
                "dimensionless",
            )?;
            finite(&key("angle"), p.angle, "rad")?;
            let (hw, hh) = (0.5 * d.width, 0.5 * d.height);
            if p.x.abs() + p.radius >= hw || p.y.abs() + p.radius >= hh {
                return Err(Error::config(
                    key("x"),
                    format!(
                        "`particles[{n}]` at ({:e}, {:e}) m with radius {:e} m touches or crosses a \
                         wall: the particle must lie inside [-{hw:e}, {hw:e}] x [-{hh:e}, {hh:e}] m",
                        p.x, p.y, p.radius
                    ),
                ));
            }
            for (m, q) in config.particles.iter().enumerate().take(n) {
                let dist = ((p.x - q.x).powi(2) + (p.y - q.y).powi(2)).sqrt();
                if dist <= p.radius + q.radius {
                    return Err(Error::config(
                        key("x"),
                        format!(
                            "`particles[{m}]` and `particles[{n}]` overlap: centre distance \
                             {dist:e} m must exceed the sum of radii {:e} m",
                            p.radius + q.radius
                        ),
                    ));
                }
            }
        }
        let s = &config.solver;
        positive(
            "solver.electric_tolerance",
            s.electric_tolerance,
            "relative residual",
        )?;
        positive(
            "solver.stokes_tolerance",
            s.stokes_tolerance,
            "relative residual",
        )?;
        if s.max_iterations == 0 {
            return Err(Error::config(
                "solver.max_iterations",
                "0 is not accepted: must be >= 1",
            ));
        }
        positive(
            "solver.max_displacement_cells",
            s.max_displacement_cells,
            "grid spacings",
        )?;
        positive(
            "solver.max_gap_fraction",
            s.max_gap_fraction,
            "fraction of the gap",
        )?;
        if s.max_gap_fraction >= 1.0 {
            return Err(Error::config(
                "solver.max_gap_fraction",
                format!("{} is not accepted: must lie in (0, 1)", s.max_gap_fraction),
            ));
        }
        if let Some(dt) = s.max_step {
            positive("solver.max_step", dt, "s")?;
        }
        if let Some(d) = s.resistance_reuse_distance {
            non_negative("solver.resistance_reuse_distance", d, "particle radii")?;
        }
        if let Some(f) = s.resistance_reuse_gap_fraction {
            non_negative(
                "solver.resistance_reuse_gap_fraction",
                f,
                "fraction of the smallest gap",
            )?;
        }
        if s.mobility == MobilitySolve::Direct && config.model.fidelity != Fidelity::Spectral {
            return Err(Error::config(
                "solver.mobility",
                format!(
                    "\"direct\" is not accepted with fidelity = \"{}\": only \"spectral\" \
                     has a solve for the velocities that does not form the resistance matrix \
                     (use \"resistance\" or \"auto\")",
                    config.model.fidelity.name()
                ),
            ));
        }
        if !(MIN_SPECTRAL_TOLERANCE..=MAX_SPECTRAL_TOLERANCE).contains(&s.spectral_tolerance) {
            return Err(Error::config(
                "solver.spectral_tolerance",
                format!(
                    "{:e} is not accepted: must lie in [{MIN_SPECTRAL_TOLERANCE:e}, \
                     {MAX_SPECTRAL_TOLERANCE:e}] (target relative error)",
                    s.spectral_tolerance
                ),
            ));
        }
        if !(MIN_SPECTRAL_ORDER..=MAX_SPECTRAL_ORDER).contains(&s.spectral_max_order) {
            return Err(Error::config(
                "solver.spectral_max_order",
                format!(
                    "{} is not accepted: must lie in [{MIN_SPECTRAL_ORDER}, {MAX_SPECTRAL_ORDER}]",
                    s.spectral_max_order
                ),
            ));
        }
        positive("run.duration", config.run.duration, "s")?;
        positive("run.output_interval", config.run.output_interval, "s")?;

        let a_min = config
            .particles
            .iter()
            .map(|p| p.radius)
            .fold(f64::INFINITY, f64::min);
        let (nx, ny) = match (config.model.fidelity, d.cells_per_radius, d.nx, d.ny) {
            // The spectral fidelity has no grid: without grid keys its field outputs use
            // `SPECTRAL_OUTPUT_CELLS_PER_RADIUS` (fewer where the box is large).
            (Fidelity::Spectral, None, None, None) => spectral_output_grid(d, a_min),
            _ => grid_size(d, a_min)?,
        };
        validate_contact(&config.model, a_min)?;
        let scales = Scales {
            length: a_min,
            permittivity: VACUUM_PERMITTIVITY * f.relative_permittivity,
            // At least 1 V/m: a zero or subnormal amplitude would make the time scale infinite.
            field: config.field.amplitude.max(1.0),
            viscosity: f.viscosity,
        };
        Ok(Case {
            config,
            scales,
            nx,
            ny,
        })
    }

    /// Parses and validates a TOML case.
    pub fn from_toml_str(text: &str) -> Result<Self> {
        Self::new(CaseConfig::from_toml_str(text)?)
    }

    /// The built-in default case, validated.
    pub fn default_case() -> Self {
        Self::new(CaseConfig::default_case()).expect("the built-in default case is valid")
    }

    /// The configuration as given (SI).
    pub fn config(&self) -> &CaseConfig {
        &self.config
    }

    /// The nondimensionalisation scales.
    pub fn scales(&self) -> &Scales {
        &self.scales
    }

    /// Grid size (cells along x, along y).
    pub fn grid_cells(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Square cell size h (m).
    pub fn cell_size(&self) -> f64 {
        self.config.domain.width / self.nx as f64
    }

    /// The uniform grid of this case, in nondimensional units (lengths over `scales().length`):
    /// the solution grid of `"dns"`, the output grid of field read-outs otherwise. Its cells are
    /// square; the grid of a `"spectral"` case without grid keys spans the width exactly and the
    /// height to within half a cell (it is used for display only).
    pub fn grid(&self) -> crate::grid::Grid {
        let a = self.scales.length;
        let width = self.config.domain.width / a;
        let height = if self.square_output_grid() {
            self.config.domain.height / a
        } else {
            self.ny as f64 * width / self.nx as f64
        };
        crate::grid::Grid::centered(self.nx, self.ny, width, height)
    }

    /// False for the display-only grid of a `"spectral"` case without grid keys whose box is not
    /// a whole number of its cells high.
    fn square_output_grid(&self) -> bool {
        let d = &self.config.domain;
        let gridless = d.cells_per_radius.is_none() && d.nx.is_none() && d.ny.is_none();
        if self.config.model.fidelity != Fidelity::Spectral || !gridless {
            return true;
        }
        let (hx, hy) = (d.width / self.nx as f64, d.height / self.ny as f64);
        ((hx - hy) / hx).abs() <= 1e-9
    }

    /// The box in nondimensional units (`a`), from the case's width and height.
    pub fn box_domain(&self) -> crate::particles::BoxDomain {
        let a = self.scales.length;
        let grid = self.grid();
        if self.config.model.fidelity == Fidelity::Spectral {
            crate::particles::BoxDomain {
                half_width: 0.5 * self.config.domain.width / a,
                half_height: 0.5 * self.config.domain.height / a,
            }
        } else {
            // The grid's extent: the box that the grid-based solvers discretise.
            crate::particles::BoxDomain {
                half_width: 0.5 * grid.width(),
                half_height: 0.5 * grid.height(),
            }
        }
    }
}

/// Cells per radius of the field-output grid of a `"spectral"` case without grid keys.
pub const SPECTRAL_OUTPUT_CELLS_PER_RADIUS: f64 = 16.0;
/// Most cells of that grid (the fields are evaluated from the expansions at every cell centre).
pub const SPECTRAL_OUTPUT_MAX_CELLS: usize = 1 << 20;

/// The field-output grid of a `"spectral"` case without grid keys: square cells of
/// `a_min / SPECTRAL_OUTPUT_CELLS_PER_RADIUS`, coarser if that exceeds
/// [`SPECTRAL_OUTPUT_MAX_CELLS`]. The cells are square when `W / H` is a ratio of whole numbers
/// of cells; otherwise the cell count along y is rounded (the grid is for display only).
fn spectral_output_grid(d: &DomainConfig, a_min: f64) -> (usize, usize) {
    let mut h = a_min / SPECTRAL_OUTPUT_CELLS_PER_RADIUS;
    let cells = (d.width / h) * (d.height / h);
    if cells > SPECTRAL_OUTPUT_MAX_CELLS as f64 {
        h *= (cells / SPECTRAL_OUTPUT_MAX_CELLS as f64).sqrt();
    }
    let nx = ((d.width / h).round() as usize).max(2);
    let ny = ((d.height / h).round() as usize).max(2);
    (nx, ny)
}

/// Square cells: `h = W/nx = H/ny`. Either `cells_per_radius` or both `nx` and `ny` are given.
fn grid_size(d: &DomainConfig, a_min: f64) -> Result<(usize, usize)> {
    let (nx, ny) = match (d.cells_per_radius, d.nx, d.ny) {
        (Some(_), Some(_), _) | (Some(_), _, Some(_)) => {
            return Err(Error::config(
                "domain.cells_per_radius",
                "give either cells_per_radius or nx and ny, not both",
            ))
        }
        (Some(cpr), None, None) => {
            positive("domain.cells_per_radius", cpr, "cells")?;
            let h = a_min / cpr;
            let nx = (d.width / h).round();
            let ny = (d.height / h).round();
            if nx * ny > MAX_CELLS as f64 {
                return Err(Error::config(
                    "domain.cells_per_radius",
                    format!(
                        "{cpr} cells per radius gives {nx} x {ny} cells, more than the {MAX_CELLS} \
                         cells that fit in memory: reduce cells_per_radius or the domain"
                    ),
                ));
            }
            (nx.max(1.0) as usize, ny.max(1.0) as usize)
        }
        (None, Some(nx), Some(ny)) => {
            if nx < 2 || ny < 2 {
                return Err(Error::config(
                    "domain.nx",
                    format!("{nx} x {ny} cells is not accepted: need at least 2 x 2"),
                ));
            }
            (nx, ny)
        }
        (None, _, _) => return Err(Error::config(
            "domain.cells_per_radius",
            "missing: give cells_per_radius (cells per smallest radius, e.g. 16) or both nx and ny",
        )),
    };
    if nx.saturating_mul(ny) > MAX_CELLS {
        return Err(Error::config(
            "domain.nx",
            format!("{nx} x {ny} cells exceeds the {MAX_CELLS} cells that fit in memory"),
        ));
    }
    let (hx, hy) = (d.width / nx as f64, d.height / ny as f64);
    if ((hx - hy) / hx).abs() > 1e-6 {
        return Err(Error::config(
            "domain",
            format!(
                "cells must be square: width/nx = {hx:e} m but height/ny = {hy:e} m; choose a width \
                 and height that are whole multiples of the cell size, or give nx and ny"
            ),
        ));
    }
    let cells_per_radius = a_min / hx;
    if cells_per_radius < MIN_CELLS_PER_RADIUS {
        return Err(Error::config(
            "domain.cells_per_radius",
            format!(
                "the smallest particle (radius {a_min:e} m) spans {cells_per_radius:.2} cells: at \
                 least {MIN_CELLS_PER_RADIUS} cells per radius are needed"
            ),
        ));
    }
    Ok((nx, ny))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_case_is_valid_and_has_square_cells() {
        let case = Case::default_case();
        let (nx, ny) = case.grid_cells();
        assert_eq!(case.config().particles.len(), 2);
        assert!(
            (case.config().domain.width / nx as f64 - case.config().domain.height / ny as f64)
                .abs()
                < 1e-18
        );
        assert!(case.cell_size() * MIN_CELLS_PER_RADIUS <= 5e-6);
    }

    fn with(edit: impl Fn(&mut CaseConfig)) -> Result<Case> {
        let mut c = CaseConfig::default_case();
        edit(&mut c);
        Case::new(c)
    }

    fn key_of(r: Result<Case>) -> String {
        match r {
            Err(Error::Config { key, .. }) => key,
            other => panic!("expected a config error, got {other:?}"),
        }
    }

    #[test]
    fn bad_values_name_their_key() {
        assert_eq!(
            key_of(with(|c| c.particles[1].radius = -1e-6)),
            "particles[1].radius"
        );
        assert_eq!(
            key_of(with(|c| c.fluid.conductivity = -1.0)),
            "fluid.conductivity"
        );
        assert_eq!(key_of(with(|c| c.field.frequency = 0.0)), "field.frequency");
        assert_eq!(
            key_of(with(|c| c.field.amplitude = f64::NAN)),
            "field.amplitude"
        );
        assert_eq!(
            key_of(with(|c| c.field.amplitude = f64::MAX)),
            "field.amplitude"
        );
        assert_eq!(
            key_of(with(|c| c.field.frequency = f64::MIN_POSITIVE)),
            "field.frequency"
        );
        assert_eq!(
            key_of(with(|c| c.field.frequency = 1e20)),
            "field.frequency"
        );
        assert_eq!(
            key_of(with(|c| c.particles[0].conductivity = 1e300)),
            "particles[0].conductivity"
        );
        assert_eq!(
            key_of(with(|c| {
                c.particles[1].x = c.particles[0].x + 1e-6;
                c.particles[1].y = c.particles[0].y;
            })),
            "particles[1].x"
        );
        assert_eq!(
            key_of(with(|c| c.particles[0].x = -0.5 * c.domain.width + 1e-6)),
            "particles[0].x"
        );
        assert_eq!(
            key_of(with(|c| c.domain.cells_per_radius = Some(3.0))),
            "domain.cells_per_radius"
        );
        assert_eq!(
            key_of(with(|c| c.domain.cells_per_radius = Some(4000.0))),
            "domain.cells_per_radius"
        );
    }

    #[test]
    fn box_interactions_need_the_dipole_fidelity_and_at_most_16_particles() {
        let e = with(|c| c.model.dipole_interactions = DipoleInteractions::Box);
        let text = e.as_ref().unwrap_err().to_string();
        assert!(text.contains("fidelity = \"dipole\""), "{text}");
        assert_eq!(key_of(e), "model.dipole_interactions");
        let ok = with(|c| {
            c.model.fidelity = Fidelity::Dipole;
            c.model.dipole_interactions = DipoleInteractions::Box;
        });
        assert!(ok.is_ok());
        let text = DEFAULT_CASE_TOML.replace(
            "fidelity = \"dns\"",
            "fidelity = \"dipole\"\ndipole_interactions = \"box\"",
        );
        assert_eq!(
            Case::from_toml_str(&text)
                .unwrap()
                .config()
                .model
                .dipole_interactions,
            DipoleInteractions::Box
        );
        let many = with(|c| {
            c.model.fidelity = Fidelity::Dipole;
            c.model.dipole_interactions = DipoleInteractions::Box;
            let p = c.particles[0].clone();
            c.particles = (0..17)
                .map(|k| {
                    let mut q = p.clone();
                    q.x = -40e-6 + 5e-6 * k as f64;
                    q.y = 30e-6 * if k % 2 == 0 { 1.0 } else { -1.0 };
                    q.radius = 2e-6;
                    q
                })
                .collect();
        });
        assert_eq!(key_of(many), "model.dipole_interactions");
    }

    #[test]
    fn contact_keys_are_validated_and_default_to_the_radius_fraction() {
        let case = Case::default_case();
        let a = case.scales().length;
        let model = &case.config().model;
        assert_eq!(model.contact_range, None);
        assert_eq!(
            model.contact_range_or_default(a),
            DEFAULT_CONTACT_RANGE_RADII * a
        );
        assert_eq!(
            model.contact_strength_or_default(),
            DEFAULT_CONTACT_STRENGTH
        );
        for bad in [0.0, -1e-7, f64::NAN, f64::INFINITY, 5.1e-6] {
            let e = with(|c| c.model.contact_range = Some(bad));
            let text = e.as_ref().unwrap_err().to_string();
            assert_eq!(key_of(e), "model.contact_range", "{bad}: {text}");
        }
        for bad in [0.0, -8.0, f64::NAN, 1.1e6] {
            let e = with(|c| c.model.contact_strength = Some(bad));
            assert_eq!(key_of(e), "model.contact_strength", "{bad}");
        }
        // In range, and written only when set (the canonical TOML of a case without them, and so
        // the fingerprint of its saved states, is unchanged).
        let ok = with(|c| {
            c.model.contact_range = Some(5e-6);
            c.model.contact_strength = Some(1e6);
        })
        .unwrap();
        let text = ok.config().to_toml_string();
        assert!(
            text.contains("contact_range") && text.contains("contact_strength"),
            "{text}"
        );
        assert_eq!(CaseConfig::from_toml_str(&text).unwrap(), *ok.config());
        assert!(!CaseConfig::default_case()
            .to_toml_string()
            .contains("contact"));
        let parsed = Case::from_toml_str(&DEFAULT_CASE_TOML.replace(
            "fidelity = \"dns\"",
            "fidelity = \"dns\"\ncontact_range = 2e-7\ncontact_strength = 20.0",
        ))
        .unwrap();
        assert_eq!(parsed.config().model.contact_range, Some(2e-7));
        assert_eq!(parsed.config().model.contact_strength, Some(20.0));
    }

    #[test]
    fn unknown_and_missing_keys_are_reported() {
        let text = DEFAULT_CASE_TOML.replace("viscosity", "viscosityy");
        let e = Case::from_toml_str(&text).unwrap_err().to_string();
        assert!(e.contains("viscosity"), "{e}");
        let text = DEFAULT_CASE_TOML.replace("width", "#width");
        let e = Case::from_toml_str(&text).unwrap_err().to_string();
        assert!(e.contains("width"), "{e}");
    }

    #[test]
    fn solver_update_and_warm_start_keys_parse_round_trip_and_reject_bad_values() {
        let text = DEFAULT_CASE_TOML.to_string()
            + "\n[solver]\nresistance_update = \"linear\"\nelectric_warm_start = false\n\
               stokes_warm_start = true\n";
        let c = CaseConfig::from_toml_str(&text).unwrap();
        assert_eq!(c.solver.resistance_update, ResistanceUpdate::Linear);
        assert!(!c.solver.electric_warm_start && c.solver.stokes_warm_start);
        assert_eq!(CaseConfig::from_toml_str(&c.to_toml_string()).unwrap(), c);
        // The defaults: quadratic update, electric warm start on, Stokes warm start off.
        let d = CaseConfig::default_case().solver;
        assert_eq!(d.resistance_update, ResistanceUpdate::Quadratic);
        assert!(d.electric_warm_start && !d.stokes_warm_start);
        let bad = DEFAULT_CASE_TOML.to_string() + "\n[solver]\nresistance_update = \"cubic\"\n";
        let e = Case::from_toml_str(&bad).unwrap_err().to_string();
        assert!(
            e.contains("resistance_update") && e.contains("quadratic"),
            "{e}"
        );
    }

    #[test]
    fn scales_are_consistent() {
        let case = Case::default_case();
        let s = case.scales();
        assert!((s.time() * s.velocity() - s.length).abs() < 1e-12 * s.length);
        assert!((s.permittivity - 78.0 * VACUUM_PERMITTIVITY).abs() < 1e-24);
    }

    #[test]
    fn tiny_amplitudes_keep_finite_scales() {
        for amplitude in [0.0, f64::MIN_POSITIVE, 1e-3] {
            let case = with(|c| c.field.amplitude = amplitude).unwrap();
            let s = case.scales();
            assert_eq!(s.field, 1.0);
            assert!(
                s.time().is_finite() && s.velocity() > 0.0,
                "{amplitude}: {s:?}"
            );
        }
    }

    #[test]
    fn toml_round_trip() {
        let c = CaseConfig::default_case();
        let again = CaseConfig::from_toml_str(&c.to_toml_string()).unwrap();
        assert_eq!(c, again);
    }
}
