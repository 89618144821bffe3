//! Checkpoints: the whole state of a run, bincode-encoded behind a header that carries a magic,
//! a format version, the payload length and a CRC-32 of header and payload, so that a foreign,
//! stale, truncated or damaged file is refused with a clear error instead of being resumed.
//!
//! Saving is crash-safe and keeps the previous checkpoint: the new one is written to a temporary
//! file and fsynced, `checkpoint.bin` is renamed to `checkpoint.prev.bin`, the temporary file is
//! renamed to `checkpoint.bin` and the folder is fsynced. A SIGKILL (or power loss) at any moment
//! leaves at least one complete checkpoint, and [`load`] falls back to the previous one when the
//! newest is missing or damaged.
use crate::atomic;
use serde::{de::DeserializeOwned, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};

/// File name of the checkpoint inside a run folder.
pub const FILE_NAME: &str = "checkpoint.bin";
/// File name of the checkpoint before it (kept in case the newest is damaged).
pub const PREV_FILE_NAME: &str = "checkpoint.prev.bin";

/// The first 7 bytes of every repose checkpoint; the 8th is the format version.
const MAGIC: &[u8; 7] = b"REPOSE\x00";
/// The format this code writes and reads: 3 = length and CRC-32 in the header.
pub const FORMAT_VERSION: u8 = 4;
/// Header: magic (7), version (1), payload length (8, little endian), CRC-32 (4).
const HEADER_LEN: usize = 20;

/// A checkpoint that cannot be written or read, naming the file.
#[derive(thiserror::Error, Debug)]
pub enum CheckpointError {
    /// Filesystem error.
    #[error("{}: {error}", path.display())]
    Io {
        /// The checkpoint file.
        path: PathBuf,
        /// The underlying error.
        error: std::io::Error,
    },
    /// The file is not a checkpoint of this version of repose, or is damaged.
    #[error("{}: not a usable repose checkpoint: {message}", path.display())]
    Format {
        /// The checkpoint file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

impl CheckpointError {
    /// The file does not exist.
    pub fn is_missing(&self) -> bool {
        matches!(self, CheckpointError::Io { error, .. } if error.kind() == std::io::ErrorKind::NotFound)
    }
}

/// Path of the checkpoint in `dir`.
pub fn path_in(dir: &Path) -> PathBuf {
    dir.join(FILE_NAME)
}

/// Path of the previous checkpoint in `dir`.
pub fn prev_path_in(dir: &Path) -> PathBuf {
    dir.join(PREV_FILE_NAME)
}

/// Whether `dir` holds a checkpoint (the newest or the previous one).
pub fn exists_in(dir: &Path) -> bool {
    path_in(dir).exists() || prev_path_in(dir).exists()
}

/// The checkpoint file's bytes for `state` (header and payload).
pub fn encode<T: Serialize>(state: &T) -> Result<Vec<u8>, String> {
    let payload = bincode::serialize(state).map_err(|e| e.to_string())?;
    let mut bytes = Vec::with_capacity(HEADER_LEN + payload.len());
    bytes.extend_from_slice(MAGIC);
    bytes.push(FORMAT_VERSION);
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    let crc = checksum(&bytes, &payload);
    bytes.extend_from_slice(&crc.to_le_bytes());
    bytes.extend_from_slice(&payload);
    Ok(bytes)
}

/// CRC-32 of the first 16 header bytes and the payload.
fn checksum(head: &[u8], payload: &[u8]) -> u32 {
    let mut h = crc32fast::Hasher::new();
    h.update(&head[..16]);
    h.update(payload);
    h.finalize()
}

/// Decodes checkpoint bytes; `Err(message)` says what is wrong. Never trusts the header's
/// length beyond the bytes actually present.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, String> {
    if bytes.len() < 8 || &bytes[..7] != MAGIC {
        return Err("wrong header: not a repose checkpoint".into());
    }
    let version = bytes[7];
    if version != FORMAT_VERSION {
        return Err(format!(
            "format version {version}, this repose reads version {FORMAT_VERSION} \
             (written by another repose version: resume it with that version, or rerun the case)"
        ));
    }
    if bytes.len() < HEADER_LEN {
        return Err(format!(
            "truncated: {} bytes, shorter than the {HEADER_LEN}-byte header",
            bytes.len()
        ));
    }
    let declared = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes"));
    let present = (bytes.len() - HEADER_LEN) as u64;
    if declared != present {
        return Err(format!(
            "truncated or damaged: {present} bytes of payload, the header says {declared}"
        ));
    }
    let stored = u32::from_le_bytes(bytes[16..20].try_into().expect("4 bytes"));
    let payload = &bytes[HEADER_LEN..];
    let actual = checksum(bytes, payload);
    if stored != actual {
        return Err(format!(
            "damaged: checksum mismatch (CRC-32 {actual:08x}, the header says {stored:08x})"
        ));
    }
    use bincode::Options;
    bincode::DefaultOptions::new()
        .with_fixint_encoding()
        .with_limit(present)
        .deserialize(payload)
        .map_err(|e| format!("damaged payload: {e}"))
}

/// Writes `state` to `dir/checkpoint.bin`, keeping the one before as `checkpoint.prev.bin`
/// (see the module notes for why a crash at any moment is safe).
pub fn save<T: Serialize>(dir: &Path, state: &T) -> Result<PathBuf, CheckpointError> {
    let (path, prev) = (path_in(dir), prev_path_in(dir));
    let io = |error| CheckpointError::Io {
        path: path.clone(),
        error,
    };
    let bytes = encode(state).map_err(|message| CheckpointError::Format {
        path: path.clone(),
        message,
    })?;
    let tmp = atomic::temporary_sibling(&path);
    let written = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&bytes)?;
        f.sync_all()
    })();
    if let Err(e) = written {
        let _ = std::fs::remove_file(&tmp);
        return Err(io(e));
    }
    if path.exists() {
        std::fs::rename(&path, &prev).map_err(io)?;
    }
    std::fs::rename(&tmp, &path).map_err(io)?;
    atomic::sync_dir(dir).map_err(io)?;
    Ok(path)
}

/// Reads and checks one checkpoint file.
pub fn read_file<T: DeserializeOwned>(path: &Path) -> Result<T, CheckpointError> {
    let bytes = std::fs::read(path).map_err(|error| CheckpointError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    decode(&bytes).map_err(|message| CheckpointError::Format {
        path: path.to_path_buf(),
        message,
    })
}

/// A checkpoint read back by [`load`].
#[derive(Debug)]
pub struct Restored<T> {
    /// The state.
    pub state: T,
    /// The file it came from.
    pub path: PathBuf,
    /// Set when the newest checkpoint was missing or damaged and the previous one was used:
    /// what was wrong (for the user).
    pub fallback: Option<String>,
}

/// Reads the checkpoint in `dir`: the newest when it is intact and passes `check` (a
/// consistency check of the decoded state), else the previous one, saying why in
/// [`Restored::fallback`]. When neither is usable the error names both files.
pub fn load<T: DeserializeOwned>(
    dir: &Path,
    check: impl Fn(&T) -> Result<(), String>,
) -> Result<Restored<T>, CheckpointError> {
    let read = |path: &Path| -> Result<T, CheckpointError> {
        let state: T = read_file(path)?;
        check(&state).map_err(|message| CheckpointError::Format {
            path: path.to_path_buf(),
            message: format!("inconsistent state: {message}"),
        })?;
        Ok(state)
    };
    let (path, prev) = (path_in(dir), prev_path_in(dir));
    let newest = match read(&path) {
        Ok(state) => {
            return Ok(Restored {
                state,
                path,
                fallback: None,
            })
        }
        Err(e) => e,
    };
    match read(&prev) {
        Ok(state) => Ok(Restored {
            state,
            path: prev.clone(),
            fallback: Some(if newest.is_missing() {
                format!(
                    "{} is missing (the run was stopped while replacing it); using the previous checkpoint {}",
                    path.display(),
                    prev.display()
                )
            } else {
                format!(
                    "{newest}; using the previous checkpoint {} instead",
                    prev.display()
                )
            }),
        }),
        Err(e) if e.is_missing() => Err(newest),
        Err(e) => Err(CheckpointError::Format {
            path,
            message: format!(
                "{}; and the previous checkpoint is unusable too: {e}",
                match newest {
                    CheckpointError::Format { message, .. } => message,
                    CheckpointError::Io { error, .. } => error.to_string(),
                }
            ),
        }),
    }
}

/// Reads the checkpoint in `dir` (the previous one when the newest is missing or damaged).
pub fn resume<T: DeserializeOwned>(dir: &Path) -> Result<T, CheckpointError> {
    load(dir, |_: &T| Ok(())).map(|r| r.state)
}

#[cfg(test)]
mod tests {
    use super::*;

    type State = (u64, Vec<f64>, String);

    fn state(k: u64) -> State {
        (k, vec![1.5f64, -0.25], String::from("settle"))
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut n: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        n.sort();
        n
    }

    #[test]
    fn save_keeps_the_previous_checkpoint_and_no_temporary() {
        let dir = tempfile::tempdir().unwrap();
        save(dir.path(), &state(1)).unwrap();
        assert_eq!(names(dir.path()), [FILE_NAME]);
        save(dir.path(), &state(2)).unwrap();
        assert_eq!(names(dir.path()), [FILE_NAME, PREV_FILE_NAME]);
        let r = load(dir.path(), |_: &State| Ok(())).unwrap();
        assert_eq!((r.state, r.fallback), (state(2), None));
        assert_eq!(
            read_file::<State>(&prev_path_in(dir.path())).unwrap(),
            state(1)
        );
    }

    #[test]
    fn every_flipped_byte_is_detected() {
        let good = encode(&state(7)).unwrap();
        for i in 0..good.len() {
            let mut bad = good.clone();
            bad[i] ^= 0x10;
            assert!(
                decode::<State>(&bad).is_err(),
                "byte {i} flipped was accepted"
            );
        }
        assert_eq!(decode::<State>(&good).unwrap(), state(7));
    }

    #[test]
    fn a_damaged_checkpoint_falls_back_to_the_previous_one() {
        let dir = tempfile::tempdir().unwrap();
        save(dir.path(), &state(1)).unwrap();
        save(dir.path(), &state(2)).unwrap();
        let p = path_in(dir.path());
        let mut bytes = std::fs::read(&p).unwrap();
        let n = bytes.len();
        bytes[n - 3] ^= 1;
        std::fs::write(&p, &bytes).unwrap();
        let r = load(dir.path(), |_: &State| Ok(())).unwrap();
        assert_eq!(r.state, state(1));
        let why = r.fallback.unwrap();
        assert!(
            why.contains("checksum") && why.contains(PREV_FILE_NAME),
            "{why}"
        );
        // The newest missing (killed between the two renames of a save): the previous is used.
        std::fs::remove_file(&p).unwrap();
        let r = load(dir.path(), |_: &State| Ok(())).unwrap();
        assert!(r.fallback.unwrap().contains("missing"));
        // A state that fails the consistency check is not used either.
        save(dir.path(), &state(3)).unwrap();
        let r = load(dir.path(), |s: &State| {
            (s.0 != 3).then_some(()).ok_or("no".to_string())
        })
        .unwrap();
        assert_eq!(r.state, state(1));
    }

    #[test]
    fn unusable_checkpoints_are_refused_naming_the_files() {
        let dir = tempfile::tempdir().unwrap();
        save(dir.path(), &vec![1u8; 100]).unwrap();
        let p = path_in(dir.path());
        let mut bytes = std::fs::read(&p).unwrap();
        bytes.truncate(50);
        std::fs::write(&p, &bytes).unwrap();
        let e = resume::<Vec<u8>>(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("checkpoint.bin") && e.contains("truncated"),
            "{e}"
        );
        std::fs::write(prev_path_in(dir.path()), b"hello").unwrap();
        let e = resume::<Vec<u8>>(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("truncated") && e.contains(PREV_FILE_NAME) && e.contains("wrong header"),
            "{e}"
        );
        let mut old = b"REPOSE\x00\x02".to_vec();
        old.extend_from_slice(&[0; 20]);
        assert!(decode::<Vec<u8>>(&old)
            .unwrap_err()
            .contains("format version 2"));
        let missing = tempfile::tempdir().unwrap();
        assert!(resume::<Vec<u8>>(missing.path()).unwrap_err().is_missing());
    }
}
