//! Output: atomic result folders, CSV tables, JSON, and SVG plots.
//! Nothing here computes physics; everything here only writes.

pub mod plot;
pub mod simulation;
pub mod solution;
pub mod statics;
pub mod study;
pub mod tuning;

use std::io::Write;
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::KersError;

/// Writes `bytes` to `path` and flushes it to disk. Only for the private staging folder:
/// the atomicity comes from [`OutDir::commit`]'s renames.
fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), KersError> {
    let err = |e| KersError::io(format!("cannot write {}", path.display()), e);
    let mut f = std::fs::File::create(path).map_err(err)?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(err)
}

const STAGING_PREFIX: &str = ".staging-";

/// Removes staging folders left by killed runs (Linux: their process no longer exists).
fn remove_stale_staging(dir: &Path) {
    let proc_fs = Path::new("/proc/self");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    if !proc_fs.exists() {
        return;
    }
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        let Some(pid) = name.strip_prefix(STAGING_PREFIX) else {
            continue;
        };
        if pid.parse::<u32>().is_ok() && !Path::new("/proc").join(pid).exists() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// A folder of results. Files are written into a hidden staging folder inside it and
/// moved into place together by [`OutDir::commit`], so a run that fails or is killed
/// before the end leaves the previous results whole (other files in the folder are
/// never touched). Dropping an uncommitted `OutDir` removes the staging folder.
#[derive(Debug)]
pub struct OutDir {
    pub path: PathBuf,
    staging: PathBuf,
    written: std::sync::Mutex<Vec<String>>,
    committed: bool,
}

impl OutDir {
    /// Creates the folder (and parents) and its staging folder before any work is done,
    /// so that an unwritable `--out` fails early and leaves nothing.
    pub fn create(path: impl Into<PathBuf>) -> Result<OutDir, KersError> {
        let path = path.into();
        std::fs::create_dir_all(&path).map_err(|e| {
            KersError::io(format!("cannot create output folder {}", path.display()), e)
        })?;
        remove_stale_staging(&path);
        let staging = path.join(format!("{STAGING_PREFIX}{}", std::process::id()));
        if staging.exists() {
            let _ = std::fs::remove_dir_all(&staging);
        }
        std::fs::create_dir(&staging).map_err(|e| {
            KersError::io(
                format!("output folder {} is not writable", path.display()),
                e,
            )
        })?;
        Ok(OutDir {
            path,
            staging,
            written: std::sync::Mutex::new(Vec::new()),
            committed: false,
        })
    }

    /// Where `name` will be once the results are committed.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Stages `name`; returns its final path.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, KersError> {
        write_synced(&self.staging.join(name), bytes)?;
        let mut w = self.written.lock().unwrap_or_else(|e| e.into_inner());
        if !w.iter().any(|n| n == name) {
            w.push(name.to_string());
        }
        Ok(self.file(name))
    }

    pub fn write_json<T: Serialize>(&self, name: &str, value: &T) -> Result<PathBuf, KersError> {
        self.write(name, to_json(value)?.as_bytes())
    }

    pub fn write_csv<T: Serialize>(&self, name: &str, rows: &[T]) -> Result<PathBuf, KersError> {
        self.write(name, &to_csv(rows)?)
    }

    /// Moves every staged file into place (each by one rename, so each file is always
    /// whole) and removes the staging folder.
    pub fn commit(&mut self) -> Result<(), KersError> {
        let names = std::mem::take(&mut *self.written.lock().unwrap_or_else(|e| e.into_inner()));
        for n in &names {
            std::fs::rename(self.staging.join(n), self.path.join(n)).map_err(|e| {
                KersError::io(
                    format!("cannot move {} into place", self.file(n).display()),
                    e,
                )
            })?;
        }
        self.committed = true;
        std::fs::remove_dir_all(&self.staging)
            .map_err(|e| KersError::io(format!("cannot remove {}", self.staging.display()), e))
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Pretty JSON with a final newline. Deterministic: struct fields in declaration order.
pub fn to_json<T: Serialize>(value: &T) -> Result<String, KersError> {
    let mut s = serde_json::to_string_pretty(value).map_err(|e| KersError::Parse(e.to_string()))?;
    s.push('\n');
    Ok(s)
}

/// CSV with a header row from the field names.
pub fn to_csv<T: Serialize>(rows: &[T]) -> Result<Vec<u8>, KersError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r)
            .map_err(|e| KersError::Parse(e.to_string()))?;
    }
    w.into_inner().map_err(|e| KersError::Parse(e.to_string()))
}
