//! profile.json: the profile stage's axis, sections, blocks and continuity.

use crate::{schema_v1, RunDirError, PROFILE_CURVE_SCHEMA_VERSION, SCHEMA_VERSION};
use serde::{Deserialize, Serialize};
use std::path::Path;
use tunnelrecon_geometry::design::DesignTemplate;
use tunnelrecon_geometry::{BlockFrame, LiningPolyline, Lofted, ProfileModel};
use tunnelrecon_profile::{
    BlockSummary, Continuity, DesignSection, FailedBlock, FailedLining, FailedSection, FrameJson, LiningSection,
    ParamsJson, ProfileResult, SectionFit,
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
    /// the lining model that carries the pixels: `"ellipse"` (the paper's,
    /// one per block: `blocks[].mean`), `"measured"` (the curves of
    /// `lining`) or `"design"` (the same curves, and `design[]`)
    pub model: String,
    /// the whole tunnel's axis: the line through all section centres,
    /// chainage 0 at its origin; on a curved axis the centre line's frame at
    /// block 0's start, its `model` and `polyline_world`
    pub axis: AxisRecord,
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
    /// the measured lining (model `"measured"`): a curve every
    /// `section_spacing_m`, `{block, chainage_m, points_m, rms_m, n_points}`
    /// in block section coordinates, left foot -> crown -> right foot
    /// (absent for the ellipse model)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub lining: Vec<LiningSection>,
    /// measured curves that could not be extracted: `{block, chainage_m,
    /// reason}` (absent when none)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub failed_lining: Vec<FailedLining>,
    /// the design model's template, as survey.toml gave it (model
    /// `"design"`; absent otherwise)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub design_template: Option<DesignTemplate>,
    /// the design model's sections (model `"design"`): per measured curve
    /// `{block, chainage_m, offset_m, rotation_rad, rms_m, over_break_m2,
    /// under_break_m2, covered_arc_m, worst: {arc_m, deviation_m}}`, the
    /// template placed at its best fit in the block's section frame
    /// (absent otherwise)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub design: Vec<DesignSection>,
    /// curves on which the design could not be placed: `{block,
    /// chainage_m, reason}` (absent when none)
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub failed_design: Vec<FailedLining>,
    /// the spacing of the measured curves (m; absent for the ellipse model)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub section_spacing_m: Option<f64>,
    /// continuity statistics along the tunnel (the paper's Fig. 13)
    pub continuity: Continuity,
    /// the cloud files the profile read (absolute paths, as survey.toml
    /// named them when the stage ran), for the commands that read the
    /// cloud again (`change`); absent in files written before it was
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub cloud_files: Vec<std::path::PathBuf>,
}

/// profile.json `axis`: the straight axis' frame (its keys at the top, as
/// version 1 wrote them) and, on a curved axis, the centre line.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AxisRecord {
    /// the whole tunnel's straight axis; on a curved one the section frame
    /// at block 0's start (its tangent as `axis`)
    #[serde(flatten)]
    pub frame: FrameJson,
    /// `"curve"` (fitted through the section centres) or `"file"` (the
    /// given alignment); absent for the straight axis (`[axis] model = "line"`)
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
    /// the centre line, `[chainage_m, x, y, z]` at most 1 m apart over the
    /// cloud (chainage: 3-D arc length); absent for the straight axis
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub polyline_world: Vec<[f64; 4]>,
}

impl AxisRecord {
    /// The axis of a profile result.
    pub fn of(result: &ProfileResult) -> Self {
        AxisRecord {
            frame: result.axis,
            model: result.centre_line.as_ref().map(|c| c.model.clone()),
            polyline_world: result.centre_line.as_ref().map(|c| c.polyline_world.clone()).unwrap_or_default(),
        }
    }

    /// Whether the centre line is curved (`model` `"curve"` or `"file"`).
    pub fn is_curved(&self) -> bool {
        self.model.is_some()
    }
}

impl ProfileRecord {
    /// The record of a profile result (`model` = "ellipse").
    pub fn new(result: &ProfileResult, survey: &str, tool_version: &str) -> Self {
        ProfileRecord {
            schema_version: if result.centre_line.is_some() { PROFILE_CURVE_SCHEMA_VERSION } else { SCHEMA_VERSION },
            survey: survey.to_string(),
            tool_version: tool_version.to_string(),
            model: "ellipse".into(),
            axis: AxisRecord::of(result),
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
            lining: Vec::new(),
            failed_lining: Vec::new(),
            section_spacing_m: None,
            design_template: None,
            design: Vec::new(),
            failed_design: Vec::new(),
            cloud_files: Vec::new(),
        }
    }

    /// Whether the pixels ride on the measured lining's curves (`model`
    /// `"measured"` or `"design"`; the design model's pixels are mapped on
    /// the measured lining, the design is what it is compared with).
    pub fn has_lining_curves(&self) -> bool {
        self.model == "measured" || self.model == "design"
    }

    /// The record of a profile result with the measured lining (`model` =
    /// "measured").
    pub fn measured(
        result: &ProfileResult,
        survey: &str,
        tool_version: &str,
        section_spacing_m: f64,
        lining: Vec<LiningSection>,
        failed_lining: Vec<FailedLining>,
    ) -> Self {
        ProfileRecord {
            model: "measured".into(),
            lining,
            failed_lining,
            section_spacing_m: Some(section_spacing_m),
            ..ProfileRecord::new(result, survey, tool_version)
        }
    }

    /// The record of the design model (`model` = "design"): the measured
    /// record, the template and its sections.
    pub fn design(
        measured: ProfileRecord,
        template: DesignTemplate,
        design: Vec<DesignSection>,
        failed_design: Vec<FailedLining>,
    ) -> Self {
        ProfileRecord { model: "design".into(), design_template: Some(template), design, failed_design, ..measured }
    }

    /// The measured lining of block `block` (frame `frame`) lofted through
    /// its curves.
    ///
    /// # Errors
    /// The block has no curve (with the reasons of its failed ones), or a
    /// curve or a pair of neighbours cannot be a lining (named by chainage).
    pub fn lofted(&self, block: usize, frame: BlockFrame) -> Result<Lofted, String> {
        let curves = self.lining_of(block);
        if curves.is_empty() {
            let failed: Vec<String> = self
                .failed_lining
                .iter()
                .filter(|f| f.block == block)
                .take(3)
                .map(|f| format!("{:.2} m: {}", f.chainage_m, f.reason))
                .collect();
            return Err(format!(
                "no lining curve in the block{}; check that the cloud covers it",
                if failed.is_empty() { String::new() } else { format!(" (failed: {})", failed.join("; ")) }
            ));
        }
        let sections = curves
            .iter()
            .map(|c| {
                LiningPolyline::new(c.points_m.clone())
                    .map(|p| (c.chainage_m, p))
                    .map_err(|e| format!("the curve at {:.2} m: {e}", c.chainage_m))
            })
            .collect::<Result<Vec<_>, _>>()?;
        Lofted::new(frame, sections).map_err(|e| e.to_string())
    }

    /// The measured curves of block `block`, in chainage order.
    pub fn lining_of(&self, block: usize) -> Vec<&LiningSection> {
        self.lining.iter().filter(|l| l.block == block).collect()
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
