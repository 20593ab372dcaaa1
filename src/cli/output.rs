//! Output helpers: files written atomically (to a temporary name, then renamed).

use anyhow::{Context, Result};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes one line to stdout (see the `out!` macro).
pub fn print_line(args: std::fmt::Arguments<'_>) -> Result<()> {
    let mut o = std::io::stdout().lock();
    writeln!(o, "{args}")?;
    o.flush()?;
    Ok(())
}

/// Whether an error is stdout closed by the reader (a pipe to `head`, say).
pub fn is_closed_stdout(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// A file being written under a temporary name beside its final path.
pub struct AtomicFile {
    tmp: PathBuf,
    path: PathBuf,
}

impl AtomicFile {
    /// Opens `path.part` for writing.
    pub fn create(path: &Path) -> Result<(Self, BufWriter<File>)> {
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".part");
        let tmp = PathBuf::from(tmp);
        let f = File::create(&tmp).with_context(|| format!("cannot create {}", tmp.display()))?;
        Ok((
            Self {
                tmp,
                path: path.to_path_buf(),
            },
            BufWriter::new(f),
        ))
    }

    /// Moves the finished file into place.
    pub fn commit(self) -> Result<()> {
        std::fs::rename(&self.tmp, &self.path).with_context(|| {
            format!(
                "cannot rename {} to {}",
                self.tmp.display(),
                self.path.display()
            )
        })
    }
}
