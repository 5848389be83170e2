//! Where processes meet: a second `alignd` on a prefix that one already serves, and
//! `align-client status` once the daemon is gone. Each test starts the real binaries on its own
//! service prefix and kills its children on drop.
//!
//! Run `cargo build --workspace` (or `--release` for a release test run) first: the tests start
//! the binaries next to the test executable.

mod common;

use std::process::Command;
use std::time::{Duration, Instant};

use common::{binary, read_log, status, unique_prefix, Proc, TempDir};

const EXIT: Duration = Duration::from_secs(20);

fn alignd(name: &str, prefix: &str, log: &std::path::Path) -> Proc {
    Proc::spawn(
        name,
        &binary("alignd"),
        &["run", "--service-prefix", prefix, "--latitude", "34"],
        log,
    )
}

/// The `alignd: ...` error lines of a log (the rest is tracing output).
fn error_lines(log: &str) -> Vec<&str> {
    log.lines().filter(|l| l.starts_with("alignd: ")).collect()
}

#[test]
fn a_second_alignd_on_a_served_prefix_exits_1_saying_so_and_the_first_goes_on() {
    let prefix = unique_prefix("second-alignd");
    let dir = TempDir::new("second-alignd");
    let mut first = alignd("first alignd", &prefix, &dir.path("first.log"));
    // Serving: its first status arrives (status.interval_s = 1).
    status(&prefix);

    let second_log = dir.path("second.log");
    let mut second = alignd("second alignd", &prefix, &second_log);
    let (exit, _) = second.finish(EXIT);
    let log = read_log(&second_log);
    assert_eq!(exit.code(), Some(1), "{log}");
    let errors = error_lines(&log);
    assert_eq!(errors.len(), 1, "{log}");
    assert!(
        errors[0].contains(&format!(
            "another alignd already serves prefix \"{prefix}\" (it publishes on \
             \"{prefix}/attitude\")"
        )),
        "{}",
        errors[0]
    );

    assert!(first.is_running(), "{}", read_log(&dir.path("first.log")));
    let line = status(&prefix);
    assert!(line.starts_with("state="), "{line}");
    first.signal("TERM");
    let (exit, _) = first.finish(EXIT);
    assert!(exit.success(), "{}", read_log(&dir.path("first.log")));
}

#[test]
fn status_after_alignd_stopped_says_no_alignd_instead_of_showing_its_last_status() {
    let prefix = unique_prefix("stopped-alignd");
    let dir = TempDir::new("stopped-alignd");
    let mut daemon = alignd("alignd", &prefix, &dir.path("alignd.log"));
    status(&prefix);
    daemon.signal("TERM");
    let (exit, _) = daemon.finish(EXIT);
    assert!(exit.success(), "{}", read_log(&dir.path("alignd.log")));

    let start = Instant::now();
    let out = Command::new(binary("align-client"))
        .args(["--service-prefix", &prefix, "status", "--timeout-s", "2"])
        .output()
        .expect("running align-client");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        out.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert!(
        stderr.contains(&format!("no alignd on prefix \"{prefix}\"")),
        "{stderr}"
    );
    assert!(
        start.elapsed() < Duration::from_secs(4),
        "{:?}",
        start.elapsed()
    );
}
