//! The model cache: trained models stored on disk under a key derived from
//! everything that determines them, so a rerun (or another sweep point or
//! figure needing the same model) loads instead of training again.
//!
//! A cache file is `MAGIC`, the format version, the 32-byte key, the payload
//! length, the payload, and a BLAKE3 checksum of everything before it. A file
//! that is truncated, altered or written for another key is reported as
//! damaged and never used; the caller retrains and overwrites it. Files are
//! written to a temporary name in the same folder and renamed into place, so
//! a crash or a concurrent writer never leaves a half-written model behind.

use std::fmt;
use std::path::{Path, PathBuf};

use crate::base::error::{Error, Result};

/// First bytes of every cache file.
const MAGIC: &[u8; 8] = b"ISACMDL\0";

/// Version of the container and of the key derivation; bump it whenever the
/// bytes a key covers, or a model's payload layout, change meaning.
pub const FORMAT_VERSION: u32 = 2;

/// Default cache folder, relative to the working directory.
pub const DEFAULT_DIR: &str = ".isac-cache";

/// Environment variable naming the cache folder (`--cache` wins over it).
pub const ENV_VAR: &str = "ISAC_CACHE";

/// A 256-bit cache key.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Key([u8; 32]);

impl fmt::Display for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for b in &self.0 {
            write!(f, "{b:02x}")?;
        }
        Ok(())
    }
}

impl fmt::Debug for Key {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Key({self})")
    }
}

/// Builds a key from labelled parts; every part is length-prefixed, so no
/// two different part lists hash the same bytes.
pub struct KeyBuilder(blake3::Hasher);

impl KeyBuilder {
    /// A key for models of `kind` (e.g. "ae"), under this cache format.
    pub fn new(kind: &str) -> Self {
        let mut h = blake3::Hasher::new();
        h.update(MAGIC);
        h.update(&FORMAT_VERSION.to_le_bytes());
        let mut b = KeyBuilder(h);
        b.bytes(kind.as_bytes());
        b
    }

    /// Adds raw bytes.
    pub fn bytes(&mut self, bytes: &[u8]) -> &mut Self {
        self.0.update(&(bytes.len() as u64).to_le_bytes());
        self.0.update(bytes);
        self
    }

    /// Adds an integer.
    pub fn u64(&mut self, v: u64) -> &mut Self {
        self.bytes(&v.to_le_bytes())
    }

    /// Adds a slice of f64 by their exact bits.
    pub fn f64s(&mut self, values: impl ExactSizeIterator<Item = f64>) -> &mut Self {
        self.0.update(&((values.len() * 8) as u64).to_le_bytes());
        let mut buf = Vec::with_capacity(8 * 4096);
        for v in values {
            buf.extend_from_slice(&v.to_le_bytes());
            if buf.len() == buf.capacity() {
                self.0.update(&buf);
                buf.clear();
            }
        }
        self.0.update(&buf);
        self
    }

    /// The key.
    pub fn finish(&self) -> Key {
        Key(*self.0.finalize().as_bytes())
    }
}

/// Outcome of a cache lookup.
#[derive(Debug)]
pub enum Lookup {
    /// A sound file for the key: its payload.
    Hit(Vec<u8>),
    /// No file for the key.
    Miss,
    /// A file exists but fails the integrity check; the reason.
    Damaged(String),
}

/// A cache folder.
#[derive(Clone, Debug)]
pub struct ModelCache {
    dir: PathBuf,
}

impl ModelCache {
    /// The cache in `dir` (created on first store).
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        ModelCache { dir: dir.into() }
    }

    /// The folder: `--cache DIR` if given, else `$ISAC_CACHE` if set and
    /// non-empty, else `.isac-cache` in the working directory.
    pub fn resolve(flag: Option<&Path>) -> Self {
        let dir = match flag {
            Some(p) => p.to_path_buf(),
            None => match std::env::var_os(ENV_VAR) {
                Some(v) if !v.is_empty() => PathBuf::from(v),
                _ => PathBuf::from(DEFAULT_DIR),
            },
        };
        ModelCache::new(dir)
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// The file a key is stored in.
    pub fn path(&self, kind: &str, key: &Key) -> PathBuf {
        self.dir.join(format!("{kind}-{key}.bin"))
    }

    /// Looks `key` up and checks the file's integrity.
    pub fn load(&self, kind: &str, key: &Key) -> Lookup {
        let path = self.path(kind, key);
        match std::fs::read(&path) {
            Ok(bytes) => match unpack(&bytes, key) {
                Ok(payload) => Lookup::Hit(payload.to_vec()),
                Err(why) => Lookup::Damaged(why),
            },
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Lookup::Miss,
            Err(e) => Lookup::Damaged(format!("cannot be read: {e}")),
        }
    }

    /// Stores `payload` under `key` atomically; returns the file written.
    pub fn store(&self, kind: &str, key: &Key, payload: &[u8]) -> Result<PathBuf> {
        let path = self.path(kind, key);
        std::fs::create_dir_all(&self.dir).map_err(|e| Error::io(&self.dir, "cannot create the cache folder", e))?;
        crate::base::atomic::write(&path, &pack(key, payload))
            .map_err(|e| Error::write(&path, "cannot write the cache file", e))?;
        Ok(path)
    }
}

fn pack(key: &Key, payload: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(payload.len() + 84);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&key.0);
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(payload);
    let sum = blake3::hash(&out);
    out.extend_from_slice(sum.as_bytes());
    out
}

const HEADER: usize = 8 + 4 + 32 + 8;

/// The payload of a packed file, or why the file cannot be trusted.
fn unpack<'a>(bytes: &'a [u8], key: &Key) -> std::result::Result<&'a [u8], String> {
    if bytes.len() < HEADER + 32 {
        return Err(format!("truncated ({} bytes)", bytes.len()));
    }
    if &bytes[..8] != MAGIC {
        return Err("not an isac model file".into());
    }
    let version = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
    if version != FORMAT_VERSION {
        return Err(format!("format version {version}, expected {FORMAT_VERSION}"));
    }
    if bytes[12..44] != key.0 {
        return Err("stored under another key".into());
    }
    let len = u64::from_le_bytes(bytes[44..52].try_into().expect("8 bytes")) as usize;
    if bytes.len() != HEADER + len + 32 {
        return Err(format!(
            "truncated or padded ({} bytes, expected {})",
            bytes.len(),
            HEADER + len + 32
        ));
    }
    let (body, sum) = bytes.split_at(HEADER + len);
    if blake3::hash(body).as_bytes() != sum {
        return Err("checksum mismatch".into());
    }
    Ok(&body[HEADER..])
}

#[cfg(test)]
mod tests {
    use super::*;

    fn key(n: u64) -> Key {
        KeyBuilder::new("test").u64(n).finish()
    }

    #[test]
    fn keys_separate_their_parts() {
        let a = KeyBuilder::new("t").bytes(b"ab").bytes(b"c").finish();
        let b = KeyBuilder::new("t").bytes(b"a").bytes(b"bc").finish();
        assert_ne!(a, b);
        assert_ne!(key(1), key(2));
        assert_eq!(key(1), key(1));
        let x = KeyBuilder::new("t").f64s([0.0, 1.0].into_iter()).finish();
        let y = KeyBuilder::new("t").f64s([-0.0, 1.0].into_iter()).finish();
        assert_ne!(x, y, "exact bits are hashed");
    }

    #[test]
    fn round_trip_and_every_damage_is_detected() {
        let dir = tempfile::tempdir().unwrap();
        let cache = ModelCache::new(dir.path().join("c"));
        let k = key(7);
        assert!(matches!(cache.load("m", &k), Lookup::Miss));
        let payload: Vec<u8> = (0..1000u32).map(|i| (i * 7) as u8).collect();
        let path = cache.store("m", &k, &payload).unwrap();
        match cache.load("m", &k) {
            Lookup::Hit(p) => assert_eq!(p, payload),
            other => panic!("{other:?}"),
        }
        let good = std::fs::read(&path).unwrap();
        // Truncated, a flipped payload byte, a flipped checksum byte, and a
        // sound file copied under another key.
        let mut flipped = good.clone();
        flipped[HEADER + 10] ^= 1;
        let mut bad_sum = good.clone();
        *bad_sum.last_mut().unwrap() ^= 0x80;
        for bytes in [good[..good.len() - 5].to_vec(), flipped, bad_sum, Vec::new()] {
            std::fs::write(&path, &bytes).unwrap();
            assert!(matches!(cache.load("m", &k), Lookup::Damaged(_)));
        }
        std::fs::write(cache.path("m", &key(8)), &good).unwrap();
        assert!(matches!(cache.load("m", &key(8)), Lookup::Damaged(_)));
        // A store over a damaged file repairs it; no temporary is left behind.
        cache.store("m", &k, &payload).unwrap();
        assert!(matches!(cache.load("m", &k), Lookup::Hit(_)));
        let names: Vec<String> = std::fs::read_dir(cache.dir())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        assert!(names.iter().all(|n| !n.contains(".tmp-")), "{names:?}");
    }
}
