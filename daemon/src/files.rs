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
        for sub in ["uploads", "patterns", "tmp", "renders"] {
            std::fs::create_dir_all(root.join(sub))?;
        }
        // People's meshes, patterns and the database are not for other users of the machine, whatever the umask.
        private(root)?;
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
    ///
    /// The file is written to a temporary name and renamed into place, so a `kill -9` leaves it whole or absent,
    /// but it is not flushed to disk here: two `fsync`s per upload (file and directory) were most of a
    /// submission's time under load, on the request path. The job that names it is committed to SQLite
    /// (synchronous = FULL) and the kernel writes the file back within seconds; if a power cut comes first, the
    /// file may be short or empty, which [`Files::upload`] detects by its hash (the job then fails saying so) and
    /// a new submission of the same mesh rewrites.
    pub fn put_upload(&self, bytes: &[u8]) -> std::io::Result<String> {
        let sha = sha256_hex(bytes);
        let path = self.upload_path(&sha);
        let whole = std::fs::metadata(&path).is_ok_and(|m| m.len() == bytes.len() as u64);
        if !whole {
            self.write_atomically(&path, bytes, false)?;
        }
        Ok(sha)
    }

    /// The bytes of an upload, checked against their hash.
    pub fn upload(&self, sha256: &str) -> std::io::Result<Vec<u8>> {
        let bytes = std::fs::read(self.upload_path(&safe(sha256)?))?;
        if sha256_hex(&bytes) != sha256.to_ascii_lowercase() {
            return Err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "the stored upload is damaged (its content does not match its hash, as after a power cut): \
                 submit the mesh again",
            ));
        }
        Ok(bytes)
    }

    /// Stores a pattern document under its SHA-256 and returns the hash.
    pub fn put_pattern(&self, json: &str) -> std::io::Result<String> {
        let sha = sha256_hex(json.as_bytes());
        let path = self.pattern_path(&sha);
        if !path.exists() {
            self.write_atomically(&path, json.as_bytes(), true)?;
        }
        Ok(sha)
    }

    /// Streams a pattern document into place under its SHA-256 and returns the hash, without holding its text
    /// (a 100,000-face pattern is over 130 MB of JSON): `write` writes the document into a buffered writer over a
    /// temporary file, hashed on the way. The result is the file [`Files::put_pattern`] stores for the same text,
    /// flushed to disk before it is renamed into place as there; on an error nothing is left behind.
    pub fn write_pattern(
        &self,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> std::io::Result<String> {
        let tmp = tempfile_in(&self.root.join("tmp"))?;
        let stored = self.stream_into_place(&tmp, write);
        if stored.is_err() {
            let _ = std::fs::remove_file(&tmp);
        }
        stored
    }

    /// A new temporary file name in the data directory's `tmp` (not made): where a generation process writes.
    pub fn temp_path(&self) -> std::io::Result<PathBuf> {
        tempfile_in(&self.root.join("tmp"))
    }

    /// Streams a pattern document into `tmp` (flushed to disk) and returns its SHA-256 and length; the file is
    /// not put in place (see [`Files::adopt_pattern`]). What a generation process does.
    pub fn write_pattern_to(
        tmp: &Path,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> std::io::Result<(String, u64)> {
        let mut out = Hashing {
            inner: std::io::BufWriter::with_capacity(1 << 16, std::fs::File::create(tmp)?),
            hash: Sha256::new(),
        };
        write(&mut out)?;
        let file = out.inner.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        let len = file.metadata()?.len();
        Ok((hex::encode(out.hash.finalize()), len))
    }

    /// Puts a pattern a generation process wrote to `tmp` in place under `sha256` (checked against the file's
    /// content); the temporary file is gone afterwards either way.
    pub fn adopt_pattern(&self, tmp: &Path, sha256: &str) -> std::io::Result<()> {
        let adopted = (|| {
            let sha = safe(sha256)?;
            let mut hash = Sha256::new();
            std::io::copy(&mut std::fs::File::open(tmp)?, &mut hash)?;
            if hex::encode(hash.finalize()) != sha {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    "the pattern written does not match its hash",
                ));
            }
            let path = self.pattern_path(&sha);
            if path.exists() {
                return std::fs::remove_file(tmp);
            }
            std::fs::rename(tmp, &path)?;
            if let Some(dir) = path.parent() {
                std::fs::File::open(dir)?.sync_all()?;
            }
            Ok(())
        })();
        if adopted.is_err() {
            let _ = std::fs::remove_file(tmp);
        }
        adopted
    }

    /// The length of a stored pattern, bytes (0 when it is not here).
    pub fn pattern_len(&self, sha256: &str) -> u64 {
        safe(sha256)
            .ok()
            .and_then(|s| std::fs::metadata(self.pattern_path(&s)).ok())
            .map_or(0, |m| m.len())
    }

    /// Removes a stored upload (when no job uses it any more).
    pub fn remove_upload(&self, sha256: &str) -> std::io::Result<()> {
        remove_if_there(&self.upload_path(&safe(sha256)?))
    }

    /// Removes a stored pattern and its cached renders (when no job uses it any more).
    pub fn remove_pattern(&self, sha256: &str) -> std::io::Result<()> {
        let sha = safe(sha256)?;
        remove_if_there(&self.pattern_path(&sha))?;
        for entry in std::fs::read_dir(self.root.join("renders"))? {
            let entry = entry?;
            if entry
                .file_name()
                .to_string_lossy()
                .starts_with(&format!("{sha}-"))
            {
                remove_if_there(&entry.path())?;
            }
        }
        Ok(())
    }

    /// The file of a stored pattern (it may not be here).
    pub fn pattern_file(&self, sha256: &str) -> std::io::Result<PathBuf> {
        Ok(self.pattern_path(&safe(sha256)?))
    }

    /// Where the PNG render of a pattern (one page, or all) at a resolution is cached.
    pub fn render_path(
        &self,
        sha256: &str,
        page: Option<usize>,
        dpi: f64,
    ) -> std::io::Result<PathBuf> {
        let page = page.map_or("all".to_string(), |p| p.to_string());
        Ok(self.root.join("renders").join(format!(
            "{}-{page}-{}.png",
            safe(sha256)?,
            dpi.to_bits()
        )))
    }

    fn stream_into_place(
        &self,
        tmp: &Path,
        write: impl FnOnce(&mut dyn Write) -> std::io::Result<()>,
    ) -> std::io::Result<String> {
        let mut out = Hashing {
            inner: std::io::BufWriter::with_capacity(1 << 16, std::fs::File::create(tmp)?),
            hash: Sha256::new(),
        };
        write(&mut out)?;
        let file = out.inner.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        let sha = hex::encode(out.hash.finalize());
        let path = self.pattern_path(&sha);
        if path.exists() {
            std::fs::remove_file(tmp)?;
            return Ok(sha);
        }
        std::fs::rename(tmp, &path)?;
        if let Some(dir) = path.parent() {
            std::fs::File::open(dir)?.sync_all()?;
        }
        Ok(sha)
    }

    /// The text of a stored pattern.
    pub fn pattern(&self, sha256: &str) -> std::io::Result<String> {
        std::fs::read_to_string(self.pattern_path(&safe(sha256)?))
    }

    /// Writes to a temporary file and renames it into place, so the file is either whole or absent after a
    /// crash of the process. With `durable`, the file is flushed to disk before the rename and the directory
    /// after it, so that holds after a power cut too.
    fn write_atomically(&self, path: &Path, bytes: &[u8], durable: bool) -> std::io::Result<()> {
        let tmp = tempfile_in(&self.root.join("tmp"))?;
        {
            let mut f = std::fs::File::create(&tmp)?;
            f.write_all(bytes)?;
            if durable {
                f.sync_all()?;
            }
        }
        std::fs::rename(&tmp, path)?;
        if durable {
            if let Some(dir) = path.parent() {
                std::fs::File::open(dir)?.sync_all()?;
            }
        }
        Ok(())
    }
}

/// A writer that hashes what it passes on.
struct Hashing<W> {
    inner: W,
    hash: Sha256,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.hash.update(&buf[..n]);
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Takes the group's write and every permission of others off a file or directory.
pub fn private(path: &Path) -> std::io::Result<()> {
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(path)?.permissions().mode();
    let wanted = mode & !0o027;
    if wanted != mode {
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(wanted))?;
    }
    Ok(())
}

fn remove_if_there(path: &Path) -> std::io::Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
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
    fn a_damaged_upload_is_refused_on_reading_and_rewritten_by_a_new_submission() {
        let dir = tempfile::tempdir().unwrap();
        let files = Files::open(dir.path()).unwrap();
        let sha = files.put_upload(b"v 0 0 0\nv 1 0 0\n").unwrap();
        // What a power cut can leave of a file not yet written back: a short one.
        std::fs::write(dir.path().join("uploads").join(&sha), b"v 0 0").unwrap();
        let err = files.upload(&sha).unwrap_err();
        assert_eq!(err.kind(), std::io::ErrorKind::InvalidData);
        assert!(err.to_string().contains("submit the mesh again"), "{err}");
        assert_eq!(files.put_upload(b"v 0 0 0\nv 1 0 0\n").unwrap(), sha);
        assert_eq!(files.upload(&sha).unwrap(), b"v 0 0 0\nv 1 0 0\n");
    }

    #[test]
    fn a_streamed_pattern_is_stored_as_its_text_would_be_and_a_failed_one_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let files = Files::open(dir.path()).unwrap();
        let text = "{\n  \"schema\": \"foldmold.pattern/1\"\n}";
        let streamed = files
            .write_pattern(|w| {
                // In pieces, as a serializer writes.
                for piece in text.as_bytes().chunks(3) {
                    w.write_all(piece)?;
                }
                Ok(())
            })
            .unwrap();
        assert_eq!(streamed, sha256_hex(text.as_bytes()));
        assert_eq!(files.pattern(&streamed).unwrap(), text);
        // The same document again, streamed or whole: one file.
        assert_eq!(
            files
                .write_pattern(|w| w.write_all(text.as_bytes()))
                .unwrap(),
            streamed
        );
        assert_eq!(files.put_pattern(text).unwrap(), streamed);
        assert_eq!(
            std::fs::read_dir(dir.path().join("patterns"))
                .unwrap()
                .count(),
            1
        );
        let err = files
            .write_pattern(|w| {
                w.write_all(b"{ half a docu")?;
                Err(std::io::Error::other("disk full"))
            })
            .unwrap_err();
        assert_eq!(err.to_string(), "disk full");
        assert_eq!(
            std::fs::read_dir(dir.path().join("tmp")).unwrap().count(),
            0,
            "no temporary file is left"
        );
        assert_eq!(
            std::fs::read_dir(dir.path().join("patterns"))
                .unwrap()
                .count(),
            1
        );
    }

    #[test]
    fn the_data_directory_is_not_readable_by_others_whatever_the_umask() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path().join("data");
        std::fs::create_dir(&root).unwrap();
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o777)).unwrap();
        Files::open(&root).unwrap();
        let mode = std::fs::metadata(&root).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o750);
    }

    #[test]
    fn a_path_that_is_not_a_hash_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        let files = Files::open(dir.path()).unwrap();
        assert!(files.pattern("../../etc/passwd").is_err());
    }
}
