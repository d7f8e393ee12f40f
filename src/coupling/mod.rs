//! The coupled DEP particle stepper: the kernel's public face, wrapped as it is by the C ABI and
//! the FMU.
//!
//! Each internal step runs the named phases potential -> forces -> contact -> mobility -> advance.

use crate::config::{validate_field, Case, FieldConfig};
use crate::error::{Error, Result};
use crate::stats::SolveStats;

/// One particle's state and loads, SI units (per unit length where a force or torque).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ParticleState {
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
    /// Orientation (rad), counter-clockwise, integrated from the angular velocity.
    pub angle: f64,
    /// Velocity x (m/s).
    pub u: f64,
    /// Velocity y (m/s).
    pub v: f64,
    /// Angular velocity (rad/s).
    pub omega: f64,
    /// DEP force x (N/m).
    pub force_x: f64,
    /// DEP force y (N/m).
    pub force_y: f64,
    /// DEP torque (N).
    pub torque: f64,
    /// Real part of the Clausius–Mossotti factor at the current frequency.
    pub cm_re: f64,
    /// Imaginary part of the Clausius–Mossotti factor.
    pub cm_im: f64,
}

/// Statistics of one internal step, phase by phase.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// Step size taken (s).
    pub dt: f64,
    /// Electric potential solve (iterations 0 when reused).
    pub potential: SolveStats,
    /// Mobility (Stokes) solve.
    pub mobility: SolveStats,
    /// Smallest surface gap between any two particles or a particle and a wall, after the step (m).
    pub min_gap: f64,
}

/// A running simulation: a validated [`Case`] and the evolving state.
#[derive(Debug, Clone)]
pub struct Simulation {
    case: Case,
    field: FieldConfig,
    time: f64,
    steps: u64,
    particles: Vec<ParticleState>,
}

impl Simulation {
    /// Sets up the solvers for `case` and computes the loads at t = 0.
    pub fn new(case: Case) -> Result<Self> {
        let field = case.config().field;
        let particles = case
            .config()
            .particles
            .iter()
            .map(|p| ParticleState {
                x: p.x,
                y: p.y,
                angle: p.angle,
                ..Default::default()
            })
            .collect();
        Ok(Simulation {
            case,
            field,
            time: 0.0,
            steps: 0,
            particles,
        })
    }

    /// The case this simulation was built from.
    pub fn case(&self) -> &Case {
        &self.case
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Internal steps taken since the start.
    pub fn steps_taken(&self) -> u64 {
        self.steps
    }

    /// The applied field now.
    pub fn field(&self) -> FieldConfig {
        self.field
    }

    /// Changes the applied field from the next step on. Amplitude >= 0 (V/m, peak), frequency > 0 (Hz).
    pub fn set_field(&mut self, amplitude: f64, frequency: f64) -> Result<()> {
        let field = FieldConfig {
            amplitude,
            frequency,
        };
        validate_field(&field)?;
        self.field = field;
        Ok(())
    }

    /// Takes one adaptive internal step.
    pub fn step(&mut self) -> Result<StepReport> {
        Err(Error::State(
            "the coupled stepper is not implemented yet".into(),
        ))
    }

    /// Advances to exactly `t_end` (s) with as many internal steps as needed.
    pub fn advance_to(&mut self, t_end: f64) -> Result<()> {
        if !t_end.is_finite() || t_end < self.time {
            return Err(Error::State(format!(
                "cannot advance to t = {t_end} s from t = {} s",
                self.time
            )));
        }
        while self.time < t_end {
            self.step()?;
        }
        Ok(())
    }

    /// Number of particles.
    pub fn particle_count(&self) -> usize {
        self.particles.len()
    }

    /// Particle states and loads now (SI).
    pub fn particles(&self) -> &[ParticleState] {
        &self.particles
    }

    /// For two particles: the angle (degrees, 0 to 90) between their line of centres and the field.
    pub fn pair_angle_degrees(&self) -> Option<f64> {
        match self.particles.as_slice() {
            [a, b] => {
                let (dx, dy) = (b.x - a.x, b.y - a.y);
                Some(dx.abs().atan2(dy.abs()).to_degrees())
            }
            _ => None,
        }
    }
}
