//! Atomic file replacement, shared by the results files and the model cache:
//! write to a temporary name unique to this process (host, pid, time and a
//! per-process random key, so processes on several machines writing one
//! shared folder never collide), sync, then rename over the target. Readers
//! see the old file or the new one, never a mix, and two writers of the same
//! file leave one whole file behind, whichever renames last.

use std::hash::{BuildHasher, Hasher};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// The folder of `path` (`.` for a bare name) and its file name.
pub fn folder_and_name(path: &Path) -> (&Path, String) {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    (dir, name)
}

/// A temporary path beside `path`, unique across threads, processes and machines.
pub fn temporary_path(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let (dir, name) = folder_and_name(path);
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64);
    // RandomState is seeded from the OS per process: it tells apart two
    // processes with the same pid on different hosts.
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u64(nanos);
    h.write_u64(COUNTER.fetch_add(1, Ordering::Relaxed));
    h.write_u32(std::process::id());
    let host = std::env::var("HOSTNAME").unwrap_or_default();
    dir.join(format!(".{name}.tmp-{host}-{}-{:016x}", std::process::id(), h.finish()))
}

/// Writes `bytes` to `path` atomically (temporary file, sync, rename); the
/// temporary file is removed on failure.
pub fn write(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    let tmp = temporary_path(path);
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_whole_file_and_leaves_nothing_behind() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        write(&p, b"old").unwrap();
        write(&p, b"new content").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"new content");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
        assert_ne!(temporary_path(&p), temporary_path(&p), "every call gets its own name");
    }
}
