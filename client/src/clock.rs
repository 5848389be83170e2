//! The latency clock shared by every process on the machine.

use rustix::time::{clock_gettime, ClockId};

/// `CLOCK_MONOTONIC` in ns: the same clock in every process on this machine (unlike
/// [`std::time::Instant`], whose epoch is opaque), so `send_ns` stamped by one process can be
/// subtracted from `monotonic_ns()` in another.
pub fn monotonic_ns() -> u64 {
    let now = clock_gettime(ClockId::Monotonic);
    // Monotonic time is never negative; 0 would only show up as an implausible latency.
    let secs = u64::try_from(now.tv_sec).unwrap_or(0);
    let nanos = u64::try_from(now.tv_nsec).unwrap_or(0);
    secs.saturating_mul(1_000_000_000).saturating_add(nanos)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn monotonic_ns_advances_with_real_time() {
        let before = monotonic_ns();
        std::thread::sleep(std::time::Duration::from_millis(2));
        let after = monotonic_ns();
        assert!(after - before >= 2_000_000, "{before} -> {after}");
    }
}
