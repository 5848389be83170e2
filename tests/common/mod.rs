//! Helpers shared by the cross-process tests (`tests/streaming.rs`, `tests/reliability.rs`):
//! the workspace binaries, unique service prefixes, temporary directories and child processes
//! that are killed when a test ends, also when it fails.
// Each test crate uses a different subset of the helpers.
#![allow(dead_code)]

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::{mpsc, Mutex, MutexGuard};
use std::thread;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

/// The cross-process tests of one test binary take turns: each runs several processes at maximum
/// speed, and on 2 cores two such runs at once starve a consumer past its 4096-sample buffer, which
/// is the overflow behaviour under test elsewhere, not a defect of the run under test.
pub fn serial() -> MutexGuard<'static, ()> {
    static TURN: Mutex<()> = Mutex::new(());
    TURN.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// The latest status `alignd` published (history 1), read with `align-client status --count 1`.
pub fn status(prefix: &str) -> String {
    run(
        &binary("align-client"),
        &[
            "--service-prefix",
            prefix,
            "status",
            "--count",
            "1",
            "--timeout-s",
            "10",
        ],
    )
}

/// The status `alignd` publishes after a run: waits past one status interval (1 s), then reads it.
pub fn latest_status(prefix: &str) -> String {
    thread::sleep(Duration::from_millis(1200));
    status(prefix)
}

/// A workspace binary next to this test executable.
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("the test executable's path");
    // target/<profile>/deps/<test>-<hash> → target/<profile>/<name>
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .expect("the test executable lies in target/<profile>/deps");
    let path = dir.join(name);
    assert!(
        path.is_file(),
        "{} is missing: run `cargo build --release --workspace` (or without --release for a \
         debug test run) before `cargo test`",
        path.display()
    );
    path
}

pub fn offline_tool() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_sins-align"))
}

/// A service prefix no other test or run uses.
pub fn unique_prefix(test: &str) -> String {
    let nanos = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("st-{}-{test}-{nanos}", std::process::id())
}

/// A temporary directory, removed on drop.
pub struct TempDir(PathBuf);

impl TempDir {
    pub fn new(test: &str) -> TempDir {
        let dir = std::env::temp_dir().join(unique_prefix(test));
        std::fs::create_dir_all(&dir).expect("creating the temporary directory");
        TempDir(dir)
    }

    pub fn path(&self, name: &str) -> PathBuf {
        self.0.join(name)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A child process, killed and reaped on drop.
pub struct Proc {
    name: String,
    child: Child,
    stdout: Option<mpsc::Receiver<String>>,
}

impl Proc {
    pub fn spawn(name: &str, program: &Path, args: &[&str], log: &Path) -> Proc {
        let mut child = Command::new(program)
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(File::create(log).expect("creating a log file"))
            .spawn()
            .unwrap_or_else(|e| panic!("starting {name} ({}): {e}", program.display()));
        let (tx, rx) = mpsc::channel();
        let stdout = child.stdout.take().expect("piped stdout");
        thread::spawn(move || {
            for line in BufReader::new(stdout).lines() {
                let Ok(line) = line else { break };
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        Proc {
            name: name.to_owned(),
            child,
            stdout: Some(rx),
        }
    }

    /// The next stdout line within `timeout`.
    pub fn line(&mut self, timeout: Duration) -> String {
        let rx = self.stdout.as_ref().expect("stdout is read");
        rx.recv_timeout(timeout)
            .unwrap_or_else(|e| panic!("{}: no output line within {timeout:?} ({e})", self.name))
    }

    /// The next stdout line within `timeout`, `None` if there is none (yet, or any more).
    pub fn try_line(&mut self, timeout: Duration) -> Option<String> {
        self.stdout.as_ref()?.recv_timeout(timeout).ok()
    }

    /// Whether the process is still running.
    pub fn is_running(&mut self) -> bool {
        matches!(self.child.try_wait(), Ok(None))
    }

    /// The process id.
    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// Waits for the exit and returns the status with every remaining stdout line.
    pub fn finish(&mut self, timeout: Duration) -> (ExitStatus, Vec<String>) {
        let start = Instant::now();
        let status = loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                break status;
            }
            assert!(
                start.elapsed() < timeout,
                "{} did not exit within {timeout:?}",
                self.name
            );
            thread::sleep(Duration::from_millis(10));
        };
        let lines = self
            .stdout
            .take()
            .map(|rx| rx.iter().collect())
            .unwrap_or_default();
        (status, lines)
    }

    pub fn signal(&self, signal: &str) {
        let status = Command::new("kill")
            .args([format!("-{signal}"), self.child.id().to_string()])
            .status()
            .expect("running kill");
        assert!(
            status.success(),
            "kill -{signal} {} failed",
            self.child.id()
        );
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn read_log(path: &Path) -> String {
    let mut text = String::new();
    if let Ok(mut f) = File::open(path) {
        let _ = f.read_to_string(&mut text);
    }
    text
}

/// Runs a command to completion, panicking with its output if it fails.
pub fn run(program: &Path, args: &[&str]) -> String {
    let out = Command::new(program)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("running {}: {e}", program.display()));
    assert!(
        out.status.success(),
        "{} {args:?} failed ({}):\n{}\n{}",
        program.display(),
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}
