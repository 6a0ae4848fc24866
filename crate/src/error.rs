//! The crate's one error type: every fallible core function returns it, and `wasm/` turns it
//! into a JS `Error` whose message is this type's `Display` and whose `code` is [`Error::code`].

/// Everything that can go wrong in the core, each variant naming the problem for a person.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// An environment name that is not one of the five.
    #[error("unknown environment '{0}': expected one of wall, umaze, medium, teleport, pusht")]
    UnknownEnv(String),
    /// An action with a NaN or infinite component, or of the wrong length.
    #[error("invalid action: {0}")]
    InvalidAction(String),
    /// A state vector or state JSON that the environment cannot take.
    #[error("invalid state: {0}")]
    InvalidState(String),
    /// A goal or start that lies inside a wall or outside the arena.
    #[error("{0}")]
    Blocked(String),
    /// A bad argument to a core function (sizes, counts, ranges).
    #[error("invalid argument: {0}")]
    InvalidArgument(String),
    /// Weights or dataset bytes that cannot be read as what they claim to be.
    #[error("invalid file: {0}")]
    InvalidFile(String),
    /// A failure inside candle (shapes, dtypes); wrapped so the message survives.
    #[error("tensor error: {0}")]
    Candle(String),
}

impl Error {
    /// A stable, machine-readable name of the kind of error, for callers that act on it (the
    /// wasm API puts it on the JS `Error` as `code`): `unknown-env`, `bad-action`, `bad-state`,
    /// `blocked`, `bad-argument`, `bad-file` or `internal`.
    pub fn code(&self) -> &'static str {
        match self {
            Error::UnknownEnv(_) => "unknown-env",
            Error::InvalidAction(_) => "bad-action",
            Error::InvalidState(_) => "bad-state",
            Error::Blocked(_) => "blocked",
            Error::InvalidArgument(_) => "bad-argument",
            Error::InvalidFile(_) => "bad-file",
            Error::Candle(_) => "internal",
        }
    }
}

impl From<candle_core::Error> for Error {
    fn from(e: candle_core::Error) -> Self {
        Error::Candle(e.to_string())
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
