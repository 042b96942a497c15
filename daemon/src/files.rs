//! Files under the data directory: uploads stored by content hash, patterns written atomically.

use sha2::{Digest, Sha256};
use std::io::Write;
use std::path::{Path, PathBuf};

/// The data directory's layout.
#[derive(Debug, Clone)]
pub struct Files {
    root: PathBuf,
}

impl Files {
    /// The layout under `root`, creating its directories.
    pub fn open(root: &Path) -> std::io::Result<Files> {
        for sub in ["uploads", "patterns", "tmp"] {
            std::fs::create_dir_all(root.join(sub))?;
        }
        Ok(Files {
            root: root.to_path_buf(),
        })
    }

    fn upload_path(&self, sha256: &str) -> PathBuf {
        self.root.join("uploads").join(sha256)
    }

    fn pattern_path(&self, sha256: &str) -> PathBuf {
        self.root.join("patterns").join(format!("{sha256}.json"))
    }

    /// Stores an upload under its SHA-256 (once per content) and returns the hash.
    pub fn put_upload(&self, bytes: &[u8]) -> std::io::Result<String> {
        let sha = sha256_hex(bytes);
        let path = self.upload_path(&sha);
        if !path.exists() {
            self.write_atomically(&path, bytes)?;
        }
        Ok(sha)
    }

    /// The bytes of an upload.
    pub fn upload(&self, sha256: &str) -> std::io::Result<Vec<u8>> {
        std::fs::read(self.upload_path(&safe(sha256)?))
    }

    /// Stores a pattern document under its SHA-256 and returns the hash.
    pub fn put_pattern(&self, json: &str) -> std::io::Result<String> {
        let sha = sha256_hex(json.as_bytes());
        let path = self.pattern_path(&sha);
        if !path.exists() {
            self.write_atomically(&path, json.as_bytes())?;
        }
        Ok(sha)
    }

    /// The text of a stored pattern.
    pub fn pattern(&self, sha256: &str) -> std::io::Result<String> {
        std::fs::read_to_string(self.pattern_path(&safe(sha256)?))
    }

    /// Writes to a temporary file, flushes it to disk, renames it into place and syncs the directory, so the
    /// file is either whole or absent after a crash.
    fn write_atomically(&self, path: &Path, bytes: &[u8]) -> std::io::Result<()> {
        let tmp = tempfile_in(&self.root.join("tmp"))?;
        {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(bytes)?;
            f.sync_all()?;
        }
        std::fs::rename(&tmp, path)?;
        if let Some(dir) = path.parent() {
            std::fs::File::open(dir)?.sync_all()?;
        }
        Ok(())
    }
}

fn tempfile_in(dir: &Path) -> std::io::Result<PathBuf> {
    let mut bytes = [0u8; 8];
    rand::RngCore::fill_bytes(&mut rand::rng(), &mut bytes);
    Ok(dir.join(format!("{}.part", hex::encode(bytes))))
}

fn safe(sha256: &str) -> std::io::Result<String> {
    if sha256.len() == 64 && sha256.bytes().all(|b| b.is_ascii_hexdigit()) {
        Ok(sha256.to_string())
    } else {
        Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            "not a content hash",
        ))
    }
}

/// SHA-256 of bytes, hex.
pub fn sha256_hex(bytes: &[u8]) -> String {
    hex::encode(Sha256::digest(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uploads_are_stored_once_by_content() {
        let dir = tempfile::tempdir().unwrap();
        let files = Files::open(dir.path()).unwrap();
        let a = files.put_upload(b"v 0 0 0\n").unwrap();
        let b = files.put_upload(b"v 0 0 0\n").unwrap();
        assert_eq!(a, b);
        assert_eq!(files.upload(&a).unwrap(), b"v 0 0 0\n");
        assert_eq!(
            std::fs::read_dir(dir.path().join("uploads"))
                .unwrap()
                .count(),
            1
        );
        assert_eq!(
            std::fs::read_dir(dir.path().join("tmp")).unwrap().count(),
            0
        );
    }

    #[test]
    fn a_path_that_is_not_a_hash_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let files = Files::open(dir.path()).unwrap();
        assert!(files.pattern("../../etc/passwd").is_err());
    }
}
