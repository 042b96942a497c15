//! The one place the daemon calls the pattern maker of `foldmold-core`.

use foldmold_core::pattern::Pattern;
use foldmold_core::settings::Settings;

/// A made pattern and the report of its making.
#[derive(Debug, Clone)]
pub struct Made {
    /// The pattern.
    pub pattern: Pattern,
    /// The generation report as JSON (islands, sheets, utilisation, seconds, ...).
    pub report: serde_json::Value,
}

/// Makes the pattern of a mesh file. Blocking and CPU-bound: call it from a blocking thread.
pub fn generate(file_name: &str, bytes: &[u8], settings: &Settings) -> Result<Made, String> {
    let made = foldmold_core::generate(file_name, bytes, settings).map_err(|e| e.to_string())?;
    let report = serde_json::to_value(&made.report).unwrap_or(serde_json::Value::Null);
    Ok(Made {
        pattern: made.pattern,
        report,
    })
}

/// Runs CPU-bound pattern work on a thread of its own at a low scheduling priority (nice 10 on Linux), so that
/// while patterns are made the HTTP handlers, the cut streams and the store keep the CPU they need (a
/// workshop's daemon often shares two cores). Resolves to the work's result, or to the panic's message.
///
/// A thread per job rather than tokio's blocking pool: the priority is set once on a thread that ends with the
/// job, so no other blocking work ever runs at the lowered priority (an unprivileged process cannot raise it
/// back).
pub fn in_background<T: Send + 'static>(
    work: impl FnOnce() -> T + Send + 'static,
) -> impl std::future::Future<Output = Result<T, String>> {
    let (tx, rx) = tokio::sync::oneshot::channel();
    let spawned = std::thread::Builder::new()
        .name("foldmold-generate".into())
        .spawn(move || {
            lower_priority();
            let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(work))
                .map_err(|panic| panic_message(&*panic));
            // The receiver is gone only when the job was given up (time limit): nothing to tell.
            let _ = tx.send(outcome);
        });
    async move {
        spawned.map_err(|e| format!("could not start a thread to make the pattern: {e}"))?;
        rx.await
            .map_err(|_| "the pattern thread ended without an answer".to_string())?
    }
}

/// Lowers the calling thread's scheduling priority to nice 10 (Linux: the nice value is per thread). Best
/// effort: where it cannot be lowered the work just runs at the usual priority.
fn lower_priority() {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: plain system calls on the calling thread's own id; no memory is shared with them.
        let lowered = unsafe {
            let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
            libc::setpriority(libc::PRIO_PROCESS, tid, 10)
        };
        if lowered != 0 {
            tracing::debug!("could not lower the pattern thread's priority");
        }
    }
}

/// The text of a panic's payload.
fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[tokio::test]
    async fn background_work_runs_at_nice_10_and_a_panic_comes_back_as_its_message() {
        let nice = in_background(|| {
            // SAFETY: reads the calling thread's own nice value.
            unsafe {
                let tid = libc::syscall(libc::SYS_gettid) as libc::id_t;
                libc::getpriority(libc::PRIO_PROCESS, tid)
            }
        })
        .await
        .unwrap();
        // 10, or more when the tests themselves run at a lower priority than that.
        assert!(nice >= 10, "nice {nice}");
        let crashed = in_background(|| -> u32 { panic!("boom at face 7") }).await;
        assert_eq!(crashed, Err("boom at face 7".to_string()));
    }
}
