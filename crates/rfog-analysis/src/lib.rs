//! Pure analysis of rate-gyro test data (DESIGN §3): plateau extraction, the least-squares
//! scale factor with the paper's eq. (9)/(10) nonlinearity and its IEEE variants, asymmetry,
//! repeatability over groups, GUM uncertainty budgets (linear and Monte Carlo), output linearization (inverse curve and compensation table), the Allan family with confidence intervals, and the IEEE 952
//! noise terms. No I/O: callers hand in samples and get serializable results whose field
//! names carry their units.

pub mod allan;
pub mod budget;
mod error;
pub mod linearize;
pub mod noise_terms;
pub mod plateau;
pub mod repeatability;
pub mod scale_factor;
pub mod stats;
pub mod synthetic;

pub use allan::{
    allan, allan_phase, phase_deviations, AllanOptions, AllanResult, Kind, NoiseModel, Phase,
    Sampling, Taus,
};
pub use error::{AnalysisError, Result};
pub use noise_terms::{
    absent_terms, bias_stability, noise_terms, AbsentTerm, AbsentTerms, BiasStability, NoiseTerms,
    Term,
};
pub use plateau::{plateau, Clock, Plateau, PlateauOptions};
pub use repeatability::{relative_deviation, repeatability, Repeatability};
pub use scale_factor::{scale_factor, FitOptions, Point, PointResult, ScaleFactorResult};
pub use stats::RunningStats;
