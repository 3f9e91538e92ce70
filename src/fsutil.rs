//! Safe output files: written under a temporary name beside the target and renamed into place
//! only when complete, so an interrupted or failed write never leaves a partial file under the
//! final name, and an existing file is never replaced unless the caller allows it.
//!
//! Not here: any format; this only moves bytes.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::{Error, Result};

/// What to do when the target already exists.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Overwrite {
    #[default]
    Refuse,
    Replace,
}

/// A file being written; call [`AtomicFile::commit`] to publish it. Dropping it uncommitted
/// removes the temporary file and leaves any previous file at the target untouched.
pub struct AtomicFile {
    target: PathBuf,
    temp: PathBuf,
    writer: Option<BufWriter<File>>,
    committed: bool,
}

impl AtomicFile {
    pub fn create(target: impl AsRef<Path>, overwrite: Overwrite) -> Result<Self> {
        let target = target.as_ref().to_path_buf();
        if overwrite == Overwrite::Refuse && target.exists() {
            return Err(Error::WouldOverwrite { path: target });
        }
        if let Some(parent) = target.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(|source| Error::Io {
                what: "cannot create the folder",
                path: parent.to_path_buf(),
                cause: source,
            })?;
        }
        let name = target.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let temp = target.with_file_name(format!(".{name}.partial-{}", std::process::id()));
        let file = File::create(&temp).map_err(|source| Error::Io {
            what: "cannot create",
            path: temp.clone(),
            cause: source,
        })?;
        Ok(Self { target, temp, writer: Some(BufWriter::new(file)), committed: false })
    }

    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Flushes, syncs and renames the file into place. On failure the temporary file is removed
    /// (by drop) and the target keeps its previous content.
    pub fn commit(mut self) -> Result<()> {
        let writer = self.writer.take().expect("writer is present until commit");
        let write_error = |source| Error::Io { what: "cannot write", path: self.temp.clone(), cause: source };
        let file = writer.into_inner().map_err(|e| write_error(e.into_error()))?;
        file.sync_all().map_err(write_error)?;
        std::fs::rename(&self.temp, &self.target).map_err(|source| Error::Io {
            what: "cannot move the finished file to",
            path: self.target.clone(),
            cause: source,
        })?;
        self.committed = true;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.writer.as_mut().expect("writer is present until commit").write(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.writer.as_mut().expect("writer is present until commit").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.committed {
            drop(self.writer.take());
            let _ = std::fs::remove_file(&self.temp);
        }
    }
}
