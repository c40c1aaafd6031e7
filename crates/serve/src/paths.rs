//! Files only inside the working directory.
//!
//! Every path a client sends is relative to the working directory `DIR` and is checked
//! twice: lexically ([`check_relative`]: no absolute paths, no `..`, no `%`-encoded or
//! backslash variants, no control characters) and after resolution (the canonical path,
//! symlinks followed, must lie inside the canonical `DIR`), so that neither `../x`,
//! `%2e%2e%2fx` nor a symlink pointing out of `DIR` reaches a file outside it.

use std::path::{Component, Path, PathBuf};

use crate::error::{ApiError, ApiResult};

/// The working directory, canonical.
#[derive(Clone, Debug)]
pub struct Root {
    dir: PathBuf,
}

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

    /// An existing file inside the directory, canonical (symlinks resolved and checked).
    ///
    /// # Errors
    /// 403 outside the directory, 404 missing.
    pub fn existing_file(&self, rel: &str) -> ApiResult<PathBuf> {
        let p = check_relative(rel)?;
        let full = self.dir.join(p);
        let canon = full.canonicalize().map_err(|_| {
            ApiError::not_found(format!("{rel}: no such file in the working directory"))
        })?;
        self.inside(&canon, rel)?;
        if !canon.is_file() {
            return Err(ApiError::bad(format!("{rel}: not a file")));
        }
        Ok(canon)
    }

    /// A file `name` inside `base` (an already resolved path inside the directory), as a
    /// spec names its image: relative, lexically checked, canonical and inside the directory.
    ///
    /// # Errors
    /// As [`Root::existing_file`].
    pub fn existing_file_from(&self, base: &Path, name: &str) -> ApiResult<PathBuf> {
        let p = check_relative(name)?;
        let canon = base
            .join(p)
            .canonicalize()
            .map_err(|_| ApiError::not_found(format!("{name}: no such file next to the spec")))?;
        self.inside(&canon, name)?;
        Ok(canon)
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
    fn symlink_escape_is_refused() {
        let outside = tempfile::tempdir().unwrap();
        std::fs::write(outside.path().join("secret.png"), b"x").unwrap();
        let root = tempfile::tempdir().unwrap();
        std::os::unix::fs::symlink(outside.path(), root.path().join("link")).unwrap();
        std::fs::write(root.path().join("ok.png"), b"x").unwrap();
        let r = Root::new(root.path()).unwrap();
        assert!(r.existing_file("ok.png").is_ok());
        let e = r.existing_file("link/secret.png").unwrap_err();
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
