//! Figures and tables of the inspection report, as self-contained SVG
//! (no fonts, no scripts, no network): the section figure of the paper's
//! Fig. 7 and the continuity figure of its Fig. 13; and the HTML report
//! that shows them with the run's tables and records ([`html`]).

mod change_page;
mod deviation;
mod figures;
pub mod html;
pub mod svg;
mod ties;

pub use change_page::{change_page, convergence_figure, CHANGE_PAGE_BLOCKS};
pub use deviation::{deviation_figure, deviation_rgb, deviation_scale_mm, DeviationFigure};
pub use figures::{
    calibration_figure, continuity_figure, distance_figure, section_figure, BlockAxes, CalibrationFigure,
    ContinuityFigure, NormalFit, SectionAxes, SectionFigure,
};
pub use ties::{residual_rgb, tie_residual_figure, TiePoint};
