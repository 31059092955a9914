//! Error types. Input errors name the JSON path, the value and what is allowed.

use thiserror::Error;

/// A bad value in a problem file, a command-line option or a `--set` override.
#[derive(Debug, Clone, PartialEq, Error)]
pub struct InputError {
    /// JSON path of the field (`params.mass_kg`) or the option (`--cft`).
    pub path: String,
    /// The offending value as written.
    pub value: String,
    /// What would be accepted.
    pub allowed: String,
}

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match (self.path.is_empty(), self.value.is_empty()) {
            (true, _) => write!(f, "{}", self.allowed),
            (false, true) => write!(f, "{}: {}", self.path, self.allowed),
            (false, false) => write!(f, "{} = {}: {}", self.path, self.value, self.allowed),
        }
    }
}

impl InputError {
    pub fn new(
        path: impl Into<String>,
        value: impl Into<String>,
        allowed: impl Into<String>,
    ) -> Self {
        InputError {
            path: path.into(),
            value: value.into(),
            allowed: allowed.into(),
        }
    }

    /// A numeric value out of its allowed range.
    pub fn range(path: &str, value: f64, allowed: &str) -> Self {
        Self::new(path, short_number(value), allowed)
    }

    /// The same error, its path placed below `prefix`.
    pub fn under(mut self, prefix: &str) -> Self {
        self.path = if self.path.is_empty() {
            prefix.to_string()
        } else if self.path.starts_with('[') {
            format!("{prefix}{}", self.path)
        } else {
            format!("{prefix}.{}", self.path)
        };
        self
    }
}

/// Everything the library can fail with.
#[derive(Debug, Error)]
pub enum KersError {
    #[error("invalid input: {0}")]
    Input(#[from] InputError),
    #[error("{0}")]
    Parse(String),
    #[error("{context}: {source}")]
    Io {
        context: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{0}")]
    Numerical(String),
}

impl KersError {
    pub fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        KersError::Io {
            context: context.into(),
            source,
        }
    }
}

/// A number as a person would write it: 1e300, not three hundred digits.
fn short_number(v: f64) -> String {
    let a = v.abs();
    if v != 0.0 && a.is_finite() && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}
