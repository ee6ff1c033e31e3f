//! The errors of rate control.

use std::fmt;

use crate::encode::EncodeError;

/// Why a rate-control search could not run.
#[derive(Debug)]
pub enum RateError {
    /// The requested figure is not a positive number.
    BadRequest { name: &'static str, value: f64 },
    /// A trial encode (or a basis derivation) failed.
    Encode(EncodeError),
    /// [`super::SearchOptions::scoring`]'s vertex map names a vertex the sequence lacks.
    ScoringVertex { vertex: u32, vertices: usize },
    /// [`super::SearchOptions::scoring`] has a triangle outside its own vertices.
    ScoringTriangle { triangle: [u32; 3], vertices: usize },
    /// A worker thread of a trial batch panicked (`what`: "basis" or "trial").
    ThreadPanicked(&'static str),
    /// The chosen trial's encode was dropped (a broken invariant of the search).
    ChosenNotKept,
}

impl fmt::Display for RateError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RateError::BadRequest { name, value } => write!(
                f,
                "rate control: the requested {name} must be a positive number, not {value}"
            ),
            RateError::Encode(e) => write!(f, "{e}"),
            RateError::ScoringVertex { vertex, vertices } => write!(
                f,
                "rate control: the scoring vertex map names vertex {vertex}, the sequence has {vertices}"
            ),
            RateError::ScoringTriangle { triangle, vertices } => write!(
                f,
                "rate control: scoring triangle {triangle:?} is out of range ({vertices} vertices)"
            ),
            RateError::ThreadPanicked(what) => write!(f, "{what} thread panicked"),
            RateError::ChosenNotKept => write!(f, "rate control: the chosen encode was not kept"),
        }
    }
}

impl std::error::Error for RateError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        match self {
            RateError::Encode(e) => Some(e),
            _ => None,
        }
    }
}

impl From<EncodeError> for RateError {
    fn from(e: EncodeError) -> Self {
        RateError::Encode(e)
    }
}

/// Callers that report errors as text (the CLI, the converter) keep using `?`.
impl From<RateError> for String {
    fn from(e: RateError) -> Self {
        e.to_string()
    }
}
