//! Output files that appear whole or not at all.
//!
//! An [`AtomicFile`] is written to a temporary file `.<name>.<pid>.<n>.tmp` in the destination's
//! directory and renamed over the destination by [`AtomicFile::commit`], after a flush and an
//! fsync; dropped without a commit (an error, a panic) it deletes the temporary file. A reader of
//! the destination therefore sees the previous file or the complete new one, never a partial one,
//! and a failed run leaves the previous file untouched. [`commit_together`] does the same for
//! several files that belong together (all replaced, or none); [`NewDir`] removes the directories
//! a failed run created; [`refuse_same_file`] refuses an output that names the input.
//!
//! A run killed by SIGKILL (no destructors) can leave its `.tmp` file behind, never a partial
//! destination.
//!
//! A large output does not wait for the disk only at the end: every 32 MiB written,
//! a background thread writes back what the kernel holds so far (an fdatasync of a duplicate of
//! the file descriptor) while the writer goes on, so the commit's fsync has only the tail left
//! (the 170 MB attitude CSV of a 1-hour file: BENCHMARKS.md). A failed write-back fails the
//! commit, as the fsync itself would.

use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::thread::JoinHandle;

/// Creating, committing or checking an output failed.
#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    /// The temporary file next to the destination could not be created.
    #[error("creating {}", .path.display())]
    Create {
        /// The destination.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// Flushing, syncing or renaming the temporary file over the destination failed; the
    /// destination (and, for [`commit_together`], every file of the group) is as it was.
    #[error("writing {}", .path.display())]
    Commit {
        /// The destination.
        path: PathBuf,
        /// Why.
        #[source]
        source: io::Error,
    },
    /// The output is the input (same path, a `./` variant, a symbolic or a hard link).
    #[error("the output {} is the input {}: writing it would destroy the input", .output.display(), .input.display())]
    SameFile {
        /// The input, as given.
        input: PathBuf,
        /// The output, as given.
        output: PathBuf,
    },
}

/// Distinguishes the temporary files of one process.
static NEXT: AtomicU64 = AtomicU64::new(0);

/// `.<name>.<pid>.<n>.<suffix>` next to `dest`.
fn sibling(dest: &Path, suffix: &str) -> io::Result<PathBuf> {
    let name = dest.file_name().ok_or_else(|| {
        io::Error::new(io::ErrorKind::InvalidInput, "the path does not name a file")
    })?;
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    let temp = format!(
        ".{}.{}.{n}.{suffix}",
        name.to_string_lossy(),
        std::process::id()
    );
    Ok(dest.with_file_name(temp))
}

/// A file written under a temporary name and renamed over its destination on [`commit`](Self::commit).
///
/// Writes are buffered (do not wrap it in another `BufWriter`). A destination that is a symbolic
/// link is replaced by the new file, as `mv` would; an existing destination's permissions are
/// kept.
#[derive(Debug)]
pub struct AtomicFile {
    dest: PathBuf,
    temp: PathBuf,
    /// `None` once committed.
    file: Option<BufWriter<File>>,
    write_back: WriteBack,
}

/// Bytes written between two background write-backs of an [`AtomicFile`].
const WRITE_BACK_BYTES: u64 = 32 << 20;

/// The background write-back of an [`AtomicFile`] (the module's doc).
#[derive(Debug, Default)]
struct WriteBack {
    /// Bytes written since the last write-back started.
    since: u64,
    /// The write-back under way.
    running: Option<JoinHandle<io::Result<()>>>,
    /// A write-back that failed: the commit fails with it.
    failed: Option<io::Error>,
}

impl WriteBack {
    /// Waits for the write-back under way, keeping its failure.
    fn wait(&mut self) {
        if let Some(handle) = self.running.take() {
            let result = handle
                .join()
                .unwrap_or_else(|_| Err(io::Error::other("the write-back thread panicked")));
            if let Err(e) = result {
                self.failed.get_or_insert(e);
            }
        }
    }

    /// Counts `n` bytes written to `file`; starts a write-back when enough have been and the
    /// previous one is done.
    fn wrote(&mut self, n: usize, file: &File) {
        self.since += n as u64;
        if self.since < WRITE_BACK_BYTES || self.running.as_ref().is_some_and(|h| !h.is_finished())
        {
            return;
        }
        self.wait();
        // Without a duplicate descriptor there is no write-back; the commit's fsync does it all.
        if let Ok(file) = file.try_clone() {
            self.running = Some(std::thread::spawn(move || file.sync_data()));
            self.since = 0;
        }
    }
}

impl AtomicFile {
    /// Creates the temporary file next to `dest` (nothing is written at `dest` itself yet).
    pub fn create(dest: impl AsRef<Path>) -> Result<AtomicFile, OutputError> {
        let dest = dest.as_ref().to_owned();
        let create = || -> io::Result<(PathBuf, File)> {
            let temp = sibling(&dest, "tmp")?;
            let file = OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&temp)?;
            if let Ok(meta) = fs::metadata(&dest) {
                if meta.is_file() {
                    // Best effort: the new file is still correct with the default mode.
                    let _ = file.set_permissions(meta.permissions());
                }
            }
            Ok((temp, file))
        };
        let (temp, file) = create().map_err(|source| OutputError::Create {
            path: dest.clone(),
            source,
        })?;
        Ok(AtomicFile {
            dest,
            temp,
            file: Some(BufWriter::new(file)),
            write_back: WriteBack::default(),
        })
    }

    /// The destination.
    pub fn path(&self) -> &Path {
        &self.dest
    }

    /// Flushes, fsyncs and renames the temporary file over the destination.
    pub fn commit(self) -> Result<(), OutputError> {
        commit_together([self])
    }

    /// Flushes and fsyncs the temporary file: everything but the rename.
    fn sync(&mut self) -> Result<(), OutputError> {
        self.write_back.wait();
        let result = match (self.write_back.failed.take(), self.file.as_mut()) {
            (Some(e), _) => Err(e),
            (None, Some(w)) => w.flush().and_then(|()| w.get_ref().sync_all()),
            (None, None) => Ok(()),
        };
        result.map_err(|source| OutputError::Commit {
            path: self.dest.clone(),
            source,
        })
    }

    fn writer(&mut self) -> io::Result<&mut BufWriter<File>> {
        self.file
            .as_mut()
            .ok_or_else(|| io::Error::other("the file is already committed"))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        let n = self.writer()?.write(buf)?;
        if let Some(w) = &self.file {
            self.write_back.wrote(n, w.get_ref());
        }
        Ok(n)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.writer()?.write_all(buf)?;
        if let Some(w) = &self.file {
            self.write_back.wrote(buf.len(), w.get_ref());
        }
        Ok(())
    }

    fn flush(&mut self) -> io::Result<()> {
        self.writer()?.flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            // Not committed: the destination keeps its previous content.
            let _ = fs::remove_file(&self.temp);
        }
    }
}

/// Commits several files that belong together: all destinations are replaced, or none is.
///
/// Every file is flushed and fsynced first; then each existing destination is kept under a
/// hard-linked backup name, and the files are renamed in order. If a rename fails, the files
/// already renamed are put back (their previous content restored, or removed when there was
/// none), so the destinations are as they were. The backups are removed at the end.
pub fn commit_together(files: impl IntoIterator<Item = AtomicFile>) -> Result<(), OutputError> {
    let mut files: Vec<AtomicFile> = files.into_iter().collect();
    for f in &mut files {
        f.sync()?;
    }
    let mut backups: Vec<Option<PathBuf>> = Vec::with_capacity(files.len());
    for f in &files {
        match backup(&f.dest) {
            Ok(b) => backups.push(b),
            Err(source) => {
                remove_backups(&backups);
                return Err(OutputError::Commit {
                    path: f.dest.clone(),
                    source,
                });
            }
        }
    }
    for k in 0..files.len() {
        if let Err(source) = fs::rename(&files[k].temp, &files[k].dest) {
            for (done, previous) in files[..k].iter().zip(&backups) {
                // Best effort: a failure here leaves the new file, complete, at the destination.
                let _ = match previous {
                    Some(b) => fs::rename(b, &done.dest),
                    None => fs::remove_file(&done.dest),
                };
            }
            remove_backups(&backups[k..]);
            return Err(OutputError::Commit {
                path: files[k].dest.clone(),
                source,
            });
        }
    }
    remove_backups(&backups);
    let mut synced: Vec<&Path> = Vec::new();
    for f in &mut files {
        // Renamed: nothing left to delete on drop.
        f.file = None;
        let dir = match f.dest.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        if !synced.contains(&dir) {
            // Best effort: makes the rename durable; the new file is in place either way.
            let _ = File::open(dir).and_then(|d| d.sync_all());
            synced.push(dir);
        }
    }
    Ok(())
}

/// A hard link to `dest` under a backup name, if `dest` exists and is not a directory.
fn backup(dest: &Path) -> io::Result<Option<PathBuf>> {
    match fs::symlink_metadata(dest) {
        Ok(meta) if !meta.is_dir() => {
            let b = sibling(dest, "bak")?;
            fs::hard_link(dest, &b)?;
            Ok(Some(b))
        }
        // A directory cannot be replaced by a file: the rename will fail and say so.
        Ok(_) => Ok(None),
        Err(e) if e.kind() == io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e),
    }
}

fn remove_backups(backups: &[Option<PathBuf>]) {
    for b in backups.iter().flatten() {
        let _ = fs::remove_file(b);
    }
}

/// An output directory created with its missing parents; dropped without [`keep`](Self::keep)
/// (a failed run), it removes the directories it created, if they are empty.
#[derive(Debug)]
pub struct NewDir {
    /// Directories created, deepest first.
    created: Vec<PathBuf>,
}

impl NewDir {
    /// Creates `dir` and its missing parents (like `mkdir -p`).
    pub fn create(dir: &Path) -> Result<NewDir, OutputError> {
        let mut missing = Vec::new();
        let mut p = Some(dir);
        while let Some(d) = p.filter(|d| !d.as_os_str().is_empty() && !d.exists()) {
            missing.push(d.to_owned());
            p = d.parent();
        }
        // Dropped on an error: removes what create_dir_all made before it failed.
        let new = NewDir { created: missing };
        fs::create_dir_all(dir).map_err(|source| OutputError::Create {
            path: dir.to_owned(),
            source,
        })?;
        Ok(new)
    }

    /// Keeps the directories.
    pub fn keep(mut self) {
        self.created.clear();
    }
}

impl Drop for NewDir {
    fn drop(&mut self) {
        for d in &self.created {
            // Fails, harmlessly, for a directory that is not empty (or was never made).
            let _ = fs::remove_dir(d);
        }
    }
}

/// Refuses an `output` that is the `input` file: the same path, a `./` or `..` variant, a
/// symbolic link to it, or a hard link (same device and inode). An output that does not exist
/// yet, or an input that cannot be inspected (its reader will report it), is accepted.
pub fn refuse_same_file(input: &Path, output: &Path) -> Result<(), OutputError> {
    let same = || OutputError::SameFile {
        input: input.to_owned(),
        output: output.to_owned(),
    };
    let Ok(input_meta) = fs::metadata(input) else {
        return Ok(());
    };
    if let Ok(output_meta) = fs::metadata(output) {
        if (input_meta.dev(), input_meta.ino()) == (output_meta.dev(), output_meta.ino()) {
            return Err(same());
        }
    }
    if let (Ok(i), Some(o)) = (fs::canonicalize(input), canonical_output(output)) {
        if i == o {
            return Err(same());
        }
    }
    Ok(())
}

/// The canonical path of a file that may not exist yet: its canonical directory and its name.
fn canonical_output(output: &Path) -> Option<PathBuf> {
    if let Ok(p) = fs::canonicalize(output) {
        return Some(p);
    }
    let name = output.file_name()?;
    let dir = match output.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    Some(fs::canonicalize(dir).ok()?.join(name))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A fresh directory under the system temp directory, removed on drop.
    struct Scratch(PathBuf);

    impl Scratch {
        fn new(tag: &str) -> Scratch {
            let d = std::env::temp_dir().join(format!(
                "sins-align-atomic-{}-{tag}-{}",
                std::process::id(),
                NEXT.fetch_add(1, Ordering::Relaxed)
            ));
            fs::create_dir_all(&d).unwrap();
            Scratch(d)
        }

        /// Names in the directory, sorted.
        fn names(&self) -> Vec<String> {
            let mut v: Vec<String> = fs::read_dir(&self.0)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .collect();
            v.sort();
            v
        }
    }

    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = fs::remove_dir_all(&self.0);
        }
    }

    #[test]
    fn commit_renames_the_temporary_file_over_the_destination() {
        let s = Scratch::new("commit");
        let dest = s.0.join("out.csv");
        fs::write(&dest, "old\n").unwrap();
        let mut f = AtomicFile::create(&dest).unwrap();
        f.write_all(b"new\n").unwrap();
        let names = s.names();
        assert_eq!(names.len(), 2, "{names:?}");
        assert!(names[0].starts_with(".out.csv.") && names[0].ends_with(".tmp"));
        // Until the commit, readers see the previous file.
        assert_eq!(fs::read_to_string(&dest).unwrap(), "old\n");
        f.commit().unwrap();
        assert_eq!(fs::read_to_string(&dest).unwrap(), "new\n");
        assert_eq!(s.names(), ["out.csv"]);
    }

    #[test]
    fn a_dropped_file_leaves_nothing_and_the_destination_untouched() {
        let s = Scratch::new("drop");
        let dest = s.0.join("out.csv");
        fs::write(&dest, "old\n").unwrap();
        let mut f = AtomicFile::create(&dest).unwrap();
        f.write_all(b"partial").unwrap();
        drop(f);
        assert_eq!(fs::read_to_string(&dest).unwrap(), "old\n");
        assert_eq!(s.names(), ["out.csv"]);
        let fresh = s.0.join("fresh.csv");
        drop(AtomicFile::create(&fresh).unwrap());
        assert_eq!(s.names(), ["out.csv"]);
    }

    #[test]
    fn a_failed_commit_keeps_the_destination_and_removes_the_temporary_file() {
        let s = Scratch::new("fail");
        // A directory cannot be replaced by a file.
        let dest = s.0.join("out.csv");
        fs::create_dir(&dest).unwrap();
        let mut f = AtomicFile::create(&dest).unwrap();
        f.write_all(b"new\n").unwrap();
        let err = f.commit().unwrap_err();
        assert!(matches!(err, OutputError::Commit { .. }), "{err}");
        assert_eq!(err.to_string(), format!("writing {}", dest.display()));
        assert!(dest.is_dir());
        assert_eq!(s.names(), ["out.csv"]);
        // A directory that does not exist: the error names the destination.
        let err = AtomicFile::create(s.0.join("missing/out.csv")).unwrap_err();
        assert!(err.to_string().ends_with("missing/out.csv"), "{err}");
    }

    #[test]
    fn a_group_is_committed_whole_or_rolled_back() {
        let s = Scratch::new("group");
        let (a, b, c) = (s.0.join("a"), s.0.join("b"), s.0.join("c"));
        fs::write(&a, "old a").unwrap();
        fs::create_dir(&b).unwrap();
        let files = [&a, &b, &c].map(|p| {
            let mut f = AtomicFile::create(p).unwrap();
            f.write_all(b"new").unwrap();
            f
        });
        let err = commit_together(files).unwrap_err();
        assert_eq!(err.to_string(), format!("writing {}", b.display()));
        // `a` was renamed before `b` failed: it is restored; `c` never appeared.
        assert_eq!(fs::read_to_string(&a).unwrap(), "old a");
        assert_eq!(s.names(), ["a", "b"]);

        fs::remove_dir(&b).unwrap();
        let files = [&a, &b, &c].map(|p| {
            let mut f = AtomicFile::create(p).unwrap();
            f.write_all(p.file_name().unwrap().as_encoded_bytes())
                .unwrap();
            f
        });
        commit_together(files).unwrap();
        assert_eq!(s.names(), ["a", "b", "c"]);
        assert_eq!(fs::read_to_string(&b).unwrap(), "b");
    }

    #[test]
    fn a_new_dir_is_removed_unless_kept() {
        let s = Scratch::new("dir");
        let deep = s.0.join("x/y/z");
        drop(NewDir::create(&deep).unwrap());
        assert!(s.names().is_empty());
        NewDir::create(&deep).unwrap().keep();
        assert!(deep.is_dir());
        // An existing directory is never removed.
        drop(NewDir::create(&deep).unwrap());
        assert!(deep.is_dir());
        // A path whose parent is a file.
        fs::write(s.0.join("file"), "").unwrap();
        assert!(NewDir::create(&s.0.join("file/sub")).is_err());
        assert_eq!(s.names(), ["file", "x"]);
        // A failure after the first levels were made removes them.
        let long = s.0.join("made").join("n".repeat(300));
        assert!(NewDir::create(&long).is_err());
        assert_eq!(s.names(), ["file", "x"]);
        // A directory that is not empty stays.
        let other = s.0.join("a/b");
        let dir = NewDir::create(&other).unwrap();
        fs::write(other.join("kept"), "").unwrap();
        drop(dir);
        assert!(other.join("kept").is_file());
    }

    #[test]
    fn the_input_is_refused_as_output_under_any_name() {
        let s = Scratch::new("same");
        let input = s.0.join("in.csv");
        fs::write(&input, "data").unwrap();
        let refused = |output: &Path| {
            matches!(
                refuse_same_file(&input, output),
                Err(OutputError::SameFile { .. })
            )
        };
        assert!(refused(&input));
        assert!(refused(&s.0.join("./in.csv")));
        fs::create_dir(s.0.join("sub")).unwrap();
        assert!(refused(&s.0.join("sub/../in.csv")));
        let link = s.0.join("link.csv");
        std::os::unix::fs::symlink(&input, &link).unwrap();
        assert!(refused(&link));
        let hard = s.0.join("hard.csv");
        fs::hard_link(&input, &hard).unwrap();
        assert!(refused(&hard));
        let err = refuse_same_file(&input, &hard).unwrap_err().to_string();
        assert!(err.contains("hard.csv") && err.contains("in.csv"), "{err}");

        let other = s.0.join("other.csv");
        fs::write(&other, "data").unwrap();
        assert!(refuse_same_file(&input, &other).is_ok());
        assert!(refuse_same_file(&input, &s.0.join("new.csv")).is_ok());
        assert!(refuse_same_file(&s.0.join("absent.csv"), &input).is_ok());
    }

    /// A file of several write-back intervals: written back in the background as it grows, and
    /// committed whole.
    #[test]
    fn a_large_file_is_written_back_as_it_grows_and_committed_whole() {
        let dir = Scratch::new("write-back");
        let dest = dir.0.join("big.bin");
        let mut f = AtomicFile::create(&dest).unwrap();
        let block: Vec<u8> = (0..1 << 20).map(|i: u32| (i % 251) as u8).collect();
        let mut started = 0;
        for _ in 0..80 {
            let before = f.write_back.since;
            f.write_all(&block).unwrap();
            started += usize::from(f.write_back.since < before);
        }
        // The first starts at 32 MiB; a later one only if the one before has finished, which
        // depends on the disk.
        assert!(started >= 1, "{started} write-backs started");
        f.commit().unwrap();
        let back = fs::read(&dest).unwrap();
        assert_eq!(back.len(), 80 << 20);
        assert!(back.chunks(1 << 20).all(|c| c == block.as_slice()));
    }
}
