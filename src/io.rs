//! Atomic output files: every file mapmerge writes goes through here, so an error never
//! leaves a half-written output and an input is never overwritten. Outputs get the mode any
//! tool's new file gets (0666 less the umask, usually 0644), not a temporary file's 0600.

use std::io::Write;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Errors writing an output file.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum OutputError {
    /// The output would replace one of the inputs.
    #[error("refusing to write {path}: it is one of the inputs")]
    WouldOverwriteInput {
        /// The output path.
        path: PathBuf,
    },
    /// The output's place cannot take a new file (checked before long work starts).
    #[error("cannot write {path}: {reason}")]
    Unwritable {
        /// The output path.
        path: PathBuf,
        /// Why.
        reason: String,
    },
    /// Another mapmerge process is writing the output folder.
    #[error(
        "{} is being written by another mapmerge process (it holds {}): wait for it or choose \
         another output",
        .dir.display(),
        .lock.display()
    )]
    Busy {
        /// The output folder or file.
        dir: PathBuf,
        /// The lock file the other process holds.
        lock: PathBuf,
    },
    /// Creating, writing or renaming failed.
    #[error("cannot write {path}: {source}")]
    Io {
        /// The output path.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
}

/// Writes `path` atomically: `fill` writes into a temporary file in the same directory,
/// which is renamed over `path` only when `fill` succeeded. On error nothing is left behind.
/// The file is created with mode 0666 less the process's umask, like `File::create`.
pub fn write_atomically<E>(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> Result<(), E>,
) -> Result<(), E>
where
    E: From<OutputError>,
{
    stage(path, fill)?.commit().map_err(E::from)
}

/// A complete output written to a temporary file beside `path`, not yet in place: files that
/// belong together (a map's image and its YAML) are all staged, then committed one right after
/// the other, so that a process killed while they are written leaves the old set. Dropped
/// without [`Staged::commit`], the temporary file is removed.
pub struct Staged {
    tmp: tempfile::NamedTempFile,
    path: PathBuf,
}

impl Staged {
    /// Renames the temporary file over the output.
    pub fn commit(self) -> Result<(), OutputError> {
        let path = self.path;
        self.tmp.persist(&path).map_err(|e| OutputError::Io {
            path: path.clone(),
            source: e.error,
        })?;
        Ok(())
    }
}

/// [`write_atomically`]'s first half: `fill` writes the output into a temporary file in
/// `path`'s directory, returned to be committed (on error nothing is left behind).
pub fn stage<E>(
    path: &Path,
    fill: impl FnOnce(&mut dyn Write) -> Result<(), E>,
) -> Result<Staged, E>
where
    E: From<OutputError>,
{
    let io_err = |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = folder_of(path);
    let mut builder = tempfile::Builder::new();
    builder.prefix(".mapmerge-").suffix(".tmp");
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // The kernel applies the umask to a new file's mode, as for any `File::create`.
        builder.permissions(std::fs::Permissions::from_mode(0o666));
    }
    let mut tmp = builder.tempfile_in(dir).map_err(io_err)?;
    {
        let mut buf = std::io::BufWriter::new(tmp.as_file_mut());
        fill(&mut buf)?;
        buf.flush().map_err(io_err)?;
    }
    Ok(Staged {
        tmp,
        path: path.to_path_buf(),
    })
}

/// The folder a file `path` goes into: its parent, `.` for a bare name.
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// The lock file of an output folder ([`lock_folder`]).
pub const LOCK_FILE: &str = ".mapmerge.lock";

/// An output folder locked for one process ([`lock_folder`]); unlocked when dropped, or by the
/// operating system when the process ends however it ends.
#[derive(Debug)]
pub struct FolderLock {
    _file: std::fs::File,
}

/// Locks the existing folder `dir` for this process's outputs: an exclusive advisory lock on
/// `dir/`[`LOCK_FILE`] (created empty if missing, and left in place), so that two runs
/// writing one folder at once do not mix their files; the second is refused with
/// [`OutputError::Busy`]. The lock dies with the process, so a killed run leaves no stale
/// lock.
pub fn lock_folder(dir: &Path) -> Result<FolderLock, OutputError> {
    lock_named(dir, LOCK_FILE, dir)
}

/// The lock on `dir/name`; `busy` is what [`OutputError::Busy`] names when it is held.
fn lock_named(dir: &Path, name: &str, busy: &Path) -> Result<FolderLock, OutputError> {
    let path = dir.join(name);
    let io_err = |source| OutputError::Io {
        path: path.clone(),
        source,
    };
    let file = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&path)
        .map_err(io_err)?;
    match file.try_lock() {
        Ok(()) => Ok(FolderLock { _file: file }),
        Err(std::fs::TryLockError::WouldBlock) => Err(OutputError::Busy {
            dir: busy.to_path_buf(),
            lock: path.clone(),
        }),
        Err(std::fs::TryLockError::Error(e)) => Err(io_err(e)),
    }
}

/// Locks the output file `path` (and the files written beside it, as a map's image) for this
/// process: [`lock_folder`]'s lock on `.<name>.mapmerge.lock` in its folder, so that two
/// processes writing one output at once do not mix their files (the second is refused with
/// [`OutputError::Busy`]) while outputs of other names in the folder stay free.
pub fn lock_output(path: &Path) -> Result<FolderLock, OutputError> {
    let dir = folder_of(path);
    let name = path
        .file_name()
        .map_or_else(String::new, |n| n.to_string_lossy().into_owned());
    lock_named(dir, &format!(".{name}.mapmerge.lock"), path)
}

/// Creates `dir` (and its parents) if missing; an error names the folder.
pub fn create_dir(dir: &Path) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(|source| OutputError::Io {
        path: dir.to_path_buf(),
        source,
    })
}

/// Writes `bytes` to `path` atomically ([`write_atomically`]); an error names the path.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    write_atomically(path, |w| {
        w.write_all(bytes).map_err(|source| OutputError::Io {
            path: path.to_path_buf(),
            source,
        })
    })
}

/// The file `path` names, as far as can be told before it exists: the canonical path if it
/// exists, else its canonical directory joined with its name, else `path` itself.
pub fn resolve(path: &Path) -> PathBuf {
    if let Ok(c) = std::fs::canonicalize(path) {
        return c;
    }
    match (path.parent(), path.file_name()) {
        (Some(d), Some(n)) => {
            let d = if d.as_os_str().is_empty() {
                Path::new(".")
            } else {
                d
            };
            std::fs::canonicalize(d).map_or_else(|_| path.to_path_buf(), |d| d.join(n))
        }
        _ => path.to_path_buf(),
    }
}

/// Whether `a` and `b` name the same file (by [`resolve`]).
pub fn same_file(a: &Path, b: &Path) -> bool {
    resolve(a) == resolve(b)
}

/// Fails with [`OutputError::WouldOverwriteInput`] if `output` names the same file as any of
/// `inputs` (by [`resolve`]).
pub fn ensure_not_input(output: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    if inputs.iter().any(|i| same_file(i, output)) {
        return Err(OutputError::WouldOverwriteInput {
            path: output.to_path_buf(),
        });
    }
    Ok(())
}

/// Fails with [`OutputError::Unwritable`] unless `path` can be created: it is no directory,
/// its directory exists and takes a new file (checked by creating and removing a temporary
/// file there), so that long work does not end in an unwritable output.
pub fn check_writable(path: &Path) -> Result<(), OutputError> {
    let unwritable = |reason: String| OutputError::Unwritable {
        path: path.to_path_buf(),
        reason,
    };
    let dir = folder_of(path);
    if path.is_dir() {
        return Err(unwritable("it is a directory".into()));
    }
    if path.file_name().is_none() {
        return Err(unwritable("it is not a file name".into()));
    }
    if !dir.is_dir() {
        return Err(unwritable(format!(
            "directory {} does not exist",
            dir.display()
        )));
    }
    tempfile::Builder::new()
        .prefix(".mapmerge-")
        .suffix(".tmp")
        .tempfile_in(dir)
        .map(drop)
        .map_err(|e| unwritable(format!("directory {} is not writable ({e})", dir.display())))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_fill_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        std::fs::write(&p, "old").unwrap();
        let r: Result<(), OutputError> = write_atomically(&p, |w| {
            w.write_all(b"partial").unwrap();
            Err(OutputError::WouldOverwriteInput { path: p.clone() })
        });
        assert!(r.is_err());
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        write_atomically::<OutputError>(&p, |w| {
            w.write_all(b"new").map_err(|source| OutputError::Io {
                path: p.clone(),
                source,
            })
        })
        .unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "new");
    }

    #[cfg(unix)]
    #[test]
    fn outputs_get_the_usual_mode() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("map.pgm");
        write_atomically::<OutputError>(&p, |w| {
            w.write_all(b"P5").map_err(|source| OutputError::Io {
                path: p.clone(),
                source,
            })
        })
        .unwrap();
        let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
        // The umask of this process, read without changing it for long.
        let umask = current_umask();
        assert_eq!(mode, 0o666 & !umask, "mode {mode:o} with umask {umask:o}");
        assert_ne!(mode & 0o044, 0, "others cannot read a {mode:o} output");
    }

    /// The process's umask (set to 022 for the tests that need a known value).
    #[cfg(unix)]
    fn current_umask() -> u32 {
        let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        status
            .lines()
            .find_map(|l| l.strip_prefix("Umask:"))
            .and_then(|v| u32::from_str_radix(v.trim(), 8).ok())
            .unwrap_or(0o022)
    }

    #[test]
    fn refuses_to_overwrite_input() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.yaml");
        std::fs::write(&a, "x").unwrap();
        let alias = dir.path().join(".").join("a.yaml");
        assert!(ensure_not_input(&alias, &[&a]).is_err());
        assert!(ensure_not_input(&dir.path().join("b.yaml"), &[&a]).is_ok());
        // A file that does not exist yet, named two ways.
        let c = dir.path().join("c.png");
        assert!(same_file(&c, &dir.path().join(".").join("c.png")));
    }

    #[test]
    fn unwritable_outputs_are_named() {
        let dir = tempfile::tempdir().unwrap();
        let e = check_writable(&dir.path().join("no/such/x.png")).unwrap_err();
        assert!(e.to_string().contains("does not exist"), "{e}");
        let e = check_writable(dir.path()).unwrap_err();
        assert!(e.to_string().contains("is a directory"), "{e}");
        check_writable(&dir.path().join("x.png")).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
