//! Files only inside the working directory.
//!
//! Every path a client sends is relative to the working directory `DIR` and is checked
//! twice: lexically ([`check_relative`]: no absolute paths, no `..`, no `%`-encoded or
//! backslash variants, no control characters) and after resolution (for a read, the real path
//! of the file as opened, read back from its descriptor; for a write, the canonical parent),
//! so that neither `../x`, `%2e%2e%2fx` nor a symlink pointing out of `DIR` reaches a file
//! outside it.

use std::path::{Component, Path, PathBuf};

use crate::error::{ApiError, ApiResult};

/// The working directory, canonical.
#[derive(Clone, Debug)]
pub struct Root {
    dir: PathBuf,
}

/// Where the open file `f` really is: on Linux read from the descriptor itself
/// (`/proc/self/fd`), so that it names what was opened; elsewhere the canonical `path`.
fn opened_path(f: &std::fs::File, path: &Path) -> std::io::Result<PathBuf> {
    #[cfg(target_os = "linux")]
    {
        use std::os::fd::AsRawFd;
        if let Ok(p) = std::fs::read_link(format!("/proc/self/fd/{}", f.as_raw_fd())) {
            return Ok(p);
        }
    }
    let _ = f;
    path.canonicalize()
}

/// Longest file or directory name, bytes (the limit of Linux and macOS file systems).
pub const MAX_NAME_LEN: usize = 255;

/// Longest accepted relative path, bytes.
pub const MAX_PATH_LEN: usize = 1024;

/// Checks a client-supplied relative path lexically; returns it as a [`PathBuf`].
///
/// # Errors
/// 403 for absolute paths, `..`, `%` (percent-encoded variants), backslashes, NUL or control
/// characters; 400 for an empty or too long path.
pub fn check_relative(rel: &str) -> ApiResult<PathBuf> {
    if rel.is_empty() {
        return Err(ApiError::bad(
            "the path is empty; give a path relative to the working directory",
        ));
    }
    if rel.len() > MAX_PATH_LEN {
        return Err(ApiError::bad(format!(
            "the path is longer than {MAX_PATH_LEN} bytes"
        )));
    }
    let refuse = |why: &str| {
        Err(ApiError::forbidden(format!(
            "path {rel:?}: {why}; give a path inside the working directory"
        )))
    };
    if rel.chars().any(|c| c.is_control()) {
        return refuse("contains a control character");
    }
    if rel.contains('%') {
        return refuse("contains '%' (percent-encoded paths are not accepted)");
    }
    if rel.contains('\\') {
        return refuse("contains a backslash");
    }
    if rel.starts_with('/') || rel.starts_with('~') || (rel.len() >= 2 && rel.as_bytes()[1] == b':')
    {
        return refuse("is absolute");
    }
    let p = PathBuf::from(rel);
    for c in p.components() {
        match c {
            Component::Normal(n) if n.len() > MAX_NAME_LEN => {
                return Err(ApiError::bad(format!(
                    "a name in the path is {} bytes long; at most {MAX_NAME_LEN} are allowed",
                    n.len()
                )))
            }
            Component::Normal(_) | Component::CurDir => {}
            Component::ParentDir => return refuse("contains '..'"),
            Component::RootDir | Component::Prefix(_) => return refuse("is absolute"),
        }
    }
    Ok(p)
}

impl Root {
    /// The working directory `dir` (must exist).
    ///
    /// # Errors
    /// The directory does not exist or cannot be resolved.
    pub fn new(dir: &Path) -> std::io::Result<Self> {
        let dir = dir.canonicalize()?;
        if !dir.is_dir() {
            return Err(std::io::Error::other(format!(
                "{}: not a directory",
                dir.display()
            )));
        }
        Ok(Self { dir })
    }

    /// The canonical working directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn inside(&self, canonical: &Path, rel: &str) -> ApiResult<()> {
        if canonical.starts_with(&self.dir) {
            Ok(())
        } else {
            Err(ApiError::forbidden(format!(
                "path {rel:?} resolves outside the working directory (a symlink?); refused"
            )))
        }
    }

    /// Opens and reads the file `rel` (at most `max_bytes`), checking where it lies on the
    /// opened file itself, not on its path beforehand: a symlink swapped in between a check
    /// and the open cannot lead outside the directory. Returns its real path and its bytes.
    ///
    /// # Errors
    /// 403 outside the directory, 404 missing, 400 not a regular file, 413 too large.
    pub fn read(&self, rel: &str, max_bytes: u64) -> ApiResult<(PathBuf, Vec<u8>)> {
        let p = check_relative(rel)?;
        self.read_at(&self.dir.join(p), rel, max_bytes)
    }

    /// [`Root::read`] of `name` relative to `base` (a directory inside the working directory,
    /// such as a spec's).
    ///
    /// # Errors
    /// As [`Root::read`].
    pub fn read_from(
        &self,
        base: &Path,
        name: &str,
        max_bytes: u64,
    ) -> ApiResult<(PathBuf, Vec<u8>)> {
        let p = check_relative(name)?;
        self.read_at(&base.join(p), name, max_bytes)
    }

    fn read_at(&self, full: &Path, rel: &str, max_bytes: u64) -> ApiResult<(PathBuf, Vec<u8>)> {
        use std::io::Read;
        let mut open = std::fs::OpenOptions::new();
        open.read(true);
        // A FIFO without a writer would block the open; regular files ignore the flag.
        #[cfg(unix)]
        std::os::unix::fs::OpenOptionsExt::custom_flags(&mut open, libc::O_NONBLOCK);
        let mut f = open.open(full).map_err(|_| {
            ApiError::not_found(format!("{rel}: no such file in the working directory"))
        })?;
        let real = opened_path(&f, full)
            .map_err(|e| ApiError::internal(format!("{rel}: cannot tell where it lies: {e}")))?;
        self.inside(&real, rel)?;
        let md = f
            .metadata()
            .map_err(|e| ApiError::bad(format!("{rel}: {e}")))?;
        if !md.is_file() {
            return Err(ApiError::bad(format!("{rel}: not a regular file")));
        }
        if md.len() > max_bytes {
            return Err(ApiError::new(
                axum::http::StatusCode::PAYLOAD_TOO_LARGE,
                format!(
                    "{rel}: {} bytes is above the limit of {max_bytes} bytes",
                    md.len()
                ),
            ));
        }
        let mut bytes = Vec::with_capacity(md.len() as usize);
        (&mut f)
            .take(max_bytes + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| ApiError::bad(format!("{rel}: {e}")))?;
        if bytes.len() as u64 > max_bytes {
            return Err(ApiError::new(
                axum::http::StatusCode::PAYLOAD_TOO_LARGE,
                format!("{rel}: above the limit of {max_bytes} bytes"),
            ));
        }
        Ok((real, bytes))
    }

    /// A directory to be (re)written: relative, lexically checked; its parent is created
    /// inside the directory and resolved; an existing target must not be a symlink.
    ///
    /// # Errors
    /// 403 outside the directory; 500 when the parent cannot be created.
    pub fn dir_for_write(&self, rel: &str) -> ApiResult<PathBuf> {
        let p = check_relative(rel)?;
        let full = self.dir.join(&p);
        let name = full
            .file_name()
            .ok_or_else(|| ApiError::bad(format!("path {rel:?} names no directory")))?
            .to_owned();
        let parent = full.parent().unwrap_or(&self.dir).to_path_buf();
        // Resolve the longest existing ancestor first, so that a symlinked ancestor cannot
        // make create_dir_all write outside.
        let mut anc = parent.clone();
        while !anc.exists() {
            anc = anc
                .parent()
                .map(Path::to_path_buf)
                .unwrap_or_else(|| self.dir.clone());
        }
        let canon_anc = anc
            .canonicalize()
            .map_err(|e| ApiError::internal(format!("{rel}: {e}")))?;
        self.inside(&canon_anc, rel)?;
        std::fs::create_dir_all(&parent).map_err(|e| {
            ApiError::internal(format!("{rel}: cannot create the parent directory: {e}"))
        })?;
        let canon_parent = parent
            .canonicalize()
            .map_err(|e| ApiError::internal(format!("{rel}: {e}")))?;
        self.inside(&canon_parent, rel)?;
        let target = canon_parent.join(name);
        if let Ok(md) = std::fs::symlink_metadata(&target) {
            if md.file_type().is_symlink() {
                return Err(ApiError::forbidden(format!("{rel} is a symlink; refused")));
            }
        }
        Ok(target)
    }

    /// The path of `canonical` relative to the working directory, for display.
    pub fn relative(&self, canonical: &Path) -> String {
        canonical
            .strip_prefix(&self.dir)
            .unwrap_or(canonical)
            .to_string_lossy()
            .into_owned()
    }

    /// Image files (png, jpg, jpeg, tif, tiff, bmp) and build specs (`*.toml`) under the
    /// directory, relative, sorted; at most `limit` entries and `depth` levels; symlinks and
    /// hidden entries are skipped.
    pub fn list(&self, depth: usize, limit: usize) -> Vec<(String, &'static str)> {
        let mut out = Vec::new();
        let mut stack = vec![(self.dir.clone(), 0usize)];
        while let Some((d, level)) = stack.pop() {
            let Ok(rd) = std::fs::read_dir(&d) else {
                continue;
            };
            let mut entries: Vec<_> = rd.flatten().collect();
            entries.sort_by_key(|e| e.file_name());
            for e in entries {
                if out.len() >= limit {
                    return out;
                }
                let name = e.file_name().to_string_lossy().into_owned();
                if name.starts_with('.') {
                    continue;
                }
                let Ok(ft) = e.file_type() else { continue };
                if ft.is_symlink() {
                    continue;
                }
                let path = e.path();
                if ft.is_dir() {
                    if level + 1 < depth && name != "node_modules" && name != "target" {
                        stack.push((path, level + 1));
                    }
                    continue;
                }
                let ext = path
                    .extension()
                    .map(|x| x.to_string_lossy().to_ascii_lowercase())
                    .unwrap_or_default();
                let kind = match ext.as_str() {
                    "png" | "jpg" | "jpeg" | "tif" | "tiff" | "bmp" | "webp" => "image",
                    "toml" => "spec",
                    _ => continue,
                };
                out.push((self.relative(&path), kind));
            }
        }
        out.sort();
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn lexical_rules() {
        for bad in [
            "../x",
            "a/../../x",
            "/etc/passwd",
            "%2e%2e%2fx",
            "a\\..\\b",
            "C:/x",
            "~/x",
            "a\0b",
        ] {
            let e = check_relative(bad).unwrap_err();
            assert_eq!(e.status, axum::http::StatusCode::FORBIDDEN, "{bad}");
        }
        assert!(check_relative("").is_err());
        assert_eq!(check_relative("a/b.png").unwrap(), PathBuf::from("a/b.png"));
        assert_eq!(check_relative("./a.png").unwrap(), PathBuf::from("./a.png"));
    }

    #[test]
    fn a_fifo_is_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("pipe.png");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if !made.is_ok_and(|s| s.success()) {
            return; // no mkfifo on this system
        }
        let r = Root::new(dir.path()).unwrap();
        let e = r.read("pipe.png", 1 << 20).unwrap_err();
        assert!(e.message.contains("not a regular file"), "{}", e.message);
    }

    #[test]
    fn symlink_escape_is_refused() {
        let outside = tempfile::tempdir().unwrap();
        std::fs::write(outside.path().join("secret.png"), b"x").unwrap();
        let root = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink(outside.path(), root.path().join("link")).unwrap();
        std::fs::write(root.path().join("ok.png"), b"x").unwrap();
        let r = Root::new(root.path()).unwrap();
        assert!(r.read("ok.png", 1 << 20).is_ok());
        let e = r.read("link/secret.png", 1 << 20).unwrap_err();
        assert_eq!(e.status, axum::http::StatusCode::FORBIDDEN);
        let e = r.dir_for_write("link/session").unwrap_err();
        assert_eq!(e.status, axum::http::StatusCode::FORBIDDEN);
        assert!(!outside.path().join("session").exists());
        assert!(r.list(4, 100).iter().all(|(p, _)| !p.contains("secret")));
    }

    proptest! {
        /// Whatever the string, an accepted path has only normal components.
        #[test]
        fn accepted_paths_stay_inside(s in "[a-z./%\\\\~:]{0,12}") {
            if let Ok(p) = check_relative(&s) {
                prop_assert!(p.components().all(|c| matches!(c, Component::Normal(_) | Component::CurDir)));
            }
        }
    }
}
