//! profile.json: the profile stage's axis, sections, blocks and continuity.

use crate::{schema_v1, RunDirError, SCHEMA_VERSION};
use serde::{Deserialize, Serialize};
use std::path::Path;
use tunnelrecon_geometry::{BlockFrame, ProfileModel};
use tunnelrecon_profile::{
    BlockSummary, Continuity, FailedBlock, FailedSection, FrameJson, ParamsJson, ProfileResult, SectionFit,
};

/// DIR/profile.json. The profile crate's result types, with the survey's
/// name and the tool version around them.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ProfileRecord {
    /// record layout version (1; absent in files before it was written = 1)
    #[serde(default = "schema_v1")]
    pub schema_version: u32,
    /// the survey's name (survey.toml `name`)
    pub survey: String,
    /// the tunnelrecon version that wrote the file
    pub tool_version: String,
    /// the profile model fitted to each section (`"ellipse"`)
    pub model: String,
    /// the whole tunnel's axis (line through all section centres), chainage 0 at its origin
    pub axis: FrameJson,
    /// cloud length along the axis (m)
    pub length_m: f64,
    /// points in the cloud
    pub n_points: u64,
    /// axis iterations
    pub iterations: usize,
    /// passes over the cloud
    pub passes: usize,
    /// the parameters used
    pub params: ParamsJson,
    /// fitted sections, by block then section (ellipse in block-frame section coordinates)
    pub sections: Vec<SectionFit>,
    /// sections that could not be fitted: `{block, section, chainage_m,
    /// reason}`, left out of the blocks and the axis (absent when none)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub failed_sections: Vec<FailedSection>,
    /// blocks without a usable section: `{block, chainage_start_m,
    /// chainage_end_m, reason}`, absent from `blocks` (absent when none)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub failed_blocks: Vec<FailedBlock>,
    /// warnings about the data (a coarse coordinate resolution), each
    /// naming its file (absent when none)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// blocks: frame, mean ellipse, representative section, lining floor
    pub blocks: Vec<BlockSummary>,
    /// continuity statistics along the tunnel (the paper's Fig. 13)
    pub continuity: Continuity,
}

impl ProfileRecord {
    /// The record of a profile result (`model` = "ellipse").
    pub fn new(result: &ProfileResult, survey: &str, tool_version: &str) -> Self {
        ProfileRecord {
            schema_version: SCHEMA_VERSION,
            survey: survey.to_string(),
            tool_version: tool_version.to_string(),
            model: "ellipse".into(),
            axis: result.axis,
            length_m: result.length_m,
            n_points: result.n_points,
            iterations: result.iterations,
            passes: result.passes,
            params: result.params.clone(),
            sections: result.sections.clone(),
            failed_sections: result.failed_sections.clone(),
            failed_blocks: result.failed_blocks.clone(),
            warnings: result.warnings.clone(),
            blocks: result.blocks.clone(),
            continuity: result.continuity.clone(),
        }
    }

    /// The failed block with index `block` (no usable section), if it failed.
    pub fn failed_block(&self, block: usize) -> Option<&FailedBlock> {
        self.failed_blocks.iter().find(|b| b.block == block)
    }

    /// The block with index `block`.
    pub fn block(&self, block: usize) -> Option<&BlockSummary> {
        self.blocks.iter().find(|b| b.block == block)
    }

    /// Section `section` of block `block`.
    pub fn section(&self, block: usize, section: usize) -> Option<&SectionFit> {
        self.sections.iter().find(|s| s.block == block && s.section == section)
    }

    /// The block's representative section, `None` when the block or its
    /// representative section is not in the record.
    pub fn representative(&self, block: usize) -> Option<&SectionFit> {
        let b = self.block(block)?;
        self.section(block, b.representative_section)
    }

    /// The block's frame and representative profile (block-frame section
    /// coordinates), what the later stages map pixels with.
    pub fn block_geometry(&self, block: usize) -> Option<(BlockFrame, ProfileModel)> {
        let b = self.block(block)?;
        Some((BlockFrame::from(&b.frame), self.representative(block)?.ellipse().into()))
    }

    /// Every block's frame and representative profile, in the record's
    /// order; `path` names the file in the error.
    ///
    /// # Errors
    /// [`RunDirError::Inconsistent`]: a block's representative section is
    /// not among the sections.
    pub fn block_geometries(&self, path: &Path) -> Result<Vec<(&BlockSummary, BlockFrame, ProfileModel)>, RunDirError> {
        self.blocks
            .iter()
            .map(|b| {
                let s = self.section(b.block, b.representative_section).ok_or_else(|| RunDirError::Inconsistent {
                    path: path.to_path_buf(),
                    key: format!("blocks[{}].representative_section", b.block),
                    problem: "names a section that is not in sections[]".into(),
                })?;
                Ok((b, BlockFrame::from(&b.frame), s.ellipse().into()))
            })
            .collect()
    }
}
