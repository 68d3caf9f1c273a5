//! The SisFall dataset on disk (Section "Dataset"): one folder per subject, one text file per
//! trial. Finds the trial files and turns each into a preprocessed [`Trial`].

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::catalog::{self, NameError, TrialName};
use super::parse::{COLUMNS, ParseError};
use super::prep::{Preprocessing, ProcessedTrial, process_trial};
use super::signal::SignalError;
use crate::io::InputFile;

/// A folder of the dataset that could not be listed.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    #[error("cannot read the SisFall folder {}", path.display())]
    Root {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot read {}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot list {}", path.display())]
    List {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// Why one trial file is unusable.
#[derive(Debug, thiserror::Error)]
pub enum TrialError {
    #[error("cannot read {}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("bad SisFall file {}", path.display())]
    Bad { path: PathBuf, source: BadTrial },
}

/// What is wrong inside a trial file (its name, its lines, or its length for the chain).
#[derive(Debug, thiserror::Error)]
pub enum BadTrial {
    #[error(transparent)]
    Name(#[from] NameError),
    #[error(transparent)]
    Parse(#[from] ParseError),
    #[error(transparent)]
    Signal(#[from] SignalError),
}

/// A trial file found under the input root.
#[derive(Debug, Clone)]
pub struct TrialFile {
    pub path: PathBuf,
    /// Path relative to the root, for messages and the manifest ("SA01/F01_SA01_R01.txt").
    pub rel: String,
    pub folder_subject: String,
}

/// One trial after preprocessing.
#[derive(Debug, Clone)]
pub struct Trial {
    pub name: TrialName,
    /// The subject in the file name, when it differs from the folder's.
    pub name_subject: Option<String>,
    pub raw_rows: usize,
    pub processed: ProcessedTrial,
}

impl Trial {
    /// The file as the dataset names it ("SA15/D17_SE15_R01.txt"), under its subject's folder.
    pub fn file(&self) -> String {
        format!(
            "{}/{}_{}_{}.txt",
            self.name.subject,
            self.name.activity.code,
            self.name_subject.as_deref().unwrap_or(&self.name.subject),
            self.name.trial
        )
    }
}

fn sorted_entries(dir: &Path, root: bool) -> Result<Vec<std::fs::DirEntry>, SourceError> {
    let path = || dir.to_path_buf();
    let entries = std::fs::read_dir(dir).map_err(|source| match root {
        true => SourceError::Root {
            path: path(),
            source,
        },
        false => SourceError::Read {
            path: path(),
            source,
        },
    })?;
    let mut entries: Vec<_> =
        entries
            .collect::<std::io::Result<_>>()
            .map_err(|source| SourceError::List {
                path: path(),
                source,
            })?;
    entries.sort_by_key(|e| e.file_name());
    Ok(entries)
}

/// Lists the trial files (every non-hidden folder of the root is a subject folder), and the
/// files beside them that are not trials.
pub fn find_trials(root: &Path) -> Result<(Vec<TrialFile>, Vec<String>), SourceError> {
    let mut files = Vec::new();
    let mut ignored = Vec::new();
    for e in sorted_entries(root, true)? {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.starts_with('.') || !e.path().is_dir() {
            continue;
        }
        for f in sorted_entries(&e.path(), false)? {
            let fname = f.file_name().to_string_lossy().into_owned();
            let rel = format!("{name}/{fname}");
            if fname.starts_with('.') {
                continue;
            }
            if !fname.ends_with(".txt") || !f.path().is_file() {
                ignored.push(rel);
                continue;
            }
            files.push(TrialFile {
                path: f.path(),
                rel,
                folder_subject: name.clone(),
            });
        }
    }
    Ok((files, ignored))
}

/// Per-thread buffers reused from file to file (no allocation, and no fresh pages to fault
/// in, per file).
#[derive(Default)]
struct Buffers {
    bytes: Vec<u8>,
    raw: Vec<[i32; COLUMNS]>,
}

fn read_into(path: &Path, bytes: &mut Vec<u8>) -> std::io::Result<()> {
    use std::io::Read;
    bytes.clear();
    std::fs::File::open(path)?.read_to_end(bytes)?;
    Ok(())
}

/// Reads, checks, hashes and preprocesses one trial file (hashing and parsing while its bytes
/// are in cache).
fn load_trial(
    f: &TrialFile,
    p: &Preprocessing,
    buffers: &mut Buffers,
) -> (Option<InputFile>, Result<Trial, TrialError>) {
    let Buffers { bytes, raw } = buffers;
    if let Err(source) = read_into(&f.path, bytes) {
        let path = f.path.clone();
        return (None, Err(TrialError::Read { path, source }));
    }
    let input = InputFile::from_bytes(&f.path, bytes);
    let result = (|| {
        let file_name = f.path.file_name().unwrap_or_default().to_string_lossy();
        let mut name = catalog::parse_trial_name(&file_name)?;
        let folder_age = catalog::subject_age_group(&f.folder_subject)
            .ok_or_else(|| NameError::UnknownSubject(f.folder_subject.clone()))?;
        // The real dataset has SA15/D17_SE15_R0*.txt: SA15's car trials (SA15 has no others,
        // and SE15/ has its own, different, D17 files), so the folder names the subject.
        let name_subject = (name.subject != f.folder_subject).then(|| {
            let s = std::mem::replace(&mut name.subject, f.folder_subject.clone());
            name.age_group = folder_age;
            s
        });
        p.parse(bytes, raw)?;
        let processed = process_trial(raw, name.activity.is_fall(), p)?;
        Ok::<_, BadTrial>(Trial {
            name,
            name_subject,
            raw_rows: raw.len(),
            processed,
        })
    })()
    .map_err(|source| TrialError::Bad {
        path: f.path.clone(),
        source,
    });
    (Some(input), result)
}

/// Loads every file in parallel, in the order given; `progress` is called once per file.
/// Each file's hash is returned when it could be read, its trial when it is usable.
pub fn load_trials(
    files: &[TrialFile],
    p: &Preprocessing,
    progress: impl Fn() + Sync,
) -> Vec<(Option<InputFile>, Result<Trial, TrialError>)> {
    files
        .par_iter()
        .map_init(Buffers::default, |buffers, f| {
            let r = load_trial(f, p, buffers);
            progress();
            r
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial_text(rows: usize) -> String {
        (0..rows)
            .map(|i| format!("{i},1,2,3,4,5,6,7,8;\n"))
            .collect()
    }

    #[test]
    fn finds_trials_in_subject_folders_and_loads_them_in_order() {
        let root = tempfile::tempdir().unwrap();
        let write = |rel: &str, text: &str| {
            let p = root.path().join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        };
        write("SA01/F01_SA01_R01.txt", &trial_text(400));
        write("SA01/D01_SA01_R01.txt", &trial_text(400));
        write("SA01/notes.csv", "x");
        write("SA15/D17_SE15_R01.txt", &trial_text(400));
        write("SA02/D01_SA02_R01.txt", "1,2;\n");
        write("Readme.txt", "beside the folders");
        let (files, ignored) = find_trials(root.path()).unwrap();
        let rel: Vec<&str> = files.iter().map(|f| f.rel.as_str()).collect();
        assert_eq!(
            rel,
            [
                "SA01/D01_SA01_R01.txt",
                "SA01/F01_SA01_R01.txt",
                "SA02/D01_SA02_R01.txt",
                "SA15/D17_SE15_R01.txt"
            ]
        );
        assert_eq!(ignored, ["SA01/notes.csv"]);
        let calls = std::sync::atomic::AtomicUsize::new(0);
        let loaded = load_trials(&files, &Preprocessing::paper(), || {
            calls.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        });
        assert_eq!(calls.into_inner(), 4);
        assert!(loaded.iter().all(|(input, _)| input.is_some()));
        let ok = loaded[0].1.as_ref().unwrap();
        assert_eq!((ok.raw_rows, ok.processed.series.len()), (400, 40));
        let bad = loaded[2].1.as_ref().unwrap_err();
        assert!(bad.to_string().starts_with("bad SisFall file"), "{bad}");
        let moved = loaded[3].1.as_ref().unwrap();
        assert_eq!(moved.name.subject, "SA15");
        assert_eq!(moved.name_subject.as_deref(), Some("SE15"));
        assert_eq!(moved.file(), "SA15/D17_SE15_R01.txt");
    }

    #[test]
    fn a_missing_root_is_named() {
        let err = find_trials(Path::new("/no/such/sisfall")).unwrap_err();
        assert_eq!(
            err.to_string(),
            "cannot read the SisFall folder /no/such/sisfall"
        );
    }
}
