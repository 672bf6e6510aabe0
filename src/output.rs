//! Outputs written atomically: every file or folder the commands, the console and the library
//! produce is written under a temporary name in the folder it goes to and renamed into place
//! only once it is complete and synced, so a failure half-way (a full disk, an error, a kill)
//! leaves the previous output as it was and no partial one (docs/cli.md, "Conventions").
//!
//! - [`NewFile`]: a file written as `.NAME.partial-PID-N.EXT` beside its target, flushed,
//!   synced and renamed over it ([`write_file`], [`write_file_with`] for one call).
//! - [`NewFolder`]: a folder built as `.NAME.partial-PID-N` beside its target, every file in it
//!   synced, then renamed into place. An existing folder is swapped out in one step (Linux
//!   `renameat2(RENAME_EXCHANGE)`; elsewhere two renames, undone on failure) and deleted only
//!   after the new one is in place; [`NewFolder::swap`] keeps it aside until the caller's
//!   other outputs are in place too ([`Swapped`]).
//! - [`check`]: the refusals up front (the target exists and may not be replaced, it is of the
//!   other kind, its folder is missing), before minutes of work.
//!
//! Without `replace` an existing target is never overwritten, even one that appears while the
//! output is written (`renameat2(RENAME_NOREPLACE)`, or a hard link, which fails on an existing
//! name). A replaced file keeps the permissions of the one it replaces. A temporary a killed
//! process left never blocks a retry (the names are unique per process and write) and is
//! removed by the next write of the same target once no process of its id runs. A symbolic
//! link at the target is replaced itself, not written through.
//!
//! The recordings of `record` and `sweep` are the exception by design: a session is appended
//! to as it is recorded, crash-safe ([`crate::session::writer`]); its manifest is rewritten
//! through here.

use std::ffi::OsString;
use std::fmt;
use std::fs::{self, File, OpenOptions};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// What an output is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    File,
    Folder,
}

impl Kind {
    fn word(self) -> &'static str {
        match self {
            Kind::File => "file",
            Kind::Folder => "folder",
        }
    }

    fn other(self) -> Kind {
        match self {
            Kind::File => Kind::Folder,
            Kind::Folder => Kind::File,
        }
    }
}

/// Why an output was not written. In every case the target is as it was: the previous output
/// (if any) unchanged, no partial one.
#[derive(Debug)]
pub enum OutputError {
    /// The target exists and replacing it was not asked for.
    Exists { path: PathBuf, kind: Kind },
    /// The target is of the other kind (a folder where a file is to go, or the reverse).
    WrongKind { path: PathBuf, kind: Kind },
    /// The output could not be started: its folder is missing or not writable.
    Create {
        path: PathBuf,
        kind: Kind,
        reason: String,
    },
    /// Writing, syncing or renaming into place failed (a full disk, an I/O error).
    Write {
        path: PathBuf,
        kind: Kind,
        reason: String,
        /// Whether a previous output was there (and still is, unchanged).
        existed: bool,
    },
}

impl OutputError {
    /// The target the error is about.
    pub fn path(&self) -> &Path {
        match self {
            OutputError::Exists { path, .. }
            | OutputError::WrongKind { path, .. }
            | OutputError::Create { path, .. }
            | OutputError::Write { path, .. } => path,
        }
    }

    /// The error in the command line's words, naming the option that gave the target
    /// (`option` without its dashes) and, for one that exists, what is allowed: a new one, or
    /// `--force` where the command offers it.
    pub fn for_option(self, option: &str, offers_force: bool) -> anyhow::Error {
        match &self {
            OutputError::Exists { path, kind } => anyhow::anyhow!(
                "invalid --{option} = {}: the {} exists (nothing was overwritten); allowed a new {}{}",
                path.display(),
                kind.word(),
                kind.word(),
                if offers_force { ", or add --force" } else { "" }
            ),
            OutputError::WrongKind { path, kind } => anyhow::anyhow!(
                "invalid --{option} = {}: it is a {}, not a {} (nothing was overwritten)",
                path.display(),
                kind.other().word(),
                kind.word()
            ),
            OutputError::Create { path, kind, reason } => anyhow::anyhow!(
                "invalid --{option} = {}: cannot create the {}: {reason}",
                path.display(),
                kind.word()
            ),
            OutputError::Write { .. } => anyhow::Error::new(self),
        }
    }
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            OutputError::Exists { path, .. } => {
                write!(f, "{} exists (nothing was overwritten)", path.display())
            }
            OutputError::WrongKind { path, kind } => write!(
                f,
                "{} is a {}, not a {} (nothing was overwritten)",
                path.display(),
                kind.other().word(),
                kind.word()
            ),
            OutputError::Create { path, kind, reason } => {
                write!(
                    f,
                    "cannot create the {} {}: {reason}",
                    kind.word(),
                    path.display()
                )
            }
            OutputError::Write {
                path,
                kind,
                reason,
                existed,
            } => write!(
                f,
                "cannot write {}: {reason}; {}",
                path.display(),
                if *existed {
                    format!("the previous {} is unchanged", kind.word())
                } else {
                    format!("no partial {} was left", kind.word())
                }
            ),
        }
    }
}

impl std::error::Error for OutputError {}

/// Checks that `target` may be written as a `kind` output: refused if it exists and `replace`
/// is false, if it is of the other kind, or (for a file) if its folder does not exist.
/// Commands call it before their work; [`NewFile::create`] and [`NewFolder::create`] check
/// again.
pub fn check(target: &Path, kind: Kind, replace: bool) -> Result<(), OutputError> {
    match fs::symlink_metadata(target) {
        Ok(_) if !replace => {
            return Err(OutputError::Exists {
                path: target.to_path_buf(),
                kind,
            });
        }
        Ok(_) => {
            // A link counts as what it points to; a dangling one as a file.
            let is_dir = fs::metadata(target).map(|m| m.is_dir()).unwrap_or(false);
            if is_dir != (kind == Kind::Folder) {
                return Err(OutputError::WrongKind {
                    path: target.to_path_buf(),
                    kind,
                });
            }
        }
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => {
            return Err(OutputError::Create {
                path: target.to_path_buf(),
                kind,
                reason: e.to_string(),
            });
        }
    }
    if kind == Kind::File {
        let parent = parent_of(target);
        if !parent.is_dir() {
            return Err(OutputError::Create {
                path: target.to_path_buf(),
                kind,
                reason: if parent.exists() {
                    format!("{} is not a folder", parent.display())
                } else {
                    format!("its folder {} does not exist", parent.display())
                },
            });
        }
    }
    Ok(())
}

/// A new file being written beside its target; [`commit`](Self::commit) puts it in place.
/// Dropped without a commit (an error on the way), it is removed and the target is untouched.
pub struct NewFile {
    target: PathBuf,
    tmp: PathBuf,
    file: BufWriter<File>,
    replace: bool,
    existed: bool,
    done: bool,
}

impl NewFile {
    /// Starts the file that will become `target` (see [`check`] for what is refused).
    pub fn create(target: &Path, replace: bool) -> Result<NewFile, OutputError> {
        check(target, Kind::File, replace)?;
        let existed = fs::symlink_metadata(target).is_ok();
        remove_stale(target);
        let tmp = temp_path(target, "partial").map_err(|e| create_error(target, Kind::File, e))?;
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| create_error(target, Kind::File, e))?;
        if existed && let Ok(m) = fs::metadata(target) {
            let _ = fs::set_permissions(&tmp, m.permissions());
        }
        Ok(NewFile {
            target: target.to_path_buf(),
            tmp,
            file: BufWriter::new(file),
            replace,
            existed,
            done: false,
        })
    }

    /// The file it becomes.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary file, for a writer that opens its output by name (the PNG encoder): what
    /// it writes there is what [`commit`](Self::commit) syncs and puts in place.
    pub fn temp_path(&self) -> &Path {
        &self.tmp
    }

    /// The error for a write that failed on the way (`reason`, with its causes); the temporary
    /// is removed, the target untouched.
    pub fn fail(self, reason: impl fmt::Display) -> OutputError {
        write_error(&self.target, Kind::File, self.existed, reason)
    }

    /// Flushes and syncs the file, then renames it over the target (onto a free name only,
    /// without `replace`) and syncs the folder's entry.
    pub fn commit(mut self) -> Result<(), OutputError> {
        if let Err(e) = self
            .file
            .flush()
            .and_then(|_| self.file.get_ref().sync_all())
        {
            return Err(self.fail(e));
        }
        let renamed = if self.replace {
            fs::rename(&self.tmp, &self.target)
        } else {
            rename_noreplace(&self.tmp, &self.target)
        };
        match renamed {
            Ok(()) => {
                self.done = true;
                sync_dir(&parent_of(&self.target));
                Ok(())
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists && !self.replace => {
                Err(OutputError::Exists {
                    path: self.target.clone(),
                    kind: Kind::File,
                })
            }
            Err(e) => Err(self.fail(e)),
        }
    }
}

impl Write for NewFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.file.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.file.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

impl Drop for NewFile {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Writes `bytes` as the file `target` (see [`NewFile`]).
pub fn write_file(target: &Path, replace: bool, bytes: &[u8]) -> Result<(), OutputError> {
    write_file_with(target, replace, |f| Ok(f.write_all(bytes)?))
}

/// Writes the file `target` with `fill` (see [`NewFile`]); an error of `fill` leaves no file.
pub fn write_file_with<T>(
    target: &Path,
    replace: bool,
    fill: impl FnOnce(&mut NewFile) -> anyhow::Result<T>,
) -> Result<T, OutputError> {
    let mut f = NewFile::create(target, replace)?;
    match fill(&mut f) {
        Ok(v) => f.commit().map(|()| v),
        Err(e) => Err(f.fail(format!("{e:#}"))),
    }
}

/// A new folder being built beside its target; [`commit`](Self::commit) puts it in place.
/// Dropped without a commit, it is removed with everything in it and the target is untouched.
pub struct NewFolder {
    target: PathBuf,
    tmp: PathBuf,
    replace: bool,
    existed: bool,
    done: bool,
}

impl NewFolder {
    /// Starts the folder that will become `target`, creating its missing parents (see
    /// [`check`] for what is refused).
    pub fn create(target: &Path, replace: bool) -> Result<NewFolder, OutputError> {
        check(target, Kind::Folder, replace)?;
        let parent = parent_of(target);
        fs::create_dir_all(&parent).map_err(|e| create_error(target, Kind::Folder, e))?;
        let existed = fs::symlink_metadata(target).is_ok();
        remove_stale(target);
        let tmp =
            temp_path(target, "partial").map_err(|e| create_error(target, Kind::Folder, e))?;
        fs::create_dir(&tmp).map_err(|e| create_error(target, Kind::Folder, e))?;
        Ok(NewFolder {
            target: target.to_path_buf(),
            tmp,
            replace,
            existed,
            done: false,
        })
    }

    /// The folder it becomes.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary folder: write the output's files in here.
    pub fn path(&self) -> &Path {
        &self.tmp
    }

    /// The error for a write that failed on the way (`reason`, with its causes); the temporary
    /// folder is removed, the target untouched.
    pub fn fail(self, reason: impl fmt::Display) -> OutputError {
        write_error(&self.target, Kind::Folder, self.existed, reason)
    }

    /// Syncs every file in the folder and puts it in place; a folder it replaces is deleted.
    pub fn commit(self) -> Result<(), OutputError> {
        self.swap().map(Swapped::finish)
    }

    /// Syncs every file in the folder and puts it in place, keeping a folder it replaces aside
    /// until [`Swapped::finish`]; a [`Swapped`] dropped unfinished puts the old one back.
    pub fn swap(mut self) -> Result<Swapped, OutputError> {
        if let Err(e) = sync_tree(&self.tmp) {
            return Err(self.fail(e));
        }
        let placed = if self.replace && fs::symlink_metadata(&self.target).is_ok() {
            exchange(&self.tmp, &self.target).map(Some)
        } else {
            match rename_noreplace(&self.tmp, &self.target) {
                Err(e) if e.kind() == io::ErrorKind::AlreadyExists && self.replace => {
                    exchange(&self.tmp, &self.target).map(Some)
                }
                other => other.map(|()| None),
            }
        };
        match placed {
            Ok(old) => {
                self.done = true;
                sync_dir(&parent_of(&self.target));
                Ok(Swapped {
                    target: self.target.clone(),
                    old,
                    finished: false,
                })
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists && !self.replace => {
                Err(OutputError::Exists {
                    path: self.target.clone(),
                    kind: Kind::Folder,
                })
            }
            Err(e) => Err(self.fail(e)),
        }
    }
}

impl Drop for NewFolder {
    fn drop(&mut self) {
        if !self.done {
            let _ = fs::remove_dir_all(&self.tmp);
        }
    }
}

/// A new folder in place, the one it replaced kept aside: [`finish`](Self::finish) deletes the
/// old one; dropped unfinished (another output of the same command failed), it puts the old
/// one back and removes the new.
pub struct Swapped {
    target: PathBuf,
    old: Option<PathBuf>,
    finished: bool,
}

impl Swapped {
    /// Keeps the new folder and deletes the old one.
    pub fn finish(mut self) {
        self.finished = true;
        if let Some(old) = &self.old {
            let _ = fs::remove_dir_all(old);
        }
    }
}

impl Drop for Swapped {
    fn drop(&mut self) {
        if self.finished {
            return;
        }
        match &self.old {
            Some(old) => {
                if exchange(old, &self.target).is_ok() {
                    let _ = fs::remove_dir_all(old);
                }
            }
            None => {
                if let Ok(aside) = temp_path(&self.target, "partial")
                    && fs::rename(&self.target, &aside).is_ok()
                {
                    let _ = fs::remove_dir_all(aside);
                }
            }
        }
        sync_dir(&parent_of(&self.target));
    }
}

/// The folder `target` goes in (`.` for a bare name).
fn parent_of(target: &Path) -> PathBuf {
    match target.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn create_error(target: &Path, kind: Kind, e: io::Error) -> OutputError {
    OutputError::Create {
        path: target.to_path_buf(),
        kind,
        reason: e.to_string(),
    }
}

fn write_error(target: &Path, kind: Kind, existed: bool, reason: impl fmt::Display) -> OutputError {
    OutputError::Write {
        path: target.to_path_buf(),
        kind,
        reason: format!("{reason:#}"),
        existed,
    }
}

/// The stem and the extension (with its dot, or empty) of `target`'s name.
fn name_parts(target: &Path) -> io::Result<(OsString, OsString)> {
    let stem = target.file_stem().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            "the path names no file or folder",
        )
    })?;
    let mut ext = OsString::new();
    if let Some(e) = target.extension() {
        ext.push(".");
        ext.push(e);
    }
    Ok((stem.to_os_string(), ext))
}

/// `.STEM.TAG-PID-N.EXT` beside `target`: hidden, unique per process and call, and with the
/// target's extension (an encoder that picks its format by the name still sees it).
fn temp_path(target: &Path, tag: &str) -> io::Result<PathBuf> {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let (stem, ext) = name_parts(target)?;
    let mut name = OsString::from(".");
    name.push(&stem);
    name.push(format!(
        ".{tag}-{}-{}",
        std::process::id(),
        NEXT.fetch_add(1, Ordering::Relaxed)
    ));
    name.push(&ext);
    Ok(parent_of(target).join(name))
}

/// Removes the temporaries of `target` that processes no longer running left behind (a kill
/// during a write). Another process's temporary, or this one's, is left alone.
fn remove_stale(target: &Path) {
    let Ok((stem, ext)) = name_parts(target) else {
        return;
    };
    let (Some(stem), Some(ext)) = (stem.to_str(), ext.to_str()) else {
        return;
    };
    let prefix = format!(".{stem}.partial-");
    let Ok(entries) = fs::read_dir(parent_of(target)) else {
        return;
    };
    for entry in entries.flatten() {
        let name = entry.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(&prefix)) else {
            continue;
        };
        let Some(rest) = rest.strip_suffix(ext) else {
            continue;
        };
        // PID-N, both numbers: anything else is not ours.
        let Some((pid, n)) = rest.split_once('-') else {
            continue;
        };
        let Ok(pid) = pid.parse::<i32>() else {
            continue;
        };
        if n.parse::<u64>().is_err()
            || pid <= 0
            || pid as u32 == std::process::id()
            || process_runs(pid)
        {
            continue;
        }
        let path = entry.path();
        let _ = match entry.file_type() {
            Ok(t) if t.is_dir() => fs::remove_dir_all(&path),
            _ => fs::remove_file(&path),
        };
    }
}

/// Whether a process of id `pid` runs (or may: one that exists but is not ours counts).
fn process_runs(pid: i32) -> bool {
    use nix::errno::Errno;
    use nix::sys::signal::kill;
    use nix::unistd::Pid;
    !matches!(kill(Pid::from_raw(pid), None), Err(Errno::ESRCH))
}

/// Renames `from` to `to` unless `to` exists (then `AlreadyExists`), atomically where the
/// system can.
fn rename_noreplace(from: &Path, to: &Path) -> io::Result<()> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use nix::errno::Errno;
        use nix::fcntl::{AT_FDCWD, RenameFlags, renameat2};
        match renameat2(AT_FDCWD, from, AT_FDCWD, to, RenameFlags::RENAME_NOREPLACE) {
            Ok(()) => return Ok(()),
            // A file system without the flag: below.
            Err(Errno::EINVAL | Errno::ENOSYS | Errno::EOPNOTSUPP) => {}
            Err(e) => return Err(e.into()),
        }
    }
    rename_noreplace_portable(from, to)
}

/// [`rename_noreplace`] without `renameat2`: a hard link for a file (it fails on an existing
/// name, atomically), else a look before the rename.
fn rename_noreplace_portable(from: &Path, to: &Path) -> io::Result<()> {
    if from.is_file() {
        // A hard link fails on an existing name, atomically.
        match fs::hard_link(from, to) {
            Ok(()) => {
                let _ = fs::remove_file(from);
                return Ok(());
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => return Err(e),
            Err(_) => {}
        }
    }
    if fs::symlink_metadata(to).is_ok() {
        return Err(io::Error::new(
            io::ErrorKind::AlreadyExists,
            "the target exists",
        ));
    }
    fs::rename(from, to)
}

/// Swaps `new` into `target`'s place; returns where the old one now is (`new`'s old name, or
/// an aside name where the system cannot exchange two names at once).
fn exchange(new: &Path, target: &Path) -> io::Result<PathBuf> {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use nix::errno::Errno;
        use nix::fcntl::{AT_FDCWD, RenameFlags, renameat2};
        match renameat2(
            AT_FDCWD,
            new,
            AT_FDCWD,
            target,
            RenameFlags::RENAME_EXCHANGE,
        ) {
            Ok(()) => return Ok(new.to_path_buf()),
            Err(Errno::EINVAL | Errno::ENOSYS | Errno::EOPNOTSUPP) => {}
            Err(e) => return Err(e.into()),
        }
    }
    exchange_by_renames(new, target)
}

/// [`exchange`] without `renameat2`: two renames, the old one aside under a name no stale
/// sweep removes (`.NAME.old-PID-N`), then the new one in; the first is undone if the second
/// fails.
fn exchange_by_renames(new: &Path, target: &Path) -> io::Result<PathBuf> {
    let aside = temp_path(target, "old")?;
    fs::rename(target, &aside)?;
    if let Err(e) = fs::rename(new, target) {
        let _ = fs::rename(&aside, target);
        return Err(e);
    }
    Ok(aside)
}

/// Syncs every file and folder under `dir`, and `dir` itself.
fn sync_tree(dir: &Path) -> io::Result<()> {
    for entry in fs::read_dir(dir)? {
        let entry = entry?;
        let t = entry.file_type()?;
        if t.is_dir() {
            sync_tree(&entry.path())?;
        } else if t.is_file() {
            File::open(entry.path())?.sync_all()?;
        }
    }
    sync_dir(dir);
    Ok(())
}

/// Syncs a folder's entries (best effort: not every file system syncs folders).
pub(crate) fn sync_dir(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn a_file_appears_only_when_committed_and_never_over_one_without_replace() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("out.csv");
        let mut f = NewFile::create(&p, false).unwrap();
        f.write_all(b"a,b\n").unwrap();
        assert!(!p.exists(), "not before the commit");
        let tmp = f.temp_path().to_path_buf();
        let tmp_name = tmp.file_name().unwrap().to_string_lossy().into_owned();
        assert!(
            tmp_name.starts_with(".out.partial-") && tmp_name.ends_with(".csv"),
            "{tmp_name}"
        );
        f.commit().unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"a,b\n");
        assert_eq!(names(d.path()), ["out.csv"]);
        // Refused up front, and at the commit when the target appeared meanwhile.
        let e = NewFile::create(&p, false).err().unwrap();
        assert!(matches!(e, OutputError::Exists { .. }), "{e}");
        let q = d.path().join("late.csv");
        let f = NewFile::create(&q, false).unwrap();
        fs::write(&q, "first").unwrap();
        assert!(matches!(f.commit(), Err(OutputError::Exists { .. })));
        assert_eq!(fs::read(&q).unwrap(), b"first");
        assert_eq!(names(d.path()), ["late.csv", "out.csv"]);
        // Replace: the old one stays until the commit, keeps its permissions.
        use std::os::unix::fs::PermissionsExt;
        fs::set_permissions(&p, fs::Permissions::from_mode(0o640)).unwrap();
        let mut f = NewFile::create(&p, true).unwrap();
        f.write_all(b"new").unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"a,b\n");
        f.commit().unwrap();
        assert_eq!(fs::read(&p).unwrap(), b"new");
        assert_eq!(
            fs::metadata(&p).unwrap().permissions().mode() & 0o777,
            0o640
        );
    }

    #[test]
    fn a_failed_or_dropped_file_leaves_the_old_one_and_no_temporary() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("m.json");
        fs::write(&p, "old").unwrap();
        let e = write_file_with(&p, true, |f| -> anyhow::Result<()> {
            f.write_all(b"half")?;
            anyhow::bail!("the encoder failed")
        })
        .unwrap_err();
        assert_eq!(
            e.to_string(),
            format!(
                "cannot write {}: the encoder failed; the previous file is unchanged",
                p.display()
            )
        );
        drop(NewFile::create(&p, true).unwrap());
        assert_eq!(fs::read(&p).unwrap(), b"old");
        assert_eq!(names(d.path()), ["m.json"]);
        let e = write_file(&d.path().join("none").join("x"), false, b"x").unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        let e = write_file(d.path(), true, b"x").unwrap_err();
        assert!(matches!(e, OutputError::WrongKind { .. }), "{e}");
        let e = e.for_option("out", true).to_string();
        assert!(e.contains("it is a folder, not a file"), "{e}");
    }

    #[test]
    fn a_killed_writers_temporary_blocks_nothing_and_is_removed() {
        let d = tempfile::tempdir().unwrap();
        // A process that ran and is gone: its id is free (until reused, when it is kept).
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = d.path().join(format!(".out.partial-{dead}-0.csv"));
        fs::write(&stale, "half").unwrap();
        let stale_dir = d.path().join(format!(".fig.partial-{dead}-3"));
        fs::create_dir(&stale_dir).unwrap();
        fs::write(stale_dir.join("a.svg"), "half").unwrap();
        // One of a running process (this one's parent) and a look-alike are kept.
        let alive = d.path().join(format!(
            ".out.partial-{}-0.csv",
            std::os::unix::process::parent_id()
        ));
        fs::write(&alive, "busy").unwrap();
        let other = d.path().join(".out.partial-x.csv");
        fs::write(&other, "mine").unwrap();
        write_file(&d.path().join("out.csv"), false, b"whole").unwrap();
        let f = NewFolder::create(&d.path().join("fig"), false).unwrap();
        f.commit().unwrap();
        assert!(!stale.exists() && !stale_dir.exists());
        assert!(alive.exists() && other.exists());
        assert_eq!(fs::read(d.path().join("out.csv")).unwrap(), b"whole");
    }

    #[test]
    fn a_folder_is_all_or_nothing_and_replaces_the_old_one_only_when_complete() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("deep").join("rep");
        let f = NewFolder::create(&p, false).unwrap();
        fs::write(f.path().join("a.txt"), "1").unwrap();
        fs::create_dir(f.path().join("fig")).unwrap();
        fs::write(f.path().join("fig").join("b.svg"), "2").unwrap();
        assert!(!p.exists());
        f.commit().unwrap();
        assert_eq!(fs::read(p.join("fig").join("b.svg")).unwrap(), b"2");
        assert!(matches!(
            NewFolder::create(&p, false),
            Err(OutputError::Exists { .. })
        ));
        // A failure half-way leaves the old folder whole and nothing else.
        let f = NewFolder::create(&p, true).unwrap();
        fs::write(f.path().join("a.txt"), "half").unwrap();
        let e = f.fail("no space");
        assert!(
            e.to_string().ends_with("the previous folder is unchanged"),
            "{e}"
        );
        assert_eq!(names(p.parent().unwrap()), ["rep"]);
        assert_eq!(names(&p), ["a.txt", "fig"]);
        // Replaced whole.
        let f = NewFolder::create(&p, true).unwrap();
        fs::write(f.path().join("c.txt"), "3").unwrap();
        f.commit().unwrap();
        assert_eq!(names(&p), ["c.txt"]);
        assert_eq!(names(p.parent().unwrap()), ["rep"]);
        // Swapped, then undone: the old one back.
        let f = NewFolder::create(&p, true).unwrap();
        fs::write(f.path().join("d.txt"), "4").unwrap();
        drop(f.swap().unwrap());
        assert_eq!(names(&p), ["c.txt"]);
        assert_eq!(names(p.parent().unwrap()), ["rep"]);
        // A file where the folder goes is refused.
        let file = d.path().join("plain");
        fs::write(&file, "x").unwrap();
        assert!(matches!(
            NewFolder::create(&file, true),
            Err(OutputError::WrongKind { .. })
        ));
    }

    #[test]
    fn the_portable_renames_do_what_renameat2_does() {
        let d = tempfile::tempdir().unwrap();
        let (a, b) = (d.path().join("a"), d.path().join("b"));
        fs::write(&a, "new").unwrap();
        fs::write(&b, "old").unwrap();
        let e = rename_noreplace_portable(&a, &b).unwrap_err();
        assert_eq!(e.kind(), io::ErrorKind::AlreadyExists);
        assert_eq!(fs::read(&b).unwrap(), b"old");
        fs::remove_file(&b).unwrap();
        rename_noreplace_portable(&a, &b).unwrap();
        assert_eq!(
            (fs::read(&b).unwrap(), a.exists()),
            (b"new".to_vec(), false)
        );
        // Folders: swapped, the old one aside until it is deleted.
        let (new, target) = (d.path().join(".t.partial-1-0"), d.path().join("t"));
        fs::create_dir(&new).unwrap();
        fs::write(new.join("n"), "").unwrap();
        fs::create_dir(&target).unwrap();
        fs::write(target.join("o"), "").unwrap();
        let old = exchange_by_renames(&new, &target).unwrap();
        assert!(target.join("n").exists() && old.join("o").exists() && !new.exists());
        assert!(
            old.file_name()
                .unwrap()
                .to_string_lossy()
                .starts_with(".t.old-"),
            "{}",
            old.display()
        );
        let back = exchange(&old, &target).unwrap();
        assert!(target.join("o").exists() && back.join("n").exists());
    }

    #[test]
    fn messages_name_the_option_and_what_is_allowed() {
        let e = OutputError::Exists {
            path: "step.csv".into(),
            kind: Kind::File,
        };
        assert_eq!(
            e.for_option("out", true).to_string(),
            "invalid --out = step.csv: the file exists (nothing was overwritten); allowed a new \
             file, or add --force"
        );
        let e = OutputError::Exists {
            path: "c1".into(),
            kind: Kind::Folder,
        };
        assert_eq!(
            e.for_option("out", false).to_string(),
            "invalid --out = c1: the folder exists (nothing was overwritten); allowed a new folder"
        );
        let e = OutputError::Write {
            path: "x.csv".into(),
            kind: Kind::File,
            reason: "No space left on device (os error 28)".into(),
            existed: false,
        };
        assert_eq!(
            e.for_option("out", true).to_string(),
            "cannot write x.csv: No space left on device (os error 28); no partial file was left"
        );
    }
}
