//! Atomic output directories: a run writes into a hidden staging directory beside the target
//! and renames it into place only when everything is written, so a failed run never leaves a
//! half-written output directory under the requested name.

use anyhow::{Context, Result};
use std::path::{Path, PathBuf};

/// A staging directory that becomes `target` on [`Staging::commit`].
pub struct Staging {
    target: PathBuf,
    staging: PathBuf,
    done: bool,
}

impl Staging {
    /// Creates `.NAME.partial-PID` next to `target` (creating the parent if needed).
    pub fn new(target: &Path) -> Result<Self> {
        let parent = match target.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = target
            .file_name()
            .with_context(|| format!("output path {} has no directory name", target.display()))?
            .to_string_lossy()
            .to_string();
        std::fs::create_dir_all(&parent)
            .with_context(|| format!("cannot create the output's parent {}", parent.display()))?;
        if target.exists() && !target.is_dir() {
            anyhow::bail!(
                "output path {} exists and is not a directory",
                target.display()
            );
        }
        remove_stale_staging(&parent, &name);
        let staging = parent.join(format!(".{name}.partial-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).ok();
        }
        std::fs::create_dir(&staging)
            .with_context(|| format!("cannot write the output directory {}", staging.display()))?;
        Ok(Staging {
            target: target.to_path_buf(),
            staging,
            done: false,
        })
    }

    /// Where to write.
    pub fn path(&self) -> &Path {
        &self.staging
    }

    /// The output directory it becomes.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Moves the staging directory to the target, replacing a previous output.
    pub fn commit(mut self) -> Result<PathBuf> {
        if self.target.exists() {
            let old = self.staging.with_extension("old");
            std::fs::rename(&self.target, &old).with_context(|| {
                format!("cannot move the previous {} aside", self.target.display())
            })?;
            std::fs::remove_dir_all(&old).ok();
        }
        std::fs::rename(&self.staging, &self.target)
            .with_context(|| format!("cannot move the outputs to {}", self.target.display()))?;
        self.done = true;
        Ok(self.target.clone())
    }

    /// Keeps what was written under `NAME.diverged` (a name that says so); returns it.
    pub fn abandon_as_diverged(self) -> Option<PathBuf> {
        self.abandon_as("diverged")
    }

    /// Keeps what was written under `NAME.failed`: an output could not be written.
    pub fn abandon_as_failed(self) -> Option<PathBuf> {
        self.abandon_as("failed")
    }

    /// Keeps what was written under `NAME.interrupted`: a signal stopped the run.
    pub fn abandon_as_interrupted(self) -> Option<PathBuf> {
        self.abandon_as("interrupted")
    }

    /// Keeps what was written under `NAME.SUFFIX`; returns it.
    fn abandon_as(mut self, suffix: &str) -> Option<PathBuf> {
        let name = format!("{}.{suffix}", self.target.file_name()?.to_string_lossy());
        let kept = self.target.with_file_name(name);
        if kept.exists() {
            std::fs::remove_dir_all(&kept).ok();
        }
        let ok = std::fs::rename(&self.staging, &kept).is_ok();
        self.done = true;
        ok.then_some(kept)
    }
}

/// Removes the staging directories `.NAME.partial-PID` that runs into the same output left when
/// they were killed (SIGKILL, power loss): those whose process is gone. Linux only (it asks
/// /proc); elsewhere they stay.
fn remove_stale_staging(parent: &Path, name: &str) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let prefix = format!(".{name}.partial-");
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(pid) = file_name
            .to_str()
            .and_then(|n| n.strip_prefix(&prefix))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        let alive = Path::new(&format!("/proc/{pid}")).exists();
        if !alive && entry.path().is_dir() && std::fs::remove_dir_all(entry.path()).is_ok() {
            eprintln!(
                "shoal: removed {}, left by a run (PID {pid}) that was killed",
                entry.path().display()
            );
        }
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.done {
            std::fs::remove_dir_all(&self.staging).ok();
        }
    }
}

/// Writes a file so that it is either absent, or complete: into `.NAME.partial` beside it, then
/// renamed over it. A write that fails for want of space (a full disk, a quota, a file-size
/// limit) is an output failure (exit code 4); any other is a bad output path (exit code 2).
pub fn write_atomic(path: &Path, contents: impl AsRef<[u8]>) -> Result<()> {
    let name = path
        .file_name()
        .with_context(|| format!("output path {} has no file name", path.display()))?
        .to_string_lossy();
    let tmp = path.with_file_name(format!(".{name}.partial"));
    if let Err(e) = std::fs::write(&tmp, contents) {
        std::fs::remove_file(&tmp).ok();
        use std::io::ErrorKind::{FileTooLarge, QuotaExceeded, StorageFull};
        if matches!(e.kind(), StorageFull | QuotaExceeded | FileTooLarge) {
            return Err(crate::output_failed(
                format!("writing {}", path.display()),
                &e,
                None,
            ));
        }
        return Err(crate::BadInput(format!("cannot write {}: {e}", path.display())).into());
    }
    std::fs::rename(&tmp, path).with_context(|| format!("moving {} into place", path.display()))
}
