//! `vec-train sweep … --emit slurm DIR`: the sweep as a Slurm job array (docs/design.md §T).
//! One array task per (variant, seed), each running `vec-train sweep <the same flags> --task I`
//! into the one shared output folder — a task whose run completed earlier keeps it, one that was
//! stopped (time limit, preemption, `scancel`) resumes from its checkpoint when the array is
//! submitted again — and a report job that starts when every task has ended well.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The Slurm resource lines, from the `--slurm-*` flags.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SlurmArgs {
    /// CPU cores per task (`#SBATCH --cpus-per-task`).
    #[arg(long, default_value_t = 2, requires = "emit")]
    pub slurm_cpus: u32,
    /// GPUs per task (`#SBATCH --gres=gpu:N`; 0: no GPU line).
    #[arg(long, default_value_t = 0, requires = "emit")]
    pub slurm_gpus: u32,
    /// Memory per task, as Slurm writes it (e.g. `8G`); absent: the partition's default.
    #[arg(long, requires = "emit")]
    pub slurm_mem: Option<String>,
    /// Time limit per task (`#SBATCH --time`, e.g. `04:00:00`).
    #[arg(long, default_value = "04:00:00", requires = "emit")]
    pub slurm_time: String,
    /// Partition (`#SBATCH --partition`); absent: the cluster's default.
    #[arg(long, requires = "emit")]
    pub slurm_partition: Option<String>,
    /// At most this many tasks running at once (`--array=0-N%P`); 0: no limit.
    #[arg(long, default_value_t = 0, requires = "emit")]
    pub slurm_max_running: u32,
}

/// What the job files are written from.
pub struct JobSpec<'a> {
    /// The vec-train binary the tasks run (absolute).
    pub binary: &'a Path,
    /// The folder the tasks run in (absolute; relative paths in `sweep_args` are read from it).
    pub workdir: &'a Path,
    /// The sweep's own flags, `--task` and `--emit` left out.
    pub sweep_args: &'a [String],
    /// The shared output folder (absolute).
    pub out: &'a Path,
    /// `(run folder name)` per task, in task order.
    pub runs: &'a [String],
    /// `--ours` of the report job, where the sweep was given one.
    pub ours: Option<&'a str>,
    pub resources: &'a SlurmArgs,
}

/// `s` as one POSIX shell word.
pub fn shell_word(s: &str) -> String {
    if !s.is_empty()
        && s.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_./=:,+@%".contains(&b))
    {
        return s.to_string();
    }
    format!("'{}'", s.replace('\'', r"'\''"))
}

fn path_word(p: &Path) -> String {
    shell_word(&p.to_string_lossy())
}

/// sbatch's time forms: `M`, `M:S`, `H:M:S`, `D-H`, `D-H:M`, `D-H:M:S`, each field digits.
fn is_slurm_time(t: &str) -> bool {
    let digits = |f: &str| !f.is_empty() && f.bytes().all(|b| b.is_ascii_digit());
    let (days, rest) = match t.split_once('-') {
        Some((d, rest)) => (Some(d), rest),
        None => (None, t),
    };
    let fields: Vec<&str> = rest.split(':').collect();
    days.is_none_or(digits) && (1..=3).contains(&fields.len()) && fields.iter().all(|f| digits(f))
}

/// Check the flag values Slurm would otherwise reject only at submission.
pub fn validate(r: &SlurmArgs) -> anyhow::Result<()> {
    anyhow::ensure!(r.slurm_cpus >= 1, "--slurm-cpus must be at least 1 (got 0)");
    let time_ok = is_slurm_time(&r.slurm_time);
    anyhow::ensure!(
        time_ok,
        "--slurm-time `{}` is not a Slurm time (minutes, MM:SS, HH:MM:SS or D-HH:MM:SS)",
        r.slurm_time
    );
    if let Some(p) = &r.slurm_partition {
        // `#SBATCH` lines are not shell words: a partition (or a comma-separated list of them)
        // is one token of name characters.
        anyhow::ensure!(
            !p.is_empty()
                && p.bytes()
                    .all(|b| b.is_ascii_alphanumeric() || b"-_.,".contains(&b)),
            "--slurm-partition `{p}` is not a Slurm partition name (letters, digits, `-_.`; a \
             list separated by commas)"
        );
    }
    if let Some(m) = &r.slurm_mem {
        let digits = m.trim_end_matches(['K', 'M', 'G', 'T']);
        anyhow::ensure!(
            !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit()),
            "--slurm-mem `{m}` is not a Slurm memory size (e.g. 4096M or 8G)"
        );
    }
    Ok(())
}

/// The job files: `(file name, contents, executable)`.
pub fn job_files(spec: &JobSpec<'_>, dir: &Path) -> Vec<(&'static str, String, bool)> {
    let r = spec.resources;
    let logs = dir.join("logs");
    let n = spec.runs.len();
    let mut array = String::new();
    let _ = write!(array, "#!/bin/bash\n# vec-train sweep as a Slurm job array: one task per (variant, seed), {n} in all\n# (plan.tsv). Written by `vec-train sweep --emit slurm`; submit with submit.sh. A task whose\n# run completed earlier keeps it; a stopped one (time limit, preemption) resumes when the\n# array is submitted again. Slurm sends SIGTERM 120 s before the time limit: the run saves\n# its state and stops (docs/design.md §T).\n");
    let _ = writeln!(array, "#SBATCH --job-name=vec-train-sweep");
    let throttle = if r.slurm_max_running > 0 {
        format!("%{}", r.slurm_max_running)
    } else {
        String::new()
    };
    let _ = writeln!(array, "#SBATCH --array=0-{}{throttle}", n.saturating_sub(1));
    let _ = writeln!(array, "#SBATCH --cpus-per-task={}", r.slurm_cpus);
    if r.slurm_gpus > 0 {
        let _ = writeln!(array, "#SBATCH --gres=gpu:{}", r.slurm_gpus);
    }
    if let Some(m) = &r.slurm_mem {
        let _ = writeln!(array, "#SBATCH --mem={m}");
    }
    let _ = writeln!(array, "#SBATCH --time={}", r.slurm_time);
    if let Some(p) = &r.slurm_partition {
        let _ = writeln!(array, "#SBATCH --partition={p}");
    }
    let _ = writeln!(array, "#SBATCH --signal=B:TERM@120");
    let _ = writeln!(array, "#SBATCH --requeue");
    let _ = writeln!(array, "#SBATCH --open-mode=append");
    let _ = writeln!(
        array,
        "#SBATCH --output={}",
        path_word(&logs.join("task-%a.out"))
    );
    let _ = writeln!(array, "#SBATCH --chdir={}", path_word(spec.workdir));
    let _ = writeln!(array, "set -euo pipefail");
    let args: Vec<String> = spec.sweep_args.iter().map(|a| shell_word(a)).collect();
    let _ = writeln!(
        array,
        "exec {} sweep {} --task \"$SLURM_ARRAY_TASK_ID\"",
        path_word(spec.binary),
        args.join(" ")
    );

    let mut report = String::new();
    let _ = writeln!(
        report,
        "#!/bin/bash\n# The sweep's report.md and figures, once every array task has ended well (submit.sh)."
    );
    let _ = writeln!(report, "#SBATCH --job-name=vec-train-report");
    let _ = writeln!(report, "#SBATCH --cpus-per-task=1");
    let _ = writeln!(report, "#SBATCH --time=00:30:00");
    if let Some(p) = &r.slurm_partition {
        let _ = writeln!(report, "#SBATCH --partition={p}");
    }
    let _ = writeln!(
        report,
        "#SBATCH --output={}",
        path_word(&logs.join("report.out"))
    );
    let _ = writeln!(report, "#SBATCH --chdir={}", path_word(spec.workdir));
    let _ = writeln!(report, "set -euo pipefail");
    let ours = spec
        .ours
        .map(|o| format!(" --ours {}", shell_word(o)))
        .unwrap_or_default();
    let _ = writeln!(
        report,
        "exec {} report {}{ours} --out {} --force",
        path_word(spec.binary),
        path_word(spec.out),
        path_word(&spec.out.join("report.md"))
    );

    let submit = format!(
        "#!/bin/sh\n# Submit the sweep's job array and its report job (after every task ends well).\n# Submitting again after a stop continues: completed runs are kept, stopped ones resume.\nset -eu\ncd \"$(dirname \"$0\")\"\nmkdir -p logs\narray=$(sbatch --parsable sweep.sbatch)\narray=${{array%%;*}}\nreport=$(sbatch --parsable --dependency=afterok:\"$array\" report.sbatch)\nreport=${{report%%;*}}\necho \"submitted job array $array ({n} tasks) and report job $report; the report:\" {}\necho \"$array $report\" > submitted\n",
        // One shell word, outside the double quotes: a path may hold `"` or `$(…)`.
        path_word(&spec.out.join("report.md"))
    );

    let mut plan = String::from("task\trun\n");
    for (i, run) in spec.runs.iter().enumerate() {
        let _ = writeln!(plan, "{i}\t{}", spec.out.join(run).display());
    }
    vec![
        ("sweep.sbatch", array, false),
        ("report.sbatch", report, false),
        ("submit.sh", submit, true),
        ("plan.tsv", plan, false),
    ]
}

/// Write the job files into `dir`, which must be absent or empty (nothing is overwritten).
pub fn write(spec: &JobSpec<'_>, dir: &Path) -> anyhow::Result<PathBuf> {
    if dir.exists() {
        let empty = std::fs::read_dir(dir)
            .map_err(|e| anyhow::anyhow!("cannot read `{}`: {e}", dir.display()))?
            .next()
            .is_none();
        anyhow::ensure!(
            empty,
            "`{}` is not empty; --emit slurm writes into a new or empty folder (nothing is overwritten)",
            dir.display()
        );
    }
    std::fs::create_dir_all(dir.join("logs"))
        .map_err(|e| anyhow::anyhow!("cannot create `{}`: {e}", dir.display()))?;
    for (name, text, exec) in job_files(spec, dir) {
        let p = dir.join(name);
        std::fs::write(&p, text)
            .map_err(|e| anyhow::anyhow!("cannot write `{}`: {e}", p.display()))?;
        #[cfg(unix)]
        if exec {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755))
                .map_err(|e| anyhow::anyhow!("cannot make `{}` executable: {e}", p.display()))?;
        }
        #[cfg(not(unix))]
        let _ = exec;
    }
    Ok(dir.join("submit.sh"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shell_words_survive_spaces_and_quotes() {
        assert_eq!(shell_word("configs/a.toml"), "configs/a.toml");
        assert_eq!(shell_word("my runs"), "'my runs'");
        assert_eq!(shell_word("it's"), r"'it'\''s'");
        assert_eq!(shell_word(""), "''");
    }

    #[test]
    fn the_array_has_one_task_per_run_and_the_resource_lines_of_the_flags() {
        let r = SlurmArgs {
            slurm_cpus: 4,
            slurm_gpus: 1,
            slurm_mem: Some("8G".into()),
            slurm_time: "01:00:00".into(),
            slurm_partition: Some("gpu".into()),
            slurm_max_running: 3,
        };
        let runs: Vec<String> = (0..6).map(|i| format!("v-s{i}")).collect();
        let args = vec!["--configs".to_string(), "/c/a b.toml".to_string()];
        let spec = JobSpec {
            binary: Path::new("/opt/vec-train"),
            workdir: Path::new("/w"),
            sweep_args: &args,
            out: Path::new("/shared/out"),
            runs: &runs,
            ours: Some("rbe-softmax"),
            resources: &r,
        };
        let files = job_files(&spec, Path::new("/jobs"));
        let array = &files[0].1;
        for line in [
            "#SBATCH --array=0-5%3",
            "#SBATCH --cpus-per-task=4",
            "#SBATCH --gres=gpu:1",
            "#SBATCH --mem=8G",
            "#SBATCH --time=01:00:00",
            "#SBATCH --partition=gpu",
            "#SBATCH --output=/jobs/logs/task-%a.out",
            "exec /opt/vec-train sweep --configs '/c/a b.toml' --task \"$SLURM_ARRAY_TASK_ID\"",
        ] {
            assert!(array.lines().any(|l| l == line), "{line} not in\n{array}");
        }
        assert!(files[1].1.contains(
            "exec /opt/vec-train report /shared/out --ours rbe-softmax --out /shared/out/report.md --force"
        ));
        assert!(files[2].1.contains("--dependency=afterok:"));
        assert_eq!(files[3].1.lines().count(), 7);

        let r = SlurmArgs {
            slurm_cpus: 2,
            slurm_time: "04:00:00".into(),
            ..SlurmArgs::default()
        };
        let spec = JobSpec {
            resources: &r,
            ..spec
        };
        let array = &job_files(&spec, Path::new("/jobs"))[0].1;
        assert!(array.contains("#SBATCH --array=0-5\n"));
        assert!(
            !array.contains("--gres") && !array.contains("--mem") && !array.contains("--partition")
        );
    }

    #[test]
    fn bad_resource_values_are_named() {
        let ok = SlurmArgs {
            slurm_cpus: 1,
            slurm_time: "30".into(),
            ..SlurmArgs::default()
        };
        assert!(validate(&ok).is_ok());
        let e = validate(&SlurmArgs {
            slurm_time: "soon".into(),
            ..ok.clone()
        })
        .unwrap_err();
        assert!(e.to_string().contains("--slurm-time `soon`"), "{e}");
        for bad in [":::", "1:2:3:4", "1--2", "-5", "5-", "1::2", ""] {
            assert!(!is_slurm_time(bad), "{bad:?}");
        }
        for good in ["30", "30:00", "04:00:00", "2-12", "2-12:30", "2-12:30:00"] {
            assert!(is_slurm_time(good), "{good:?}");
        }
        let e = validate(&SlurmArgs {
            slurm_mem: Some("lots".into()),
            ..ok.clone()
        })
        .unwrap_err();
        assert!(e.to_string().contains("--slurm-mem `lots`"), "{e}");
        for bad in ["", "a b", "gpu\n#SBATCH --x"] {
            let e = validate(&SlurmArgs {
                slurm_partition: Some(bad.into()),
                ..ok.clone()
            })
            .unwrap_err();
            assert!(e.to_string().contains("--slurm-partition"), "{e}");
        }
        assert!(validate(&SlurmArgs {
            slurm_partition: Some("gpu,cpu-long".into()),
            ..ok.clone()
        })
        .is_ok());
    }

    /// A `--out` path with shell syntax in it is one quoted word in every file, `submit.sh`'s
    /// last message included: `sh -n` parses it and nothing in the path would run.
    #[test]
    fn an_out_path_with_quotes_and_dollars_stays_one_word() {
        let r = SlurmArgs {
            slurm_cpus: 1,
            slurm_time: "30".into(),
            ..SlurmArgs::default()
        };
        let runs = vec!["v-s0".to_string()];
        let out = Path::new("/shared/q\"uote$(touch pwned)");
        let spec = JobSpec {
            binary: Path::new("/opt/vec-train"),
            workdir: Path::new("/w"),
            sweep_args: &[],
            out,
            runs: &runs,
            ours: None,
            resources: &r,
        };
        let files = job_files(&spec, Path::new("/jobs"));
        let quoted = shell_word(&out.join("report.md").to_string_lossy());
        let submit = &files[2].1;
        assert!(
            submit.contains(&format!("the report:\" {quoted}\n")),
            "{submit}"
        );
        let dir = std::env::temp_dir().join(format!("vec-train-slurm-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        for (name, text, _) in &files[..3] {
            let path = dir.join(name);
            std::fs::write(&path, text).unwrap();
            let Ok(check) = std::process::Command::new("sh")
                .arg("-n")
                .arg(&path)
                .output()
            else {
                continue; // no sh here
            };
            assert!(check.status.success(), "{name}: {check:?}\n{text}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
