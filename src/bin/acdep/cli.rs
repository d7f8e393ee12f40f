//! The command line: every subcommand and option, with their help text (clap, derive API).

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

const AFTER_HELP: &str = "\
Case files are TOML in SI units (examples/cases/two_particles.toml is the built-in default case,
used when no CASE is given). Outputs are SI with the unit in every CSV column name and a `units`
block in every JSON; CSV angles are in degrees, JSON and VTK angles in radians.

Exit status: 0 success, 1 runtime error, 2 usage error, 130 interrupted (`run`).";

/// AC dielectrophoretic motion of rigid circular particles in a viscous fluid (2D).
#[derive(Debug, Parser)]
#[command(name = "acdep", version, about, after_help = AFTER_HELP, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the coupled DEP dynamics of a case: a trajectory CSV streamed row by row, and
    /// optionally a figure and VTK field files.
    Run(RunArgs),
    /// DEP force, torque and Clausius–Mossotti factor of every particle of a case's initial
    /// configuration, by the case's fidelity (JSON on stdout).
    Forces(ForcesArgs),
    /// The grand resistance matrix of a case's initial configuration, by the case's fidelity
    /// (JSON on stdout).
    Resistance(ResistanceArgs),
    /// Velocity and pressure of a prescribed rigid motion of the particles (the grid Stokes solve,
    /// whatever the case's fidelity): a cell-centre CSV and optionally VTK files.
    Flow(FlowArgs),
    /// Write FMI 2.0 and FMI 3.0 co-simulation FMUs for a case.
    Fmu(FmuArgs),
    /// Print a shell completion script (e.g. `acdep completions bash > /etc/bash_completion.d/acdep`).
    Completions {
        /// The shell to complete for.
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
}

/// How `acdep run` reports progress on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ProgressMode {
    /// A bar when stderr is a terminal, else a plain line every 10 s of wall time.
    Auto,
    /// Always plain lines (every 10 s of wall time).
    Lines,
    /// Nothing.
    None,
}

/// `acdep run`.
#[derive(Debug, Args)]
#[command(after_help = "\
CSV columns: time_s, then per particle i: pi.x_m, pi.y_m, pi.angle_deg, pi.u_m_per_s,
pi.v_m_per_s, pi.omega_deg_per_s, pi.fx_n_per_m, pi.fy_n_per_m, pi.torque_n, and for two
particles pair_angle_deg (the line of centres against the field, 0 to 90); last min_gap_m (the
smallest surface gap, particle-particle or particle-wall) and active_contacts (pairs within the
contact range, whose repulsion acts). A row is written and
flushed every `[run] output_interval`; on Ctrl-C (or SIGTERM) the run finishes the current row and
exits with status 130 (a second Ctrl-C stops at once; the rows written so far stay).")]
pub struct RunArgs {
    /// The case file (TOML, SI units); the built-in default case when omitted.
    pub case: Option<PathBuf>,
    /// Trajectory CSV, or `-` for stdout.
    #[arg(short, long, value_name = "FILE.csv", default_value = "trajectory.csv")]
    pub output: PathBuf,
    /// Figure of the trajectories over the final |E|^2 map: PNG or SVG, by the extension.
    #[arg(long, value_name = "FILE.png|FILE.svg")]
    pub plot: Option<PathBuf>,
    /// VTK XML field files for ParaView: grid_NNNNNN.vti (potential, |E|^2), particles_NNNNNN.vtp
    /// and the time series grid.pvd, particles.pvd, written into DIR (created if missing).
    #[arg(long, value_name = "DIR")]
    pub fields: Option<PathBuf>,
    /// With --fields: write a frame every K-th trajectory row (the first and the last rows always).
    #[arg(long, value_name = "K", default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..))]
    pub fields_every: u64,
    /// Progress on stderr.
    #[arg(long, value_enum, default_value_t = ProgressMode::Auto)]
    pub progress: ProgressMode,
}

/// `acdep forces`.
#[derive(Debug, Args)]
pub struct ForcesArgs {
    /// The case file (TOML, SI units); the built-in default case when omitted.
    pub case: Option<PathBuf>,
    /// Also write VTK XML files into DIR (created if missing): grid.vti (potential, |E|^2, where
    /// the model has a field) and particles.vtp (centres, radius, orientation, DEP force and
    /// torque).
    #[arg(long, value_name = "DIR")]
    pub fields: Option<PathBuf>,
}

/// `acdep resistance`.
#[derive(Debug, Args)]
pub struct ResistanceArgs {
    /// The case file (TOML, SI units); the built-in default case when omitted.
    pub case: Option<PathBuf>,
}

/// `acdep flow`.
#[derive(Debug, Args)]
pub struct FlowArgs {
    /// The case file (TOML, SI units); the built-in default case when omitted.
    pub case: Option<PathBuf>,
    /// Rigid motion of every particle: ux, uy (m/s) and omega (rad/s, counter-clockwise) per
    /// particle, comma-separated: U0X,U0Y,OMEGA0[,U1X,U1Y,OMEGA1,...].
    #[arg(long, value_name = "U0X,U0Y,OMEGA0,...", allow_hyphen_values = true)]
    pub velocities: String,
    /// Cell-centre CSV (x_m, y_m, u_m_per_s, v_m_per_s, p_pa); stdout when omitted or `-`.
    #[arg(short, long, value_name = "FILE.csv")]
    pub output: Option<PathBuf>,
    /// Also write VTK XML files into DIR (created if missing): grid.vti (velocity, pressure)
    /// and particles.vtp (centres, radius, orientation, the prescribed velocities).
    #[arg(long, value_name = "DIR")]
    pub fields: Option<PathBuf>,
}

/// `acdep fmu`.
#[derive(Debug, Args)]
pub struct FmuArgs {
    /// Output directory for acdep-fmi2.fmu and acdep-fmi3.fmu (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// The case whose values are the FMUs' start values; the built-in default case when omitted.
    #[arg(long, value_name = "CASE.toml")]
    pub case: Option<PathBuf>,
    /// The shared library to package; by default libacdep.so beside this executable.
    #[arg(long, value_name = "libacdep.so")]
    pub lib: Option<PathBuf>,
}
