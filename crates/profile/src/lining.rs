//! The measured lining curve of one section (issue 14, SPEC "Lining models",
//! `measured`): from the points of one cross-section (a slab of a dense MLS
//! cloud projected onto the section plane, or one profile-scanner profile) to
//! one smooth curve from the foot of the left wall over the crown to the foot
//! of the right wall, which the measured lining model uses as its projection
//! surface.
//!
//! Why not a fit of a shape: a masonry lining, a niche or a lay-by has no
//! closed form, and the pixels must land on the lining as it is. Why not the
//! mean of the points near a ray: what is not lining (catenary wires, cables,
//! lamps, vehicles, people) lies *inside* the lining, and what is lining but
//! not on a smooth shape (niches, lay-bys) lies *outside*; so each direction
//! takes the outermost dense surface.
//!
//! # Parameters
//! The points in the section frame (x right, y up, metres, the origin on the
//! tunnel axis, near the lining's centre) and [`LiningParams`] (documented
//! defaults: 0.02 m output spacing, 0.1 m smoothing window, 2 m longest hole).
//!
//! # Returns
//! A [`LiningCurve`]: points ordered left foot -> crown -> right foot about
//! `step_m` of arc apart, the rms of the lining points about it, how many
//! lining points it rests on and the arc ranges it bridges; or a
//! [`LiningError`] that says what is missing (the pipeline reports and skips
//! the section).
//!
//! # Algorithm
//! 1. **Polar bins.** Every point gets its angle `alpha`, clockwise from
//!    straight down about the origin (so left wall, crown and right wall are
//!    one increasing range and the seam lies under the floor), and its radius.
//!    The bins are `bin_m` of arc wide at the median radius (wider where the
//!    section is so sparse that a bin would hold fewer than 10 points on
//!    average).
//! 2. **The outer surface of each bin**: the outermost radius with at least
//!    `min_bin_points` points within `surface_band_m` below it; the bin's
//!    surface radius is their median, its point their centroid. Clutter in
//!    front of a lining that is seen behind it is never outermost; niches and
//!    lay-bys, outward, are kept.
//! 3. **Clutter that hides the lining** (a cable bundle a few cm off the wall
//!    hides the wall behind it, so it is the outermost surface there): an
//!    occluder is a jump in depth at both its edges, so a run of bins at most
//!    `clutter_width_m` wide whose surface lies more than `clutter_depth_m`
//!    inside the trend of the lining on either side of it (the line through
//!    the two bins before it, and through the two after it), and inside its
//!    neighbours at its very edges too (the median radius of the three
//!    points nearest each edge at least `clutter_depth_m / 2` inside the
//!    neighbour's: a jump point by point, not a lining that bends between
//!    coarse bins), is dropped and becomes part of a hole. This runs between the floors found in step 4
//!    (which needs a run longer than any clutter, so it goes first). So a *lining* feature narrower than `clutter_width_m` that stands
//!    inward by more than `clutter_depth_m` with sharp edges (a rib) is taken
//!    for clutter and bridged; outward features of any width (niches,
//!    lay-bys), steps and inward bulges with smooth edges are kept. An
//!    occluder wider than `clutter_width_m` that hides the lining entirely (a
//!    vehicle against the wall) is taken for lining: survey without it.
//! 4. **The floor and the feet.** From each wall's horizontal (alpha = pi/2 on
//!    the left, 3 pi/2 on the right) downwards, the floor candidates are the
//!    places below the axis from where the bins' surface runs towards the
//!    centre line within `floor_slope_rad` of horizontal for at least
//!    `floor_run_m` (two bins or more, from the wall-side edge of the first
//!    to the far edge of the last at their surface points' heights: a bin
//!    of floor seen at grazing incidence is 0.15-0.4 m long); each one's
//!    level is the median height of its first seven bins. Where that finds no floor next to a wall, below its
//!    horizontal a bin without an outer surface by radius gets its surface
//!    by height (the lowest `min_bin_points` points within `surface_band_m`
//!    of height) and the search runs again, each run then starting at its
//!    first bin within `foot_clearance_m` of its level (a bin at the foot
//!    that kept its surface by radius is the wall's corner: on a sparse
//!    slab one bin spans 0.4 m of arc there, next to a floor bin by height
//!    a metre further in; by radius a kerb's top leads the run and is the
//!    floor, so the first pass keeps its first bin): the floor next to a wall is
//!    seen at grazing incidence from the axis, so its radius changes by
//!    about 1 m per metre of floor, and on a sparse slab the radial band
//!    holds one or two of a bin's 10-30 floor points (the design twin: "no
//!    floor found" on 6-11 of 80 curves before). The floor next to a wall
//!    is its first candidate at most `floor_rise_m` above the lowest
//!    candidate of both walls (the track bed
//!    or road): a kerb, a walkway or a bench next to the wall is the floor
//!    there, and the lining's foot is on it (what the scanner sees); a
//!    niche's floor higher up is lining. The wall's lining points end
//!    `foot_clearance_m` above the floor's level (so the floor's roughness is
//!    not taken for wall), and the curve is then extended along the wall's
//!    tangent (step 7's quadratic fit) down to the floor's level: the foot is
//!    where the wall meets the floor's level. The floor is not lining.
//! 5. **The lining points**: the points of the bins between the two floors,
//!    above the clearance, within `surface_band_m` of their bin's surface
//!    radius or of the coarse polyline through the bins' surface points
//!    (centroids): where the lining is oblique to the ray (near the feet,
//!    all the more with the origin above the lining's centre) a bin's radii
//!    span more than the band, 0.14 m over the 0.28 m of wall that one bin
//!    of the small preset's slab holds at a foot, and the radial band alone
//!    kept a few of them, too few for a fit, so the lowest 1-1.5 m of wall
//!    was extrapolated. The wall's last points in the floor's first two
//!    bins (the floor's surface, not the wall's) are lining too where they
//!    are within the band of the polyline's end segment, extended. A bin
//!    with no outer surface of its own (a surface oblique to the radius
//!    spreads its points over more radius than the band: a niche's back
//!    wall below the axis on a slab where one scan line is in the niche)
//!    gives its points within the band of the coarse polyline between two
//!    nodes; beyond the end nodes, down to the feet, within the band of the
//!    line through the lining points of the last two bins that have them,
//!    bin by bin (an end segment extended by a metre is off the wall by its
//!    nodes' noise). Each
//!    point has its arc length `s`, its projection on the polyline, and the
//!    points are ordered by it.
//! 6. **Smoothing**: every `step_m` of arc, a total-least-squares line through
//!    the lining points within `smooth_m / 2` of arc on either side (at least
//!    5 points, and two on either side where there are: widened to the
//!    nearest), and the point of that line nearest the coarse polyline. The
//!    noise falls as `1/sqrt(points in the window)`; on a curve of radius R
//!    the line's bias is `smooth_m^2 / (24 R)` (0.08 mm at 5 m); a sharp
//!    feature smaller than `smooth_m` (the edge of a niche) is rounded over
//!    about `smooth_m / 2` on either side of it.
//! 7. **Holes**: where consecutive lining points are more than `smooth_m`
//!    apart, in arc or in the plane (occlusions; a niche's side wall, seen
//!    edge-on from the axis, so without its own bins). A hole up to
//!    `max_gap_m` is bridged by a cubic Hermite curve between the samples at
//!    its edges, with the tangents of a quadratic fit over `bridge_fit_m` of
//!    lining points at either edge (over a 1.5 m occlusion of a 5-7 m radius
//!    wall it stays within 8 mm of the wall on 3 mm noise, the tests' number);
//!    where the chord turns by more than 30 degrees
//!    from either tangent (a step: a niche's side wall, an overhang's
//!    ceiling), along the step's faces where the section's points link
//!    them: the shortest chain of points (links of at most `smooth_m`,
//!    costed by their squared length, so that it hops from neighbour to
//!    neighbour) among those within the hole's angle widened by two bins
//!    and within `surface_band_m` of the radii between its edges', each
//!    inner point then on the line through the chain's points within
//!    `smooth_m / 2` of its arc; no chain, or one more than 4 times the
//!    chord, a straight line. An overhang seen edge-on from the origin (a
//!    lay-by's ceiling at the axis's height) lies all in the bins at the
//!    hole's end, behind their outermost surface; a mobile scanner sees
//!    it from along the track, so its points can be in the slab.
//!    A longer hole is an error naming its position. Holes are recorded.
//! 8. **Checks**: at least `min_points` lining points, and holes covering at
//!    most `1 - min_coverage` of the curve's arc.
//!
//! # Limits
//! - Points beyond the lining that are dense (terrain past a portal, the far
//!   wall of a cross passage) are outermost, so they are taken for lining, as a
//!   niche would be.
//! - An occluder wider than `clutter_width_m` (a vehicle), or one standing on
//!   the floor against the wall (a person, hiding the wall's foot: there is
//!   no lining after it to judge it against), is taken for lining.
//! - The curve is a function of the angle about the origin, but across a
//!   step: a part of the lining hidden from the origin behind another (an
//!   overhang) is followed along its faces where the section holds their
//!   points, and bridged straight where it does not. A chain that runs
//!   along clutter within `smooth_m` of a step's faces (a cable bundle at
//!   the step's corner) would be followed too.
//!
//! Cost: one `atan2` per point, a counting sort into the bins, a sort of the
//! lining points along the arc and one 2 x 2 line fit per output point:
//! about 0.7 ms for a 4 500-point profile and 3 ms for a 20 000-point slab
//! (release build, one core; the tests print it).

use std::f64::consts::{FRAC_PI_2, PI, TAU};
use thiserror::Error;
use tunnelrecon_geometry::P2;

/// Points a polar bin holds on average, at least (a sparse section gets wider bins).
const MEAN_BIN_POINTS: f64 = 10.0;
/// The fastest change of a bin's radius along the arc that is a trend of the
/// lining (m per m): a surface seen at 45 degrees from its normal.
const MAX_TREND: f64 = std::f64::consts::FRAC_1_SQRT_2;
/// Fewest points a local line fit uses.
const MIN_FIT_POINTS: usize = 5;
/// Points of a bin's outer surface at either edge whose median radius is the
/// surface's depth there (a median of three: one noisy point does not make a jump).
const EDGE_POINTS: usize = 3;
/// Bins of the floor next to a wall whose median is the floor's level.
const FLOOR_LEVEL_BINS: usize = 7;
/// A hole whose chord turns by more than this from an edge tangent is a step,
/// bridged straight.
const STEP_TURN_RAD: f64 = 30.0 * PI / 180.0;

/// Parameters of [`extract_lining`]; `Default` gives the documented values.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct LiningParams {
    /// arc between output points (m); default 0.02
    pub step_m: f64,
    /// arc of one polar bin at the median radius (m), widened where the
    /// section is sparse so that a bin holds 10 points on average; default 0.05
    pub bin_m: f64,
    /// radial thickness of the outer surface in a bin, and the half-width of
    /// the band of points kept around it (m); default 0.02 (about 6 times
    /// the noise of a profile scanner)
    pub surface_band_m: f64,
    /// points a bin's outer surface needs (fewer is noise); default 3
    pub min_bin_points: usize,
    /// arc of the local line fit: the smoothing scale (m); default 0.1
    pub smooth_m: f64,
    /// widest inward dip taken for clutter hiding the lining (m); default 0.5
    pub clutter_width_m: f64,
    /// shallowest such dip (m); default 0.01
    pub clutter_depth_m: f64,
    /// longest hole bridged (m of arc); default 2.0
    pub max_gap_m: f64,
    /// arc of lining points whose quadratic fit gives the tangent at a hole's
    /// edge or at a foot (m); default 0.3
    pub bridge_fit_m: f64,
    /// a surface within this angle of horizontal below the axis is floor
    /// (rad); default 30 degrees
    pub floor_slope_rad: f64,
    /// ... if it runs towards the centre line this far (m); default 0.3
    pub floor_run_m: f64,
    /// ... and lies at most this far above the lowest such surface of the
    /// section (the track bed or road) (m); default 0.5: a kerb, a walkway or
    /// a bench next to the wall is floor, a niche's floor higher up is lining
    pub floor_rise_m: f64,
    /// the wall's lining points end this far above the floor (m); default 0.05
    pub foot_clearance_m: f64,
    /// fewest lining points of a section; default 200
    pub min_points: usize,
    /// least fraction of the curve's arc backed by lining points; default 0.5
    pub min_coverage: f64,
}

impl Default for LiningParams {
    fn default() -> Self {
        LiningParams {
            step_m: 0.02,
            bin_m: 0.05,
            surface_band_m: 0.02,
            min_bin_points: 3,
            smooth_m: 0.1,
            clutter_width_m: 0.5,
            clutter_depth_m: 0.01,
            max_gap_m: 2.0,
            bridge_fit_m: 0.3,
            floor_slope_rad: 30f64.to_radians(),
            floor_run_m: 0.3,
            floor_rise_m: 0.5,
            foot_clearance_m: 0.05,
            min_points: 200,
            min_coverage: 0.5,
        }
    }
}

impl LiningParams {
    fn check(&self) -> Result<(), LiningError> {
        let positive = [
            ("step_m", self.step_m),
            ("bin_m", self.bin_m),
            ("surface_band_m", self.surface_band_m),
            ("smooth_m", self.smooth_m),
            ("clutter_width_m", self.clutter_width_m),
            ("clutter_depth_m", self.clutter_depth_m),
            ("max_gap_m", self.max_gap_m),
            ("bridge_fit_m", self.bridge_fit_m),
            ("foot_clearance_m", self.foot_clearance_m),
            ("floor_run_m", self.floor_run_m),
            ("floor_rise_m", self.floor_rise_m),
        ];
        for (name, value) in positive {
            if !(value > 0.0 && value.is_finite()) {
                return Err(LiningError::Parameter { name, value, expected: "a finite length > 0 m" });
            }
        }
        if !(self.floor_slope_rad > 0.0 && self.floor_slope_rad < FRAC_PI_2) {
            return Err(LiningError::Parameter {
                name: "floor_slope_rad",
                value: self.floor_slope_rad,
                expected: "an angle in (0, pi/2) rad",
            });
        }
        if !(self.min_coverage >= 0.0 && self.min_coverage <= 1.0) {
            return Err(LiningError::Parameter {
                name: "min_coverage",
                value: self.min_coverage,
                expected: "a fraction in [0, 1]",
            });
        }
        if self.min_bin_points == 0 {
            return Err(LiningError::Parameter { name: "min_bin_points", value: 0.0, expected: "at least 1" });
        }
        if self.min_points < MIN_FIT_POINTS {
            return Err(LiningError::Parameter {
                name: "min_points",
                value: self.min_points as f64,
                expected: "at least 5 (one local line fit)",
            });
        }
        Ok(())
    }
}

/// The lining curve of one section, in the section frame.
#[derive(Debug, Clone, PartialEq)]
pub struct LiningCurve {
    /// ordered left foot -> crown -> right foot, about `step_m` of arc apart (m)
    pub points_m: Vec<P2>,
    /// rms distance of the lining points to the curve (m)
    pub rms_m: f64,
    /// lining points the curve rests on
    pub n_points: usize,
    /// arc ranges bridged, (from, to) in m of arc along `points_m` from its
    /// first point: occlusions, clutter dropped, a niche's side walls (seen
    /// edge-on, bridged straight), a foot extended more than `smooth_m`
    pub holes: Vec<(f64, f64)>,
}

/// Why a section has no lining curve; each says what is missing.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum LiningError {
    /// Too few points, or too few of them on the lining.
    #[error("the section has {n_points} lining points ({n_total} points in all), at least {min} are needed; widen slice_width_m or check that the cloud covers this chainage")]
    TooFewPoints {
        /// lining points found
        n_points: usize,
        /// points given
        n_total: usize,
        /// lining points needed
        min: usize,
    },
    /// Holes cover too much of the lining.
    #[error("lining points cover {coverage_pct:.0} % of the lining's {arc_m:.2} m of arc, at least {min_pct:.0} % are needed; the section is mostly occluded")]
    LowCoverage {
        /// covered fraction (%)
        coverage_pct: f64,
        /// least fraction (%)
        min_pct: f64,
        /// the curve's arc (m)
        arc_m: f64,
    },
    /// A hole longer than the longest bridged.
    #[error("a hole of {length_m:.2} m of arc in the lining, from ({fx:.3}, {fy:.3}) to ({tx:.3}, {ty:.3}) m (section frame), {arc_from_m:.2} m of arc from the left end; at most {max_m:.2} m is bridged (max_gap_m)", fx = .from_m[0], fy = .from_m[1], tx = .to_m[0], ty = .to_m[1])]
    Gap {
        /// the hole's arc length (m)
        length_m: f64,
        /// the last lining point before it (m, section frame)
        from_m: P2,
        /// the first lining point after it (m, section frame)
        to_m: P2,
        /// where it starts, arc from the left end of the lining points (m)
        arc_from_m: f64,
        /// `max_gap_m`
        max_m: f64,
    },
    /// No floor below a wall, so no foot.
    #[error("no floor found below the {side} wall (no surface below the axis within {slope_deg:.0} degrees of horizontal over {run_m:.2} m towards the centre line, within floor_rise_m of the lowest); the section must reach the track bed or road next to both walls")]
    NoFloor {
        /// "left" or "right"
        side: &'static str,
        /// `floor_slope_rad` in degrees
        slope_deg: f64,
        /// `floor_run_m`
        run_m: f64,
    },
    /// The points do not surround the origin.
    #[error("the points' median distance to the section origin is {median_radius_m:.3} m: the origin must be on the tunnel axis, inside the lining")]
    NotAroundOrigin {
        /// median radius (m)
        median_radius_m: f64,
    },
    /// A point is NaN or infinite.
    #[error("point {index} of the section is not finite ({x}, {y})")]
    NonFinite {
        /// its index
        index: usize,
        /// its x
        x: f64,
        /// its y
        y: f64,
    },
    /// A parameter is out of range.
    #[error("invalid lining parameter {name} = {value}: expected {expected}")]
    Parameter {
        /// the parameter
        name: &'static str,
        /// its value
        value: f64,
        /// what is expected
        expected: &'static str,
    },
}

/// The measured lining curve of one section; see the module docs.
pub fn extract_lining(points_m: &[P2], params: &LiningParams) -> Result<LiningCurve, LiningError> {
    params.check()?;
    if let Some(index) = points_m.iter().position(|p| !(p[0].is_finite() && p[1].is_finite())) {
        let [x, y] = points_m[index];
        return Err(LiningError::NonFinite { index, x, y });
    }
    let n_total = points_m.len();
    let too_few = |n_points| LiningError::TooFewPoints { n_points, n_total, min: params.min_points };
    if n_total < params.min_points {
        return Err(too_few(n_total));
    }

    // 1. polar bins (a counting sort)
    let polar: Vec<(f64, f64)> = points_m.iter().map(|p| (alpha_of(*p), norm(*p))).collect();
    // the median radius sizes the bins; a strided sample of ~1000 is enough
    let mut radii: Vec<f64> = polar.iter().step_by((n_total / 1024).max(1)).map(|q| q.1).collect();
    let r_ref = median(&mut radii);
    if !(r_ref > 2.0 * params.bin_m) {
        return Err(LiningError::NotAroundOrigin { median_radius_m: r_ref });
    }
    let bin_m = params.bin_m.max(MEAN_BIN_POINTS * TAU * r_ref / n_total as f64);
    let bins = Bins::new(&polar, ((TAU * r_ref / bin_m).ceil() as usize).max(16));

    // 2. outer surface
    let mut buffer = Vec::new();
    let mut surface: Vec<Option<Surface>> =
        (0..bins.n).map(|b| outer_surface(points_m, &polar, bins.members(b), &mut buffer, params)).collect();

    // 4. the floor next to each wall
    let no_floor =
        |side| LiningError::NoFloor { side, slope_deg: params.floor_slope_rad.to_degrees(), run_m: params.floor_run_m };
    let (left_end, right_start) = (bins.of(FRAC_PI_2), bins.of(1.5 * PI));
    let mut left_runs = flat_runs(&surface, (0..=left_end).rev(), -1.0, false, bins.d_alpha, params);
    let mut right_runs = flat_runs(&surface, right_start..bins.n, 1.0, false, bins.d_alpha, params);
    let (left, right) = find_floors(&left_runs, &right_runs, params);
    // where no floor is found by radius: below that wall's horizontal, the
    // bins without a surface by radius get their surface by height (the
    // floor at grazing incidence: its surface by height, `surface_by`); where the radius finds
    // the floor, nothing changes
    let (left, right) = if left.is_none() || right.is_none() {
        let below: Vec<Option<Surface>> = (0..bins.n)
            .map(|b| {
                let under = (left.is_none() && b <= left_end) || (right.is_none() && b >= right_start);
                surface[b].or_else(|| {
                    under
                        .then(|| {
                            let height = |i: usize| -points_m[i][1];
                            surface_by(points_m, &polar, bins.members(b), &mut buffer, params, height)
                        })
                        .flatten()
                })
            })
            .collect();
        if left.is_none() {
            left_runs = flat_runs(&below, (0..=left_end).rev(), -1.0, true, bins.d_alpha, params);
        }
        if right.is_none() {
            right_runs = flat_runs(&below, right_start..bins.n, 1.0, true, bins.d_alpha, params);
        }
        find_floors(&left_runs, &right_runs, params)
    } else {
        (left, right)
    };
    let (left, right) = (left.ok_or(no_floor("left"))?, right.ok_or(no_floor("right"))?);
    // step 3 between the floors, so that the floor is nobody's neighbour (its
    // radius about the origin falls fast past a foot); the floor's
    // detection needs a run longer than any clutter, so it goes first
    let max_bins = ((params.clutter_width_m / (r_ref * bins.d_alpha)).round() as usize).max(2);
    let bin_arc_m = r_ref * bins.d_alpha;
    // the bins without an outer surface of their own (not those dropped as clutter)
    let bare: Vec<bool> = surface.iter().map(Option::is_none).collect();
    drop_clutter(&mut surface[left.bin + 1..right.bin], max_bins, bin_arc_m, params.clutter_depth_m);

    // 5. lining points (with their bin's node) and the coarse polyline
    // through the bins' surface points between the floors
    let mut nodes: Vec<P2> = Vec::new();
    let mut node_of: Vec<(usize, usize, f64)> = Vec::new(); // (bin, node, surface radius)
    for b in left.bin + 1..right.bin {
        if let Some(Surface { r_m, at_m, .. }) = surface[b] {
            node_of.push((b, nodes.len(), r_m));
            nodes.push(at_m);
        }
    }
    if nodes.len() < 2 {
        return Err(too_few(0));
    }
    let coarse = Coarse::new(nodes);
    let mut lining: Vec<(usize, P2)> = Vec::new();
    // and the wall's last points in the floor's first bins, on the line of
    // the coarse polyline's end segment (a floor bin's surface is the
    // floor's, and at the feet a bin spans 0.1-0.3 m of wall)
    let last_node = coarse.p.len() - 1;
    let feet = [left.bin.saturating_sub(1), left.bin]
        .map(|b| (b, 0, f64::NAN))
        .into_iter()
        .chain([right.bin, right.bin + 1].map(|b| (b, last_node, f64::NAN)))
        .filter(|q| q.0 < bins.n);
    // and the points of the bins between the floors that have no outer
    // surface of their own: a surface oblique to the radius spreads a bin's
    // points over more radius than the band (a niche's back wall below the
    // axis, seen 25-35 degrees off its normal on a slab of two scan lines
    // of which one is in the niche: 5-6 points a bin over 0.13 m of
    // radius; its lowest metre had no lining points and was extrapolated
    // along the edge's tangent, 0.29 m out at the foot). Between two
    // nodes, the points on the coarse polyline there
    let (first_bin, last_bin) = (node_of[0].0, node_of[last_node].0);
    let interior =
        (first_bin + 1..last_bin).filter(|&b| bare[b]).map(|b| (b, node_of.partition_point(|q| q.0 < b), f64::NAN));
    let above_floor = |i: usize| {
        let floor_y_m = if polar[i].0 < PI { left.y_m } else { right.y_m };
        points_m[i][1] > floor_y_m + params.foot_clearance_m
    };
    let mut by_bin: Vec<(usize, P2)> = Vec::new();
    for (b, node, r_b) in node_of.iter().copied().chain(feet).chain(interior) {
        for &i in bins.members(b) {
            if !above_floor(i) {
                continue;
            }
            let r = polar[i].1;
            // within the band of the bin's surface radius, or of the
            // surface itself where it is oblique to the radius (near the
            // feet a bin's radii span more than the band)
            if (r - r_b).abs() <= params.surface_band_m
                || coarse.surface_distance2(points_m[i], node) <= params.surface_band_m.powi(2)
            {
                lining.push((node, points_m[i]));
                by_bin.push((b, points_m[i]));
            }
        }
    }
    // beyond the end nodes (down to a foot), grown bin by bin from the
    // wall's lining points: the points within the band of the line through
    // those of the last two bins that have them (an end segment of the
    // coarse polyline, extended by a metre or more, is off the wall by its
    // nodes' noise: 2 cm at a foot 1.5 m down, where a kerb's top meets the wall)
    let ends = [
        (node_of.get(1).map(|q| q.0), first_bin, 0),
        (last_node.checked_sub(1).map(|k| node_of[k].0), last_bin, last_node),
    ];
    for (second, end_bin, node) in ends {
        let of = |b: usize| by_bin.iter().filter(move |q| q.0 == b).map(|q| q.1);
        let mut last_two: [Vec<P2>; 2] = [second.map_or(Vec::new(), |b| of(b).collect()), of(end_bin).collect()];
        let walk: Vec<usize> =
            if node == 0 { (left.bin + 1..first_bin).rev().collect() } else { (last_bin + 1..right.bin).collect() };
        for b in walk.into_iter().filter(|&b| bare[b]) {
            let reference: Vec<P2> = last_two.concat();
            if reference.len() < 2 {
                break;
            }
            let (c, d) = line_fit(&reference, [1.0, 0.0]);
            let accepted: Vec<P2> = bins
                .members(b)
                .iter()
                .filter(|&&i| above_floor(i))
                .map(|&i| points_m[i])
                .filter(|p| ((p[0] - c[0]) * d[1] - (p[1] - c[1]) * d[0]).abs() <= params.surface_band_m)
                .collect();
            if accepted.is_empty() {
                continue;
            }
            lining.extend(accepted.iter().map(|&p| (node, p)));
            last_two = [std::mem::take(&mut last_two[1]), accepted];
        }
    }
    if lining.len() < params.min_points {
        return Err(too_few(lining.len()));
    }
    let mut along: Vec<(f64, P2)> = lining.iter().map(|&(node, p)| (coarse.project(p, node), p)).collect();
    along.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let (s_of, pts): (Vec<f64>, Vec<P2>) = along.into_iter().unzip();

    // segments between holes; a run too short to fit is dropped into the hole
    let mut segments: Vec<(usize, usize)> = Vec::new();
    let mut first = 0;
    for i in 1..=pts.len() {
        // a gap in arc, or a jump across a step (seen edge-on, so short in arc)
        if i == pts.len() || s_of[i] - s_of[i - 1] > params.smooth_m || dist(pts[i], pts[i - 1]) > params.smooth_m {
            if i - first >= MIN_FIT_POINTS {
                segments.push((first, i));
            }
            first = i;
        }
    }
    let n_points: usize = segments.iter().map(|(a, b)| b - a).sum();
    if n_points < params.min_points {
        return Err(too_few(n_points));
    }
    for w in segments.windows(2) {
        let (end, start) = (w[0].1 - 1, w[1].0);
        let length_m = s_of[start] - s_of[end];
        if length_m > params.max_gap_m {
            return Err(LiningError::Gap {
                length_m,
                from_m: pts[end],
                to_m: pts[start],
                arc_from_m: s_of[end] - s_of[0],
                max_m: params.max_gap_m,
            });
        }
    }

    // 6. smoothing, 7. bridges and feet
    let mut out = Curve::default();
    for (k, &(a, b)) in segments.iter().enumerate() {
        let (seg_pts, seg_s) = (&pts[a..b], &s_of[a..b]);
        let samples = smooth_segment(seg_pts, seg_s, &coarse, params);
        let (Some(&(s_first, q_first)), Some(&(s_last, q_last))) = (samples.first(), samples.last()) else {
            continue;
        };
        let t_first = edge_tangent(seg_pts, seg_s, true, q_first, params);
        if k == 0 {
            out.foot(q_first, [-t_first[0], -t_first[1]], s_first, left.y_m, true, params)?;
        } else if let Some(&(s_prev, q_prev, t_prev)) = out.open_edge.as_ref() {
            let faces = |p0: P2, p1: P2| face_path(points_m, &polar, p0, p1, bins.d_alpha, params);
            out.bridge((s_prev, q_prev, t_prev), (s_first, q_first, t_first), params.step_m, faces);
        }
        out.extend(&samples);
        let t_last = edge_tangent(seg_pts, seg_s, false, q_last, params);
        out.open_edge = Some((s_last, q_last, t_last));
        if k + 1 == segments.len() {
            out.foot(q_last, t_last, s_last, right.y_m, false, params)?;
        }
    }

    // 8. coverage and rms
    let arc = out.arc_lengths();
    let total_m = arc.last().copied().unwrap_or(0.0);
    let holes: Vec<(f64, f64)> = out.holes.iter().map(|&(i, j)| (arc[i], arc[j])).collect();
    let covered = 1.0 - holes.iter().map(|h| h.1 - h.0).sum::<f64>() / total_m.max(f64::MIN_POSITIVE);
    if covered < params.min_coverage {
        return Err(LiningError::LowCoverage {
            coverage_pct: 100.0 * covered,
            min_pct: 100.0 * params.min_coverage,
            arc_m: total_m,
        });
    }
    let sum_sq: f64 = segments.iter().flat_map(|&(a, b)| a..b).map(|i| out.distance2_near(pts[i], s_of[i])).sum();
    Ok(LiningCurve { points_m: out.points, rms_m: (sum_sq / n_points as f64).sqrt(), n_points, holes })
}

/// Angle clockwise from straight down, in [0, 2 pi).
fn alpha_of(p: P2) -> f64 {
    (-p[0]).atan2(-p[1]).rem_euclid(TAU)
}

fn median(v: &mut [f64]) -> f64 {
    let mid = v.len() / 2;
    let (_, m, _) = v.select_nth_unstable_by(mid, f64::total_cmp);
    *m
}

/// The points' indices sorted into equal polar bins.
struct Bins {
    n: usize,
    d_alpha: f64,
    start: Vec<usize>,
    order: Vec<usize>,
}

impl Bins {
    fn new(polar: &[(f64, f64)], n: usize) -> Self {
        let d_alpha = TAU / n as f64;
        let of = |alpha: f64| ((alpha / d_alpha) as usize).min(n - 1);
        let mut start = vec![0usize; n + 1];
        for q in polar {
            start[of(q.0) + 1] += 1;
        }
        for b in 0..n {
            start[b + 1] += start[b];
        }
        let mut fill = start.clone();
        let mut order = vec![0usize; polar.len()];
        for (i, q) in polar.iter().enumerate() {
            let b = of(q.0);
            order[fill[b]] = i;
            fill[b] += 1;
        }
        Bins { n, d_alpha, start, order }
    }
    fn of(&self, alpha: f64) -> usize {
        ((alpha / self.d_alpha) as usize).min(self.n - 1)
    }
    fn members(&self, b: usize) -> &[usize] {
        &self.order[self.start[b]..self.start[b + 1]]
    }
}

/// The outer surface of a bin: its radius and the centroid of its points,
/// and the median radius of its `EDGE_POINTS` points nearest either edge
/// of the bin (in angle): what [`drop_clutter`] takes for the surface's
/// depth at the bin's edges.
#[derive(Debug, Clone, Copy)]
struct Surface {
    r_m: f64,
    at_m: P2,
    /// at the bin's low-angle edge (m)
    r_lo_m: f64,
    /// at the bin's high-angle edge (m)
    r_hi_m: f64,
}

/// The outermost radius of a bin with `min_bin_points` within
/// `surface_band_m` below it: the median radius and the centroid of those
/// points. `buffer` is scratch space, reused from bin to bin.
fn outer_surface(
    points_m: &[P2],
    polar: &[(f64, f64)],
    members: &[usize],
    buffer: &mut Vec<usize>,
    params: &LiningParams,
) -> Option<Surface> {
    surface_by(points_m, polar, members, buffer, params, |i| polar[i].1)
}

/// The outermost cluster of a bin's points by `depth` (larger is further
/// out): the first with `min_bin_points` points within `surface_band_m` of
/// depth below its outermost point. By radius ([`outer_surface`]); by
/// height (the lowest points) for the floor search where the radius finds
/// no floor: the floor near a foot is seen at grazing incidence from the
/// axis (12 degrees at a 5.3 m wall over a floor 1.1 m down), so its radius
/// changes by about 1 m per metre of floor, and a radial band of 0.02 m
/// holds one or two of a bin's 10-30 floor points at the design twin's
/// 40 mm sampling (issue 14). A floor is within `floor_slope_rad` of
/// horizontal by definition, so its thickness is measured in height.
fn surface_by(
    points_m: &[P2],
    polar: &[(f64, f64)],
    members: &[usize],
    buffer: &mut Vec<usize>,
    params: &LiningParams,
    depth: impl Fn(usize) -> f64,
) -> Option<Surface> {
    buffer.clear();
    buffer.extend_from_slice(members);
    buffer.sort_by(|&a, &b| depth(b).total_cmp(&depth(a)));
    let r = |k: usize| depth(buffer[k]);
    let mut end = 0;
    for i in 0..buffer.len() {
        end = end.max(i);
        while end < buffer.len() && r(i) - r(end) <= params.surface_band_m {
            end += 1;
        }
        if end - i >= params.min_bin_points {
            let cluster = &buffer[i..end];
            let n = cluster.len() as f64;
            let at_m = [0, 1].map(|c| cluster.iter().map(|&k| points_m[k][c]).sum::<f64>() / n);
            // the radii at either edge: the cluster's points by angle
            let mut by_angle: Vec<(f64, f64)> = cluster.iter().map(|&k| polar[k]).collect();
            by_angle.sort_by(|a, b| a.0.total_cmp(&b.0));
            let m = EDGE_POINTS.min(by_angle.len());
            let edge = |part: &[(f64, f64)]| median(&mut part.iter().map(|q| q.1).collect::<Vec<f64>>());
            let (r_lo_m, r_hi_m) = (edge(&by_angle[..m]), edge(&by_angle[by_angle.len() - m..]));
            // sorted by decreasing depth: the median is the middle one
            return Some(Surface { r_m: polar[cluster[cluster.len() / 2]].1, at_m, r_lo_m, r_hi_m });
        }
    }
    None
}

/// Clutter hiding the lining: a run of bins at most `max_bins` wide whose
/// surface lies more than `depth_m` inside the lining's trend on both sides
/// of it: at its start, below the line through the two bins before it; at
/// its end, below the line through the two bins after it, the bin after it
/// back at least halfway up to the trend before it (an occluder in front of
/// the lining is a jump in depth at both its edges, and the lining goes on
/// behind it). And the jump itself, point by point: the surface's depth at
/// the run's edge (its edge points, [`Surface::r_lo_m`] and `r_hi_m`) at
/// least `depth_m / 2` inside that of the bin next to it on both sides. A
/// lining whose radius about the origin bends by more than `depth_m` within
/// two bins (a concave corner, a break's edge, next to where an off-centre
/// wall is nearest the origin; on a slab of 1-2 scan lines a bin is 0.17 m
/// wide) is below both trends too, but continuous at its edges: kept (the
/// design twin's over-break's upper edge was bridged over 0.46 m, 15 mm
/// inside the wall). Trends, not
/// levels, because a wall's radius about the origin changes by up to a few
/// cm a bin where the wall is oblique to the radius (near the feet), and a
/// wall next to a niche's edge is a jump at one edge only; two bins, so that
/// clutter further on does not bend the trend. A pair whose radius changes
/// faster than `MAX_TREND` per metre of arc (a surface seen at more than 45
/// degrees from its normal, or a step) is no trend. Empty bins (sparse data)
/// up to half `max_bins` may lie between. Without a trend on either side (at
/// the ends) nothing is dropped.
fn drop_clutter(surface: &mut [Option<Surface>], max_bins: usize, bin_arc_m: f64, depth_m: f64) {
    let valid: Vec<(usize, f64)> = surface.iter().enumerate().filter_map(|(b, q)| q.map(|q| (b, q.r_m))).collect();
    let edges: Vec<(f64, f64)> = surface.iter().flatten().map(|q| (q.r_lo_m, q.r_hi_m)).collect();
    // a jump in depth between valid[i] and the next valid bin
    let jump_after = |i: usize| edges[i].1 - edges[i + 1].0 >= 0.5 * depth_m;
    let jump_before = |i: usize| edges[i + 1].0 - edges[i].1 >= 0.5 * depth_m;
    let near = |i: usize, j: usize| valid[j].0 - valid[i].0 <= max_bins / 2 + 1;
    // the radius at bin `at` on the line through valid[i] and valid[i + 1],
    // if they are near and the line is a trend
    let trend = |i: usize, at: usize| {
        let (a, b) = (valid[i], valid[i + 1]);
        let slope = (b.1 - a.1) / (b.0 - a.0) as f64;
        (near(i, i + 1) && slope.abs() <= MAX_TREND * bin_arc_m).then_some(a.1 + slope * (at as f64 - a.0 as f64))
    };
    let below = |i: usize, at: (usize, f64)| trend(i, at.0).is_some_and(|r| r > at.1 + depth_m);
    let mut k = 2;
    while k + 2 < valid.len() {
        let (before, start) = (k - 2, valid[k]);
        let mut end = None;
        if near(k - 1, k) && below(before, start) {
            let mut j = k;
            while j + 2 < valid.len() && valid[j].0 - start.0 < max_bins && near(j, j + 1) {
                // an end: a jump up to the trend after the run, which is the
                // lining's before the run continued (at least halfway back
                // up to it: a wall below a niche's edge never comes back)
                let (last, after) = (valid[j], valid[j + 1]);
                let back_up = match (trend(before, last.0), trend(before, after.0)) {
                    (Some(at_last), Some(at_after)) => after.1 >= at_after - 0.5 * (at_last - last.1),
                    _ => false,
                };
                if back_up && below(j + 1, last) && jump_after(k - 1) && jump_before(j) {
                    end = Some(j);
                    break;
                }
                // the next bin must be below the trend before the run too
                if !below(before, valid[j + 1]) {
                    break;
                }
                j += 1;
            }
        }
        match end {
            Some(j) => {
                for q in &valid[k..=j] {
                    surface[q.0] = None;
                }
                k = j + 1;
            }
            None => k += 1,
        }
    }
}

/// A floor candidate next to one wall: the first bin of a near-horizontal
/// run below the axis, and its level.
#[derive(Debug, Clone, Copy)]
struct Floor {
    bin: usize,
    y_m: f64,
}

/// The near-horizontal runs below the axis, at least `floor_run_m` towards
/// the centre line (so facing up), in the order of the walk down one wall.
fn flat_runs(
    surface: &[Option<Surface>],
    walk: impl Iterator<Item = usize>,
    side_x: f64,
    by_height: bool,
    d_alpha: f64,
    params: &LiningParams,
) -> Vec<Floor> {
    let seen: Vec<(usize, P2)> = walk.filter_map(|b| surface[b].map(|q| (b, q.at_m))).collect();
    let tan = params.floor_slope_rad.tan();
    // near-horizontal, towards the centre line, no hole between
    let flat = |a: (usize, P2), b: (usize, P2)| {
        let dx = (b.1[0] - a.1[0]) * side_x;
        a.0.abs_diff(b.0) <= 2 && dx < 0.0 && (b.1[1] - a.1[1]).abs() <= tan * dx.abs()
    };
    let mut runs = Vec::new();
    let mut k = 0;
    while k + 1 < seen.len() {
        let run = (k..seen.len() - 1).take_while(|&j| flat(seen[j], seen[j + 1])).count();
        let level = |from: usize| {
            let mut ys: Vec<f64> =
                seen[from..=(k + run).min(from + FLOOR_LEVEL_BINS - 1)].iter().map(|q| q.1[1]).collect();
            median(&mut ys)
        };
        // where the floor is searched by height (step 4's second pass): a
        // bin that kept its surface by radius at the foot is the wall's
        // corner (its outermost points), its point above the floor's level,
        // and the floor's bins by height beyond it have their centroids
        // 0.5-1 m further in (the floor across the whole bin), so the link
        // between them passes as flat (design twin seed 3, 0.00 m: a 0.39 m
        // bin, 0.14 m above the road; as the floor's first bin it ended the
        // wall 0.2 m up and the foot was extrapolated 8 cm inside the
        // wall). There the floor starts at its first bin within
        // `foot_clearance_m` of its level. Not by radius: a kerb's top
        // leads the run there, 0.15 m above a level the road's bins set,
        // and is the floor (trimmed, the curve ran over the kerb: seed 1,
        // 29.50 m)
        let first = if by_height {
            (k..=k + run).find(|&j| seen[j].1[1] <= level(k) + params.foot_clearance_m).unwrap_or(k)
        } else {
            k
        };
        // how far the run's surface runs: from the wall-side edge of its
        // first bin to the far edge of its last, each at its surface
        // point's height, not between the bins' surface points (short of
        // it by a bin's footprint, 0.15-0.4 m of arc at a foot and longer
        // on a floor seen at grazing incidence: as much as `floor_run_m`).
        // A kerb's top 0.6 m wide against the wall of the masonry twin with
        // a portal (block 1, 32.50 m) spans 2.3 bins of 0.29 m seen from the
        // axis: their surface points lay 0.28 m apart, it was no floor, the
        // road in front of it was, and the curve ran from the kerb's edge
        // along its top to the wall, 0.56 m inside the lining
        let (p, q) = (seen[first], seen[k + run]);
        let edge = |b: usize, wall_side: bool| {
            let upper = (side_x < 0.0) == wall_side;
            (b + usize::from(upper)) as f64 * d_alpha
        };
        let reach = (p.1[1] * edge(p.0, true).tan() - q.1[1] * edge(q.0, false).tan()).abs();
        if first < k + run && p.1[1] < 0.0 && reach >= params.floor_run_m {
            runs.push(Floor { bin: seen[first].0, y_m: level(first) });
        }
        k += run.max(1);
    }
    runs
}

/// The floor next to each wall: the first of its runs within `floor_rise_m`
/// of the lowest run of both walls (the track bed or road).
fn find_floors(left: &[Floor], right: &[Floor], params: &LiningParams) -> (Option<Floor>, Option<Floor>) {
    let lowest = left.iter().chain(right).map(|f| f.y_m).fold(f64::INFINITY, f64::min);
    let first = |runs: &[Floor]| runs.iter().find(|f| f.y_m <= lowest + params.floor_rise_m).copied();
    (first(left), first(right))
}

/// The polyline through the bins' surface points, with its arc length.
struct Coarse {
    p: Vec<P2>,
    s: Vec<f64>,
}

impl Coarse {
    fn new(p: Vec<P2>) -> Self {
        let mut s = vec![0.0; p.len()];
        for i in 1..p.len() {
            s[i] = s[i - 1] + dist(p[i], p[i - 1]);
        }
        Coarse { p, s }
    }
    /// Arc length of a point of node `node`'s bin: its projection on the
    /// nearest of the polyline's segments next to that node (beyond the
    /// ends, on the end segments' lines). A projection, not an interpolation
    /// in angle, so that a step (a chord between two bins) is not stretched
    /// over the points of the bins at its ends.
    fn project(&self, p: P2, node: usize) -> f64 {
        let last = self.p.len() - 2;
        let mut best = (f64::INFINITY, 0.0);
        for j in node.saturating_sub(2).min(last)..=(node + 1).min(last) {
            let (a, b) = (self.p[j], self.p[j + 1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            let mut t = if len2 > 0.0 { ((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2 } else { 0.0 };
            t = t.clamp(if j == 0 { f64::NEG_INFINITY } else { 0.0 }, if j == last { f64::INFINITY } else { 1.0 });
            let (ex, ey) = (p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
            let d2 = ex * ex + ey * ey;
            if d2 < best.0 {
                best = (d2, self.s[j] + t * (self.s[j + 1] - self.s[j]));
            }
        }
        best.1
    }
    /// Squared distance of `p` to the nearer of the two segments at node
    /// `node`, the end segments extended beyond the ends. A segment that
    /// spans a step (a niche's side wall, seen edge-on) is near the side
    /// wall's points only where it crosses it: at most a few points, which a
    /// run shorter than `MIN_FIT_POINTS` or the jump test of the segmenting
    /// leaves out; a surface seen at grazing incidence from the origin (a
    /// lay-by's ceiling, all in one or two bins) is kept.
    fn surface_distance2(&self, p: P2, node: usize) -> f64 {
        let last = self.p.len() - 2;
        let mut best = f64::INFINITY;
        for j in node.saturating_sub(1)..=node.min(last) {
            let (a, b) = (self.p[j], self.p[j + 1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let len2 = dx * dx + dy * dy;
            if !(len2 > 0.0) {
                continue;
            }
            let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / len2)
                .clamp(if j == 0 { f64::NEG_INFINITY } else { 0.0 }, if j == last { f64::INFINITY } else { 1.0 });
            let (ex, ey) = (p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
            best = best.min(ex * ex + ey * ey);
        }
        best
    }
    /// The point and the unit direction of the polyline at arc `s`.
    fn at(&self, s: f64) -> (P2, P2) {
        let j = self.s.partition_point(|&x| x < s).clamp(1, self.s.len() - 1);
        let (a, b) = (self.p[j - 1], self.p[j]);
        let len = self.s[j] - self.s[j - 1];
        let f = if len > 0.0 { (s - self.s[j - 1]) / len } else { 0.0 };
        let d = unit([b[0] - a[0], b[1] - a[1]]).unwrap_or([1.0, 0.0]);
        ([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])], d)
    }
}

/// Step 6 over one run of lining points (sorted by `s`): (s, point) every
/// `step_m` of arc from its first point to its last.
fn smooth_segment(pts: &[P2], s: &[f64], coarse: &Coarse, params: &LiningParams) -> Vec<(f64, P2)> {
    let (s0, s1) = (s[0], s[s.len() - 1]);
    let n = ((s1 - s0) / params.step_m).ceil().max(1.0) as usize;
    let half = 0.5 * params.smooth_m;
    (0..=n)
        .map(|k| {
            let sk = s0 + (s1 - s0) * k as f64 / n as f64;
            let (mut a, mut b) = (s.partition_point(|&x| x < sk - half), s.partition_point(|&x| x <= sk + half));
            // at least two points on either side where the run has them (a
            // line fitted on one side only and extended would tilt with the
            // noise), and MIN_FIT_POINTS in all: widen to the nearest
            let mid = s.partition_point(|&x| x < sk);
            a = a.min(mid.saturating_sub(2));
            b = b.max((mid + 2).min(s.len()));
            while b - a < MIN_FIT_POINTS {
                if a > 0 && (b == s.len() || sk - s[a - 1] < s[b] - sk) {
                    a -= 1;
                } else {
                    b += 1;
                }
            }
            let (anchor, along) = coarse.at(sk);
            let (c, d) = line_fit(&pts[a..b], along);
            let t = (anchor[0] - c[0]) * d[0] + (anchor[1] - c[1]) * d[1];
            (sk, [c[0] + t * d[0], c[1] + t * d[1]])
        })
        .collect()
}

/// The path along a step's faces from `p0` to `p1` (the samples at a
/// hole's edges): the shortest chain of the section's points with links of
/// at most `smooth_m`, among the points within the hole's angle widened by
/// two bins either side and within `surface_band_m` of the radii between
/// its edges' (an overhang seen edge-on from the origin: its faces lie in
/// the bins at the hole's ends, behind the outermost surface there). Its
/// points smoothed over `smooth_m / 2` of the chain either side; None where
/// no chain links the edges or it is more than 4 times the chord.
fn face_path(
    points_m: &[P2],
    polar: &[(f64, f64)],
    p0: P2,
    p1: P2,
    d_alpha: f64,
    params: &LiningParams,
) -> Option<Vec<P2>> {
    let (a0, a1) = (alpha_of(p0), alpha_of(p1));
    let (lo, hi) = (a0.min(a1) - 2.0 * d_alpha, a0.max(a1) + 2.0 * d_alpha);
    let (r0, r1) = (norm(p0), norm(p1));
    let (r_lo, r_hi) = (r0.min(r1) - params.surface_band_m, r0.max(r1) + params.surface_band_m);
    let mut cand: Vec<P2> = vec![p0];
    cand.extend(
        polar
            .iter()
            .zip(points_m)
            .filter(|(q, _)| q.0 >= lo && q.0 <= hi && q.1 >= r_lo && q.1 <= r_hi)
            .map(|(_, &p)| p),
    );
    cand.push(p1);
    let n = cand.len();
    if n > 4000 {
        return None;
    }
    let link = params.smooth_m;
    // Dijkstra on the dense graph (a few hundred points)
    let mut d = vec![f64::INFINITY; n];
    let mut prev = vec![usize::MAX; n];
    let mut done = vec![false; n];
    d[0] = 0.0;
    loop {
        let u = (0..n).filter(|&i| !done[i] && d[i].is_finite()).min_by(|&i, &j| d[i].total_cmp(&d[j]))?;
        if u == n - 1 {
            break;
        }
        done[u] = true;
        for v in 0..n {
            // squared lengths: the chain hops from neighbour to neighbour
            // along the faces rather than cutting their corners
            let l = dist(cand[u], cand[v]);
            if !done[v] && l <= link && d[u] + l * l < d[v] {
                d[v] = d[u] + l * l;
                prev[v] = u;
            }
        }
    }
    let mut chain = vec![n - 1];
    while chain[chain.len() - 1] != 0 {
        chain.push(prev[chain[chain.len() - 1]]);
    }
    chain.reverse();
    let raw: Vec<P2> = chain.iter().map(|&i| cand[i]).collect();
    let mut arc = vec![0.0];
    for w in raw.windows(2) {
        arc.push(arc[arc.len() - 1] + dist(w[0], w[1]));
    }
    if arc[arc.len() - 1] > 4.0 * dist(p0, p1) {
        return None;
    }
    // each inner point on the line through the chain's points within
    // smooth_m / 2 of its arc (the ends stay: the curve's samples)
    let half = 0.5 * params.smooth_m;
    let mut path = raw.clone();
    for i in 1..raw.len() - 1 {
        let (a, b) = (arc.partition_point(|&x| x < arc[i] - half), arc.partition_point(|&x| x <= arc[i] + half));
        if b - a < 3 {
            continue;
        }
        let along = [raw[b - 1][0] - raw[a][0], raw[b - 1][1] - raw[a][1]];
        let (c, dir) = line_fit(&raw[a..b], along);
        let t = (raw[i][0] - c[0]) * dir[0] + (raw[i][1] - c[1]) * dir[1];
        path[i] = [c[0] + t * dir[0], c[1] + t * dir[1]];
    }
    Some(path)
}

/// Total-least-squares line: centroid and unit direction, oriented like `along`.
fn line_fit(pts: &[P2], along: P2) -> (P2, P2) {
    let n = pts.len() as f64;
    let c = [pts.iter().map(|p| p[0]).sum::<f64>() / n, pts.iter().map(|p| p[1]).sum::<f64>() / n];
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in pts {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let phi = 0.5 * (2.0 * sxy).atan2(sxx - syy);
    let d = [phi.cos(), phi.sin()];
    if d[0] * along[0] + d[1] * along[1] < 0.0 {
        (c, [-d[0], -d[1]])
    } else {
        (c, d)
    }
}

/// The unit tangent (along increasing s) at the first (`at_start`) or last
/// sample `edge` of a run: a quadratic fit over `bridge_fit_m` of its points,
/// in the frame of their line.
fn edge_tangent(pts: &[P2], s: &[f64], at_start: bool, edge: P2, params: &LiningParams) -> P2 {
    let (a, b) = if at_start {
        (0, s.partition_point(|&x| x <= s[0] + params.bridge_fit_m))
    } else {
        (s.partition_point(|&x| x < s[s.len() - 1] - params.bridge_fit_m), s.len())
    };
    let window = &pts[a..b];
    // orientation along +s: from the first point of the window to its last
    let along = unit([window[window.len() - 1][0] - window[0][0], window[window.len() - 1][1] - window[0][1]])
        .unwrap_or([1.0, 0.0]);
    let (c, d) = line_fit(window, along);
    let nrm = [-d[1], d[0]];
    let uv = |p: &P2| {
        let (dx, dy) = (p[0] - c[0], p[1] - c[1]);
        (dx * d[0] + dy * d[1], dx * nrm[0] + dy * nrm[1])
    };
    // v = q0 + q1 u + q2 u^2 by least squares (normal equations)
    let mut m = [[0.0; 4]; 3];
    for p in window {
        let (u, v) = uv(p);
        let basis = [1.0, u, u * u];
        for r in 0..3 {
            for k in 0..3 {
                m[r][k] += basis[r] * basis[k];
            }
            m[r][3] += basis[r] * v;
        }
    }
    let Some(q) = solve3(m) else { return d };
    let (u_edge, _) = uv(&edge);
    let slope = q[1] + 2.0 * q[2] * u_edge;
    unit([d[0] + slope * nrm[0], d[1] + slope * nrm[1]]).unwrap_or(d)
}

/// Gaussian elimination with partial pivoting of an augmented 3 x 4 system.
fn solve3(mut m: [[f64; 4]; 3]) -> Option<[f64; 3]> {
    let scale = m.iter().flat_map(|r| r[..3].iter()).fold(0.0f64, |a, &x| a.max(x.abs()));
    for col in 0..3 {
        let piv = (col..3).max_by(|&i, &j| m[i][col].abs().total_cmp(&m[j][col].abs()))?;
        if !(m[piv][col].abs() > 1e-12 * scale) {
            return None;
        }
        m.swap(col, piv);
        for r in col + 1..3 {
            let f = m[r][col] / m[col][col];
            for k in col..4 {
                m[r][k] -= f * m[col][k];
            }
        }
    }
    let mut x = [0.0; 3];
    for r in (0..3).rev() {
        x[r] = (m[r][3] - (r + 1..3).map(|k| m[r][k] * x[k]).sum::<f64>()) / m[r][r];
    }
    Some(x)
}

/// Euclidean norm (not `hypot`: its care for overflow costs 3x, and section
/// coordinates are metres).
fn norm(v: P2) -> f64 {
    (v[0] * v[0] + v[1] * v[1]).sqrt()
}

fn dist(a: P2, b: P2) -> f64 {
    norm([a[0] - b[0], a[1] - b[1]])
}

fn unit(v: P2) -> Option<P2> {
    let n = norm(v);
    (n > 0.0).then(|| [v[0] / n, v[1] / n])
}

/// The curve being assembled: points with their coarse arc `s` (for the
/// rms), the holes as index ranges, and the last run's end (s, point, tangent).
#[derive(Default)]
struct Curve {
    points: Vec<P2>,
    s: Vec<f64>,
    holes: Vec<(usize, usize)>,
    open_edge: Option<(f64, P2, P2)>,
}

impl Curve {
    fn extend(&mut self, samples: &[(f64, P2)]) {
        for &(s, p) in samples {
            self.s.push(s);
            self.points.push(p);
        }
    }

    /// The interior points of the bridge from edge `e0` to `e1` (s, point,
    /// unit tangent), recorded as a hole.
    fn bridge(
        &mut self,
        e0: (f64, P2, P2),
        e1: (f64, P2, P2),
        step_m: f64,
        faces: impl FnOnce(P2, P2) -> Option<Vec<P2>>,
    ) {
        let ((s0, p0, t0), (s1, p1, t1)) = (e0, e1);
        let chord = [p1[0] - p0[0], p1[1] - p0[1]];
        let len = chord[0].hypot(chord[1]);
        let turn = |t: P2| ((t[0] * chord[0] + t[1] * chord[1]) / len.max(f64::MIN_POSITIVE)).clamp(-1.0, 1.0).acos();
        let straight = turn(t0) > STEP_TURN_RAD || turn(t1) > STEP_TURN_RAD;
        let start = self.points.len() - 1;
        if let Some(path) = straight.then(|| faces(p0, p1)).flatten() {
            // the step's faces: the path through the points, every step_m of its arc
            let mut arc = vec![0.0];
            for w in path.windows(2) {
                arc.push(arc[arc.len() - 1] + dist(w[0], w[1]));
            }
            let total = arc[arc.len() - 1];
            let n = (total / step_m).ceil().max(1.0) as usize;
            for k in 1..n {
                let a = total * k as f64 / n as f64;
                let j = arc.partition_point(|&x| x < a).clamp(1, path.len() - 1);
                let f = ((a - arc[j - 1]) / (arc[j] - arc[j - 1]).max(f64::MIN_POSITIVE)).clamp(0.0, 1.0);
                let (u, v) = (path[j - 1], path[j]);
                self.points.push([u[0] + f * (v[0] - u[0]), u[1] + f * (v[1] - u[1])]);
                self.s.push(s0 + (k as f64 / n as f64) * (s1 - s0));
            }
            self.holes.push((start, self.points.len()));
            return;
        }
        let n = (len / step_m).ceil().max(1.0) as usize;
        for k in 1..n {
            let u = k as f64 / n as f64;
            let p = if straight {
                [p0[0] + u * chord[0], p0[1] + u * chord[1]]
            } else {
                let (h00, h10, h01, h11) = (
                    2.0 * u.powi(3) - 3.0 * u * u + 1.0,
                    u.powi(3) - 2.0 * u * u + u,
                    -2.0 * u.powi(3) + 3.0 * u * u,
                    u.powi(3) - u * u,
                );
                [0, 1].map(|i| h00 * p0[i] + h10 * len * t0[i] + h01 * p1[i] + h11 * len * t1[i])
            };
            self.points.push(p);
            self.s.push(s0 + u * (s1 - s0));
        }
        self.holes.push((start, self.points.len()));
    }

    /// The extension of the curve's end `q` along `down` (unit, towards the
    /// floor) to the floor's level: before the first run (`at_start`) or after
    /// the last. None where the wall is not steeper than the floor slope.
    fn foot(
        &mut self,
        q: P2,
        down: P2,
        s_q: f64,
        floor_y_m: f64,
        at_start: bool,
        params: &LiningParams,
    ) -> Result<(), LiningError> {
        if !(down[1] < -params.floor_slope_rad.sin()) || !(q[1] > floor_y_m) {
            return Ok(());
        }
        let len = (floor_y_m - q[1]) / down[1];
        let foot = [q[0] + len * down[0], q[1] + len * down[1]];
        if len > params.max_gap_m {
            return Err(LiningError::Gap {
                length_m: len,
                from_m: if at_start { foot } else { q },
                to_m: if at_start { q } else { foot },
                arc_from_m: if at_start { 0.0 } else { s_q },
                max_m: params.max_gap_m,
            });
        }
        let n = (len / params.step_m).ceil().max(1.0) as usize;
        // distances from q along `down`: n..1 before the first run, 1..n after the last
        let ks: Vec<usize> = if at_start { (1..=n).rev().collect() } else { (1..=n).collect() };
        let first = self.points.len();
        for k in ks {
            let t = len * k as f64 / n as f64;
            self.points.push([q[0] + t * down[0], q[1] + t * down[1]]);
            self.s.push(if at_start { s_q - t } else { s_q + t });
        }
        if len > params.smooth_m {
            // before the first run the hole ends at q, the run's first point (next index)
            self.holes.push(if at_start { (first, self.points.len()) } else { (first - 1, self.points.len() - 1) });
        }
        Ok(())
    }

    /// Cumulative arc length of the points.
    fn arc_lengths(&self) -> Vec<f64> {
        let mut arc = vec![0.0; self.points.len()];
        for i in 1..self.points.len() {
            arc[i] = arc[i - 1] + dist(self.points[i], self.points[i - 1]);
        }
        arc
    }

    /// Squared distance of `p` (at coarse arc `s`) to the curve's segments
    /// near `s`.
    fn distance2_near(&self, p: P2, s: f64) -> f64 {
        let pts = &self.points;
        let n = pts.len();
        if n < 2 {
            return pts.first().map_or(f64::INFINITY, |&q| dist(p, q).powi(2));
        }
        let i = self.s.partition_point(|&x| x < s);
        let (lo, hi) = (i.saturating_sub(3).min(n - 2), (i + 3).min(n - 1));
        (lo..hi).map(|j| segment_distance2(p, pts[j], pts[j + 1])).fold(f64::INFINITY, f64::min)
    }
}

/// Squared distance from `p` to the segment `a`-`b`.
fn segment_distance2(p: P2, a: P2, b: P2) -> f64 {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let l2 = dx * dx + dy * dy;
    let t = if l2 > 0.0 { (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0) } else { 0.0 };
    let (ex, ey) = (p[0] - a[0] - t * dx, p[1] - a[1] - t * dy);
    ex * ex + ey * ey
}

#[cfg(test)]
mod tests {
    use super::*;

    fn surfaces(r_m: &[f64]) -> Vec<Option<Surface>> {
        r_m.iter().map(|&r| (r > 0.0).then_some(Surface { r_m: r, at_m: [0.0, r], r_lo_m: r, r_hi_m: r })).collect()
    }

    fn kept(s: &[Option<Surface>]) -> Vec<bool> {
        s.iter().map(Option::is_some).collect()
    }

    #[test]
    fn an_occluder_is_dropped_across_empty_bins() {
        // a wall at 5 m, a cable 30 mm inside over 3 bins, an empty bin at its edge
        let mut r = vec![5.0; 20];
        r[8..11].copy_from_slice(&[4.97, 4.968, 4.971]);
        r[11] = 0.0;
        let mut s = surfaces(&r);
        drop_clutter(&mut s, 10, 0.05, 0.01);
        let expected: Vec<bool> = (0..20).map(|b| !(8..12).contains(&b)).collect();
        assert_eq!(kept(&s), expected);
    }

    #[test]
    fn a_wall_rising_from_a_niche_edge_is_not_clutter() {
        // regression: a niche 0.5 m out, then a wall whose radius about the
        // origin rises 4 mm a bin (a valley at the scale of the closing that
        // the first version of this step used)
        let mut r: Vec<f64> = (0..30).map(|b| 5.18 + 0.004 * b as f64).collect();
        r[..10].iter_mut().for_each(|x| *x = 5.65);
        let mut s = surfaces(&r);
        drop_clutter(&mut s, 10, 0.05, 0.01);
        assert!(s.iter().all(Option::is_some));
    }

    #[test]
    fn a_wall_oblique_to_the_radius_below_a_niche_is_not_clutter() {
        // regression: near a foot the wall's radius rises 2 cm a bin; below a
        // niche's floor (a radius falling 0.2 m a bin) it is a jump at one
        // edge only
        let mut r: Vec<f64> = (0..30).map(|b| 5.0 + 0.02 * b as f64).collect();
        r[..10].copy_from_slice(&[6.0, 6.0, 6.0, 6.0, 6.0, 6.0, 6.0, 6.0, 5.8, 5.6]);
        let mut s = surfaces(&r);
        drop_clutter(&mut s, 10, 0.05, 0.01);
        assert!(s.iter().all(Option::is_some));
        // and a cable on that wall is found
        r[15..18].iter_mut().for_each(|x| *x -= 0.03);
        let mut s = surfaces(&r);
        drop_clutter(&mut s, 10, 0.05, 0.01);
        let expected: Vec<bool> = (0..30).map(|b| !(15..18).contains(&b)).collect();
        assert_eq!(kept(&s), expected);
    }

    #[test]
    fn a_lining_bending_inward_between_bins_is_not_clutter_unless_it_jumps() {
        // regression, the design twin (seed 1, 9.5 m): 0.17 m bins (a slab of
        // 1-2 scan lines) on the right wall above the over-break: bins 2-3
        // lie 12-14 mm inside both trends (the wall nearest the origin, then
        // the break's upper edge), but the surface is continuous at their
        // edges
        let r = [5.3522, 5.3434, 5.3230, 5.3112, 5.3417, 5.3587, 5.3490];
        // (the median radius of each bin's three outer points nearest its
        // edges, as that slab gave them: 4.5 mm between bins 1 and 2)
        let edges = [
            (5.3598, 5.3496),
            (5.3453, 5.3319),
            (5.3274, 5.3146),
            (5.3125, 5.3073),
            (5.3417, 5.3541),
            (5.3626, 5.3550),
            (5.3582, 5.3448),
        ];
        let mut s: Vec<Option<Surface>> = r
            .iter()
            .zip(edges)
            .map(|(&r_m, (r_lo_m, r_hi_m))| Some(Surface { r_m, at_m: [0.0, r_m], r_lo_m, r_hi_m }))
            .collect();
        drop_clutter(&mut s, 3, 0.17, 0.01);
        assert!(s.iter().all(Option::is_some));
        // the same bins with jumps at the run's edges (an occluder): dropped
        let mut s = surfaces(&r);
        drop_clutter(&mut s, 3, 0.17, 0.01);
        assert_eq!(kept(&s), [true, true, false, false, true, true, true]);
    }

    #[test]
    fn an_inward_dip_wider_than_the_clutter_width_is_kept() {
        let mut r = vec![5.0; 40];
        r[10..25].iter_mut().for_each(|x| *x = 4.9);
        let mut s = surfaces(&r);
        drop_clutter(&mut s, 10, 0.05, 0.01);
        assert!(s.iter().all(Option::is_some));
    }

    #[test]
    fn edge_tangent_of_a_circle() {
        // points on a circle of 5 m radius, noise-free: the quadratic's tangent
        // at the run's end against the circle's (an error in angle of 1e-4 rad
        // is 0.05 mm at the middle of a 2 m bridge)
        let r = 5.0;
        let pts: Vec<P2> = (0..100).map(|k| 0.5 + 0.003 * k as f64).map(|a: f64| [r * a.cos(), r * a.sin()]).collect();
        let s: Vec<f64> = (0..100).map(|k| r * 0.003 * k as f64).collect();
        let params = LiningParams::default();
        for at_start in [true, false] {
            let (edge, a): (P2, f64) = if at_start { (pts[0], 0.5) } else { (pts[99], 0.5 + 0.297) };
            let t = edge_tangent(&pts, &s, at_start, edge, &params);
            let truth = [-a.sin(), a.cos()];
            let err = (t[0] * truth[1] - t[1] * truth[0]).abs();
            assert!(err < 1e-4 && t[0] * truth[0] + t[1] * truth[1] > 0.0, "{t:?} {truth:?} {err}");
        }
    }

    #[test]
    fn solve3_against_a_known_system() {
        // x = (1, -2, 3)
        let m = [[2.0, 1.0, -1.0, -3.0], [-3.0, -1.0, 2.0, 5.0], [-2.0, 1.0, 2.0, 2.0]];
        let x = solve3(m).unwrap();
        for (got, want) in x.iter().zip([1.0, -2.0, 3.0]) {
            assert!((got - want).abs() < 1e-12, "{x:?}");
        }
        assert!(solve3([[1.0, 2.0, 3.0, 1.0], [2.0, 4.0, 6.0, 2.0], [0.0, 1.0, 1.0, 0.0]]).is_none());
    }
}
