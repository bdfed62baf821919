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

/// Failures of the numerical analyses. Each says what to change.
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
    /// A design is unstable (an eigenvalue with positive real part or k_eq <= 0).
    #[error("unstable design: {detail}")]
    Unstable {
        /// What is unstable and by how much.
        detail: String,
    },
    /// A transient run could not go on.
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
    /// The user asked to stop (Ctrl-C); completed work is kept.
    #[error("interrupted: {kept} completed pieces of work kept{}", dir.as_ref().map_or(String::new(), |d| format!(" in {d}; run the same command with --resume to continue")))]
    Interrupted {
        /// Records kept.
        kept: usize,
        /// Where, if anywhere.
        dir: Option<String>,
    },
    /// Completed work could not be kept or read back.
    #[error("checkpoint {path}: {detail}")]
    Checkpoint {
        /// The file or folder.
        path: String,
        /// What went wrong, and what to do.
        detail: String,
    },
}
