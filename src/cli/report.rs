//! `vec-train report RUN...`: the paper's tables from finished runs (mean and std over runs of
//! the converged score; RBE-Softmax vs each baseline: % improvement, % std reduction, one-sided
//! Welch t-test and Mann–Whitney U at α), and with `--out` the figures beside the tables
//! (`report::figures`).

use crate::report::runs;
use std::path::PathBuf;

#[derive(clap::Args, Debug, Clone)]
pub struct ReportArgs {
    /// Run folders (with summary.json), or folders of runs (e.g. `runs/`).
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// The strategy compared against every other one (one of the runs'; default rbe-softmax,
    /// whose absence leaves the comparisons out).
    #[arg(long)]
    pub ours: Option<String>,
    /// Significance level of the one-sided tests.
    #[arg(long, default_value_t = 0.05)]
    pub alpha: f64,
    /// Also write the Markdown tables to this file, and the figures (PNG and SVG) into a
    /// `figures/` folder beside it, linked from it.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// With --out: write the tables only, no figures.
    #[arg(long, requires = "out")]
    pub no_figures: bool,
    /// With --out: overwrite an existing file (and the figures beside it).
    #[arg(long, requires = "out")]
    pub force: bool,
    /// Print one JSON object instead of Markdown.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: ReportArgs) -> anyhow::Result<i32> {
    anyhow::ensure!(
        args.alpha > 0.0 && args.alpha < 1.0,
        "--alpha must be in (0, 1) (got {})",
        args.alpha
    );
    if let Some(out) = &args.out {
        // Checked before the figures are drawn beside it, so a bad --out writes nothing.
        anyhow::ensure!(
            !out.is_dir(),
            "--out `{}` is a folder; name the Markdown file to write (e.g. `{}`)",
            out.display(),
            out.join("report.md").display()
        );
        anyhow::ensure!(
            args.force || !out.exists(),
            "`{}` exists; pass --force to overwrite it (and the figures beside it), or --out \
             another file",
            out.display()
        );
    }
    let records = runs::collect(&args.runs)?;
    let figures_in = args.out.as_ref().filter(|_| !args.no_figures).map(|out| {
        out.parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(std::path::Path::new("."))
    });
    let (report, md) =
        crate::report::document(&records, args.ours.as_deref(), args.alpha, figures_in)?;
    if let Some(out) = &args.out {
        // The figures create the folder they go in; with --no-figures the file alone must too.
        if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)
                .map_err(|e| anyhow::anyhow!("cannot create `{}`: {e}", parent.display()))?;
        }
        crate::train::write_atomic(out, md.as_bytes())
            .map_err(|e| anyhow::anyhow!("cannot write `{}`: {e}", out.display()))?;
    }
    if args.json {
        crate::say!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({"report": report, "runs": records}))?
        );
    } else {
        crate::say_raw!("{md}");
    }
    Ok(0)
}
