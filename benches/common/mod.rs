//! What the process-spawning benches share: where the release binaries are, counts from the
//! environment, and the JSON results under `target/bench-results/`.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context};

/// The directory of the release binaries: `SINS_ALIGN_BIN_DIR`, default `target/release`.
pub fn bin_dir() -> PathBuf {
    std::env::var_os("SINS_ALIGN_BIN_DIR").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("target/release"),
        PathBuf::from,
    )
}

/// `dir/name`, or a clear error that says how to build it.
pub fn release_binary(dir: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let path = dir.join(name);
    if !path.is_file() {
        bail!(
            "{} is missing: build the release binaries first with \
             `cargo build --release --workspace` (or set SINS_ALIGN_BIN_DIR)",
            path.display()
        );
    }
    Ok(path)
}

/// A positive count from the environment, or the default.
pub fn env_count(name: &str, default: usize) -> anyhow::Result<usize> {
    match std::env::var(name) {
        Ok(v) => v
            .parse()
            .with_context(|| format!("{name}={v} is not a count")),
        Err(_) => Ok(default),
    }
}

/// Writes `results` as pretty JSON to `target/bench-results/<file>` and says where.
pub fn write_results(file: &str, results: &impl serde::Serialize) -> anyhow::Result<()> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-results");
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let path = dir.join(file);
    std::fs::write(&path, serde_json::to_string_pretty(results)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    println!("wrote {}", path.display());
    Ok(())
}
