//! Calls into dependencies that may panic on corrupt input (found by
//! fuzzing: assertions and index errors inside the `tiff` and `laz`
//! decoders). A guarded call turns such a panic into `None`, which the
//! caller reports as bad input; while any guarded call runs (on any thread:
//! `laz` decodes on rayon's threads), [`in_guarded_call`] is true, so a
//! process-wide panic hook can let the panic unwind quietly.

use std::sync::atomic::{AtomicUsize, Ordering};

static IN_FLIGHT: AtomicUsize = AtomicUsize::new(0);

/// Whether a guarded call is running somewhere in the process.
pub fn in_guarded_call() -> bool {
    IN_FLIGHT.load(Ordering::SeqCst) > 0
}

/// Run `f`; `None` if it panicked.
pub fn guarded<T>(f: impl FnOnce() -> T) -> Option<T> {
    IN_FLIGHT.fetch_add(1, Ordering::SeqCst);
    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    IN_FLIGHT.fetch_sub(1, Ordering::SeqCst);
    r.ok()
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_panic_becomes_none_and_the_flag_is_cleared() {
        let prev = std::panic::take_hook();
        std::panic::set_hook(Box::new(|_| {}));
        let r: Option<u8> = super::guarded(|| panic!("decoder bug"));
        std::panic::set_hook(prev);
        assert!(r.is_none());
        assert_eq!(super::guarded(|| 7), Some(7));
        assert!(!super::in_guarded_call());
    }
}
