//! The results folders this process is staging, so that a signal that ends the process
//! can remove them first ([`discard_staged`]): a run that is stopped leaves the previous
//! folder as it was and nothing beside it.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// What one uncommitted [`super::OutDir`] has put on disk.
struct Staged {
    id: u64,
    staging: PathBuf,
    /// The parent folders it created, deepest first.
    created: Vec<PathBuf>,
}

/// Every uncommitted results folder of the process. Held while a folder is staged or
/// swapped into place, so that [`discard_staged`] never runs in the middle of either.
pub(super) struct Registry {
    next_id: u64,
    runs: Vec<Staged>,
}

static REGISTRY: Mutex<Registry> = Mutex::new(Registry {
    next_id: 0,
    runs: Vec::new(),
});

/// The registry, locked (a panic elsewhere does not stop the clean-up).
pub(super) fn lock() -> MutexGuard<'static, Registry> {
    REGISTRY.lock().unwrap_or_else(|e| e.into_inner())
}

impl Registry {
    /// Records a staging folder and the parents created for it; the id forgets it.
    pub(super) fn add(&mut self, staging: &Path, created: &[PathBuf]) -> u64 {
        self.next_id += 1;
        self.runs.push(Staged {
            id: self.next_id,
            staging: staging.to_path_buf(),
            created: created.to_vec(),
        });
        self.next_id
    }

    /// Forgets a folder that was committed or removed.
    pub(super) fn forget(&mut self, id: u64) {
        self.runs.retain(|r| r.id != id);
    }
}

/// Removes a staging folder, again if a writer added a file while it was being removed.
fn remove_staging(dir: &Path) {
    for _ in 0..10 {
        if std::fs::remove_dir_all(dir).is_ok() || std::fs::symlink_metadata(dir).is_err() {
            return;
        }
    }
}

/// Removes every uncommitted staging folder of the process, and the parent folders
/// created for it where they are empty; returns how many there were. For a process that
/// is about to end (on a signal): the registry stays locked, so that no run of the
/// process stages or commits a folder after this (a process that went on would wait
/// for ever at its next results folder).
pub fn discard_staged() -> usize {
    let registry = lock();
    for r in &registry.runs {
        remove_staging(&r.staging);
        super::remove_empty(&r.created);
    }
    let n = registry.runs.len();
    std::mem::forget(registry);
    n
}
