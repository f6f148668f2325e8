//! `csd slurm`: a Slurm job array of `csd build --shard I/N` plus a dependent final build.
//! The scripts are plain, commented bash so they can be read and edited before submitting.
use std::path::{Path, PathBuf};
use std::process::Command;

pub struct SlurmSpec {
    pub name: String,
    pub csd: PathBuf,
    pub pipeline: PathBuf,
    pub cache: PathBuf,
    pub out: PathBuf,
    pub shards: u64,
    pub partition: Option<String>,
    pub time: String,
    pub cpus: usize,
    pub sets: Vec<String>,
}

/// Quotes a string for bash (single quotes; embedded quotes closed and escaped).
pub fn sh_quote(s: &str) -> String {
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn header(spec: &SlurmSpec, job: &str, log: &str) -> String {
    let mut h = format!(
        "#!/bin/bash\n#SBATCH --job-name={job}\n#SBATCH --cpus-per-task={}\n#SBATCH --time={}\n#SBATCH --output={}\n",
        spec.cpus,
        spec.time,
        spec.out.join(log).display()
    );
    if let Some(p) = &spec.partition {
        h.push_str(&format!("#SBATCH --partition={p}\n"));
    }
    h
}

fn sets(spec: &SlurmSpec) -> String {
    spec.sets
        .iter()
        .map(|s| format!(" --set {}", sh_quote(s)))
        .collect()
}

/// The array script (one task per shard) and the final script.
pub fn scripts(spec: &SlurmSpec) -> (String, String) {
    let name = spec.name.replace(
        |c: char| !c.is_ascii_alphanumeric() && c != '-' && c != '_',
        "_",
    );
    let common = format!(
        "CSD={}\nPIPELINE={}\nCACHE={}\nOUT={}\n",
        sh_quote(&spec.csd.display().to_string()),
        sh_quote(&spec.pipeline.display().to_string()),
        sh_quote(&spec.cache.display().to_string()),
        sh_quote(&spec.out.display().to_string()),
    );
    let mut array = header(spec, &format!("csd-{name}-shards"), "slurm-shard-%A_%a.log");
    array.push_str(&format!("#SBATCH --array=0-{}\n", spec.shards - 1));
    array.push_str(&format!(
        "# Shard I of {n}: the per-shape artifacts of the shapes whose content hash falls in\n\
         # shard I, written to the shared cache. Any number of shards may run at once.\n\
         set -euo pipefail\n{common}\
         exec \"$CSD\" build \"$PIPELINE\" --cache \"$CACHE\" --shard \"${{SLURM_ARRAY_TASK_ID}}/{n}\" \
         --jobs \"${{SLURM_CPUS_PER_TASK:-{c}}}\" --quiet{s}\n",
        n = spec.shards,
        c = spec.cpus,
        s = sets(spec)
    ));
    let mut fin = header(spec, &format!("csd-{name}-final"), "slurm-final-%j.log");
    fin.push_str(&format!(
        "# After every shard: a plain build finds all per-shape artifacts in the cache and\n\
         # computes only the dataset stages (LMNN, metrics).\n\
         set -euo pipefail\n{common}\
         mkdir -p \"$OUT\"\n\
         \"$CSD\" build \"$PIPELINE\" --cache \"$CACHE\" --out \"$OUT\" --jobs \"${{SLURM_CPUS_PER_TASK:-{c}}}\" --quiet --json{s} > \"$OUT/final.json\"\n",
        c = spec.cpus,
        s = sets(spec)
    ));
    (array, fin)
}

/// Writes `DIR/shards.sh` and `DIR/final.sh`.
pub fn write_scripts(spec: &SlurmSpec, dir: &Path) -> std::io::Result<(PathBuf, PathBuf)> {
    std::fs::create_dir_all(dir)?;
    std::fs::create_dir_all(&spec.out)?;
    let (a, f) = scripts(spec);
    let (pa, pf) = (dir.join("shards.sh"), dir.join("final.sh"));
    std::fs::write(&pa, a)?;
    std::fs::write(&pf, f)?;
    Ok((pa, pf))
}

/// Submits the array, then the final job with `--dependency=afterok:ARRAY`.
pub fn submit(array: &Path, final_job: &Path) -> Result<(String, String), String> {
    let run = |args: &[&str]| -> Result<String, String> {
        let o = Command::new("sbatch")
            .args(args)
            .output()
            .map_err(|e| format!("cannot run sbatch: {e}"))?;
        if !o.status.success() {
            return Err(String::from_utf8_lossy(&o.stderr).trim().replace('\n', " "));
        }
        let id = String::from_utf8_lossy(&o.stdout)
            .trim()
            .split(';')
            .next()
            .unwrap_or("")
            .to_string();
        Ok(id)
    };
    let a = run(&["--parsable", &array.display().to_string()])?;
    let f = run(&[
        "--parsable",
        &format!("--dependency=afterok:{a}"),
        &final_job.display().to_string(),
    ])?;
    Ok((a, f))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scripts_name_every_shard_and_quote_paths() {
        let spec = SlurmSpec {
            name: "demo".into(),
            csd: "/opt/csd".into(),
            pipeline: "/p/it's.toml".into(),
            cache: "/c".into(),
            out: "/o".into(),
            shards: 4,
            partition: Some("debug".into()),
            time: "00:10:00".into(),
            cpus: 2,
            sets: vec!["eigen.k=50".into()],
        };
        let (a, f) = scripts(&spec);
        assert!(a.contains("#SBATCH --array=0-3"));
        assert!(a.contains("--shard \"${SLURM_ARRAY_TASK_ID}/4\""));
        assert!(a.contains("PIPELINE='/p/it'\\''s.toml'"));
        assert!(a.contains("#SBATCH --partition=debug"));
        assert!(f.contains("--out \"$OUT\"") && f.contains("--set 'eigen.k=50'"));
        assert!(!f.contains("--shard"));
    }
}
