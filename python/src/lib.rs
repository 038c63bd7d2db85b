//! `tunnelrecon._native`: the library's entry points for Python (numpy in
//! and out), and the per-item stage entry points that `tunnelrecon.dask.run`
//! gives its tasks. Every long call releases the GIL. Errors are
//! `BadInputError` (a `ValueError`: what the binary exits 2 for, the user's
//! to fix) or `TunnelreconError` (exit 1), with the binary's message.

use numpy::{PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::{Path, PathBuf};
use tunnelrecon_survey::fit_section::{fit_section_points, FitSectionParams};
use tunnelrecon_survey::records::{RunDir, Stage};
use tunnelrecon_survey::{calibrate_stage, compare_stage, measure_stage, profile_stage, recon_stage, run_stage};
use tunnelrecon_survey::{report_stage, Survey};

create_exception!(
    tunnelrecon._native,
    TunnelreconError,
    PyException,
    "An error of tunnelrecon that is not the input's (the binary's exit code 1)."
);
create_exception!(
    tunnelrecon._native,
    BadInputError,
    PyValueError,
    "Bad input: a file, key, line or value to fix, named in the message (the binary's exit code 2)."
);

/// The exception of a library error: the binary's message, and its class by
/// the binary's exit code.
fn py_err(e: &(dyn std::error::Error + 'static)) -> PyErr {
    let line = tunnelrecon_survey::error_line(e);
    if tunnelrecon_survey::chain_is_bad_input(e) {
        BadInputError::new_err(line)
    } else {
        TunnelreconError::new_err(line)
    }
}

fn err<E: std::error::Error + 'static>(e: E) -> PyErr {
    py_err(&e)
}

fn bad(msg: String) -> PyErr {
    BadInputError::new_err(msg)
}

fn json<T: serde::Serialize>(v: &T) -> PyResult<String> {
    serde_json::to_string(v).map_err(|e| TunnelreconError::new_err(format!("a record that is not JSON: {e}")))
}

fn strings(paths: &[PathBuf]) -> Vec<String> {
    paths.iter().map(|p| p.to_string_lossy().into_owned()).collect()
}

fn stage_of(name: &str) -> PyResult<Stage> {
    Stage::from_name(name)
        .ok_or_else(|| bad(format!("unknown stage {name:?}: one of {}", run_stage::STAGES.join(", "))))
}

fn load_survey(py: Python<'_>, survey: &str) -> PyResult<Survey> {
    py.allow_threads(|| Survey::load(Path::new(survey))).map_err(err)
}

/// An (N, 2) float64 array as pairs.
fn pairs(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<[f64; 2]>> {
    let shape = a.shape();
    if shape[1] != 2 {
        return Err(bad(format!("{what}: an (N, 2) array is needed, not {shape:?}")));
    }
    Ok(a.as_array().outer_iter().map(|r| [r[0], r[1]]).collect())
}

/// An (N, 2) float64 array as points, NaN and infinities refused by row.
fn points2(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<[f64; 2]>> {
    let pts = pairs(a, what)?;
    if let Some((k, p)) = pts.iter().enumerate().find(|(_, p)| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(bad(format!("{what}: row {k} is not finite: {p:?}")));
    }
    Ok(pts)
}

/// Read a point cloud (LAS/LAZ/E57/PLY/XYZ) into numpy arrays.
#[pyfunction]
fn read_cloud<'py>(py: Python<'py>, path: PathBuf) -> PyResult<Bound<'py, PyDict>> {
    let c = py.allow_threads(|| tunnelrecon_cloud::read_all(&path)).map_err(err)?;
    let d = PyDict::new(py);
    d.set_item("x", PyArray1::from_vec(py, c.x))?;
    d.set_item("y", PyArray1::from_vec(py, c.y))?;
    d.set_item("z", PyArray1::from_vec(py, c.z))?;
    d.set_item("intensity", PyArray1::from_vec(py, c.intensity))?;
    Ok(d)
}

/// The fit-ellipse command's fit of (N, 2) section points, as its JSON.
#[pyfunction]
#[pyo3(signature = (xy, sector_deg=None, plain=false))]
fn fit_ellipse_json(
    py: Python<'_>,
    xy: PyReadonlyArray2<'_, f64>,
    sector_deg: Option<(f64, f64)>,
    plain: bool,
) -> PyResult<String> {
    if let Some((a, b)) = sector_deg {
        if !(a.is_finite() && b.is_finite()) {
            return Err(bad(format!("sector_deg needs (FROM, TO) in degrees (two numbers), got {:?}", (a, b))));
        }
    }
    let pts = points2(&xy, "xy")?;
    let params = FitSectionParams { sector_deg: sector_deg.map(|(a, b)| [a, b]), plain };
    let fit = py.allow_threads(|| fit_section_points(&pts, &params)).map_err(err)?;
    json(&fit)
}

/// The profile stage: the paths written.
#[pyfunction(name = "profile")]
fn run_profile(py: Python<'_>, survey: &str, out_dir: PathBuf) -> PyResult<Vec<String>> {
    let s = load_survey(py, survey)?;
    py.allow_threads(|| profile_stage::run(&s, &out_dir, None, &|_| {})).map_err(err)?;
    let run = RunDir::new(&out_dir);
    Ok(strings(&[run.profile_json(), run.sections_csv(), run.blocks_csv()]))
}

/// The calibrate stage of every image (or one), calibration.csv included:
/// the images calibrated.
#[pyfunction]
#[pyo3(signature = (survey, out_dir, image=None))]
fn calibrate(py: Python<'_>, survey: &str, out_dir: PathBuf, image: Option<String>) -> PyResult<Vec<String>> {
    let s = load_survey(py, survey)?;
    let r = py.allow_threads(|| calibrate_stage::run(&s, &out_dir, image.as_deref(), false, &|_| {})).map_err(err)?;
    Ok(r.into_iter().map(|(id, _)| id).collect())
}

/// World points of (N, 2) pixels `[row, col]` of a run's image: (N, 3), NaN
/// rows for pixels outside the image or off the lining.
#[pyfunction]
fn map_pixels<'py>(
    py: Python<'py>,
    run_dir: PathBuf,
    image: String,
    pixels: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    // NaN pixels are allowed: they map to NaN rows
    let px = pairs(&pixels, "pixels")?;
    let w = py.allow_threads(|| measure_stage::map_pixels(&run_dir, &image, &px)).map_err(err)?;
    let rows: Vec<Vec<f64>> = w.iter().map(|p| p.map_or(vec![f64::NAN; 3], |q| q.to_vec())).collect();
    if rows.is_empty() {
        return Ok(PyArray2::zeros(py, [0, 3], false));
    }
    PyArray2::from_vec2(py, &rows).map_err(|e| TunnelreconError::new_err(e.to_string()))
}

/// A record of a run folder as JSON: `profile`, `sensor` (`key` = image id),
/// `seams`, `ortho`, `compare` (`key` = block), `stage` (`key` = stage name).
#[pyfunction]
#[pyo3(signature = (run_dir, record, key=None))]
fn load_record_json(py: Python<'_>, run_dir: PathBuf, record: &str, key: Option<String>) -> PyResult<String> {
    let run = RunDir::new(&run_dir);
    let need = |what: &str| key.clone().ok_or_else(|| bad(format!("the {record} record needs its {what}")));
    let block = |k: String| -> PyResult<usize> {
        k.parse().map_err(|_| bad(format!("the {record} record's block must be a number, not {k:?}")))
    };
    match record {
        "profile" => json(&py.allow_threads(|| run.load_profile()).map_err(err)?),
        "sensor" => {
            let id = need("image id")?;
            json(&run.load_sensor(&id).map_err(err)?)
        }
        "seams" => json(&run.load_seams(block(need("block")?)?).map_err(err)?),
        "ortho" => json(&run.load_ortho(block(need("block")?)?).map_err(err)?),
        "compare" => json(&run.load_compare(block(need("block")?)?).map_err(err)?),
        "stage" => json(&run.load_stage(stage_of(&need("stage name")?)?).map_err(err)?),
        other => Err(bad(format!("unknown record {other:?}: one of profile, sensor, seams, ortho, compare, stage"))),
    }
}

/// The image ids with a sensor record in a run folder, sorted.
#[pyfunction]
fn sensor_ids(run_dir: PathBuf) -> Vec<String> {
    RunDir::new(&run_dir).sensor_ids()
}

// ---- the per-item entry points of the distributed run -------------------

/// The survey as a distributed run splits it: `{"images": [[id, block]],
/// "blocks": [blocks with images], "stages": [the stages run runs]}`.
#[pyfunction]
fn run_plan(py: Python<'_>, survey: &str) -> PyResult<String> {
    let s = load_survey(py, survey)?;
    // whole-run images have no block (null)
    let images: Vec<(String, Option<usize>)> = s.images.iter().map(|i| (i.id.clone(), i.block)).collect();
    let mut blocks: Vec<usize> = s.images.iter().filter_map(|i| i.block).collect();
    blocks.sort_unstable();
    blocks.dedup();
    let clouds = s.output.format != tunnelrecon_survey::config::CloudFormat::None;
    let stages: Vec<&str> = run_stage::STAGES
        .iter()
        .copied()
        .filter(|st| (clouds || *st != "reconstruct") && (s.cracks.enabled || *st != "cracks"))
        .collect();
    json(&serde_json::json!({ "images": images, "blocks": blocks, "stages": stages }))
}

/// Remove the temporaries that killed processes left in `out_dir`, as `run` does first.
#[pyfunction]
fn remove_stale_temps(out_dir: PathBuf) {
    tunnelrecon_survey::output::remove_stale_temps(&out_dir);
}

/// Whether `run` would skip `stage` (its record, settings and output times).
#[pyfunction]
fn stage_up_to_date(py: Python<'_>, survey: &str, out_dir: PathBuf, stage: &str) -> PyResult<bool> {
    let s = load_survey(py, survey)?;
    let st = stage_of(stage)?;
    py.allow_threads(|| run_stage::stage_up_to_date(&s, &out_dir, st)).map_err(err)
}

/// Write the stage's record with its outputs in `run`'s order.
#[pyfunction]
fn record_stage(
    py: Python<'_>,
    survey: &str,
    out_dir: PathBuf,
    stage: &str,
    outputs: Vec<PathBuf>,
) -> PyResult<String> {
    let s = load_survey(py, survey)?;
    let st = stage_of(stage)?;
    let p = run_stage::record_stage(&s, &out_dir, st, &outputs).map_err(err)?;
    Ok(p.to_string_lossy().into_owned())
}

/// Calibrate one image (its sensor record and figure; no calibration.csv).
#[pyfunction]
fn calibrate_image(py: Python<'_>, survey: &str, out_dir: PathBuf, image: String) -> PyResult<Vec<String>> {
    let s = load_survey(py, survey)?;
    py.allow_threads(|| calibrate_stage::calibrate_images(&s, &out_dir, Some(&image), false, &|_| {})).map_err(err)?;
    Ok(strings(&[RunDir::new(&out_dir).sensor_json(&image)]))
}

/// DIR/calibration.csv from the sensor records (the calibrate stage's last step).
#[pyfunction]
fn write_calibration_csv(py: Python<'_>, survey: &str, out_dir: PathBuf) -> PyResult<String> {
    let s = load_survey(py, survey)?;
    let p = py.allow_threads(|| calibrate_stage::write_calibration_csv(&s, &out_dir)).map_err(err)?;
    Ok(p.to_string_lossy().into_owned())
}

/// Reconstruct one block: its images' clouds and its stitched cloud with
/// its seams. Returns (image clouds, block clouds).
#[pyfunction]
fn reconstruct_block(
    py: Python<'_>,
    survey: &str,
    out_dir: PathBuf,
    block: usize,
) -> PyResult<(Vec<String>, Vec<String>)> {
    let s = load_survey(py, survey)?;
    let r =
        py.allow_threads(|| recon_stage::reconstruct(&s, &out_dir, None, Some(block), &|_, _, _| {})).map_err(err)?;
    let images: Vec<PathBuf> = r.images.iter().map(|x| x.1.clone()).collect();
    let blocks: Vec<PathBuf> = r.blocks.iter().map(|x| x.1.clone()).collect();
    Ok((strings(&images), strings(&blocks)))
}

/// The developed orthophoto of one block: [TIFF, sidecar JSON].
#[pyfunction]
fn ortho_block(py: Python<'_>, survey: &str, out_dir: PathBuf, block: usize) -> PyResult<Vec<String>> {
    let s = load_survey(py, survey)?;
    let r = py.allow_threads(|| recon_stage::ortho(&s, &out_dir, Some(block), &|_, _, _| {})).map_err(err)?;
    Ok(r.iter()
        .flat_map(|o| {
            [o.path.to_string_lossy().into_owned(), o.path.with_extension("json").to_string_lossy().into_owned()]
        })
        .collect())
}

/// The comparison of one block against the MLS cloud: [its record].
#[pyfunction]
fn compare_block(py: Python<'_>, survey: &str, out_dir: PathBuf, block: usize) -> PyResult<Vec<String>> {
    let s = load_survey(py, survey)?;
    let r = py.allow_threads(|| compare_stage::run_blocks(&s, &out_dir, Some(block), &|_| {})).map_err(err)?;
    Ok(strings(&r))
}

/// The cracks stage (`[cracks] enabled`): every block's ortho into DIR/cracks; the files written.
#[pyfunction]
fn cracks(py: Python<'_>, survey: &str, out_dir: PathBuf) -> PyResult<Vec<String>> {
    let s = load_survey(py, survey)?;
    let params = tunnelrecon_survey::cracks_stage::CracksParams::of_survey(&s);
    let dir = RunDir::new(&out_dir).cracks_dir();
    let r = py
        .allow_threads(|| tunnelrecon_survey::cracks_stage::run(&out_dir, None, &dir, &params, &|_, _, _| {}))
        .map_err(err)?;
    Ok(strings(&r.files))
}

/// DIR/report.html.
#[pyfunction]
fn report(py: Python<'_>, survey: &str, out_dir: PathBuf) -> PyResult<String> {
    let s = load_survey(py, survey)?;
    let p = py.allow_threads(|| report_stage::write(&s, &out_dir)).map_err(err)?;
    Ok(p.to_string_lossy().into_owned())
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("TunnelreconError", m.py().get_type::<TunnelreconError>())?;
    m.add("BadInputError", m.py().get_type::<BadInputError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(read_cloud, m)?)?;
    m.add_function(wrap_pyfunction!(fit_ellipse_json, m)?)?;
    m.add_function(wrap_pyfunction!(run_profile, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate, m)?)?;
    m.add_function(wrap_pyfunction!(map_pixels, m)?)?;
    m.add_function(wrap_pyfunction!(load_record_json, m)?)?;
    m.add_function(wrap_pyfunction!(sensor_ids, m)?)?;
    m.add_function(wrap_pyfunction!(run_plan, m)?)?;
    m.add_function(wrap_pyfunction!(remove_stale_temps, m)?)?;
    m.add_function(wrap_pyfunction!(stage_up_to_date, m)?)?;
    m.add_function(wrap_pyfunction!(record_stage, m)?)?;
    m.add_function(wrap_pyfunction!(calibrate_image, m)?)?;
    m.add_function(wrap_pyfunction!(write_calibration_csv, m)?)?;
    m.add_function(wrap_pyfunction!(reconstruct_block, m)?)?;
    m.add_function(wrap_pyfunction!(ortho_block, m)?)?;
    m.add_function(wrap_pyfunction!(compare_block, m)?)?;
    m.add_function(wrap_pyfunction!(cracks, m)?)?;
    m.add_function(wrap_pyfunction!(report, m)?)?;
    Ok(())
}
