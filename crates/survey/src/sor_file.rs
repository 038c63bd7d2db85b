//! Statistical outlier removal of a cloud file (the `sor` command), as
//! CloudCompare's SOR filter ([`tunnelrecon_cloud::sor`]): every point and
//! attribute of the input that passes, in its order, to the output.

use crate::SurveyError;
use std::path::Path;
use tunnelrecon_cloud::sor::sor;
use tunnelrecon_cloud::{create, read_all, WriteOptions};

pub use tunnelrecon_cloud::sor::SorParams;

/// What [`sor_file`] is doing.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SorStep {
    /// reading the input
    Reading,
    /// finding the neighbours of this many points
    Neighbours(usize),
    /// writing the output
    Writing,
}

/// What [`sor_file`] kept.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SorOutcome {
    /// points read
    pub n_in: usize,
    /// points kept
    pub n_kept: usize,
    /// the mean-distance threshold (m): mean + n_sigma std
    pub threshold_m: f64,
}

/// Filter `input` into `output` (see the module doc).
///
/// # Errors
/// An unreadable input, writing the output.
pub fn sor_file(
    input: &Path,
    output: &Path,
    params: &SorParams,
    progress: &dyn Fn(SorStep),
) -> Result<SorOutcome, SurveyError> {
    progress(SorStep::Reading);
    let mut cloud = read_all(input)?;
    progress(SorStep::Neighbours(cloud.len()));
    let (keep, threshold_m) = sor(&cloud.to_rows(), params);
    let n_in = cloud.len();
    cloud.retain_mask(&keep);
    progress(SorStep::Writing);
    let mut w = create(output, WriteOptions::default())?;
    w.write(&cloud, &[])?;
    w.finish()?;
    Ok(SorOutcome { n_in, n_kept: cloud.len(), threshold_m })
}
