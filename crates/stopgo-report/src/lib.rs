//! stopgo figures, reports and the ring viewer: the paper's figures 2-7 and
//! tables 2-5 from any simulated run or recorded file in the data set's schema.
//!
//! - [`figures`]: PNG and SVG figures (space-time diagram, velocities, the
//!   instantaneous std, FollowerStopper's regions, interval bars; a metric
//!   over seeds against a swept parameter or a study's intervals);
//! - [`viewer`]: a self-contained HTML animation of the ring seen from above;
//! - [`film`]: the same ring as a PNG frame sequence, and an MP4 with ffmpeg;
//! - [`tables`]: the interval tables in Markdown, CSV, JSON and HTML;
//! - [`folder`]: a report folder with all of these and an index.html;
//! - [`seed_stats`]: a metric's mean ± sd over seeds, from a sweep's rows or a
//!   seed study, which [`figures::sweep`] draws.
#![warn(missing_docs)]

use thiserror::Error;

pub mod figures;
pub mod film;
pub mod folder;
mod font;
pub mod seed_stats;
pub mod stability;
pub mod tables;
pub mod viewer;

pub use figures::{FigureInput, FigureKind};
pub use folder::{write_report_folder, ReportInput};

/// Every error of this crate; each names the file or figure concerned.
#[derive(Debug, Error)]
pub enum ReportError {
    /// Drawing a figure failed.
    #[error("figure `{figure}`: {message}")]
    Figure {
        /// The figure's name.
        figure: String,
        /// What went wrong.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error(transparent)]
    Io(#[from] stopgo_io::IoError),
    /// The core library refused the input.
    #[error(transparent)]
    Core(#[from] stopgo_core::StopgoError),
    /// The input cannot be shown.
    #[error("{0}")]
    Invalid(String),
}

/// Result alias.
pub type Result<T> = std::result::Result<T, ReportError>;
