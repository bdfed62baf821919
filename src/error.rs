//! The library's error types. Each carries what is needed to explain it.

use thiserror::Error;

/// A problem file that cannot be read or does not describe a valid rotor.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{file}:{line}:{column}: {key}{}{message}", if message.starts_with("= ") { " " } else { ": " })]
pub struct InputError {
    /// The file as the user named it.
    pub file: String,
    /// Line of the offending key or value (1-based; 0 when unknown).
    pub line: usize,
    /// Column (1-based; 0 when unknown).
    pub column: usize,
    /// Dotted key path, e.g. `disks[1].node`.
    pub key: String,
    /// What is wrong and what is allowed.
    pub message: String,
}

/// Failures to compute: a numerical analysis that could not produce its
/// result. Each says what to change. A verdict about a design (unstable, an
/// air gap reached) is not an error: it is carried in the results.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum AnalysisError {
    /// A linear system could not be solved (singular dynamic stiffness).
    #[error(
        "singular system while {context} at {speed_rpm:.2} rpm (pivot ratio {pivot_ratio:.2e}): \
         the model has an unrestrained rigid-body motion or a zero mass; check bearings and supports"
    )]
    Singular {
        /// What was being solved.
        context: String,
        /// Shaft speed (rpm).
        speed_rpm: f64,
        /// Smallest over largest pivot magnitude.
        pivot_ratio: f64,
    },
    /// The eigen-solver did not converge.
    #[error("eigenvalue solver did not converge at {speed_rpm:.2} rpm")]
    EigenFailed {
        /// Shaft speed (rpm).
        speed_rpm: f64,
    },
    /// Eigenvalue estimates could not be refined to distinct modes of the
    /// full model, even from the widest basis.
    #[error(
        "eigenvalues at {speed_rpm:.2} rpm could not be confirmed on the full model: {detail}; \
         lower the analysis range or check the model for near-zero masses or extreme stiffnesses"
    )]
    EigenNotConverged {
        /// Shaft speed (rpm).
        speed_rpm: f64,
        /// What failed.
        detail: String,
    },
    /// The mass matrix is not positive definite.
    #[error("mass matrix is singular or not positive definite: every DOF needs mass or inertia")]
    MassNotPositive,
    /// The static equilibrium under gravity could not be found.
    #[error("static equilibrium under gravity did not converge after {iterations} Newton steps (residual {residual_n:.3e} N): {hint}")]
    StaticNotConverged {
        /// Newton steps taken.
        iterations: usize,
        /// Final residual norm (N).
        residual_n: f64,
        /// What to change.
        hint: String,
    },
    /// A ball bearing carries no load at the static equilibrium, so its
    /// tangent stiffness is zero and the linear analyses have no value for it.
    #[error("ball bearing \"{bearing}\" carries no load at the static equilibrium under gravity (found in {iterations} Newton steps): the linear analyses have no stiffness for it; give linear_stiffness_n_per_m")]
    UnloadedBearing {
        /// The bearing.
        bearing: String,
        /// Newton steps the equilibrium took.
        iterations: usize,
    },
    /// A transient step could not be computed.
    #[error("transient stopped at t = {time_s:.5} s ({speed_rpm:.1} rpm): {detail}; {hint}")]
    TransientFailed {
        /// Simulated time (s).
        time_s: f64,
        /// Shaft speed (rpm).
        speed_rpm: f64,
        /// What happened.
        detail: String,
        /// What to change.
        hint: String,
    },
    /// A result contains a non-finite number.
    #[error("non-finite result while {context}: {hint}")]
    NonFinite {
        /// What was being computed.
        context: String,
        /// What to change.
        hint: String,
    },
}

/// Settings a transient run cannot start with.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum TransientError {
    /// The time step or the duration is out of range.
    #[error("duration {duration_s} s with time step {dt_s} s: need 0 < duration <= {max_duration_s} s, 0 < dt <= {max_dt_s} s, at most {max_steps:.0e} steps")]
    Settings {
        /// Simulated time asked for (s).
        duration_s: f64,
        /// Time step asked for (s).
        dt_s: f64,
        /// Longest run (s).
        max_duration_s: f64,
        /// Largest step (s).
        max_dt_s: f64,
        /// Most steps.
        max_steps: f64,
    },
    /// The start state does not fit the model.
    #[error("the start state has {got} values where the model needs {expected} ({what})")]
    Start {
        /// Which part of the state.
        what: &'static str,
        /// Values needed.
        expected: usize,
        /// Values given.
        got: usize,
    },
    /// The model could not be reduced to its bearing and support DOFs.
    #[error("reducing the model for the transient: {0}")]
    Reduction(AnalysisError),
}

/// Kept work that could not be written or read back.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("checkpoint {path}: {detail}")]
pub struct StoreError {
    /// The file or folder.
    pub path: String,
    /// What went wrong, and what to do.
    pub detail: String,
}

/// Why a study (or one of its long jobs) did not finish.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum StudyError {
    /// An analysis failed to compute.
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
    /// A transient could not start.
    #[error(transparent)]
    Transient(#[from] TransientError),
    /// Kept work could not be written or read.
    #[error(transparent)]
    Store(#[from] StoreError),
    /// The problem cannot be studied as asked (a library caller's problem
    /// that the commands would have refused on reading).
    #[error(transparent)]
    Input(#[from] InputError),
    /// The user asked to stop (Ctrl-C); completed work is kept.
    #[error("interrupted: {kept} completed pieces of work kept{}", dir.as_ref().map_or(String::new(), |d| format!(" in {d}; run the same command with --resume to continue")))]
    Interrupted {
        /// Records kept.
        kept: usize,
        /// Where, if anywhere.
        dir: Option<String>,
    },
}
