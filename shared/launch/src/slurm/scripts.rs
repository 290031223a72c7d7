//! The batch scripts a submission writes into `DIR/slurm/`: one for the
//! shards (an array task runs shard `$SLURM_ARRAY_TASK_ID`) and one for the
//! merge. They are plain files, so what runs can be read, and run by hand.

use super::state::Submission;
use crate::{bad_input, Failure};
use std::path::Path;

/// The folder of the scripts and the jobs' logs.
pub const SCRIPTS: &str = "slurm";
/// The array job's script, in [`SCRIPTS`].
pub const SHARD_SCRIPT: &str = "shard.sh";
/// The merge job's script, in [`SCRIPTS`].
pub const MERGE_SCRIPT: &str = "merge.sh";
/// The merged result; the merge writes `MERGED.partial` and renames it, so
/// `merged/` exists only whole.
pub const MERGED: &str = "merged";

/// Shard `k`'s folder.
pub fn shard_dir(dir: &Path, k: u32) -> std::path::PathBuf {
    dir.join(format!("shard-{k}"))
}

/// `word` quoted for bash; a NUL byte cannot be, and is bad input.
pub fn quote(word: &str) -> Result<String, Failure> {
    shlex::try_quote(word)
        .map(|q| q.into_owned())
        .map_err(|_| bad_input(format!("`{}`: a NUL byte cannot be passed to a job", word.escape_debug())))
}

fn quoted(words: &[String]) -> Result<String, Failure> {
    Ok(words.iter().map(|w| quote(w)).collect::<Result<Vec<_>, _>>()?.join(" "))
}

/// The command of array task `$k`, as bash reads it. `--resume` keeps the
/// cells a killed or cancelled attempt finished (and is a fresh start when
/// the folder is new).
pub fn shard_command(s: &Submission, dir: &Path) -> Result<String, Failure> {
    Ok(format!(
        "{auvsim} experiment {args} --resume --shard \"$k/{n}\" --out {dir}/shard-\"$k\"",
        auvsim = quote(&s.auvsim)?,
        args = quoted(&s.experiment_args)?,
        n = s.shards,
        dir = quote(&dir.to_string_lossy())?,
    ))
}

/// The shard script: [`shard_command`] with `k` the array task's id.
pub fn shard_script(s: &Submission, dir: &Path) -> Result<String, Failure> {
    Ok(format!(
        "#!/bin/bash\n\
         # Written by `auvsim slurm submit`: shard $SLURM_ARRAY_TASK_ID of {n} of {title}.\n\
         set -eu\n\
         k=\"${{SLURM_ARRAY_TASK_ID:?not run as a Slurm array task}}\"\n\
         exec {command}\n",
        n = s.shards,
        title = s.title().escape_debug(),
        command = shard_command(s, dir)?,
    ))
}

/// The merge script: every shard folder into `merged/`, through a partial
/// folder renamed once the merge succeeded.
pub fn merge_script(s: &Submission, dir: &Path) -> Result<String, Failure> {
    let shards: Vec<String> = (0..s.shards).map(|k| shard_dir(dir, k).to_string_lossy().into_owned()).collect();
    let merged = quote(&dir.join(MERGED).to_string_lossy())?;
    let partial = quote(&dir.join(format!("{MERGED}.partial")).to_string_lossy())?;
    Ok(format!(
        "#!/bin/bash\n\
         # Written by `auvsim slurm submit`: merges the {n} shards of {title}.\n\
         set -eu\n\
         rm -rf {partial}\n\
         {auvsim} merge {shards} --out {partial}\n\
         mv {partial} {merged}\n",
        n = s.shards,
        title = s.title().escape_debug(),
        auvsim = quote(&s.auvsim)?,
        shards = quoted(&shards)?,
    ))
}
