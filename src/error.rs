//! Error types. Input errors name the JSON path, the value and what is allowed.

use thiserror::Error;

/// Failures of the adaptive integrator (`sim::integrator`): a leaf here, so that every
/// module can report them without depending on the simulator.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum IntegrationError {
    /// `max_steps` steps, accepted or rejected, used up in one call: the budget and the
    /// time reached, s.
    #[error("integrator step budget of {0} steps exhausted at t = {1} s")]
    StepBudget(usize, f64),
    #[error(
        "step size underflow at t = {0} s (the right-hand side is not smooth enough or not finite)"
    )]
    /// The step fell to roundoff (1e-14 of t) before the end or an event: the time, s.
    StepUnderflow(f64),
    /// The state became non-finite even with a step under 1e-10 s: the time, s.
    #[error("non-finite state at t = {0} s")]
    NonFinite(f64),
}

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
    /// `value` at `path` refused, with what would be `allowed`. The message leaves out an
    /// empty value, and is `allowed` alone when the path is empty.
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

/// Everything the library can fail with, each kind with its source.
#[derive(Debug, Error)]
pub enum KersError {
    /// A bad value in a problem file, an option or an override.
    #[error("invalid input: {0}")]
    Input(#[from] InputError),
    /// A problem file that is not JSON (with line and column).
    #[error("{0}")]
    Parse(String),
    /// Reading or writing a file.
    #[error("{context}: {source}")]
    Io {
        /// What was being done, with the path (`cannot write results/x.csv`).
        context: String,
        /// The operating system's error.
        #[source]
        source: std::io::Error,
    },
    /// The integrator failed on a run (step budget, non-finite state); `context` says
    /// which run.
    #[error("{context}: {source}")]
    Integration {
        /// What was being integrated (`the baseline controller's run`; `a simulation` when
        /// converted by `?`).
        context: String,
        /// What the integrator ran into.
        #[source]
        source: IntegrationError,
    },
    /// A solver gave up in a way that is not a result (argmin, a study's missing optimum).
    #[error("{0}")]
    Numerical(String),
    /// A result could not be written out (a table, a JSON document, a plot): not the
    /// input's fault.
    #[error("cannot write {context}: {message}")]
    Output {
        /// What was being written.
        context: String,
        /// Why it could not be.
        message: String,
    },
    /// The run was stopped by its caller before it finished (an observer's
    /// `cancelled`, e.g. Ctrl-C in Python): no result.
    #[error("cancelled before the run finished")]
    Cancelled,
}

impl KersError {
    /// A failed read or write; `context` says what was being done, with the path.
    pub fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        KersError::Io {
            context: context.into(),
            source,
        }
    }

    /// An integration failure of the run named by `context`.
    pub fn integration(context: impl Into<String>, source: IntegrationError) -> Self {
        KersError::Integration {
            context: context.into(),
            source,
        }
    }

    /// An output that could not be produced (`context`: what was being written).
    pub fn output(context: impl Into<String>, message: impl std::fmt::Display) -> Self {
        KersError::Output {
            context: context.into(),
            message: message.to_string(),
        }
    }

    /// The exit code of the command line for this error (its `--help` documents them):
    /// 2 bad input, 3 a numerical failure, 1 anything else (files, output).
    pub fn exit_code(&self) -> u8 {
        match self {
            KersError::Input(_) | KersError::Parse(_) => 2,
            KersError::Numerical(_) | KersError::Integration { .. } => 3,
            KersError::Io { .. } | KersError::Output { .. } | KersError::Cancelled => 1,
        }
    }
}

impl From<IntegrationError> for KersError {
    fn from(e: IntegrationError) -> Self {
        KersError::integration("a simulation", e)
    }
}

/// `s` shortened to at most `max` chars for a message, the rest replaced by "...". Counts
/// and cuts chars, not bytes, so that user text (any Unicode) is never cut inside a
/// multi-byte char.
pub fn ellipsize(s: &str, max: usize) -> String {
    match s.char_indices().nth(max) {
        None => s.to_string(),
        Some(_) => {
            let keep = max.saturating_sub(3);
            let mut out: String = s.chars().take(keep).collect();
            out.push_str("...");
            out
        }
    }
}

/// A number as a person would write it: 1e300, not three hundred digits.
pub fn short_number(v: f64) -> String {
    let a = v.abs();
    if v != 0.0 && a.is_finite() && !(1e-4..1e6).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

#[cfg(test)]
mod tests {
    use super::ellipsize;

    #[test]
    fn ellipsize_cuts_between_chars() {
        assert_eq!(ellipsize("short", 60), "short");
        let exactly: String = "日".repeat(60);
        assert_eq!(ellipsize(&exactly, 60), exactly);
        for c in ["é", "日", "😀", "e\u{301}", "\u{202E}"] {
            let long = format!("\"{}\"", c.repeat(70));
            let s = ellipsize(&long, 60);
            assert!(s.ends_with("...") && s.chars().count() == 60, "{s}");
            assert!(long.starts_with(s.trim_end_matches("...")));
        }
        assert_eq!(ellipsize("abcdef", 2), "...");
    }
}
