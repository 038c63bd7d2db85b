//! Progress bars on stderr (hidden when stderr is not a terminal or with --quiet).

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::PoisonError;

/// A bar for work of known or unknown size.
pub fn bar(quiet: bool, len: Option<u64>, what: &str) -> ProgressBar {
    let pb = match len {
        Some(n) => ProgressBar::new(n),
        None => ProgressBar::new_spinner(),
    };
    if quiet {
        pb.set_draw_target(ProgressDrawTarget::hidden());
    } else {
        pb.set_draw_target(ProgressDrawTarget::stderr());
    }
    let style = ProgressStyle::with_template("{prefix:>10} [{bar:40}] {human_pos}/{human_len} {msg} ({elapsed})")
        .unwrap_or_else(|_| ProgressStyle::default_bar())
        .progress_chars("=> ");
    pb.set_style(style);
    pb.set_prefix(what.to_string());
    pb
}

/// Simulate a scenario with a progress bar.
pub fn simulate_with_bar(
    quiet: bool,
    scenario: &tunnelrecon_sim::Scenario,
    out: &std::path::Path,
) -> Result<tunnelrecon_sim::SimSummary, tunnelrecon_sim::SimError> {
    use tunnelrecon_sim::SimProgress;
    let pb = std::sync::Mutex::new(bar(quiet, None, "simulate"));
    let summary = tunnelrecon_sim::simulate(scenario, out, &|p| {
        let pb = pb.lock().unwrap_or_else(PoisonError::into_inner);
        match p {
            SimProgress::Cloud { points } => {
                pb.set_message(format!("cloud: {points} points"));
                pb.tick();
            }
            SimProgress::Image { id, lines, total } => {
                pb.set_length(total as u64);
                pb.set_position(lines as u64);
                pb.set_message(format!("image {id}"));
            }
        }
    });
    pb.lock().unwrap_or_else(PoisonError::into_inner).finish_and_clear();
    summary
}
