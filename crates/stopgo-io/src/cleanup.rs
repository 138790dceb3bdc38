//! The temporary files and folders this process has open, so that a signal
//! handler (SIGINT, SIGTERM in the CLI) can remove them before the process ends.
//! Writers register their temporary path when they create it and unregister it
//! when they rename or remove it.

use std::path::{Path, PathBuf};
use std::sync::Mutex;

static PENDING: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Records a temporary file or folder to remove if the process is interrupted.
pub fn register(path: &Path) {
    if let Ok(mut v) = PENDING.lock() {
        v.push(path.to_path_buf());
    }
}

/// Forgets a temporary path (renamed to its final name, or removed).
pub fn unregister(path: &Path) {
    if let Ok(mut v) = PENDING.lock() {
        if let Some(k) = v.iter().rposition(|p| p == path) {
            v.swap_remove(k);
        }
    }
}

/// The temporary paths registered now.
pub fn pending() -> Vec<PathBuf> {
    PENDING.lock().map(|v| v.clone()).unwrap_or_default()
}

/// Removes every registered temporary file and folder; returns how many were removed.
pub fn remove_all() -> usize {
    let paths = match PENDING.lock() {
        Ok(mut v) => std::mem::take(&mut *v),
        Err(_) => return 0,
    };
    paths
        .iter()
        .filter(|p| {
            if p.is_dir() {
                std::fs::remove_dir_all(p).is_ok()
            } else {
                std::fs::remove_file(p).is_ok()
            }
        })
        .count()
}
