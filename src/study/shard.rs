//! Shards of a study (CONTRACT.md, "Shards"): trial k of a study split N ways belongs to shard
//! k mod N, so every shard meets the same mix of trials and the split needs no coordination.
//! A shard's document is the study's document over its own trials, plus its place (`shard`),
//! what the study was (`study`: the command, the whole study's trial count, seed and flags),
//! and what merging needs. [`check_shards`] takes the documents of all N shards, in any order,
//! and refuses a missing, repeated or mismatched one, naming its file.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Which study a shard document is of (its `study.command`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum StudyCommand {
    Simulate,
    Montecarlo,
    Campaign,
}

/// Shard `index` of `count`: the trials `index, index + count, index + 2 count, ...`.
/// Serialised as `[index, count]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "[usize; 2]", into = "[usize; 2]")]
pub struct Shard {
    index: usize,
    count: usize,
}

impl Shard {
    /// The whole study, unsplit.
    pub const WHOLE: Self = Self { index: 0, count: 1 };

    /// Shard `index` of `count` (0 <= index < count).
    pub fn new(index: usize, count: usize) -> Result<Self, ShardError> {
        if index < count {
            Ok(Self { index, count })
        } else {
            Err(ShardError::OutOfRange { index, count })
        }
    }

    pub fn index(self) -> usize {
        self.index
    }

    pub fn count(self) -> usize {
        self.count
    }

    /// Whether trial `trial` is this shard's.
    pub fn owns(self, trial: usize) -> bool {
        trial % self.count == self.index
    }

    /// This shard's trials of a study of `trials`, in order.
    pub fn trials(self, trials: usize) -> impl Iterator<Item = usize> {
        (self.index..trials).step_by(self.count)
    }

    /// How many of a study's `trials` are this shard's.
    pub fn share(self, trials: usize) -> usize {
        trials.saturating_sub(self.index).div_ceil(self.count)
    }

    pub fn is_whole(self) -> bool {
        self.count == 1
    }
}

impl TryFrom<[usize; 2]> for Shard {
    type Error = ShardError;

    fn try_from([index, count]: [usize; 2]) -> Result<Self, Self::Error> {
        Self::new(index, count)
    }
}

impl From<Shard> for [usize; 2] {
    fn from(shard: Shard) -> Self {
        [shard.index, shard.count]
    }
}

impl std::str::FromStr for Shard {
    type Err = ShardError;

    /// `I/N`, as `--shard` takes it.
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let malformed = || ShardError::Malformed(text.to_owned());
        let (index, count) = text.split_once('/').ok_or_else(malformed)?;
        let index = index.trim().parse().map_err(|_| malformed())?;
        let count = count.trim().parse().map_err(|_| malformed())?;
        Self::new(index, count)
    }
}

/// Why shards cannot be made or merged.
#[derive(Debug, thiserror::Error)]
pub enum ShardError {
    /// `--shard` is not `I/N`.
    #[error("`{0}` is not a shard: expected I/N, such as 0/4")]
    Malformed(String),
    /// The index is not below the count (or the count is 0).
    #[error("shard {index}/{count} does not exist: the index must be below the count")]
    OutOfRange { index: usize, count: usize },
    /// A file could not be read.
    #[error("cannot read {}: {cause}", path.display())]
    Read {
        path: PathBuf,
        cause: std::io::Error,
    },
    /// A file is not a shard document of a study (a field missing or of the wrong type).
    #[error("{} is not a shard document: {cause}", path.display())]
    NotAShard {
        path: PathBuf,
        cause: serde_json::Error,
    },
    /// No file was given.
    #[error("no shard documents to merge")]
    Nothing,
    /// A shard of another study: another command, seed, trial count or flags.
    #[error("{} is a shard of another study than {}: its `{field}` differs", path.display(), first.display())]
    Mismatched {
        path: PathBuf,
        first: PathBuf,
        field: String,
    },
    /// The same shard given twice.
    #[error("{} repeats shard {index}/{count}, already given by {}", path.display(), first.display())]
    Repeated {
        path: PathBuf,
        first: PathBuf,
        index: usize,
        count: usize,
    },
    /// A shard document whose records are not its shard's trials (cut short or edited).
    #[error("{}: its trial records ({found}) are not the trials of shard {index}/{count} ({expected})", path.display())]
    WrongTrials {
        path: PathBuf,
        index: usize,
        count: usize,
        expected: usize,
        found: usize,
    },
    /// Shards missing from the set.
    #[error("shards {missing:?} of {count} are missing (given: {})", given.join(", "))]
    Missing {
        missing: Vec<usize>,
        count: usize,
        given: Vec<String>,
    },
}

/// What every shard document carries besides its study's own fields.
#[derive(Debug, Clone, Deserialize)]
pub struct ShardHeader {
    pub shard: Shard,
    /// The study's identity: command, the whole study's trials, seed and flags.
    pub study: serde_json::Map<String, serde_json::Value>,
    pub elapsed_s: f64,
}

/// A shard document read from a file.
#[derive(Debug, Clone)]
pub struct ShardFile {
    pub path: PathBuf,
    /// The study's command (`study.command`).
    pub command: StudyCommand,
    pub header: ShardHeader,
    pub document: serde_json::Value,
}

impl ShardFile {
    /// Reads and parses `path`.
    pub fn read(path: &Path) -> Result<Self, ShardError> {
        let bytes = std::fs::read(path).map_err(|cause| ShardError::Read {
            path: path.to_owned(),
            cause,
        })?;
        Self::from_bytes(path, &bytes)
    }

    /// Parses the shard document `path` holds `bytes`.
    pub fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Self, ShardError> {
        let not_a_shard = |cause| ShardError::NotAShard {
            path: path.to_owned(),
            cause,
        };
        let document: serde_json::Value = serde_json::from_slice(bytes).map_err(not_a_shard)?;
        let header = ShardHeader::deserialize(&document).map_err(not_a_shard)?;
        let command = header.study.get("command").cloned().unwrap_or_default();
        let command = StudyCommand::deserialize(command).map_err(not_a_shard)?;
        Ok(Self {
            path: path.to_owned(),
            command,
            header,
            document,
        })
    }

    /// The part of the document merging needs, as `T`.
    pub fn parse<T: serde::de::DeserializeOwned>(&self) -> Result<T, ShardError> {
        T::deserialize(&self.document).map_err(|cause| ShardError::NotAShard {
            path: self.path.clone(),
            cause,
        })
    }
}

/// Checks that `files` are all N shards of one study, each once, and returns them in shard
/// order.
pub fn check_shards(mut files: Vec<ShardFile>) -> Result<Vec<ShardFile>, ShardError> {
    let first = files.first().ok_or(ShardError::Nothing)?.clone();
    let count = first.header.shard.count();
    for file in &files[1..] {
        let mismatch = |field: &str| ShardError::Mismatched {
            path: file.path.clone(),
            first: first.path.clone(),
            field: field.to_owned(),
        };
        if file.header.shard.count() != count {
            return Err(mismatch("shard"));
        }
        let mine = &file.header.study;
        let theirs = &first.header.study;
        let differing = mine
            .keys()
            .chain(theirs.keys())
            .find(|key| mine.get(*key) != theirs.get(*key));
        if let Some(field) = differing {
            return Err(mismatch(&format!("study.{field}")));
        }
    }
    files.sort_by_key(|file| file.header.shard.index());
    for pair in files.windows(2) {
        if pair[0].header.shard == pair[1].header.shard {
            return Err(ShardError::Repeated {
                path: pair[1].path.clone(),
                first: pair[0].path.clone(),
                index: pair[1].header.shard.index(),
                count,
            });
        }
    }
    if files.len() < count {
        let given: Vec<usize> = files.iter().map(|f| f.header.shard.index()).collect();
        return Err(ShardError::Missing {
            missing: (0..count).filter(|i| !given.contains(i)).collect(),
            count,
            given: files.iter().map(|f| f.path.display().to_string()).collect(),
        });
    }
    Ok(files)
}

/// The part of each shard document that its kind's merge reads, in shard order; at least one.
pub fn parse_all<T: serde::de::DeserializeOwned>(
    files: &[ShardFile],
) -> Result<Vec<T>, ShardError> {
    if files.is_empty() {
        return Err(ShardError::Nothing);
    }
    files.iter().map(ShardFile::parse).collect()
}

/// A shard's document as it is printed: the study's own document over the shard's trials, the
/// shard's place, the study's identity, and what merging needs (its fields flattened in).
#[derive(Debug, Serialize)]
pub struct ShardDocument<'a, D, S, M> {
    #[serde(flatten)]
    pub document: &'a D,
    pub shard: Shard,
    pub study: &'a S,
    #[serde(flatten)]
    pub merge: M,
}

/// Checks that `file`'s records are of exactly its shard's trials of a study of `trials`, in
/// order (a document cut short or edited is refused, naming the file).
pub fn check_trials(
    file: &ShardFile,
    recorded: impl Iterator<Item = usize>,
    trials: usize,
) -> Result<(), ShardError> {
    let shard = file.header.shard;
    let expected: Vec<usize> = shard.trials(trials).collect();
    let found: Vec<usize> = recorded.collect();
    if found == expected {
        return Ok(());
    }
    Err(ShardError::WrongTrials {
        path: file.path.clone(),
        index: shard.index(),
        count: shard.count(),
        expected: expected.len(),
        found: found.len(),
    })
}

/// Trials run in parallel before they are handed on: what a study holds at once.
const TRIALS_PER_BATCH: usize = 256;

/// Runs `run` on each of shard `shard`'s trials of a study of `trials`, in parallel on the
/// current rayon pool, and hands each result to `keep` in trial order, a batch at a time: what is
/// kept does not depend on the thread count, and a long study holds one batch at most.
/// `progress()` is called per trial.
pub fn run_in_order<T: Send>(
    shard: Shard,
    trials: usize,
    run: impl Fn(usize) -> T + Sync,
    progress: &(dyn Fn() + Sync),
    mut keep: impl FnMut(T),
) {
    use rayon::prelude::*;
    let mine: Vec<usize> = shard.trials(trials).collect();
    for batch in mine.chunks(TRIALS_PER_BATCH) {
        let results: Vec<T> = batch
            .par_iter()
            .map(|&trial| {
                let result = run(trial);
                progress();
                result
            })
            .collect();
        results.into_iter().for_each(&mut keep);
    }
}

/// The shards' summed host time, seconds (the merged document's `elapsed_s`).
pub fn total_elapsed_s(files: &[ShardFile]) -> f64 {
    files.iter().map(|file| file.header.elapsed_s).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_trial_belongs_to_exactly_one_shard() {
        let shards: Vec<Shard> = (0..3).map(|i| Shard::new(i, 3).unwrap()).collect();
        for trial in 0..100 {
            assert_eq!(shards.iter().filter(|s| s.owns(trial)).count(), 1);
        }
        let shares: Vec<usize> = shards.iter().map(|s| s.share(10)).collect();
        assert_eq!(shares, [4, 3, 3]);
        let listed: Vec<usize> = shards[1].trials(10).collect();
        assert_eq!(listed, [1, 4, 7]);
        assert_eq!(Shard::new(5, 8).unwrap().share(3), 0);
    }

    #[test]
    fn a_shard_is_parsed_from_i_slash_n_and_refused_outside_its_count() {
        assert_eq!("2/4".parse::<Shard>().unwrap(), Shard::new(2, 4).unwrap());
        assert!(matches!(
            "4/4".parse::<Shard>(),
            Err(ShardError::OutOfRange { .. })
        ));
        assert!(matches!(
            "0/0".parse::<Shard>(),
            Err(ShardError::OutOfRange { .. })
        ));
        assert!(matches!(
            "2".parse::<Shard>(),
            Err(ShardError::Malformed(_))
        ));
        assert!(serde_json::from_str::<Shard>("[3, 2]").is_err());
        assert_eq!(serde_json::to_string(&Shard::WHOLE).unwrap(), "[0,1]");
    }
}
