//! Errors of the test station, each with the context needed to act on it.

/// What went wrong on the bench.
#[derive(Debug, thiserror::Error)]
pub enum StationError {
    /// A gyro frame specification is malformed.
    #[error("frame spec: {0}")]
    FrameSpec(String),
}
