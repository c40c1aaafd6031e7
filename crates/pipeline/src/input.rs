//! Reading the text inputs (spec.toml, model.json, features.json, scenario files): regular
//! files only (a FIFO without a writer would block forever, `/dev/zero` would be read until
//! memory runs out), at most [`MAX_TEXT_BYTES`], with a UTF-8 byte-order mark dropped (editors
//! on Windows write one; the parsers take it for a stray character).

use std::io::Read;
use std::path::Path;

use crate::error::{Error, Result};

/// The largest text input, bytes: a model.json of a 4096² slice at the finest sampling is
/// about 30 MB.
pub const MAX_TEXT_BYTES: u64 = 256 * 1024 * 1024;

/// The bytes of the input file `path` (a text file or a surface), read under the checks of
/// [`read_text`] but for the encoding.
///
/// # Errors
/// As [`read_text`].
pub fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    let meta = std::fs::metadata(path).map_err(|e| Error::read(path, e))?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a directory"
        } else {
            "not a regular file (a device, FIFO or socket)"
        };
        return Err(Error::Usage(format!("{}: is {what}", path.display())));
    }
    if meta.len() > MAX_TEXT_BYTES {
        return Err(Error::Usage(format!(
            "{}: is {} MB, larger than any eyeforge input ({} MB at most)",
            path.display(),
            meta.len() / (1024 * 1024),
            MAX_TEXT_BYTES / (1024 * 1024)
        )));
    }
    let file = std::fs::File::open(path).map_err(|e| Error::read(path, e))?;
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    // The cap holds even if the file grows while it is read.
    file.take(MAX_TEXT_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| Error::read(path, e))?;
    if bytes.len() as u64 > MAX_TEXT_BYTES {
        return Err(Error::Usage(format!(
            "{}: grew past {} MB while it was read",
            path.display(),
            MAX_TEXT_BYTES / (1024 * 1024)
        )));
    }
    Ok(bytes)
}

/// `bytes` without a leading UTF-8 byte-order mark.
pub fn strip_bom(bytes: &[u8]) -> &[u8] {
    bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes)
}

/// The text of the input file `path`.
///
/// # Errors
/// [`Error::Read`] when it cannot be opened or read (missing, no permission); [`Error::Usage`]
/// naming it when it is not a regular file, larger than [`MAX_TEXT_BYTES`], or not UTF-8.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = read_bytes(path)?;
    String::from_utf8(strip_bom(&bytes).to_vec()).map_err(|e| {
        Error::Usage(format!(
            "{}: is not UTF-8 text (invalid byte at offset {})",
            path.display(),
            e.utf8_error().valid_up_to()
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_bom_is_dropped_and_non_files_refused() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.json");
        std::fs::write(&p, b"\xEF\xBB\xBF{\"a\": 1}").unwrap();
        assert_eq!(read_text(&p).unwrap(), "{\"a\": 1}");
        let e = read_text(dir.path()).unwrap_err();
        assert!(
            e.to_string().contains("is a directory") && e.is_bad_input(),
            "{e}"
        );
        std::fs::write(&p, b"\xff\xfe{}").unwrap();
        let e = read_text(&p).unwrap_err().to_string();
        assert!(e.contains("not UTF-8 text"), "{e}");
        assert!(read_text(&dir.path().join("missing"))
            .unwrap_err()
            .is_bad_input());
    }

    /// A FIFO with no writer is refused at once instead of blocking; so is /dev/zero.
    #[cfg(target_os = "linux")]
    #[test]
    fn a_fifo_and_a_device_are_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("spec.toml");
        let ok = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .is_ok_and(|s| s.success());
        if ok {
            let e = read_text(&fifo).unwrap_err().to_string();
            assert!(e.contains("not a regular file"), "{e}");
        }
        let e = read_text(Path::new("/dev/zero")).unwrap_err().to_string();
        assert!(e.contains("not a regular file"), "{e}");
    }
}
