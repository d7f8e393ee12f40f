//! The FMI-version-independent instance: state machine, parameters and inputs, get/set dispatch
//! through the variable table, communication steps and FMU states. Safe Rust only; the FMI 2
//! and FMI 3 adapters translate C calls into calls of [`Model`] and its errors into statuses and
//! log messages.

use super::variables::{
    fmu_name_of_case_key, rename_case_keys, Causality, Layout, LogCategory, Naming, Quantity,
    ValueType, VARIABLES,
};
use crate::config::{
    validate_field, Case, CaseConfig, DipoleInteractions, Fidelity, MobilitySolve, ResistanceUpdate,
};
use crate::coupling::Simulation;
use crate::error::Error;

/// FMI status codes, equal in FMI 2 and FMI 3.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// All well.
    Ok = 0,
    /// Something questionable, the call succeeded.
    Warning = 1,
    /// The call was not carried out, the instance is unchanged.
    Discard = 2,
    /// The call failed; the instance may be rolled back with a saved FMU state or freed.
    Error = 3,
    /// The instance is unusable.
    Fatal = 4,
}

/// What went wrong in a call: the status to return and the message to log.
pub type CallResult<T> = Result<T, String>;

/// The life cycle of an instance (FMI 2 section 4.2.4, FMI 3 section 4.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase {
    /// After instantiation: parameters and inputs may be set.
    Instantiated,
    /// Initialization mode: parameters may still be set; outputs are computed from them.
    Initialization,
    /// Step mode (FMI 2 "stepComplete"): the case is fixed, steps may be taken.
    Step,
    /// A step failed: only getters, FMU-state functions, reset, terminate and free are allowed.
    Failed,
    /// After terminate.
    Terminated,
}

/// Receives the instance's log messages: status, category name, message.
pub type LogFn = Box<dyn Fn(Status, &'static str, &str)>;

/// A snapshot of an instance (an FMI "FMU state").
#[derive(Debug, Clone)]
pub struct SavedState {
    phase: Phase,
    start_time: f64,
    comm_time: f64,
    config: CaseConfig,
    sim: Option<Simulation>,
}

/// Magic bytes that open a serialized FMU state.
const STATE_MAGIC: &[u8; 8] = b"ACDEPFMU";
/// Version of the serialized FMU-state layout; bump on any change.
const STATE_FORMAT_VERSION: u32 = 1;

/// One FMU instance.
pub struct Model {
    instance_name: String,
    token: String,
    /// Whose variable names the messages use.
    naming: Naming,
    layout: Layout,
    log: LogFn,
    logging_on: bool,
    categories: [bool; super::variables::LOG_CATEGORIES.len()],
    base_config: CaseConfig,
    config: CaseConfig,
    phase: Phase,
    start_time: f64,
    comm_time: f64,
    sim: Option<Simulation>,
    /// The last string read by getString, NUL-terminated (valid until the next call).
    string_value: std::ffi::CString,
}

/// The instantiation token (FMI 2 `guid`, FMI 3 `instantiationToken`) of an FMU whose
/// `resources/case.toml` holds `case_text`: a 128-bit FNV-1a hash of the crate version, the
/// variable table ([`super::variables::table_signature`]) and the case text, written as a GUID,
/// so that a binary refuses a description of another case or of another variable table.
pub fn instantiation_token(case_text: &str) -> String {
    // FNV-1a, 128-bit variant (offset basis and prime from the FNV reference).
    let mut hash: u128 = 0x6c62272e07bb014262b821756295c58d;
    const PRIME: u128 = 0x0000000001000000000000000000013B;
    let table = super::variables::table_signature();
    for byte in crate::VERSION
        .bytes()
        .chain(std::iter::once(0u8))
        .chain(table.bytes())
        .chain(std::iter::once(0u8))
        .chain(case_text.bytes())
    {
        hash ^= u128::from(byte);
        hash = hash.wrapping_mul(PRIME);
    }
    let h = format!("{hash:032x}");
    format!(
        "{{{}-{}-{}-{}-{}}}",
        &h[0..8],
        &h[8..12],
        &h[12..16],
        &h[16..20],
        &h[20..32]
    )
}

/// Reads `case.toml` from the resources directory `dir`. When `dir` is `None` (no resources
/// given) the built-in default case is used if `token` is the default FMU's token.
pub fn load_case(dir: Option<&std::path::Path>, token: &str) -> CallResult<(String, CaseConfig)> {
    let text = match dir {
        Some(dir) => {
            let path = dir.join("case.toml");
            std::fs::read_to_string(&path).map_err(|e| {
                format!(
                    "cannot read the FMU's case file {}: {e} (the FMU's resources folder is \
                     missing or incomplete)",
                    path.display()
                )
            })?
        }
        None => {
            let default = CaseConfig::default_case().to_toml_string();
            if instantiation_token(&default) != token {
                return Err(
                    "no resource location was given and this FMU is not the default-case \
                            FMU: its case file resources/case.toml is needed"
                        .into(),
                );
            }
            default
        }
    };
    let found = instantiation_token(&text);
    if found != token {
        return Err(format!(
            "instantiation token {token} does not match the FMU's resources (case file gives \
             {found}): the modelDescription.xml and resources/case.toml are from different FMUs"
        ));
    }
    let config = CaseConfig::from_toml_str(&text).map_err(|e| e.to_string())?;
    Ok((text, config))
}

/// The case file's spelling of an enumerated case value (serde's, so that a new variant needs
/// no change here).
fn variant_name<T: serde::Serialize>(value: &T) -> String {
    match serde_json::to_value(value) {
        Ok(serde_json::Value::String(s)) => s,
        _ => String::new(),
    }
}

/// An enumerated case value from its case-file spelling, by serde (the error lists the accepted
/// values).
fn parse_variant<T: serde::de::DeserializeOwned>(name: &str, value: &str) -> CallResult<T> {
    T::deserialize(serde::de::value::StrDeserializer::<serde::de::value::Error>::new(value))
        .map_err(|e| format!("\"{value}\" is not accepted for `{name}`: {e}"))
}

fn opt_to_real(v: Option<f64>) -> f64 {
    v.unwrap_or(0.0)
}

/// An optional case value whose absence means "the fidelity's default", as an FMU real: -1.
const FIDELITY_DEFAULT: f64 = -1.0;

fn default_to_real(v: Option<f64>) -> f64 {
    v.unwrap_or(FIDELITY_DEFAULT)
}

fn real_to_default(name: &str, v: f64) -> CallResult<Option<f64>> {
    if v == FIDELITY_DEFAULT {
        Ok(None)
    } else if v.is_finite() && v >= 0.0 {
        Ok(Some(v))
    } else {
        Err(format!(
            "{v} is not accepted for `{name}`: must be a finite number >= 0, or -1 for the \
             fidelity's default"
        ))
    }
}

fn real_to_opt(name: &str, v: f64) -> CallResult<Option<f64>> {
    if !v.is_finite() || v < 0.0 {
        return Err(format!(
            "{v} is not accepted for `{name}`: must be a finite number >= 0 (0: not set)"
        ));
    }
    Ok((v != 0.0).then_some(v))
}

fn finite(name: &str, v: f64) -> CallResult<f64> {
    if v.is_finite() {
        Ok(v)
    } else {
        Err(format!("{v} is not accepted for `{name}`: must be finite"))
    }
}

/// Reads parameter or input `q` (element `i`) from a configuration: also the start values.
pub fn config_real(config: &CaseConfig, q: Quantity, i: usize) -> Option<f64> {
    let p = config.particles.get(i);
    Some(match q {
        Quantity::FieldAmplitude => config.field.amplitude,
        Quantity::FieldFrequency => config.field.frequency,
        Quantity::DomainWidth => config.domain.width,
        Quantity::DomainHeight => config.domain.height,
        Quantity::DomainCellsPerRadius => opt_to_real(config.domain.cells_per_radius),
        Quantity::FluidPermittivity => config.fluid.relative_permittivity,
        Quantity::FluidConductivity => config.fluid.conductivity,
        Quantity::FluidViscosity => config.fluid.viscosity,
        Quantity::SolverElectricTolerance => config.solver.electric_tolerance,
        Quantity::SolverStokesTolerance => config.solver.stokes_tolerance,
        Quantity::SolverMaxDisplacementCells => config.solver.max_displacement_cells,
        Quantity::SolverMaxGapFraction => config.solver.max_gap_fraction,
        Quantity::SolverMaxStep => opt_to_real(config.solver.max_step),
        Quantity::SolverResistanceReuseDistance => {
            default_to_real(config.solver.resistance_reuse_distance)
        }
        Quantity::SolverResistanceReuseGapFraction => {
            default_to_real(config.solver.resistance_reuse_gap_fraction)
        }
        Quantity::SolverSpectralTolerance => config.solver.spectral_tolerance,
        Quantity::ModelContactRange => opt_to_real(config.model.contact_range),
        Quantity::ModelContactStrength => opt_to_real(config.model.contact_strength),
        Quantity::ParticleX0 => p?.x,
        Quantity::ParticleY0 => p?.y,
        Quantity::ParticleAngle0 => p?.angle,
        Quantity::ParticleRadius => p?.radius,
        Quantity::ParticlePermittivity => p?.relative_permittivity,
        Quantity::ParticleConductivity => p?.conductivity,
        _ => return None,
    })
}

/// Reads integer parameter `q` from a configuration: also the start values.
pub fn config_integer(config: &CaseConfig, q: Quantity) -> Option<i64> {
    let clamp = |v: usize| i64::try_from(v).unwrap_or(i64::MAX);
    Some(match q {
        Quantity::DomainNx => clamp(config.domain.nx.unwrap_or(0)),
        Quantity::DomainNy => clamp(config.domain.ny.unwrap_or(0)),
        Quantity::SolverMaxIterations => clamp(config.solver.max_iterations),
        Quantity::SolverSpectralMaxOrder => clamp(config.solver.spectral_max_order),
        _ => return None,
    })
}

/// Reads Boolean parameter `q` from a configuration: also the start values.
pub fn config_boolean(config: &CaseConfig, q: Quantity) -> Option<bool> {
    match q {
        Quantity::SolverElectricWarmStart => Some(config.solver.electric_warm_start),
        Quantity::SolverStokesWarmStart => Some(config.solver.stokes_warm_start),
        _ => None,
    }
}

/// Reads string parameter `q` from a configuration: also the start values.
pub fn config_string(config: &CaseConfig, q: Quantity) -> Option<String> {
    match q {
        Quantity::Fidelity => Some(variant_name(&config.model.fidelity)),
        Quantity::DipoleInteractions => Some(variant_name(&config.model.dipole_interactions)),
        Quantity::SolverResistanceUpdate => Some(variant_name(&config.solver.resistance_update)),
        Quantity::SolverMobility => Some(variant_name(&config.solver.mobility)),
        _ => None,
    }
}

/// A kernel error as the FMU reports it: the case keys it names (`particles[0].radius`) become
/// the FMU's variable names (`particle[1].radius` in FMI 2, `particle.radius[1]` in FMI 3).
pub fn fmu_message(naming: Naming, e: &Error) -> String {
    match e {
        Error::Config { key, message } => {
            let message = rename_case_keys(naming, message);
            match fmu_name_of_case_key(naming, key) {
                Some(name) => format!("invalid value of `{name}`: {message}"),
                None if key.is_empty() => format!("invalid case: {message}"),
                None => format!(
                    "invalid case value `{key}` (not an FMU variable; from resources/case.toml): \
                     {message}"
                ),
            }
        }
        other => rename_case_keys(naming, &other.to_string()),
    }
}

impl Model {
    /// A new instance of the FMU whose case is `config` (read from its resources) and whose
    /// token is `token`; its messages name variables as `naming`'s standard does.
    pub fn new(
        instance_name: &str,
        token: &str,
        config: CaseConfig,
        naming: Naming,
        log: LogFn,
    ) -> Self {
        let layout = Layout::new(config.particles.len());
        Model {
            instance_name: instance_name.to_string(),
            token: token.to_string(),
            naming,
            layout,
            log,
            logging_on: false,
            categories: [true; super::variables::LOG_CATEGORIES.len()],
            base_config: config.clone(),
            config,
            phase: Phase::Instantiated,
            start_time: 0.0,
            comm_time: 0.0,
            sim: None,
            string_value: std::ffi::CString::default(),
        }
    }

    /// The message of a kernel error, in this FMU's variable names ([`fmu_message`]).
    fn message(&self, e: &Error) -> String {
        fmu_message(self.naming, e)
    }

    /// This FMU's name of element `element` of table entry `spec`.
    fn name_of(&self, spec: &super::variables::VariableSpec, element: usize) -> String {
        spec.element_name(self.naming, element)
    }

    /// The instance name given at instantiation.
    pub fn instance_name(&self) -> &str {
        &self.instance_name
    }

    /// The variable layout of this FMU.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Communication time reached (s).
    pub fn time(&self) -> f64 {
        self.comm_time
    }

    /// Logs `message`. Errors are always passed on; other messages only with logging on and
    /// their category enabled.
    pub fn log(&self, status: Status, category: LogCategory, message: &str) {
        let always = matches!(status, Status::Error | Status::Fatal);
        if always || (self.logging_on && self.categories[category as usize]) {
            (self.log)(status, category.name(), message);
        }
    }

    /// Logs a failed call under `logStatusError` and returns [`Status::Error`].
    pub fn fail(&self, function: &str, message: &str) -> Status {
        self.log(
            Status::Error,
            LogCategory::Error,
            &format!("{function}: {message}"),
        );
        Status::Error
    }

    /// Logs a call under `logCalls` (only built when that category is on).
    pub fn trace(&self, message: impl FnOnce() -> String) {
        if self.logging_on && self.categories[LogCategory::Calls as usize] {
            self.log(Status::Ok, LogCategory::Calls, &message());
        }
    }

    /// fmi*SetDebugLogging: logging on/off, for the named categories (all when none given).
    pub fn set_debug_logging(&mut self, on: bool, categories: &[String]) -> CallResult<()> {
        if categories.is_empty() {
            self.logging_on = on;
            self.categories = [on; super::variables::LOG_CATEGORIES.len()];
            return Ok(());
        }
        for name in categories {
            let index = super::variables::LOG_CATEGORIES
                .iter()
                .position(|(n, _)| n == name)
                .ok_or_else(|| {
                    format!(
                        "unknown log category `{name}`; declared: {}",
                        super::variables::LOG_CATEGORIES
                            .iter()
                            .map(|(n, _)| *n)
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                })?;
            self.categories[index] = on;
        }
        self.logging_on = self.categories.iter().any(|&c| c);
        Ok(())
    }

    fn require(&self, allowed: &[Phase], what: &str) -> CallResult<()> {
        if allowed.contains(&self.phase) {
            Ok(())
        } else {
            Err(format!(
                "{what} is not allowed in the {:?} state (allowed in: {:?})",
                self.phase, allowed
            ))
        }
    }

    /// Sets the experiment's start time (FMI 2 setupExperiment, FMI 3 enterInitializationMode).
    /// The stop time is not used: the FMU can step to any time.
    pub fn setup_experiment(&mut self, start_time: f64) -> CallResult<()> {
        self.require(&[Phase::Instantiated], "setting up the experiment")?;
        if !start_time.is_finite() {
            return Err(format!("start time {start_time} s must be finite"));
        }
        self.start_time = start_time;
        self.comm_time = start_time;
        Ok(())
    }

    /// Enter initialization mode.
    pub fn enter_initialization(&mut self) -> CallResult<()> {
        self.require(&[Phase::Instantiated], "entering initialization mode")?;
        self.phase = Phase::Initialization;
        Ok(())
    }

    /// Builds the simulation from the current parameters if there is none.
    fn ensure_simulation(&mut self) -> CallResult<&mut Simulation> {
        if self.sim.is_none() {
            let case = Case::new(self.config.clone()).map_err(|e| self.message(&e))?;
            self.sim = Some(Simulation::new(case).map_err(|e| self.message(&e))?);
        }
        Ok(self.sim.as_mut().expect("just built"))
    }

    /// Leave initialization mode: the case is validated and fixed, the simulation built.
    pub fn exit_initialization(&mut self) -> CallResult<()> {
        self.require(&[Phase::Initialization], "exiting initialization mode")?;
        self.ensure_simulation()?;
        self.phase = Phase::Step;
        Ok(())
    }

    /// Terminate.
    pub fn terminate(&mut self) -> CallResult<()> {
        self.require(&[Phase::Step, Phase::Failed], "terminating")?;
        self.phase = Phase::Terminated;
        Ok(())
    }

    /// Reset to the state after instantiation (case values back to the FMU's start values).
    pub fn reset(&mut self) {
        self.config = self.base_config.clone();
        self.sim = None;
        self.phase = Phase::Instantiated;
        self.start_time = 0.0;
        self.comm_time = 0.0;
    }

    fn spec_check(
        &self,
        entry: usize,
        element: usize,
    ) -> CallResult<&'static super::variables::VariableSpec> {
        if !self.layout.has_entry(entry) || element >= self.layout.len(entry) {
            return Err(format!("no variable {entry}[{element}] in this FMU"));
        }
        Ok(&VARIABLES[entry])
    }

    fn outputs_ready(&mut self, name: &str) -> CallResult<&Simulation> {
        match self.phase {
            Phase::Instantiated => Err(format!(
                "output `{name}` is available from initialization mode on"
            )),
            _ => {
                let sim = self.ensure_simulation()?;
                Ok(&*sim)
            }
        }
    }

    /// Value of real variable (entry, element).
    pub fn get_real(&mut self, entry: usize, element: usize) -> CallResult<f64> {
        let spec = self.spec_check(entry, element)?;
        if spec.value_type != ValueType::Real {
            return Err(format!(
                "`{}` is not a Real/Float64 variable",
                self.name_of(spec, element)
            ));
        }
        if let Some(v) = config_real(&self.config, spec.quantity, element) {
            return Ok(v);
        }
        if spec.quantity == Quantity::Time {
            return Ok(self.comm_time);
        }
        let name = self.name_of(spec, element);
        let sim = self.outputs_ready(&name)?;
        let p = sim.particles().get(element).copied().unwrap_or_default();
        Ok(match spec.quantity {
            Quantity::X => p.x,
            Quantity::Y => p.y,
            Quantity::Angle => p.angle,
            Quantity::U => p.u,
            Quantity::V => p.v,
            Quantity::Omega => p.omega,
            Quantity::ForceX => p.force_x,
            Quantity::ForceY => p.force_y,
            Quantity::Torque => p.torque,
            Quantity::CmRe => p.cm_re,
            Quantity::CmIm => p.cm_im,
            Quantity::PairAngle => sim.pair_angle_degrees().unwrap_or(0.0),
            q => return Err(format!("no real value for {q:?}")),
        })
    }

    /// Value of integer variable (entry, element).
    pub fn get_integer(&mut self, entry: usize, element: usize) -> CallResult<i64> {
        let spec = self.spec_check(entry, element)?;
        let name = self.name_of(spec, element);
        if spec.value_type != ValueType::Integer {
            return Err(format!("`{name}` is not an Integer/Int64 variable"));
        }
        if let Some(v) = config_integer(&self.config, spec.quantity) {
            return Ok(v);
        }
        let sim = self.outputs_ready(&name)?;
        match spec.quantity {
            Quantity::InternalSteps => Ok(i64::try_from(sim.steps_taken()).unwrap_or(i64::MAX)),
            Quantity::ActiveContacts => {
                Ok(i64::try_from(sim.active_contacts()).unwrap_or(i64::MAX))
            }
            q => Err(format!("no integer value for {q:?}")),
        }
    }

    /// Value of Boolean variable (entry, element).
    pub fn get_boolean(&mut self, entry: usize, element: usize) -> CallResult<bool> {
        let spec = self.spec_check(entry, element)?;
        match config_boolean(&self.config, spec.quantity) {
            Some(v) if spec.value_type == ValueType::Boolean => Ok(v),
            _ => Err(format!(
                "`{}` is not a Boolean variable",
                self.name_of(spec, element)
            )),
        }
    }

    /// Value of string variable (entry, element), NUL-terminated, valid until the next call.
    pub fn get_string(&mut self, entry: usize, element: usize) -> CallResult<&std::ffi::CStr> {
        let spec = self.spec_check(entry, element)?;
        match config_string(&self.config, spec.quantity) {
            Some(s) => {
                self.string_value = c_string(&s);
                Ok(&self.string_value)
            }
            None => Err(format!(
                "`{}` is not a String variable",
                self.name_of(spec, element)
            )),
        }
    }

    /// Checks that (entry) may be set now; returns the spec.
    fn settable(
        &self,
        entry: usize,
        element: usize,
    ) -> CallResult<&'static super::variables::VariableSpec> {
        let spec = self.spec_check(entry, element)?;
        let name = self.name_of(spec, element);
        match spec.causality {
            Causality::Parameter => {
                if !matches!(self.phase, Phase::Instantiated | Phase::Initialization) {
                    return Err(format!(
                        "parameter `{name}` is fixed after initialization: it can be set only \
                         before exitInitializationMode (the FMU is in the {:?} state)",
                        self.phase
                    ));
                }
            }
            Causality::Input => {
                if matches!(self.phase, Phase::Terminated | Phase::Failed) {
                    return Err(format!(
                        "input `{name}` cannot be set in the {:?} state",
                        self.phase
                    ));
                }
            }
            _ => {
                return Err(format!(
                    "`{name}` is an {} and cannot be set",
                    spec.causality.as_str()
                ))
            }
        }
        Ok(spec)
    }

    /// A case value was changed before the end of initialization: rebuild lazily.
    fn config_changed(&mut self) {
        self.sim = None;
    }

    /// Sets real variable (entry, element).
    pub fn set_real(&mut self, entry: usize, element: usize, value: f64) -> CallResult<()> {
        let spec = self.settable(entry, element)?;
        let name = self.name_of(spec, element);
        if spec.value_type != ValueType::Real {
            return Err(format!("`{name}` is not a Real/Float64 variable"));
        }
        let naming = self.naming;
        let c = &mut self.config;
        match spec.quantity {
            Quantity::FieldAmplitude | Quantity::FieldFrequency => {
                let mut field = c.field;
                if spec.quantity == Quantity::FieldAmplitude {
                    field.amplitude = value;
                } else {
                    field.frequency = value;
                }
                validate_field(&field).map_err(|e| fmu_message(naming, &e))?;
                c.field = field;
                return match (self.phase, self.sim.as_mut()) {
                    // Setting an unchanged value is a no-op (importers such as fmpy set every
                    // input before every step); a change takes effect from the next step on.
                    (Phase::Step, Some(sim)) => {
                        if sim.field() == field {
                            Ok(())
                        } else {
                            sim.set_field(field.amplitude, field.frequency)
                                .map_err(|e| fmu_message(naming, &e))
                        }
                    }
                    _ => {
                        self.config_changed();
                        Ok(())
                    }
                };
            }
            Quantity::DomainWidth => c.domain.width = finite(&name, value)?,
            Quantity::DomainHeight => c.domain.height = finite(&name, value)?,
            Quantity::DomainCellsPerRadius => {
                c.domain.cells_per_radius = real_to_opt(&name, value)?
            }
            Quantity::FluidPermittivity => c.fluid.relative_permittivity = finite(&name, value)?,
            Quantity::FluidConductivity => c.fluid.conductivity = finite(&name, value)?,
            Quantity::FluidViscosity => c.fluid.viscosity = finite(&name, value)?,
            Quantity::SolverElectricTolerance => {
                c.solver.electric_tolerance = finite(&name, value)?
            }
            Quantity::SolverStokesTolerance => c.solver.stokes_tolerance = finite(&name, value)?,
            Quantity::SolverMaxDisplacementCells => {
                c.solver.max_displacement_cells = finite(&name, value)?
            }
            Quantity::SolverMaxGapFraction => c.solver.max_gap_fraction = finite(&name, value)?,
            Quantity::SolverMaxStep => c.solver.max_step = real_to_opt(&name, value)?,
            Quantity::SolverResistanceReuseDistance => {
                c.solver.resistance_reuse_distance = real_to_default(&name, value)?
            }
            Quantity::SolverResistanceReuseGapFraction => {
                c.solver.resistance_reuse_gap_fraction = real_to_default(&name, value)?
            }
            Quantity::SolverSpectralTolerance => {
                c.solver.spectral_tolerance = finite(&name, value)?
            }
            Quantity::ModelContactRange => c.model.contact_range = real_to_opt(&name, value)?,
            Quantity::ModelContactStrength => c.model.contact_strength = real_to_opt(&name, value)?,
            q => {
                let value = finite(&name, value)?;
                let p = &mut c.particles[element];
                match q {
                    Quantity::ParticleX0 => p.x = value,
                    Quantity::ParticleY0 => p.y = value,
                    Quantity::ParticleAngle0 => p.angle = value,
                    Quantity::ParticleRadius => p.radius = value,
                    Quantity::ParticlePermittivity => p.relative_permittivity = value,
                    Quantity::ParticleConductivity => p.conductivity = value,
                    _ => return Err(format!("`{name}` cannot be set")),
                }
            }
        }
        self.config_changed();
        Ok(())
    }

    /// Sets integer variable (entry, element).
    pub fn set_integer(&mut self, entry: usize, element: usize, value: i64) -> CallResult<()> {
        let spec = self.settable(entry, element)?;
        let name = self.name_of(spec, element);
        if spec.value_type != ValueType::Integer {
            return Err(format!("`{name}` is not an Integer/Int64 variable"));
        }
        let count = usize::try_from(value)
            .map_err(|_| format!("{value} is not accepted for `{name}`: must be >= 0"))?;
        let c = &mut self.config;
        match spec.quantity {
            Quantity::DomainNx => c.domain.nx = (count > 0).then_some(count),
            Quantity::DomainNy => c.domain.ny = (count > 0).then_some(count),
            Quantity::SolverMaxIterations => c.solver.max_iterations = count,
            Quantity::SolverSpectralMaxOrder => c.solver.spectral_max_order = count,
            _ => return Err(format!("`{name}` cannot be set")),
        }
        self.config_changed();
        Ok(())
    }

    /// Sets Boolean variable (entry, element).
    pub fn set_boolean(&mut self, entry: usize, element: usize, value: bool) -> CallResult<()> {
        let spec = self.settable(entry, element)?;
        match spec.quantity {
            Quantity::SolverElectricWarmStart => self.config.solver.electric_warm_start = value,
            Quantity::SolverStokesWarmStart => self.config.solver.stokes_warm_start = value,
            _ => {
                return Err(format!(
                    "`{}` is not a Boolean variable",
                    self.name_of(spec, element)
                ))
            }
        }
        self.config_changed();
        Ok(())
    }

    /// Sets string variable (entry, element).
    pub fn set_string(&mut self, entry: usize, element: usize, value: &str) -> CallResult<()> {
        let spec = self.settable(entry, element)?;
        let name = self.name_of(spec, element);
        match spec.quantity {
            Quantity::Fidelity => {
                self.config.model.fidelity = parse_variant::<Fidelity>(&name, value)?;
            }
            Quantity::DipoleInteractions => {
                self.config.model.dipole_interactions =
                    parse_variant::<DipoleInteractions>(&name, value)?;
            }
            Quantity::SolverResistanceUpdate => {
                self.config.solver.resistance_update =
                    parse_variant::<ResistanceUpdate>(&name, value)?;
            }
            Quantity::SolverMobility => {
                self.config.solver.mobility = parse_variant::<MobilitySolve>(&name, value)?;
            }
            _ => return Err(format!("`{name}` is not a String variable")),
        }
        self.config_changed();
        Ok(())
    }

    /// One communication step from `t` (must match the FMU's time within a relative 1e-9) to
    /// `t + h`, with as many internal steps as the kernel needs. The end time is the importer's
    /// `t + h`, so no time drift accumulates.
    pub fn do_step(&mut self, t: f64, h: f64) -> CallResult<()> {
        self.require(&[Phase::Step], "doStep")?;
        if !(h.is_finite() && h > 0.0) {
            return Err(format!(
                "communication step size {h} s is not accepted: must be a finite number > 0"
            ));
        }
        let tolerance = 1e-9 * self.comm_time.abs().max(h);
        if !t.is_finite() || (t - self.comm_time).abs() > tolerance {
            return Err(format!(
                "currentCommunicationPoint {t} s does not match the FMU's time {} s",
                self.comm_time
            ));
        }
        let target = t + h;
        let start = self.start_time;
        let sim = self.sim.as_mut().ok_or("no simulation in step mode")?;
        let before = sim.steps_taken();
        match sim.advance_to(target - start) {
            Ok(()) => {
                let taken = sim.steps_taken() - before;
                self.comm_time = target;
                if self.logging_on && self.categories[LogCategory::Step as usize] {
                    self.log(
                        Status::Ok,
                        LogCategory::Step,
                        &format!("doStep to t = {target} s: {taken} internal steps"),
                    );
                }
                Ok(())
            }
            Err(e) => {
                self.phase = Phase::Failed;
                Err(format!(
                    "the step from t = {t} s to {target} s failed: {e}; restore a saved FMU \
                     state to roll back"
                ))
            }
        }
    }

    /// A snapshot of the instance (getFMUstate).
    pub fn save(&self) -> CallResult<SavedState> {
        self.require(
            &[
                Phase::Instantiated,
                Phase::Initialization,
                Phase::Step,
                Phase::Failed,
                Phase::Terminated,
            ],
            "getFMUstate",
        )?;
        Ok(SavedState {
            phase: self.phase,
            start_time: self.start_time,
            comm_time: self.comm_time,
            config: self.config.clone(),
            sim: self.sim.clone(),
        })
    }

    /// Overwrites `into` with a snapshot, reusing its allocations where possible.
    pub fn save_into(&self, into: &mut SavedState) -> CallResult<()> {
        into.phase = self.phase;
        into.start_time = self.start_time;
        into.comm_time = self.comm_time;
        into.config.clone_from(&self.config);
        into.sim.clone_from(&self.sim);
        Ok(())
    }

    /// Restores a snapshot (setFMUstate). A failed step is rolled back this way.
    pub fn restore(&mut self, state: &SavedState) -> CallResult<()> {
        if state.config.particles.len() != self.layout.particle_count() {
            return Err("the FMU state belongs to an FMU with another particle count".into());
        }
        self.phase = state.phase;
        self.start_time = state.start_time;
        self.comm_time = state.comm_time;
        self.config.clone_from(&state.config);
        self.sim.clone_from(&state.sim);
        Ok(())
    }

    /// Serializes a snapshot into self-contained, versioned bytes (serializeFMUstate). Layout:
    /// magic `ACDEPFMU`, format version (u32 LE), token, phase, start and communication time
    /// (f64 LE), the case as TOML, and the kernel's own versioned state bytes.
    pub fn serialize(&self, state: &SavedState) -> CallResult<Vec<u8>> {
        let mut out = Vec::new();
        out.extend_from_slice(STATE_MAGIC);
        out.extend_from_slice(&STATE_FORMAT_VERSION.to_le_bytes());
        put_bytes(&mut out, self.token.as_bytes());
        out.push(phase_code(state.phase));
        out.extend_from_slice(&state.start_time.to_le_bytes());
        out.extend_from_slice(&state.comm_time.to_le_bytes());
        put_bytes(&mut out, state.config.to_toml_string().as_bytes());
        match &state.sim {
            Some(sim) => {
                out.push(1);
                put_bytes(&mut out, &super::snapshot::save(sim)?);
            }
            None => out.push(0),
        }
        Ok(out)
    }

    /// Rebuilds a snapshot from [`Model::serialize`]'s bytes, possibly written by another
    /// process (deserializeFMUstate).
    pub fn deserialize(&self, bytes: &[u8]) -> CallResult<SavedState> {
        let mut r = Reader { bytes, pos: 0 };
        if r.take(8)? != STATE_MAGIC {
            return Err("the bytes are not a serialized acdep FMU state".into());
        }
        let version = u32::from_le_bytes(r.array()?);
        if version != STATE_FORMAT_VERSION {
            return Err(format!(
                "serialized FMU state format version {version} is not supported (this FMU reads \
                 version {STATE_FORMAT_VERSION})"
            ));
        }
        let token = r.bytes()?;
        if token != self.token.as_bytes() {
            return Err(format!(
                "the serialized FMU state belongs to another FMU (token {}), not this one ({})",
                String::from_utf8_lossy(token),
                self.token
            ));
        }
        let phase = phase_from_code(r.take(1)?[0])?;
        let start_time = f64::from_le_bytes(r.array()?);
        let comm_time = f64::from_le_bytes(r.array()?);
        let toml = std::str::from_utf8(r.bytes()?).map_err(|_| "corrupt case in FMU state")?;
        let config = CaseConfig::from_toml_str(toml).map_err(|e| self.message(&e))?;
        let sim = match r.take(1)?[0] {
            0 => None,
            1 => {
                let case = Case::new(config.clone()).map_err(|e| self.message(&e))?;
                let mut sim = Simulation::new(case).map_err(|e| self.message(&e))?;
                super::snapshot::restore(&mut sim, r.bytes()?)?;
                Some(sim)
            }
            other => return Err(format!("corrupt FMU state (simulation flag {other})")),
        };
        if r.pos != bytes.len() {
            return Err(format!(
                "corrupt FMU state: {} trailing bytes",
                bytes.len() - r.pos
            ));
        }
        Ok(SavedState {
            phase,
            start_time,
            comm_time,
            config,
            sim,
        })
    }
}

fn c_string(s: &str) -> std::ffi::CString {
    std::ffi::CString::new(s.replace('\0', " ")).expect("NULs replaced")
}

fn phase_code(p: Phase) -> u8 {
    match p {
        Phase::Instantiated => 0,
        Phase::Initialization => 1,
        Phase::Step => 2,
        Phase::Failed => 3,
        Phase::Terminated => 4,
    }
}

fn phase_from_code(c: u8) -> CallResult<Phase> {
    Ok(match c {
        0 => Phase::Instantiated,
        1 => Phase::Initialization,
        2 => Phase::Step,
        3 => Phase::Failed,
        4 => Phase::Terminated,
        _ => return Err(format!("corrupt FMU state (phase {c})")),
    })
}

fn put_bytes(out: &mut Vec<u8>, bytes: &[u8]) {
    out.extend_from_slice(&(bytes.len() as u64).to_le_bytes());
    out.extend_from_slice(bytes);
}

struct Reader<'a> {
    bytes: &'a [u8],
    pos: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> CallResult<&'a [u8]> {
        let end = self
            .pos
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or("truncated FMU state")?;
        let s = &self.bytes[self.pos..end];
        self.pos = end;
        Ok(s)
    }
    fn array<const N: usize>(&mut self) -> CallResult<[u8; N]> {
        Ok(self.take(N)?.try_into().expect("length N"))
    }
    fn bytes(&mut self) -> CallResult<&'a [u8]> {
        let n = u64::from_le_bytes(self.array()?);
        let n = usize::try_from(n).map_err(|_| "corrupt FMU state length")?;
        self.take(n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::cell::RefCell;
    use std::rc::Rc;

    fn model() -> (Model, Rc<RefCell<Vec<String>>>) {
        model_named(Naming::Fmi2)
    }

    fn model_named(naming: Naming) -> (Model, Rc<RefCell<Vec<String>>>) {
        let log = Rc::new(RefCell::new(Vec::new()));
        let sink = log.clone();
        let text = CaseConfig::default_case().to_toml_string();
        let token = instantiation_token(&text);
        let m = Model::new(
            "test",
            &token,
            CaseConfig::from_toml_str(&text).unwrap(),
            naming,
            Box::new(move |_, cat, msg| sink.borrow_mut().push(format!("{cat}: {msg}"))),
        );
        (m, log)
    }

    #[test]
    fn case_errors_name_the_fmu_variables_one_based() {
        for (naming, radius, pair) in [
            (
                Naming::Fmi2,
                "`particle[2].radius`",
                "`particle[1]` and `particle[2]` overlap",
            ),
            (
                Naming::Fmi3,
                "`particle.radius[2]`",
                "`particle.*[1]` and `particle.*[2]` overlap",
            ),
        ] {
            let (mut m, _) = model_named(naming);
            m.set_real(entry(Quantity::ParticleRadius), 1, -1e-6)
                .unwrap();
            m.enter_initialization().unwrap();
            let err = m.exit_initialization().unwrap_err();
            assert!(
                err.starts_with(&format!("invalid value of {radius}: ")),
                "{err}"
            );
            assert!(!err.contains("particles["), "{err}");
            m.reset();
            let x = m.get_real(entry(Quantity::ParticleX0), 0).unwrap();
            let y = m.get_real(entry(Quantity::ParticleY0), 0).unwrap();
            m.set_real(entry(Quantity::ParticleX0), 1, x + 1e-6)
                .unwrap();
            m.set_real(entry(Quantity::ParticleY0), 1, y).unwrap();
            m.enter_initialization().unwrap();
            let err = m.exit_initialization().unwrap_err();
            assert!(err.contains(pair), "{err}");
            assert!(!err.contains("particles["), "{err}");
        }
    }

    #[test]
    fn the_new_parameters_set_their_case_keys() {
        let (mut m, _) = model();
        let reuse = entry(Quantity::SolverResistanceReuseDistance);
        assert_eq!(m.get_real(reuse, 0).unwrap(), -1.0);
        m.set_real(reuse, 0, 0.1).unwrap();
        assert_eq!(m.config.solver.resistance_reuse_distance, Some(0.1));
        m.set_real(reuse, 0, -1.0).unwrap();
        assert_eq!(m.config.solver.resistance_reuse_distance, None);
        let err = m.set_real(reuse, 0, -0.5).unwrap_err();
        assert!(err.contains("-1 for the fidelity's default"), "{err}");
        let gap = entry(Quantity::SolverResistanceReuseGapFraction);
        m.set_real(gap, 0, 0.0).unwrap();
        assert_eq!(m.config.solver.resistance_reuse_gap_fraction, Some(0.0));
        let warm = entry(Quantity::SolverElectricWarmStart);
        assert!(m.get_boolean(warm, 0).unwrap());
        m.set_boolean(warm, 0, false).unwrap();
        assert!(!m.config.solver.electric_warm_start);
        let stokes_warm = entry(Quantity::SolverStokesWarmStart);
        assert!(!m.get_boolean(stokes_warm, 0).unwrap());
        m.set_boolean(stokes_warm, 0, true).unwrap();
        assert!(m.config.solver.stokes_warm_start);
        let update = entry(Quantity::SolverResistanceUpdate);
        assert_eq!(
            m.get_string(update, 0).unwrap().to_str().unwrap(),
            "quadratic"
        );
        m.set_string(update, 0, "frozen").unwrap();
        assert_eq!(m.config.solver.resistance_update, ResistanceUpdate::Frozen);
        assert!(m.set_string(update, 0, "cubic").is_err());
        let mobility = entry(Quantity::SolverMobility);
        assert_eq!(m.get_string(mobility, 0).unwrap().to_str().unwrap(), "auto");
        m.set_string(mobility, 0, "direct").unwrap();
        assert_eq!(m.config.solver.mobility, MobilitySolve::Direct);
        assert!(m.set_string(mobility, 0, "iterative").is_err());
        // This model is "dipole", which has no direct mobility solve (refused when the case is
        // validated, at the end of initialisation).
        m.set_string(mobility, 0, "auto").unwrap();
        let interactions = entry(Quantity::DipoleInteractions);
        assert_eq!(
            m.get_string(interactions, 0).unwrap().to_str().unwrap(),
            "isolated"
        );
        m.set_string(interactions, 0, "box").unwrap();
        assert_eq!(m.config.model.dipole_interactions, DipoleInteractions::Box);
        let err = m.set_string(interactions, 0, "boxed").unwrap_err();
        assert!(err.contains("`isolated`") && err.contains("`box`"), "{err}");
        // "box" needs the dipole fidelity: refused at the end of initialization, by name.
        m.enter_initialization().unwrap();
        let err = m.exit_initialization().unwrap_err();
        assert!(
            err.starts_with("invalid value of `model.dipole_interactions`"),
            "{err}"
        );
        m.set_string(entry(Quantity::Fidelity), 0, "dipole")
            .unwrap();
        m.exit_initialization().unwrap();
        assert!(m.get_boolean(entry(Quantity::FieldFrequency), 0).is_err());
    }

    #[test]
    fn the_contact_parameters_set_their_case_keys_and_are_validated_by_name() {
        let (mut m, _) = model();
        let range = entry(Quantity::ModelContactRange);
        let strength = entry(Quantity::ModelContactStrength);
        // Not set: 0, the law's default (0.25 x the smallest radius, 8).
        assert_eq!(m.get_real(range, 0).unwrap(), 0.0);
        assert_eq!(m.get_real(strength, 0).unwrap(), 0.0);
        m.set_real(range, 0, 1e-6).unwrap();
        m.set_real(strength, 0, 20.0).unwrap();
        assert_eq!(m.config.model.contact_range, Some(1e-6));
        assert_eq!(m.config.model.contact_strength, Some(20.0));
        assert!(m.set_real(strength, 0, -1.0).is_err());
        m.set_real(strength, 0, 0.0).unwrap();
        assert_eq!(m.config.model.contact_strength, None);
        // Larger than the particles: refused at the end of initialization, by name.
        m.set_real(range, 0, 1e-3).unwrap();
        m.enter_initialization().unwrap();
        let err = m.exit_initialization().unwrap_err();
        assert!(
            err.starts_with("invalid value of `model.contact_range`"),
            "{err}"
        );
    }

    fn entry(q: Quantity) -> usize {
        VARIABLES.iter().position(|v| v.quantity == q).unwrap()
    }

    #[test]
    fn token_depends_on_the_case_text() {
        let a = instantiation_token("a");
        assert_ne!(a, instantiation_token("b"));
        assert_eq!(a.len(), 38);
        assert!(a.starts_with('{') && a.ends_with('}'));
    }

    #[test]
    fn invalid_inputs_are_rejected_with_a_message_and_change_nothing() {
        let (mut m, _) = model();
        let f = entry(Quantity::FieldFrequency);
        let before = m.get_real(f, 0).unwrap();
        let err = m.set_real(f, 0, f64::NAN).unwrap_err();
        assert!(err.contains("field.frequency"), "{err}");
        let err = m.set_real(f, 0, -1e5).unwrap_err();
        assert!(err.contains("> 0"), "{err}");
        assert_eq!(m.get_real(f, 0).unwrap(), before);
        let a = entry(Quantity::FieldAmplitude);
        assert!(m.set_real(a, 0, -1.0).is_err());
        assert!(m.set_string(entry(Quantity::Fidelity), 0, "exact").is_err());
        assert!(m.set_integer(entry(Quantity::DomainNx), 0, -3).is_err());
    }

    #[test]
    fn outputs_need_initialization_and_outputs_cannot_be_set() {
        let (mut m, _) = model();
        assert!(m.get_real(entry(Quantity::X), 0).is_err());
        assert!(m.set_real(entry(Quantity::X), 0, 1.0).is_err());
        assert!(m.do_step(0.0, 1e-3).is_err());
        assert!(m.exit_initialization().is_err());
    }

    #[test]
    fn errors_are_logged_even_with_logging_off_and_calls_only_with_it_on() {
        let (mut m, log) = model();
        m.trace(|| "call".into());
        assert!(log.borrow().is_empty());
        m.fail("fmi2DoStep", "bad");
        assert_eq!(log.borrow().len(), 1);
        assert!(log.borrow()[0].starts_with("logStatusError: fmi2DoStep: bad"));
        m.set_debug_logging(true, &["logCalls".into()]).unwrap();
        m.trace(|| "call".into());
        assert_eq!(log.borrow().len(), 2);
        assert!(m.set_debug_logging(true, &["nonsense".into()]).is_err());
    }

    #[test]
    fn serialized_state_rejects_foreign_and_corrupt_bytes() {
        let (m, _) = model();
        let state = m.save().unwrap();
        let bytes = m.serialize(&state).unwrap();
        assert!(m.deserialize(&bytes).is_ok());
        assert!(m.deserialize(&bytes[..bytes.len() - 1]).is_err());
        assert!(m.deserialize(b"garbage").is_err());
        let mut other = bytes.clone();
        other[8] = 99; // format version
        assert!(m.deserialize(&other).unwrap_err().contains("version"));
    }

    #[test]
    fn load_case_checks_the_token_and_reports_a_missing_folder() {
        let err = load_case(Some(std::path::Path::new("/nonexistent/acdep")), "{x}").unwrap_err();
        assert!(err.contains("resources"), "{err}");
        let default = CaseConfig::default_case().to_toml_string();
        let token = instantiation_token(&default);
        assert!(load_case(None, &token).is_ok());
        assert!(load_case(None, "{other}").is_err());
    }
}
