//! The one table of FMU variables.
//!
//! [`VARIABLES`] lists every variable once, with its name, causality, variability, initial, unit
//! and description. Both `modelDescription.xml` files ([`super::model_description`]) and the
//! get/set dispatch of both FMI versions ([`Layout`] and [`super::model::Model`]) are derived from
//! it, so the description and the behaviour cannot disagree.
//!
//! Value references:
//! * FMI 3: the index of the entry in [`VARIABLES`]; a per-particle entry is one `Float64` array
//!   of fixed dimension N (the case's particle count).
//! * FMI 2: the scalars are numbered consecutively in table order, a per-particle entry expanding
//!   into N scalars `particle[1].x` ... `particle[N].x` (structured names, 1-based).
//!
//! Every parameter and input names the case key it sets ([`VariableSpec::case_key`]), so that a
//! configuration error, which names a case key (`particles[0].radius`), is reported to the
//! importer under the FMU's own name of that value ([`fmu_name_of_case_key`]: `particle[1].radius`
//! in FMI 2, `particle.radius[1]`, element 1 of the array, in FMI 3). The case keys that are not
//! variables, and why, are listed in [`CASE_KEYS_NOT_VARIABLES`].

/// FMI causality of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    /// The independent variable (time).
    Independent,
    /// A case value, fixed after initialization.
    Parameter,
    /// Set by the importer between any two steps.
    Input,
    /// Computed by the FMU.
    Output,
}

impl Causality {
    /// The attribute value in `modelDescription.xml`.
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Independent => "independent",
            Causality::Parameter => "parameter",
            Causality::Input => "input",
            Causality::Output => "output",
        }
    }
}

/// FMI variability of a variable.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    /// Fixed after initialization.
    Fixed,
    /// Changes only at communication points (integers).
    Discrete,
    /// A real-valued time function.
    Continuous,
}

impl Variability {
    /// The attribute value in `modelDescription.xml`.
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Fixed => "fixed",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

/// The value type: FMI 2 `Real`/`Integer`/`Boolean`/`String`, FMI 3
/// `Float64`/`Int64`/`Boolean`/`String`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ValueType {
    /// 64-bit floating point.
    Real,
    /// Integer (FMI 2 `Integer`, 32 bits; FMI 3 `Int64`).
    Integer,
    /// Boolean (FMI 2 `fmi2Boolean`, an `int`; FMI 3 `fmi3Boolean`, a C `bool`).
    Boolean,
    /// Text.
    String,
}

/// Which standard's variable names an instance uses in its messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Naming {
    /// FMI 2: one scalar per particle, `particle[i].x` (1-based).
    Fmi2,
    /// FMI 3: one array per quantity, `particle.x`; element i (1-based) is `particle.x[i]`.
    Fmi3,
}

/// What a variable stands for: the key of the get/set dispatch.
#[allow(missing_docs)] // each variant is described by its table entry's `description`
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantity {
    Time,
    FieldAmplitude,
    FieldFrequency,
    DomainWidth,
    DomainHeight,
    DomainCellsPerRadius,
    DomainNx,
    DomainNy,
    FluidPermittivity,
    FluidConductivity,
    FluidViscosity,
    Fidelity,
    SolverElectricTolerance,
    SolverStokesTolerance,
    SolverMaxIterations,
    SolverMaxDisplacementCells,
    SolverMaxGapFraction,
    SolverMaxStep,
    ParticleX0,
    ParticleY0,
    ParticleAngle0,
    ParticleRadius,
    ParticlePermittivity,
    ParticleConductivity,
    X,
    Y,
    Angle,
    U,
    V,
    Omega,
    ForceX,
    ForceY,
    Torque,
    CmRe,
    CmIm,
    PairAngle,
    InternalSteps,
    ActiveContacts,
    DipoleInteractions,
    ModelContactRange,
    ModelContactStrength,
    SolverElectricWarmStart,
    SolverResistanceReuseDistance,
    SolverResistanceReuseGapFraction,
    SolverStokesWarmStart,
    SolverResistanceUpdate,
    SolverSpectralTolerance,
    SolverSpectralMaxOrder,
    SolverMobility,
}

/// One entry of the variable table.
#[derive(Debug, Clone, Copy)]
pub struct VariableSpec {
    /// Name; per-particle entries give the member name (`x`), expanded to `particle[i].x` (FMI 2)
    /// or `particle.x` (FMI 3).
    pub name: &'static str,
    /// One value per particle (true) or a scalar.
    pub per_particle: bool,
    /// Present only when the case has exactly two particles (`pair_angle`).
    pub pair_only: bool,
    /// Dispatch key.
    pub quantity: Quantity,
    /// Causality.
    pub causality: Causality,
    /// Variability.
    pub variability: Variability,
    /// Value type.
    pub value_type: ValueType,
    /// Unit name, one of [`UNITS`], or none.
    pub unit: Option<&'static str>,
    /// Description for the importer's user.
    pub description: &'static str,
    /// The case key this parameter or input sets: the dotted key (`fluid.viscosity`), or for a
    /// per-particle entry the member of `particles[n]` (`radius`). `None` for outputs and time.
    pub case_key: Option<&'static str>,
}

impl VariableSpec {
    /// Whether the variable carries a start value (parameters and inputs: `initial="exact"`).
    pub fn has_start(&self) -> bool {
        matches!(self.causality, Causality::Parameter | Causality::Input)
    }

    /// FMI 2 name of element `i` (0-based) of this entry.
    pub fn fmi2_name(&self, i: usize) -> String {
        if self.per_particle {
            format!("particle[{}].{}", i + 1, self.name)
        } else {
            self.name.to_string()
        }
    }

    /// FMI 3 name of this entry.
    pub fn fmi3_name(&self) -> String {
        if self.per_particle {
            format!("particle.{}", self.name)
        } else {
            self.name.to_string()
        }
    }

    /// The name of element `i` (0-based) of this entry in messages: the FMI 2 scalar
    /// `particle[i+1].x`, or in FMI 3 element `i+1` of the array, `particle.x[i+1]`.
    pub fn element_name(&self, naming: Naming, i: usize) -> String {
        match (naming, self.per_particle) {
            (Naming::Fmi2, _) => self.fmi2_name(i),
            (Naming::Fmi3, true) => format!("particle.{}[{}]", self.name, i + 1),
            (Naming::Fmi3, false) => self.name.to_string(),
        }
    }
}

const fn entry(
    name: &'static str,
    quantity: Quantity,
    causality: Causality,
    value_type: ValueType,
    unit: Option<&'static str>,
    description: &'static str,
) -> VariableSpec {
    let variability = match (causality, value_type) {
        (Causality::Parameter, _) => Variability::Fixed,
        (_, ValueType::Real) => Variability::Continuous,
        _ => Variability::Discrete,
    };
    VariableSpec {
        name,
        per_particle: false,
        pair_only: false,
        quantity,
        causality,
        variability,
        value_type,
        unit,
        description,
        // A parameter or input sets the case key of its name (per-particle: the member of that
        // name, unless `sets_member` says otherwise).
        case_key: match causality {
            Causality::Parameter | Causality::Input => Some(name),
            _ => None,
        },
    }
}

/// A per-particle parameter whose name differs from the member of `particles[n]` it sets.
const fn sets_member(member: &'static str, mut spec: VariableSpec) -> VariableSpec {
    spec.case_key = Some(member);
    spec
}

const fn per_particle(mut spec: VariableSpec) -> VariableSpec {
    spec.per_particle = true;
    spec
}

const fn pair_only(mut spec: VariableSpec) -> VariableSpec {
    spec.pair_only = true;
    spec
}

use Causality::{Independent, Input, Output, Parameter};
use ValueType::{Boolean, Integer, Real, String as Text};

/// The variable table (module docs). Order is the FMI 2 value-reference order; the index is the
/// FMI 3 value reference.
pub const VARIABLES: &[VariableSpec] = &[
    entry("time", Quantity::Time, Independent, Real, Some("s"), "Simulated time"),
    entry(
        "field.amplitude",
        Quantity::FieldAmplitude,
        Input,
        Real,
        Some("V/m"),
        "Peak amplitude E0 of the applied uniform AC field (along y), >= 0",
    ),
    entry(
        "field.frequency",
        Quantity::FieldFrequency,
        Input,
        Real,
        Some("Hz"),
        "Frequency f of the applied field, > 0",
    ),
    entry("domain.width", Quantity::DomainWidth, Parameter, Real, Some("m"), "Box width W (along x)"),
    entry(
        "domain.height",
        Quantity::DomainHeight,
        Parameter,
        Real,
        Some("m"),
        "Box height H (along y, between the electrodes)",
    ),
    entry(
        "domain.cells_per_radius",
        Quantity::DomainCellsPerRadius,
        Parameter,
        Real,
        None,
        "Grid spacing h = a_min / cells_per_radius (0: use domain.nx and domain.ny)",
    ),
    entry(
        "domain.nx",
        Quantity::DomainNx,
        Parameter,
        Integer,
        None,
        "Cells along x (0: derived from domain.cells_per_radius)",
    ),
    entry(
        "domain.ny",
        Quantity::DomainNy,
        Parameter,
        Integer,
        None,
        "Cells along y (0: derived from domain.cells_per_radius)",
    ),
    entry(
        "fluid.relative_permittivity",
        Quantity::FluidPermittivity,
        Parameter,
        Real,
        None,
        "Relative permittivity of the fluid",
    ),
    entry(
        "fluid.conductivity",
        Quantity::FluidConductivity,
        Parameter,
        Real,
        Some("S/m"),
        "Electric conductivity of the fluid",
    ),
    entry(
        "fluid.viscosity",
        Quantity::FluidViscosity,
        Parameter,
        Real,
        Some("Pa.s"),
        "Dynamic viscosity of the fluid",
    ),
    entry(
        "model.fidelity",
        Quantity::Fidelity,
        Parameter,
        Text,
        None,
        "\"dns\" (sharp-interface electric solve, Maxwell stress, immersed-boundary Stokes), \"dipole\" (point dipoles, tabulated drag) or \"spectral\" (the dns physics solved exactly for circles by multipoles)",
    ),
    entry(
        "model.dipole_interactions",
        Quantity::DipoleInteractions,
        Parameter,
        Text,
        None,
        "With model.fidelity = \"dipole\": \"isolated\" (free-space point dipoles, \
         isolated-particle drag) or \"box\" (their images in the electrode box and the \
         first-reflection hydrodynamic interaction)",
    ),
    entry(
        "model.contact_range",
        Quantity::ModelContactRange,
        Parameter,
        Real,
        Some("m"),
        "Range of the short-range contact repulsion: it acts below this surface gap \
         (0: 0.25 x the smallest radius)",
    ),
    entry(
        "model.contact_strength",
        Quantity::ModelContactStrength,
        Parameter,
        Real,
        None,
        "Contact repulsion at zero gap, in units of the DEP force scale eps_f E0^2 a (0: 8)",
    ),
    entry(
        "solver.electric_tolerance",
        Quantity::SolverElectricTolerance,
        Parameter,
        Real,
        None,
        "Relative residual at which the electric solve stops",
    ),
    entry(
        "solver.stokes_tolerance",
        Quantity::SolverStokesTolerance,
        Parameter,
        Real,
        None,
        "Relative residual at which the Stokes solve stops",
    ),
    entry(
        "solver.max_iterations",
        Quantity::SolverMaxIterations,
        Parameter,
        Integer,
        None,
        "Iteration cap of either solver",
    ),
    entry(
        "solver.max_displacement_cells",
        Quantity::SolverMaxDisplacementCells,
        Parameter,
        Real,
        None,
        "Largest particle displacement in one internal step, in grid spacings",
    ),
    entry(
        "solver.max_gap_fraction",
        Quantity::SolverMaxGapFraction,
        Parameter,
        Real,
        None,
        "Largest displacement in one internal step as a fraction of the smallest gap",
    ),
    entry(
        "solver.max_step",
        Quantity::SolverMaxStep,
        Parameter,
        Real,
        Some("s"),
        "Largest internal step (0: no limit)",
    ),
    entry(
        "solver.electric_warm_start",
        Quantity::SolverElectricWarmStart,
        Parameter,
        Boolean,
        None,
        "\"dns\": start each electric solve from the last solution (fewer iterations; the \
         loads then depend on the path at the solver tolerance)",
    ),
    entry(
        "solver.resistance_reuse_distance",
        Quantity::SolverResistanceReuseDistance,
        Parameter,
        Real,
        None,
        "Reuse the resistance matrix while every particle is within this many radii of where \
         it was computed (-1: the fidelity's default)",
    ),
    entry(
        "solver.resistance_reuse_gap_fraction",
        Quantity::SolverResistanceReuseGapFraction,
        Parameter,
        Real,
        None,
        "... and within this fraction of its smallest gap then (-1: the fidelity's default)",
    ),
    entry(
        "solver.stokes_warm_start",
        Quantity::SolverStokesWarmStart,
        Parameter,
        Boolean,
        None,
        "\"dns\": start each Stokes solve of a resistance column from its last solution (the \
         guesses are then part of the saved state)",
    ),
    entry(
        "solver.resistance_update",
        Quantity::SolverResistanceUpdate,
        Parameter,
        Text,
        None,
        "Resistance matrix between two computations: \"quadratic\", \"linear\" \
         (extrapolated along the trajectory) or \"frozen\"",
    ),
    entry(
        "solver.spectral_tolerance",
        Quantity::SolverSpectralTolerance,
        Parameter,
        Real,
        None,
        "\"spectral\": target relative error of the DEP loads and the resistance matrix",
    ),
    entry(
        "solver.spectral_max_order",
        Quantity::SolverSpectralMaxOrder,
        Parameter,
        Integer,
        None,
        "\"spectral\": largest expansion order of a particle",
    ),
    entry(
        "solver.mobility",
        Quantity::SolverMobility,
        Parameter,
        Text,
        None,
        "Velocities from the loads: \"resistance\" (through the grand resistance matrix), \
         \"direct\" (\"spectral\": one solve for the velocities, without forming the matrix) \
         or \"auto\" (\"direct\" for \"spectral\", else \"resistance\")",
    ),
    per_particle(sets_member(
        "x",
        entry(
            "x0",
            Quantity::ParticleX0,
            Parameter,
            Real,
            Some("m"),
            "Initial centre x",
        ),
    )),
    per_particle(sets_member(
        "y",
        entry(
            "y0",
            Quantity::ParticleY0,
            Parameter,
            Real,
            Some("m"),
            "Initial centre y",
        ),
    )),
    per_particle(sets_member(
        "angle",
        entry(
            "angle0",
            Quantity::ParticleAngle0,
            Parameter,
            Real,
            Some("rad"),
            "Initial orientation, counter-clockwise",
        ),
    )),
    per_particle(entry(
        "radius",
        Quantity::ParticleRadius,
        Parameter,
        Real,
        Some("m"),
        "Radius",
    )),
    per_particle(entry(
        "relative_permittivity",
        Quantity::ParticlePermittivity,
        Parameter,
        Real,
        None,
        "Relative permittivity of the particle",
    )),
    per_particle(entry(
        "conductivity",
        Quantity::ParticleConductivity,
        Parameter,
        Real,
        Some("S/m"),
        "Electric conductivity of the particle",
    )),
    per_particle(entry("x", Quantity::X, Output, Real, Some("m"), "Centre x")),
    per_particle(entry("y", Quantity::Y, Output, Real, Some("m"), "Centre y")),
    per_particle(entry(
        "angle",
        Quantity::Angle,
        Output,
        Real,
        Some("rad"),
        "Orientation, counter-clockwise, integrated from the angular velocity",
    )),
    per_particle(entry("u", Quantity::U, Output, Real, Some("m/s"), "Velocity x")),
    per_particle(entry("v", Quantity::V, Output, Real, Some("m/s"), "Velocity y")),
    per_particle(entry(
        "omega",
        Quantity::Omega,
        Output,
        Real,
        Some("rad/s"),
        "Angular velocity",
    )),
    per_particle(entry(
        "force_x",
        Quantity::ForceX,
        Output,
        Real,
        Some("N/m"),
        "Time-averaged DEP force x per unit length",
    )),
    per_particle(entry(
        "force_y",
        Quantity::ForceY,
        Output,
        Real,
        Some("N/m"),
        "Time-averaged DEP force y per unit length",
    )),
    per_particle(entry(
        "torque",
        Quantity::Torque,
        Output,
        Real,
        Some("N"),
        "Time-averaged DEP torque per unit length",
    )),
    per_particle(entry(
        "cm_re",
        Quantity::CmRe,
        Output,
        Real,
        None,
        "Real part of the Clausius-Mossotti factor K at the current frequency",
    )),
    per_particle(entry(
        "cm_im",
        Quantity::CmIm,
        Output,
        Real,
        None,
        "Imaginary part of the Clausius-Mossotti factor K",
    )),
    pair_only(entry(
        "pair_angle",
        Quantity::PairAngle,
        Output,
        Real,
        Some("deg"),
        "Angle (0 to 90 degrees) between the line of centres and the field direction",
    )),
    entry(
        "diagnostics.internal_steps",
        Quantity::InternalSteps,
        Output,
        Integer,
        None,
        "Internal steps taken since the start",
    ),
    entry(
        "diagnostics.active_contacts",
        Quantity::ActiveContacts,
        Output,
        Integer,
        None,
        "Particle-particle and particle-wall pairs within the contact range (model.contact_range)",
    ),
];

/// Case keys that are not FMU variables, with the reason. Every other key of a case is a
/// parameter or an input (checked by a test against the serde fields of the configuration).
pub const CASE_KEYS_NOT_VARIABLES: &[(&str, &str)] = &[
    (
        "run.duration",
        "the importer chooses the stop time; the case value is the DefaultExperiment's stopTime",
    ),
    (
        "run.output_interval",
        "the importer chooses the communication steps; the case value is the \
         DefaultExperiment's stepSize",
    ),
];

/// The FMU's name for the value of case key `key` (as named by [`crate::error::Error::Config`]):
/// a scalar key is its own variable name; `particles[n].member` is element `n` of the
/// per-particle variable that sets `member` (`particle[n+1].radius`, `particle.radius[n+1]`);
/// `particles[n]` alone is particle `n + 1` (`particle[n+1]`, `particle.*[n+1]`). `None` for a
/// key that is no variable (see [`CASE_KEYS_NOT_VARIABLES`]) or not a key.
pub fn fmu_name_of_case_key(naming: Naming, key: &str) -> Option<String> {
    if let Some(rest) = key.strip_prefix("particles[") {
        let close = rest.find(']')?;
        let n: usize = rest[..close].parse().ok()?;
        let member = &rest[close + 1..];
        if member.is_empty() {
            return Some(match naming {
                Naming::Fmi2 => format!("particle[{}]", n + 1),
                Naming::Fmi3 => format!("particle.*[{}]", n + 1),
            });
        }
        let member = member.strip_prefix('.')?;
        return VARIABLES
            .iter()
            .find(|s| s.per_particle && s.case_key == Some(member))
            .map(|s| s.element_name(naming, n));
    }
    VARIABLES
        .iter()
        .find(|s| !s.per_particle && s.case_key == Some(key))
        .map(|s| s.name.to_string())
}

/// `text` with every case key of a particle in it (`particles[0]`, `particles[0].radius`)
/// replaced by the FMU's name for it ([`fmu_name_of_case_key`]): the messages of the case
/// validation name particles by their 0-based keys.
pub fn rename_case_keys(naming: Naming, text: &str) -> String {
    const PREFIX: &str = "particles[";
    let mut out = String::with_capacity(text.len() + 16);
    let mut rest = text;
    while let Some(at) = rest.find(PREFIX) {
        out.push_str(&rest[..at]);
        let tail = &rest[at..];
        let digits = tail[PREFIX.len()..]
            .bytes()
            .take_while(u8::is_ascii_digit)
            .count();
        let close = PREFIX.len() + digits;
        if digits == 0 || tail.as_bytes().get(close) != Some(&b']') {
            out.push_str(PREFIX);
            rest = &tail[PREFIX.len()..];
            continue;
        }
        let particle = &tail[..=close];
        let member_len = match tail.as_bytes().get(close + 1) {
            Some(b'.') => tail[close + 2..]
                .bytes()
                .take_while(|b| b.is_ascii_lowercase() || b.is_ascii_digit() || *b == b'_')
                .count(),
            _ => 0,
        };
        let with_member = &tail[..close + 1 + if member_len > 0 { 1 + member_len } else { 0 }];
        let (key, name) = match fmu_name_of_case_key(naming, with_member) {
            Some(name) => (with_member, name),
            None => (
                particle,
                fmu_name_of_case_key(naming, particle).expect("particles[n] always maps"),
            ),
        };
        out.push_str(&name);
        rest = &tail[key.len()..];
    }
    out.push_str(rest);
    out
}

/// A fingerprint of the variable table (names, kinds and types in value-reference order), part
/// of the instantiation token: a binary whose table differs from the one a model description
/// was written from refuses it, instead of serving other variables under its value references.
pub fn table_signature() -> String {
    let mut s = String::new();
    for v in VARIABLES {
        s.push_str(v.name);
        s.push(if v.per_particle { '*' } else { ' ' });
        s.push_str(v.causality.as_str());
        s.push_str(match v.value_type {
            ValueType::Real => " r;",
            ValueType::Integer => " i;",
            ValueType::Boolean => " b;",
            ValueType::String => " s;",
        });
    }
    s
}

/// A unit of the `UnitDefinitions`: name, SI base-unit exponents, factor to the base units.
#[derive(Debug, Clone, Copy)]
pub struct UnitSpec {
    /// Unit name as used in `unit="..."`.
    pub name: &'static str,
    /// Exponents of kg, m, s, A, K, mol, cd, rad.
    pub exponents: [i32; 8],
    /// `value_SI = factor * value`.
    pub factor: f64,
}

/// Base-unit names in the order of [`UnitSpec::exponents`].
pub const BASE_UNITS: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

/// Every unit that a variable uses. V = kg m^2 s^-3 A^-1, S = kg^-1 m^-2 s^3 A^2.
pub const UNITS: &[UnitSpec] = &[
    UnitSpec {
        name: "s",
        exponents: [0, 0, 1, 0, 0, 0, 0, 0],
        factor: 1.0,
    },
    UnitSpec {
        name: "V/m",
        exponents: [1, 1, -3, -1, 0, 0, 0, 0],
        factor: 1.0,
    },
    UnitSpec {
        name: "Hz",
        exponents: [0, 0, -1, 0, 0, 0, 0, 0],
        factor: 1.0,
    },
    UnitSpec {
        name: "m",
        exponents: [0, 1, 0, 0, 0, 0, 0, 0],
        factor: 1.0,
    },
    UnitSpec {
        name: "m/s",
        exponents: [0, 1, -1, 0, 0, 0, 0, 0],
        factor: 1.0,
    },
    UnitSpec {
        name: "rad",
        exponents: [0, 0, 0, 0, 0, 0, 0, 1],
        factor: 1.0,
    },
    UnitSpec {
        name: "rad/s",
        exponents: [0, 0, -1, 0, 0, 0, 0, 1],
        factor: 1.0,
    },
    UnitSpec {
        name: "deg",
        exponents: [0, 0, 0, 0, 0, 0, 0, 1],
        factor: std::f64::consts::PI / 180.0,
    },
    UnitSpec {
        name: "N/m",
        exponents: [1, 0, -2, 0, 0, 0, 0, 0],
        factor: 1.0,
    },
    UnitSpec {
        name: "N",
        exponents: [1, 1, -2, 0, 0, 0, 0, 0],
        factor: 1.0,
    },
    UnitSpec {
        name: "S/m",
        exponents: [-1, -3, 3, 2, 0, 0, 0, 0],
        factor: 1.0,
    },
    UnitSpec {
        name: "Pa.s",
        exponents: [1, -1, -1, 0, 0, 0, 0, 0],
        factor: 1.0,
    },
];

/// Log categories declared in both model descriptions: (name, description).
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logStatusError",
        "Errors (always reported, even with logging off)",
    ),
    ("logStatusWarning", "Warnings"),
    ("logCalls", "Calls of FMI functions and their arguments"),
    (
        "logStep",
        "Communication steps: internal steps taken, time reached",
    ),
];

/// Index of a log category in [`LOG_CATEGORIES`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogCategory {
    /// `logStatusError`.
    Error = 0,
    /// `logStatusWarning`.
    Warning = 1,
    /// `logCalls`.
    Calls = 2,
    /// `logStep`.
    Step = 3,
}

impl LogCategory {
    /// The declared name.
    pub fn name(self) -> &'static str {
        LOG_CATEGORIES[self as usize].0
    }
}

/// One FMI 2 scalar: which table entry and which element of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Scalar {
    /// Index into [`VARIABLES`] (also the FMI 3 value reference).
    pub entry: usize,
    /// Element (particle index, 0-based; 0 for scalars).
    pub element: usize,
}

/// The variables of an FMU for a given particle count: which table entries are present and the
/// FMI 2 scalar numbering.
#[derive(Debug, Clone, PartialEq)]
pub struct Layout {
    particle_count: usize,
    fmi2: Vec<Scalar>,
}

impl Layout {
    /// The layout for `particle_count` particles.
    pub fn new(particle_count: usize) -> Self {
        let mut fmi2 = Vec::new();
        for (entry, spec) in VARIABLES.iter().enumerate() {
            if spec.pair_only && particle_count != 2 {
                continue;
            }
            let count = if spec.per_particle { particle_count } else { 1 };
            fmi2.extend((0..count).map(|element| Scalar { entry, element }));
        }
        Layout {
            particle_count,
            fmi2,
        }
    }

    /// Particle count N.
    pub fn particle_count(&self) -> usize {
        self.particle_count
    }

    /// Whether table entry `entry` exists in this FMU.
    pub fn has_entry(&self, entry: usize) -> bool {
        VARIABLES
            .get(entry)
            .is_some_and(|s| !(s.pair_only && self.particle_count != 2))
    }

    /// Number of elements of table entry `entry` (N for per-particle entries, else 1).
    pub fn len(&self, entry: usize) -> usize {
        if VARIABLES[entry].per_particle {
            self.particle_count
        } else {
            1
        }
    }

    /// FMI 2 scalars in value-reference order.
    pub fn fmi2_scalars(&self) -> &[Scalar] {
        &self.fmi2
    }

    /// The FMI 2 scalar with value reference `vr`.
    pub fn fmi2_scalar(&self, vr: u32) -> Option<Scalar> {
        self.fmi2.get(vr as usize).copied()
    }

    /// The FMI 3 entry with value reference `vr`, when present.
    pub fn fmi3_entry(&self, vr: u32) -> Option<usize> {
        let entry = vr as usize;
        self.has_entry(entry).then_some(entry)
    }

    /// Present table entries with their index.
    pub fn entries(&self) -> impl Iterator<Item = (usize, &'static VariableSpec)> + '_ {
        VARIABLES
            .iter()
            .enumerate()
            .filter(|(i, _)| self.has_entry(*i))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_unit_used_is_defined_and_names_are_unique() {
        for v in VARIABLES {
            if let Some(u) = v.unit {
                assert!(
                    UNITS.iter().any(|d| d.name == u),
                    "unit {u} of {} undefined",
                    v.name
                );
            }
        }
        let layout = Layout::new(3);
        let mut names: Vec<String> = layout
            .fmi2_scalars()
            .iter()
            .map(|s| VARIABLES[s.entry].fmi2_name(s.element))
            .collect();
        let n = names.len();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), n);
    }

    /// The serde fields of a section of the case file, read from serde's own "unknown field"
    /// error (`deny_unknown_fields` lists every field it expects), so that the list follows
    /// `src/config.rs` without a copy of it. `section` is a TOML header (`[domain]`,
    /// `[[particles]]`) or empty for the top level.
    fn serde_fields(section: &str) -> Vec<String> {
        let text = format!("{section}\nnot_a_case_key = 1\n");
        let e = crate::config::CaseConfig::from_toml_str(&text)
            .unwrap_err()
            .to_string();
        let expected = e
            .split("expected one of ")
            .nth(1)
            .or_else(|| e.split("expected ").nth(1))
            .unwrap_or_else(|| panic!("no field list in {e}"));
        expected
            .split('`')
            .skip(1)
            .step_by(2)
            .map(str::to_string)
            .collect()
    }

    /// Every case key, `particles[n].member` written `particles.member`.
    fn case_keys() -> Vec<String> {
        let mut keys = Vec::new();
        for section in serde_fields("") {
            let header = if section == "particles" {
                "[[particles]]".to_string()
            } else {
                format!("[{section}]")
            };
            keys.extend(
                serde_fields(&header)
                    .into_iter()
                    .map(|k| format!("{section}.{k}")),
            );
        }
        keys
    }

    #[test]
    fn every_case_key_is_a_variable_or_documented_as_none() {
        let keys = case_keys();
        assert!(keys.len() > 25 && keys.contains(&"particles.radius".to_string()));
        let mapped: Vec<String> = VARIABLES
            .iter()
            .filter_map(|v| {
                v.case_key.map(|k| {
                    if v.per_particle {
                        format!("particles.{k}")
                    } else {
                        k.to_string()
                    }
                })
            })
            .collect();
        for key in &keys {
            let documented = CASE_KEYS_NOT_VARIABLES.iter().any(|(k, _)| k == key);
            assert!(
                mapped.contains(key) != documented,
                "case key {key}: variable {}, documented as none {documented}",
                mapped.contains(key)
            );
        }
        let documented = CASE_KEYS_NOT_VARIABLES.iter().map(|(k, _)| k.to_string());
        for key in mapped.iter().cloned().chain(documented) {
            assert!(keys.contains(&key), "{key} is not a case key");
        }
    }

    #[test]
    fn case_keys_are_renamed_to_one_based_fmu_names() {
        use Naming::{Fmi2, Fmi3};
        assert_eq!(
            fmu_name_of_case_key(Fmi2, "particles[0].radius").as_deref(),
            Some("particle[1].radius")
        );
        assert_eq!(
            fmu_name_of_case_key(Fmi3, "particles[0].radius").as_deref(),
            Some("particle.radius[1]")
        );
        assert_eq!(
            fmu_name_of_case_key(Fmi2, "particles[2].x").as_deref(),
            Some("particle[3].x0")
        );
        assert_eq!(
            fmu_name_of_case_key(Fmi3, "particles[1].angle").as_deref(),
            Some("particle.angle0[2]")
        );
        assert_eq!(
            fmu_name_of_case_key(Fmi3, "fluid.viscosity").as_deref(),
            Some("fluid.viscosity")
        );
        assert_eq!(fmu_name_of_case_key(Fmi2, "run.duration"), None);
        assert_eq!(fmu_name_of_case_key(Fmi2, "domain"), None);
        assert_eq!(
            rename_case_keys(Fmi2, "`particles[0]` and `particles[11]` overlap"),
            "`particle[1]` and `particle[12]` overlap"
        );
        assert_eq!(
            rename_case_keys(Fmi3, "see particles[1].y, particles[x] and particles["),
            "see particle.y0[2], particles[x] and particles["
        );
        assert_eq!(
            rename_case_keys(Fmi3, "particles[0].unknown_member"),
            "particle.*[1].unknown_member"
        );
    }

    #[test]
    fn layout_numbers_fmi2_scalars_consecutively_and_pair_angle_only_for_two() {
        let two = Layout::new(2);
        let three = Layout::new(3);
        let pair = VARIABLES
            .iter()
            .position(|v| v.quantity == Quantity::PairAngle)
            .unwrap();
        assert!(two.has_entry(pair));
        assert!(!three.has_entry(pair));
        assert_eq!(
            two.fmi2_scalar(0),
            Some(Scalar {
                entry: 0,
                element: 0
            })
        );
        let per_particle = VARIABLES.iter().filter(|v| v.per_particle).count();
        let scalars = VARIABLES.iter().filter(|v| !v.per_particle).count();
        assert_eq!(three.fmi2_scalars().len(), scalars - 1 + 3 * per_particle);
        assert_eq!(two.fmi2_scalars().len(), scalars + 2 * per_particle);
        assert_eq!(three.fmi3_entry(pair as u32), None);
    }
}
