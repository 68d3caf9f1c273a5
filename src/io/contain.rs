//! Panics of third-party decoders, contained.
//!
//! polars-parquet 0.55.2 panics on some malformed files instead of returning an error: an
//! `expect` on a Thrift field of the wrong type in the footer, an assert while decoding a
//! dictionary page (found by fuzzing `windows_parquet`; RELIABILITY.md). A prep folder can come
//! from anywhere, so such a file must be an error naming it, like any other damage. The decoder
//! runs under [`contain`], which turns its panic into an error and keeps the panic hook quiet
//! meanwhile: the decoder works on rayon's threads, where the hook runs, while rayon hands the
//! panic itself back to the calling thread, where it is caught.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::Once;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Contained sections running now, on any thread.
static ACTIVE: AtomicUsize = AtomicUsize::new(0);
static QUIET_HOOK: Once = Once::new();

/// Runs `decode`; a panic inside it becomes `Err` with the panic's message. While a section
/// runs, the panic hook prints nothing for any thread (a panic elsewhere in that moment loses
/// its message, not its effect); outside one, the previous hook runs as before.
pub fn contain<T>(decode: impl FnOnce() -> T) -> Result<T, String> {
    QUIET_HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            if ACTIVE.load(Ordering::SeqCst) == 0 {
                previous(info);
            }
        }));
    });
    ACTIVE.fetch_add(1, Ordering::SeqCst);
    // The closure's state is dropped or discarded on a panic: nothing half-updated escapes.
    let outcome = catch_unwind(AssertUnwindSafe(decode));
    ACTIVE.fetch_sub(1, Ordering::SeqCst);
    outcome.map_err(|payload| {
        payload
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_its_message_and_values_pass_through() {
        assert_eq!(contain(|| 7), Ok(7));
        assert_eq!(
            contain(|| -> u8 { panic!("thrift bool field") }),
            Err("thrift bool field".to_string())
        );
        let n = 3;
        assert_eq!(
            contain(|| -> u8 { panic!("field {n}") }),
            Err("field 3".to_string())
        );
        // A panic on a rayon worker comes back to the caller and is contained too.
        let r = contain(|| {
            use rayon::prelude::*;
            (0..64)
                .into_par_iter()
                .map(|i| if i == 40 { panic!("row group {i}") } else { i })
                .sum::<i32>()
        });
        assert_eq!(r, Err("row group 40".to_string()));
    }
}
