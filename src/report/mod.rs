//! Output: result folders replaced whole, CSV tables, JSON, and SVG plots.
//! Nothing here computes physics; everything here only writes.

pub mod closed_loop;
pub mod design;
pub mod fields;
pub mod lap;
pub mod lap_plots;
pub mod layout;
pub mod plot;
pub mod simulation;
pub mod solution;
mod staged;
pub mod statics;
pub mod study;
pub mod style;
pub mod ticks;
pub mod tuning;

use std::ffi::OsString;
use std::io::{Read, Write};
use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::error::{InputError, KersError};

pub use staged::discard_staged;

/// The marker file kers-opt writes into every result folder. A non-empty folder
/// without it is not replaced unless the user says `--force`.
pub const MARKER: &str = ".kers-opt";

/// The marker's one line is `MARKER_START`, the version and the command, `MARKER_END`;
/// a first line that starts with `MARKER_START` tells a folder kers-opt wrote from one
/// that holds a `.kers-opt` file of the user's own.
const MARKER_START: &str = "written by kers-opt ";
const MARKER_END: &str = ": the next run that writes here replaces this folder whole";

/// What a folder's [`MARKER`] says about who wrote the folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Marker {
    /// No file of that name.
    Missing,
    /// One kers-opt wrote.
    Ours,
    /// A file of that name that kers-opt did not write (or a folder, or a link).
    Foreign,
}

/// The marker of `dir`: kers-opt's when it is a plain file whose first line is the one
/// [`OutDir::create`] writes.
fn marker_of(dir: &Path) -> Marker {
    let path = dir.join(MARKER);
    let Ok(meta) = std::fs::symlink_metadata(&path) else {
        return Marker::Missing;
    };
    let mut head = Vec::new();
    let read = meta.is_file()
        && std::fs::File::open(&path)
            .and_then(|f| f.take(1024).read_to_end(&mut head))
            .is_ok();
    let first = head.split(|&b| b == b'\n').next().unwrap_or_default();
    match std::str::from_utf8(first) {
        // Any version's marker, and one whose line ends got CRLF on the way.
        Ok(line) if read && line.starts_with(MARKER_START) => Marker::Ours,
        _ => Marker::Foreign,
    }
}

/// Why a non-empty folder with this marker may not be replaced without `--force`.
fn unmarked_refusal(marker: Marker) -> Option<String> {
    let why = match marker {
        Marker::Ours => return None,
        Marker::Missing => "a non-empty folder that kers-opt did not write".to_string(),
        Marker::Foreign => format!(
            "a non-empty folder that kers-opt did not write: its {MARKER} file is not the \
             marker kers-opt writes (a first line \"{MARKER_START}...\")"
        ),
    };
    Some(format!(
        "{why}; allowed: an empty or new folder, or one kers-opt wrote (it has a {MARKER} \
         marker); pass --force to replace it (everything in it is then deleted)"
    ))
}

/// The refusal of `--out` (or the policy's option) = `shown`, with what is allowed.
fn refusal(policy: &OutPolicy, shown: &str, allowed: &str) -> KersError {
    KersError::Input(InputError::new(policy.option, shown, allowed.to_string()))
}

/// The real path of an existing `path` a run may replace, or why it may not: a protected
/// folder, not a folder, a folder holding an input, or one kers-opt did not write (unless
/// `--force`).
fn existing_folder(
    path: &Path,
    meta: &std::fs::Metadata,
    policy: &OutPolicy,
) -> Result<PathBuf, KersError> {
    let shown = path.display().to_string();
    let real = std::fs::canonicalize(path)
        .map_err(|e| KersError::io(format!("cannot resolve output folder {shown}"), e))?;
    if let Some(what) = protected(&real) {
        return Err(refusal(
            policy,
            &shown,
            &format!(
                "this is {what}, which kers-opt never replaces, not even with --force (a \
                 results folder is replaced whole, so everything in it would be deleted); \
                 name a new sub-folder instead"
            ),
        ));
    }
    if !meta.is_dir() {
        let allowed = "is not a folder; name an empty or new folder, or one kers-opt wrote";
        return Err(refusal(policy, &shown, allowed));
    }
    // Before the marker: --force cannot help here, so it is not offered.
    if let Some(input) = policy.inputs.iter().find(|i| lies_in(i, &real)) {
        return Err(refusal(
            policy,
            &shown,
            &format!(
                "it holds the input {}, which replacing the folder whole would delete; \
                 allowed: a folder that does not hold the input (name another folder, or \
                 move the input out)",
                input.display()
            ),
        ));
    }
    let empty = std::fs::read_dir(&real)
        .map_err(|e| KersError::io(format!("cannot read output folder {shown}"), e))?
        .next()
        .is_none();
    if !empty && !policy.force {
        if let Some(why) = unmarked_refusal(marker_of(&real)) {
            return Err(refusal(policy, &shown, &why));
        }
    }
    Ok(real)
}

/// The real path a new folder `path` will have, its missing parents made (and listed, to
/// be removed again if the run ends without results), or why none can be made.
fn new_folder(path: &Path, policy: &OutPolicy) -> Result<(PathBuf, Vec<PathBuf>), KersError> {
    let shown = path.display().to_string();
    let Some(name) = path.file_name() else {
        return Err(refusal(policy, &shown, "a folder path that ends in a name"));
    };
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    if let Some(blocker) = not_a_folder_above(&parent) {
        return Err(refusal(
            policy,
            &shown,
            &format!(
                "{} is a file, not a folder, so no folder can be made under it; name a path \
                 whose parents are folders (or do not exist yet)",
                blocker.display()
            ),
        ));
    }
    let created = missing_folders(&parent);
    let made = std::fs::create_dir_all(&parent).and_then(|()| std::fs::canonicalize(&parent));
    match made {
        Ok(real_parent) => Ok((real_parent.join(name), created)),
        Err(e) => {
            remove_empty(&created);
            Err(KersError::io(
                format!("cannot create output folder {shown}"),
                e,
            ))
        }
    }
}

/// Shares below this are below what the numbers resolve (the simulator's rtol is 1e-10,
/// the SQP's feasibility 1e-8 of the scales): they print as an unsigned zero.
const RESOLVED_SHARE: f64 = 1e-9;

/// A signed share as a percentage with `decimals` places ("+1.25 %"). A share that is
/// resolved but would print as ±0 gets two significant digits ("-0.0014 %"), so that a
/// sign is never shown without a digit behind it; one below 1e-9 (`RESOLVED_SHARE`) is
/// "0.00 %".
pub fn signed_percent(share: f64, decimals: usize) -> String {
    let p = 100.0 * share;
    if share.abs() < RESOLVED_SHARE {
        return format!("{:.decimals$} %", 0.0);
    }
    let fixed = format!("{p:+.decimals$}");
    if fixed.parse::<f64>().is_ok_and(|v| v != 0.0) {
        return format!("{fixed} %");
    }
    let places = 1 - p.abs().log10().floor() as i64;
    format!("{p:+.*} %", places.max(0) as usize)
}

/// Writes `bytes` to `path` and flushes it to disk. Only for private staging paths: the
/// atomicity comes from the renames that move them into place.
fn write_synced(path: &Path, bytes: &[u8]) -> Result<(), KersError> {
    let err = |e| KersError::io(format!("cannot write {}", path.display()), e);
    let mut f = std::fs::File::create(path).map_err(err)?;
    f.write_all(bytes).and_then(|_| f.sync_all()).map_err(err)
}

/// Flushes a folder's entries (the renames in it) to disk; best effort.
fn sync_dir(dir: &Path) {
    if let Ok(f) = std::fs::File::open(dir) {
        let _ = f.sync_all();
    }
}

/// `.<name><tag><pid>`: the sibling of folder `name` that a run with that pid uses.
fn sibling(name: &std::ffi::OsStr, tag: &str, pid: u32) -> OsString {
    let mut s = OsString::from(".");
    s.push(name);
    s.push(format!("{tag}{pid}"));
    s
}

const STAGING_TAG: &str = ".staging-";
const ASIDE_TAG: &str = ".old-";

/// Whether another process with this id is running (Linux: /proc). Our own id counts as
/// not running: a folder named after it is a dead run's whose id we reuse.
fn other_process_alive(pid: u32) -> bool {
    pid != std::process::id() && Path::new("/proc").join(pid.to_string()).exists()
}

/// Cleans up after runs on `dir` that were killed: their staging folders are removed,
/// and a folder set aside in the middle of a swap is put back if nothing replaced it
/// (or removed if something did). Only where /proc tells which processes are alive.
fn recover_dead_runs(parent: &Path, name: &std::ffi::OsStr, dir: &Path) {
    if !Path::new("/proc/self").exists() {
        return;
    }
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    let prefix = format!(".{}", name.to_string_lossy());
    for e in entries.flatten() {
        let file = e.file_name().to_string_lossy().to_string();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        let (aside, pid) = if let Some(p) = rest.strip_prefix(STAGING_TAG) {
            (false, p)
        } else if let Some(p) = rest.strip_prefix(ASIDE_TAG) {
            (true, p)
        } else {
            continue;
        };
        let Ok(pid) = pid.parse::<u32>() else {
            continue;
        };
        if other_process_alive(pid) {
            continue;
        }
        if aside && std::fs::symlink_metadata(dir).is_err() {
            let _ = std::fs::rename(e.path(), dir);
        } else {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// The folders `create_dir_all(dir)` would create, deepest first.
fn missing_folders(dir: &Path) -> Vec<PathBuf> {
    dir.ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && std::fs::symlink_metadata(a).is_err())
        .map(Path::to_path_buf)
        .collect()
}

/// The nearest existing one of `dir` and its parents, when it is not a folder (a file
/// in the way of the folders to be made).
pub fn not_a_folder_above(dir: &Path) -> Option<PathBuf> {
    dir.ancestors()
        .take_while(|a| !a.as_os_str().is_empty())
        .find(|a| std::fs::symlink_metadata(a).is_ok())
        .filter(|a| !a.is_dir())
        .map(Path::to_path_buf)
}

/// Removes these folders, deepest first, where they are empty.
fn remove_empty(dirs: &[PathBuf]) {
    for d in dirs {
        if std::fs::remove_dir(d).is_err() {
            break;
        }
    }
}

/// Exchanges two paths in one step (Linux `renameat2(RENAME_EXCHANGE)`), so that
/// neither is ever missing. Fails where the system or the file system cannot.
#[cfg(target_os = "linux")]
fn exchange(a: &Path, b: &Path) -> std::io::Result<()> {
    use std::ffi::CString;
    use std::os::unix::ffi::OsStrExt;
    let ca = CString::new(a.as_os_str().as_bytes())?;
    let cb = CString::new(b.as_os_str().as_bytes())?;
    // SAFETY: both pointers are valid NUL-terminated strings that outlive the call; the
    // system call only reads them.
    let r = unsafe {
        libc::syscall(
            libc::SYS_renameat2,
            libc::AT_FDCWD,
            ca.as_ptr(),
            libc::AT_FDCWD,
            cb.as_ptr(),
            libc::RENAME_EXCHANGE,
        )
    };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(not(target_os = "linux"))]
fn exchange(_: &Path, _: &Path) -> std::io::Result<()> {
    Err(std::io::ErrorKind::Unsupported.into())
}

/// What a run may do with the folder it is asked to write; see [`OutDir::create`].
#[derive(Debug, Clone, Copy)]
pub struct OutPolicy<'a> {
    /// The option that named the folder, for messages: `--out`, or `OUT` for `merge`.
    pub option: &'a str,
    /// The command writing the folder, recorded in its marker.
    pub command: &'a str,
    /// Replace a non-empty folder that has no marker (its files are deleted).
    pub force: bool,
    /// What the run reads (a problem file, a scenario file, shard folders): the folder
    /// must not contain any of it, since replacing the folder would delete it.
    pub inputs: &'a [&'a Path],
}

/// Why a folder may not be replaced whatever `--force` says: it is (or contains) the
/// root, the home folder or the current folder.
fn protected(real: &Path) -> Option<&'static str> {
    if real.parent().is_none() {
        return Some("the root folder");
    }
    let canon = |p: Option<PathBuf>| p.and_then(|p| std::fs::canonicalize(p).ok());
    let home = canon(std::env::var_os("HOME").map(PathBuf::from));
    let cwd = canon(std::env::current_dir().ok());
    for (p, same, inside) in [
        (
            home,
            "your home folder",
            "a folder that contains your home folder",
        ),
        (
            cwd,
            "the current folder",
            "a folder that contains the current folder",
        ),
    ] {
        match p {
            Some(p) if p == real => return Some(same),
            Some(p) if p.starts_with(real) => return Some(inside),
            _ => {}
        }
    }
    None
}

/// Whether replacing the folder `real` (resolved) would delete `input`: the file or
/// folder its path leads to lies inside, or the path itself does (a symbolic link in the
/// folder is deleted with it wherever it points).
fn lies_in(input: &Path, real: &Path) -> bool {
    let parent = match input.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    let place = input
        .file_name()
        .and_then(|n| Some(std::fs::canonicalize(parent).ok()?.join(n)));
    [std::fs::canonicalize(input).ok(), place]
        .into_iter()
        .flatten()
        .any(|p| p.starts_with(real))
}

/// A folder of results, replaced whole by a successful run. Files are written into a
/// hidden sibling staging folder (`<parent>/.<name>.staging-<pid>`, with the
/// [`MARKER`]), which [`OutDir::commit`] swaps in for the old folder; the old one is then
/// removed. A run that fails or is killed before the swap leaves the previous folder
/// exactly as it was, and a successful one leaves only its own files. Dropping an
/// uncommitted `OutDir` removes the staging folder, and so does [`discard_staged`] for a
/// process ended by a signal; the next run on the same folder removes those of killed
/// runs.
#[derive(Debug)]
pub struct OutDir {
    /// The folder as the user named it.
    pub path: PathBuf,
    /// The same folder, absolute with symbolic links resolved: where the swap happens.
    real: PathBuf,
    staging: PathBuf,
    /// The parent folders this run created, deepest first: removed again (if still
    /// empty) when the run fails, so that a failed run leaves nothing behind.
    created: Vec<PathBuf>,
    committed: bool,
    /// Its entry in the process's list of staged folders.
    id: u64,
}

impl OutDir {
    /// Checks that the folder may be replaced, then creates its parents and the staging
    /// folder, before any work is done (so an unwritable folder fails early and leaves
    /// nothing). Refused, as bad input and with nothing written: a path that is not a
    /// folder, a non-empty folder without kers-opt's [`MARKER`] (unless `policy.force`), the
    /// root, home or current folder or one containing them (even with `force`), and a
    /// folder that contains one of `policy.inputs`.
    pub fn create(path: impl Into<PathBuf>, policy: &OutPolicy) -> Result<OutDir, KersError> {
        let path = path.into();
        let shown = path.display().to_string();
        // Held until the staging folder is registered: a signal's clean-up then finds
        // every folder this run makes.
        let mut registry = staged::lock();
        let (real, created) = match std::fs::metadata(&path) {
            Ok(meta) => (existing_folder(&path, &meta, policy)?, Vec::new()),
            Err(_) => new_folder(&path, policy)?,
        };
        let (Some(parent), Some(name)) = (real.parent(), real.file_name()) else {
            return Err(refusal(policy, &shown, "a folder path that ends in a name"));
        };
        recover_dead_runs(parent, name, &real);
        let staging = parent.join(sibling(name, STAGING_TAG, std::process::id()));
        if std::fs::symlink_metadata(&staging).is_ok() {
            let _ = std::fs::remove_dir_all(&staging);
        }
        if let Err(e) = std::fs::create_dir(&staging) {
            remove_empty(&created);
            return Err(KersError::io(
                format!("output folder {shown} is not writable"),
                e,
            ));
        }
        let id = registry.add(&staging, &created);
        drop(registry);
        let dir = OutDir {
            path,
            real,
            staging,
            created,
            committed: false,
            id,
        };
        let marker = format!(
            "{MARKER_START}{} {}{MARKER_END}\n",
            env!("CARGO_PKG_VERSION"),
            policy.command
        );
        write_synced(&dir.staging.join(MARKER), marker.as_bytes())?;
        Ok(dir)
    }

    /// Where `name` will be once the results are committed.
    pub fn file(&self, name: &str) -> PathBuf {
        self.path.join(name)
    }

    /// Stages `name`; returns its final path.
    pub fn write(&self, name: &str, bytes: &[u8]) -> Result<PathBuf, KersError> {
        write_synced(&self.staging.join(name), bytes)?;
        Ok(self.file(name))
    }

    /// Stages `name` holding `value` as pretty JSON ([`to_json`]); returns its final
    /// path.
    pub fn write_json<T: Serialize>(&self, name: &str, value: &T) -> Result<PathBuf, KersError> {
        self.write(name, to_json(value)?.as_bytes())
    }

    /// Stages `name` holding `rows` as CSV with a header row ([`to_csv`]); returns its
    /// final path.
    pub fn write_csv<T: Serialize>(&self, name: &str, rows: &[T]) -> Result<PathBuf, KersError> {
        self.write(name, &to_csv(rows)?)
    }

    /// Swaps the staging folder in for the old folder and removes the old one. On Linux
    /// one `renameat2(RENAME_EXCHANGE)` does the swap, so the folder is never missing;
    /// elsewhere (or where the file system cannot) the old folder is renamed aside and the
    /// new one into its place, and a run killed between the two renames has its folder
    /// put back by the next run.
    pub fn commit(&mut self) -> Result<(), KersError> {
        self.commit_by(exchange)
    }

    /// [`OutDir::commit`] with the exchange given (the tests pass one that fails, to run
    /// the two-rename fallback).
    fn commit_by(
        &mut self,
        exchange: fn(&Path, &Path) -> std::io::Result<()>,
    ) -> Result<(), KersError> {
        let mut registry = staged::lock();
        sync_dir(&self.staging);
        let fail = |e| KersError::io(format!("cannot move {} into place", self.path.display()), e);
        let parent = self.real.parent().unwrap_or(Path::new("/")).to_path_buf();
        let exists = std::fs::symlink_metadata(&self.real).is_ok();
        if !exists {
            std::fs::rename(&self.staging, &self.real).map_err(fail)?;
        } else if exchange(&self.staging, &self.real).is_ok() {
            // The staging path now holds the old folder.
            let _ = std::fs::remove_dir_all(&self.staging);
        } else {
            let name = self.real.file_name().unwrap_or_default();
            let aside = parent.join(sibling(name, ASIDE_TAG, std::process::id()));
            if std::fs::symlink_metadata(&aside).is_ok() {
                let _ = std::fs::remove_dir_all(&aside);
            }
            match std::fs::rename(&self.real, &aside) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(fail(e)),
            }
            if let Err(e) = std::fs::rename(&self.staging, &self.real) {
                let _ = std::fs::rename(&aside, &self.real);
                return Err(fail(e));
            }
            let _ = std::fs::remove_dir_all(&aside);
        }
        self.committed = true;
        registry.forget(self.id);
        sync_dir(&parent);
        Ok(())
    }
}

impl Drop for OutDir {
    fn drop(&mut self) {
        let mut registry = staged::lock();
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.staging);
            remove_empty(&self.created);
        }
        registry.forget(self.id);
    }
}

/// Writes files into an existing or new folder, each moved into place by a rename at the
/// end (each file is always whole), without touching the folder's other files: for
/// `init`, whose folder is the user's (often `.`), not a results folder.
pub fn write_files_into(dir: &Path, files: &[(String, &[u8])]) -> Result<Vec<PathBuf>, KersError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| KersError::io(format!("cannot create output folder {}", dir.display()), e))?;
    let tmp = |n: &str| dir.join(format!(".{n}.tmp-{}", std::process::id()));
    let staged: Result<(), KersError> =
        files.iter().try_for_each(|(n, b)| write_synced(&tmp(n), b));
    if let Err(e) = staged {
        for (n, _) in files {
            let _ = std::fs::remove_file(tmp(n));
        }
        return Err(e);
    }
    let mut done = Vec::new();
    for (n, _) in files {
        let to = dir.join(n);
        std::fs::rename(tmp(n), &to)
            .map_err(|e| KersError::io(format!("cannot move {} into place", to.display()), e))?;
        done.push(to);
    }
    sync_dir(dir);
    Ok(done)
}

/// Pretty JSON with a final newline. Deterministic: struct fields in declaration order.
pub fn to_json<T: Serialize>(value: &T) -> Result<String, KersError> {
    let mut s = serde_json::to_string_pretty(value).map_err(|e| KersError::output("JSON", e))?;
    s.push('\n');
    Ok(s)
}

/// CSV with a header row from the field names.
pub fn to_csv<T: Serialize>(rows: &[T]) -> Result<Vec<u8>, KersError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for r in rows {
        w.serialize(r).map_err(|e| KersError::output("CSV", e))?;
    }
    w.into_inner().map_err(|e| KersError::output("CSV", e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_percentage_never_shows_a_sign_without_a_digit() {
        for (share, decimals, want) in [
            (0.0125, 2, "+1.25 %"),
            (-0.0125, 2, "-1.25 %"),
            (0.0, 2, "0.00 %"),
            (-0.0, 2, "0.00 %"),
            (-5.7e-12, 2, "0.00 %"),
            (-1.4e-5, 2, "-0.0014 %"),
            (3.0e-9, 1, "+0.00000030 %"),
            (-4.0e-5, 1, "-0.0040 %"),
            (0.5, 1, "+50.0 %"),
        ] {
            assert_eq!(signed_percent(share, decimals), want, "{share}");
        }
    }

    fn temp(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("kers-opt-unit-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    /// A run killed between the two renames of the fallback swap left the old folder
    /// aside and none in place: the next run puts it back. (Our own pid stands for a dead
    /// run's: a folder named after it cannot belong to a live one.)
    #[test]
    fn a_folder_set_aside_by_a_killed_swap_is_put_back() {
        let base = temp("aside");
        let pid = std::process::id();
        let dir = base.join("out");
        let aside = base.join(sibling(dir.file_name().unwrap(), ASIDE_TAG, pid));
        std::fs::create_dir(&aside).unwrap();
        std::fs::write(aside.join("old.csv"), "old").unwrap();
        let staging = base.join(sibling(dir.file_name().unwrap(), STAGING_TAG, pid));
        std::fs::create_dir(&staging).unwrap();
        recover_dead_runs(&base, dir.file_name().unwrap(), &dir);
        assert_eq!(std::fs::read_to_string(dir.join("old.csv")).unwrap(), "old");
        assert!(!aside.exists() && !staging.exists());
        // Once the new folder is in place, a leftover aside folder is only removed.
        std::fs::create_dir(&aside).unwrap();
        recover_dead_runs(&base, dir.file_name().unwrap(), &dir);
        assert!(!aside.exists() && dir.join("old.csv").exists());
        // Another folder's siblings are not touched.
        let other = base.join(sibling("out.b".as_ref(), STAGING_TAG, pid));
        std::fs::create_dir(&other).unwrap();
        recover_dead_runs(&base, dir.file_name().unwrap(), &dir);
        assert!(other.exists());
        let _ = std::fs::remove_dir_all(base);
    }

    #[test]
    fn commit_replaces_the_folder_whole() {
        commit_replaces_whole(false);
    }

    /// The same by rename aside + rename into place, where the exchange is not available.
    #[test]
    fn the_fallback_commit_replaces_the_folder_whole() {
        commit_replaces_whole(true);
    }

    fn commit_replaces_whole(fallback: bool) {
        let base = temp(if fallback { "fallback" } else { "commit" });
        let dir = base.join("out");
        let policy = OutPolicy {
            option: "--out",
            command: "test",
            force: false,
            inputs: &[],
        };
        let mut a = OutDir::create(&dir, &policy).unwrap();
        a.write("a.txt", b"1").unwrap();
        a.write("b.txt", b"1").unwrap();
        assert!(!dir.exists(), "nothing in place before the commit");
        a.commit().unwrap();
        let b = OutDir::create(&dir, &policy).unwrap();
        b.write("b.txt", b"2").unwrap();
        drop(b);
        assert_eq!(
            std::fs::read(dir.join("b.txt")).unwrap(),
            b"1",
            "an uncommitted run changes nothing"
        );
        let mut c = OutDir::create(&dir, &policy).unwrap();
        c.write("b.txt", b"3").unwrap();
        if fallback {
            c.commit_by(|_, _| Err(std::io::ErrorKind::Unsupported.into()))
                .unwrap();
        } else {
            c.commit().unwrap();
        }
        let mut names: Vec<String> = std::fs::read_dir(&base)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().to_string())
            .collect();
        names.sort();
        assert_eq!(names, ["out"]);
        let mut names: Vec<String> = std::fs::read_dir(&dir)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().to_string())
            .collect();
        names.sort();
        assert_eq!(names, [MARKER, "b.txt"]);
        assert_eq!(std::fs::read(dir.join("b.txt")).unwrap(), b"3");
        let _ = std::fs::remove_dir_all(base);
    }
}
