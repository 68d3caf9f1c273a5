//! Image folders: which files are images (by extension, case-insensitive) and the one sorted
//! listing every subcommand uses (eval-vision's dataset splits, yolo-convert's E-FPDS folders,
//! pipeline-run's frames), so they agree on what an image is.

use std::path::{Path, PathBuf};

/// The extensions read as images (the `image` crate's png, jpeg, bmp and pnm decoders).
pub const IMAGE_EXTENSIONS: [&str; 6] = ["png", "jpg", "jpeg", "bmp", "ppm", "pgm"];

#[derive(Debug, thiserror::Error)]
#[error("cannot list image folder {}: {source}", dir.display())]
pub struct ListError {
    pub dir: PathBuf,
    pub source: std::io::Error,
}

/// Whether `path` has an image extension.
pub fn is_image(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| IMAGE_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()))
}

/// The image files directly in `dir`, sorted by path.
pub fn list_images(dir: &Path) -> Result<Vec<PathBuf>, ListError> {
    let mut out: Vec<PathBuf> = list_files(dir)?
        .into_iter()
        .filter(|p| is_image(p))
        .collect();
    out.sort();
    Ok(out)
}

/// Every file directly in `dir` (not folders), sorted by path.
pub fn list_files(dir: &Path) -> Result<Vec<PathBuf>, ListError> {
    let entries = std::fs::read_dir(dir).map_err(|source| ListError {
        dir: dir.to_path_buf(),
        source,
    })?;
    let mut out: Vec<PathBuf> = entries
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    out.sort();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_images_sorted_case_insensitively() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["b.PNG", "a.jpg", "c.txt", "d.pgm", "e.ppm", "f.gif"] {
            std::fs::write(dir.path().join(name), b"").unwrap();
        }
        std::fs::create_dir(dir.path().join("sub.png")).unwrap();
        let names: Vec<String> = list_images(dir.path())
            .unwrap()
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(names, ["a.jpg", "b.PNG", "d.pgm", "e.ppm"]);
        assert_eq!(list_files(dir.path()).unwrap().len(), 6);
        let e = list_images(&dir.path().join("missing")).unwrap_err();
        assert!(e.to_string().starts_with("cannot list image folder"));
    }
}
