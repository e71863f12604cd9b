//! One writer per run directory: an exclusive advisory lock (`flock` on `RUN_DIR/.lock`) held
//! for the rest of the process's life by whatever writes a run: `rfog test`, `--resume`, and
//! anything that writes results or the report into it.
//!
//! The kernel releases the lock when its process dies, however it dies, so a lock left by a
//! killed run is taken over by the next writer without any stale-lock guessing; the holder's pid
//! is written into the file only to name it in the refusal. Within one process the lock is
//! reentrant (the station's run and the results written after it are one writer).

use std::collections::HashMap;
use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

use crate::run_dir::RunDirError;

/// The lock file inside a run directory.
pub const LOCK_FILE: &str = ".lock";

/// Locks held by this process, by canonical run directory; never released before exit.
fn held() -> &'static Mutex<HashMap<PathBuf, File>> {
    static HELD: OnceLock<Mutex<HashMap<PathBuf, File>>> = OnceLock::new();
    HELD.get_or_init(|| Mutex::new(HashMap::new()))
}

/// Takes the run directory `dir` for this process, or refuses naming the process that has it.
pub fn lock_run_dir(dir: &Path) -> Result<(), RunDirError> {
    let io = |path: &Path| {
        let path = path.to_owned();
        move |source| RunDirError::Io { path, source }
    };
    let canonical = std::fs::canonicalize(dir).map_err(io(dir))?;
    let mut held = held()
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if held.contains_key(&canonical) {
        return Ok(());
    }
    let path = canonical.join(LOCK_FILE);
    let mut file = OpenOptions::new()
        .create(true)
        .truncate(false)
        .read(true)
        .write(true)
        .open(&path)
        .map_err(io(&path))?;
    match file.try_lock() {
        Ok(()) => {}
        Err(TryLockError::WouldBlock) => {
            let mut holder = String::new();
            // Best effort: the holder may be writing its pid right now.
            let _ = file.read_to_string(&mut holder);
            let holder = holder.trim();
            return Err(RunDirError::Locked {
                path: canonical,
                holder: if holder.is_empty() {
                    "another process".to_owned()
                } else {
                    format!("process {holder}")
                },
            });
        }
        Err(TryLockError::Error(e)) => return Err(io(&path)(e)),
    }
    file.set_len(0).map_err(io(&path))?;
    file.seek(SeekFrom::Start(0)).map_err(io(&path))?;
    write!(file, "{}", std::process::id()).map_err(io(&path))?;
    file.flush().map_err(io(&path))?;
    held.insert(canonical, file);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_open_file_description_is_refused_and_the_first_is_reentrant() {
        let dir = std::env::temp_dir().join(format!("rfog-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        lock_run_dir(&dir).unwrap();
        lock_run_dir(&dir).unwrap();
        // Another writer (here: another open file description, as another process has).
        let other = File::open(dir.join(LOCK_FILE)).unwrap();
        assert!(matches!(other.try_lock(), Err(TryLockError::WouldBlock)));
        let pid = std::fs::read_to_string(dir.join(LOCK_FILE)).unwrap();
        assert_eq!(pid, std::process::id().to_string());
    }
}
