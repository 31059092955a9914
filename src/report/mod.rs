//! Output: atomic file writes, CSV tables, JSON, and SVG plots.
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

/// Writes `bytes` to `path` atomically: a temporary file in the same folder, flushed
/// to disk, then renamed over the target. A reader sees the old file or the new one,
/// never a part.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), KersError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_else(|| "out".into());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let ctx = |what: &str| format!("{what} {}", path.display());
    let mut f = std::fs::File::create(&tmp).map_err(|e| KersError::io(ctx("cannot write"), e))?;
    let res = f.write_all(bytes).and_then(|_| f.sync_all());
    if let Err(e) = res {
        let _ = std::fs::remove_file(&tmp);
        return Err(KersError::io(ctx("cannot write"), e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        KersError::io(ctx("cannot move into place"), e)
    })
}

/// A folder of results, created on first use.
#[derive(Debug, Clone)]
pub struct OutDir {
    pub path: PathBuf,
}

impl OutDir {
    /// Creates the folder (and parents) and checks that it can be written, before any
    /// work is done, so that an unwritable `--out` fails early and leaves nothing.
    pub fn create(path: impl Into<PathBuf>) -> Result<OutDir, KersError> {
        let path = path.into();
        std::fs::create_dir_all(&path).map_err(|e| {
            KersError::io(format!("cannot create output folder {}", path.display()), e)
        })?;
        let probe = path.join(format!(".write-test-{}", std::process::id()));
        std::fs::write(&probe, b"").map_err(|e| {
            KersError::io(
                format!("output folder {} is not writable", path.display()),
                e,
            )
        })?;
        let _ = std::fs::remove_file(&probe);
        Ok(OutDir { path })
    }

    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, KersError> {
        let p = self.file(name);
        write_atomic(&p, bytes)?;
        Ok(p)
    }

    pub fn write_json<T: Serialize>(&self, name: &str, value: &T) -> Result<PathBuf, KersError> {
        self.write(name, to_json(value)?.as_bytes())
    }

    pub fn write_csv<T: Serialize>(&self, name: &str, rows: &[T]) -> Result<PathBuf, KersError> {
        self.write(name, &to_csv(rows)?)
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
