//! The temporary files and folders this process has open, so that a signal
//! handler (SIGINT, SIGTERM in the CLI) can remove them before the process ends.
//! Writers register their temporary path when they create it and unregister it
//! when they rename or remove it.
//!
//! A process killed outright (SIGKILL, a crash, the machine losing power) removes
//! nothing; its temporary names carry its process id ([`temp_name`]), so the next
//! writer to the same target removes them once that process is gone
//! ([`remove_dead_leftovers`]).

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

/// The temporary name of a writer of `target` (a file or folder name) in process
/// `pid`, with `k` telling apart the temporaries of one process:
/// `.TARGET.tmp-PID-K` (`.TARGET.tmp-PID` without `k`).
pub fn temp_name(target: &str, pid: u32, k: Option<u64>) -> String {
    match k {
        Some(k) => format!(".{target}.tmp-{pid}-{k}"),
        None => format!(".{target}.tmp-{pid}"),
    }
}

/// The process id in `name` if it is a temporary name of `target` ([`temp_name`]).
fn leftover_pid(name: &str, target: &str) -> Option<u32> {
    let rest = name.strip_prefix(&format!(".{target}.tmp-"))?;
    let (pid, k) = match rest.split_once('-') {
        Some((pid, k)) => (pid, Some(k)),
        None => (rest, None),
    };
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    if !digits(pid) || !k.is_none_or(digits) {
        return None;
    }
    pid.parse().ok()
}

/// True unless process `pid` is known to be gone: on Unix, `kill(pid, 0)` failing
/// with "no such process"; elsewhere every process counts as alive.
pub fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        // 0 and ids beyond pid_t are no process's (and kill would address groups).
        let Ok(p) = libc::pid_t::try_from(pid) else {
            return false;
        };
        if p <= 0 {
            return false;
        }
        // SAFETY: signal 0 sends nothing; it only checks that the process exists.
        if unsafe { libc::kill(p, 0) } == 0 {
            return true;
        }
        std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Removes the temporary files and folders that writers of `target` left beside it
/// in processes that are gone (killed before they could remove them); returns how
/// many were removed. Those of this process and of live processes are kept, as is
/// anything else (a name that is not exactly a temporary name of `target`). Errors
/// (a folder that cannot be listed, a leftover that cannot be removed) are ignored:
/// the leftovers stay, and writing goes on.
pub fn remove_dead_leftovers(target: &Path) -> usize {
    let Some(name) = target.file_name().and_then(|n| n.to_str()) else {
        return 0;
    };
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    let me = std::process::id();
    let mut removed = 0;
    for e in entries.flatten() {
        let file_name = e.file_name();
        let Some(pid) = file_name.to_str().and_then(|n| leftover_pid(n, name)) else {
            continue;
        };
        if pid == me || process_alive(pid) {
            continue;
        }
        let path = e.path();
        // Not followed: a link is removed as a link.
        let gone = match std::fs::symlink_metadata(&path) {
            Ok(m) if m.is_dir() => std::fs::remove_dir_all(&path).is_ok(),
            Ok(_) => std::fs::remove_file(&path).is_ok(),
            Err(_) => false,
        };
        removed += usize::from(gone);
    }
    removed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_are_recognised_exactly() {
        assert_eq!(temp_name("a.csv", 12, Some(3)), ".a.csv.tmp-12-3");
        assert_eq!(temp_name("rep", 12, None), ".rep.tmp-12");
        assert_eq!(leftover_pid(".a.csv.tmp-12-3", "a.csv"), Some(12));
        assert_eq!(leftover_pid(".rep.tmp-12", "rep"), Some(12));
        for bad in [
            ".a.csv.tmp-",
            ".a.csv.tmp-x-1",
            ".a.csv.tmp-12-",
            ".a.csv.tmp-12-3-4",
        ] {
            assert_eq!(leftover_pid(bad, "a.csv"), None, "{bad}");
        }
        // The temporary of a target named `a.csv.tmp-5` is not one of `a.csv`'s.
        assert_eq!(leftover_pid(".a.csv.tmp-5.tmp-12-0", "a.csv"), None);
    }

    #[cfg(unix)]
    #[test]
    fn leftovers_of_dead_processes_go_those_of_live_ones_stay() {
        // A process that has ended: its id is free (unless reused in the meantime, when
        // the leftover is kept, which this test would report).
        let mut done = std::process::Command::new("true").spawn().unwrap();
        let dead = done.id();
        done.wait().unwrap();
        assert!(!process_alive(dead), "pid {dead} reused already");
        let mut sleeper = std::process::Command::new("sleep")
            .arg("30")
            .spawn()
            .unwrap();
        let live = sleeper.id();
        let me = std::process::id();
        let d = tempfile::tempdir().unwrap();
        let target = d.path().join("t.csv");
        let keep = [
            temp_name("t.csv", me, Some(0)),
            temp_name("t.csv", live, Some(1)),
            temp_name("other.csv", dead, Some(0)),
            format!(".t.csv.tmp-{dead}-x"),
            "t.csv.partial".to_string(),
        ];
        let go = [
            temp_name("t.csv", dead, Some(0)),
            temp_name("t.csv", dead, Some(7)),
        ];
        for n in keep.iter().chain(&go) {
            std::fs::write(d.path().join(n), "x").unwrap();
        }
        // A dead report writer's folder, with a file inside.
        let folder = d.path().join(temp_name("t.csv", dead, None));
        std::fs::create_dir(&folder).unwrap();
        std::fs::write(folder.join("index.html"), "x").unwrap();
        assert_eq!(remove_dead_leftovers(&target), 3);
        let mut left: Vec<String> = std::fs::read_dir(d.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        let mut want = keep.to_vec();
        want.sort();
        assert_eq!(left, want);
        let _ = sleeper.kill();
        let _ = sleeper.wait();
        assert!(process_alive(me));
        assert!(!process_alive(0) && !process_alive(u32::MAX));
    }
}
