//! Error values of the library. Every error names what was wrong and where.

use thiserror::Error;

/// Everything that can go wrong in EulerBush, as a value.
#[derive(Debug, Error)]
pub enum Error {
    /// A scene (file, preset or override) is malformed or physically invalid.
    /// `source` names the file or preset, `key` the dotted path of the offending key.
    #[error("{source_name}: key `{key}`: {message}")]
    Scene {
        /// File path or preset name the scene came from.
        source_name: String,
        /// Dotted path of the key (empty for whole-document errors).
        key: String,
        /// What was expected.
        message: String,
    },
    /// A scene name that is neither a preset nor a readable file.
    #[error("unknown scene `{0}`: not a preset (see `eulerbush presets`) and not a readable file")]
    UnknownScene(String),
    /// The solver met a state it cannot continue from (non-finite values, time step floor).
    #[error("solver failure at t = {time:.6e} s: {message}")]
    Solver {
        /// Simulation time at which the failure was detected.
        time: f64,
        /// What failed.
        message: String,
    },
    /// Input/output failure, with the path involved.
    #[error("{path}: {message}")]
    Io {
        /// File or directory involved.
        path: String,
        /// The underlying error text.
        message: String,
    },
    /// Invalid command-line or API argument.
    #[error("{0}")]
    Invalid(String),
    /// A run that stopped on a solver failure (`error`), with what it had produced up to
    /// the last good step (history, fits of the periods it finished, statistics), so that
    /// no result is lost.
    #[error("{error}")]
    RunFailed {
        /// The failure.
        error: Box<Error>,
        /// The run's outputs up to the failure.
        partial: Partial,
    },
}

/// The outputs of a run up to its failure (see [`Error::RunFailed`]); its `Debug` names
/// what it holds instead of printing every sample.
#[derive(Clone)]
pub struct Partial(pub Box<crate::simulation::Outputs>);

impl std::fmt::Debug for Partial {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "Partial {{ steps: {}, history samples: {}, fit: {:?} }}",
            self.0.steps,
            self.0.history.len(),
            self.0.fit
        )
    }
}

impl std::ops::Deref for Partial {
    type Target = crate::simulation::Outputs;
    fn deref(&self) -> &Self::Target {
        &self.0
    }
}

impl std::ops::DerefMut for Partial {
    fn deref_mut(&mut self) -> &mut Self::Target {
        &mut self.0
    }
}

impl Error {
    /// Shorthand for a scene error.
    pub fn scene(source_name: &str, key: &str, message: impl Into<String>) -> Self {
        Error::Scene {
            source_name: source_name.to_string(),
            key: key.to_string(),
            message: message.into(),
        }
    }

    /// Shorthand for an I/O error on `path`.
    pub fn io(path: impl AsRef<std::path::Path>, e: impl std::fmt::Display) -> Self {
        Error::Io {
            path: path.as_ref().display().to_string(),
            message: e.to_string(),
        }
    }

    /// True for errors caused by bad user input (exit code 2 on the command line).
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            Error::Scene { .. } | Error::UnknownScene(_) | Error::Invalid(_)
        )
    }
}

/// Result alias used throughout the crate.
pub type Result<T> = std::result::Result<T, Error>;
