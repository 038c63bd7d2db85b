//! Exit codes: 2 for bad input (every typed error of the libraries is the
//! user's to fix), 1 for internal errors (a panic is a bug).

use std::process::ExitCode;

/// A bad-input error raised by the CLI itself (arguments that parse but
/// make no sense).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct BadInput(pub String);

fn is_bad_input(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.is::<BadInput>()
            || tunnelrecon_survey::is_bad_input(c)
            || c.is::<tunnelrecon_sim::SimError>()
            || c.is::<tunnelrecon_twin_check::TwinCheckError>()
            || c.is::<tunnelrecon_survey::cracks::CrackError>()
            || c.is::<tunnelrecon_view::ViewError>()
    })
}

/// Print the error chain on one line and pick the exit code.
pub fn report(e: &anyhow::Error) -> ExitCode {
    let line = tunnelrecon_survey::error_line(e.as_ref());
    eprintln!("error: {line}");
    if is_bad_input(e) {
        ExitCode::from(2)
    } else {
        ExitCode::from(1)
    }
}

/// A panic is an internal error: say so, exit 1.
pub fn install_panic_hook() {
    std::panic::set_hook(Box::new(|info| {
        // a dependency's panic that tunnelrecon catches and reports as bad input
        if tunnelrecon_survey::in_guarded_call() {
            return;
        }
        eprintln!("internal error (a bug in tunnelrecon, please report it): {info}");
        std::process::exit(1);
    }));
}
