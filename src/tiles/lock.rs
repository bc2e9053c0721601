//! One `drape tiles` run per output folder: a lock file (`.drape-tiles.lock`, holding the
//! writer's process id) made with exclusive creation. A second run on the same folder is
//! refused naming the first; a lock whose process is gone (a run killed with SIGKILL) is
//! taken over, so a resumed run needs nothing removed by hand.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// The lock file's name in the output folder.
pub const LOCK_NAME: &str = ".drape-tiles.lock";

/// A held lock; dropping it removes the file.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
}

/// True when process `pid` is running (Linux: `/proc/PID`; elsewhere a lock is assumed
/// held, and the message says which file to remove).
fn alive(pid: u32) -> bool {
    if !Path::new("/proc/self").exists() {
        return true;
    }
    Path::new(&format!("/proc/{pid}")).exists()
}

impl FolderLock {
    /// Takes the lock on `dir` (which exists), or refuses: another live run holds it.
    pub fn take(dir: &Path) -> Result<FolderLock> {
        let path = dir.join(LOCK_NAME);
        for _ in 0..3 {
            match std::fs::OpenOptions::new().write(true).create_new(true).open(&path) {
                Ok(mut f) => {
                    write!(f, "{}", std::process::id()).map_err(|e| Error::io(&path, e))?;
                    return Ok(FolderLock { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|s| s.trim().parse::<u32>().ok());
                    match holder {
                        Some(pid) if pid != std::process::id() && alive(pid) => {
                            return Err(Error::input(
                                dir,
                                format!(
                                    "another drape tiles run (process {pid}) is writing into this folder; wait for it, or remove {} if it is gone",
                                    path.display()
                                ),
                            ))
                        }
                        // a lock left by a run that died (or unreadable, half written):
                        // take it over
                        _ => {
                            let _ = std::fs::remove_file(&path);
                        }
                    }
                }
                Err(e) => return Err(Error::io(&path, e)),
            }
        }
        Err(Error::input(
            dir,
            format!("cannot take the folder's lock {}", path.display()),
        ))
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
