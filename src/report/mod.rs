//! Reports over runs: the paper's statistics (`stats`), tables built from run folders (`runs`),
//! the paper's own numbers beside them (`paper`) and their figures (`figures`).

pub mod figures;
pub mod paper;
pub mod runs;
pub mod stats;

/// The report over `records` (`ours` against every baseline at `alpha`, `runs::build`;
/// `runs::resolve_ours` when `--ours` is absent or names no run's strategy) and the
/// whole `report.md`: the tables, the paper beside them, and where `figures_in` names the
/// report's folder, the figures drawn into its `figures/` and linked. The runs are grouped into
/// variants once, for every part.
pub fn document(
    records: &[runs::RunRecord],
    ours: Option<&str>,
    alpha: f64,
    figures_in: Option<&std::path::Path>,
) -> anyhow::Result<(runs::Report, String)> {
    let strategies: Vec<&str> = records.iter().map(|r| r.strategy.as_str()).collect();
    let ours = runs::resolve_ours(ours, &strategies)?;
    let (differing, variants) = runs::variants(records);
    let report = runs::build(differing, &variants, ours, alpha);
    // `collect` has refused an empty set and mixed envs.
    let env = records.first().map_or("", |r| r.env.as_str());
    let mut md = format!("# {env}: {} runs\n\n", records.len());
    md.push_str(&runs::to_markdown(&report));
    if report.comparisons.is_empty() && variants.len() > 1 {
        md.push_str(&format!(
            "\nNo variant is {ours}, so none is compared with the others; `--ours STRATEGY` names \
             the one that is.\n"
        ));
    }
    md.push_str(&paper::to_markdown(&report, &variants)?);
    if let Some(dir) = figures_in {
        md.push_str(&figures::write_section(dir, &variants)?);
    }
    Ok((report, md))
}
