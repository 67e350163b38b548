//! Reports over runs: the paper's statistics (`stats`), tables built from run folders (`runs`),
//! the paper's own numbers beside them (`paper`) and their figures (`figures`).

pub mod figures;
pub mod paper;
pub mod runs;
pub mod stats;

/// The whole `report.md`: the tables, the paper beside them, and where `figures_in` names the
/// report's folder, the figures drawn into its `figures/` and linked.
pub fn document(
    report: &runs::Report,
    records: &[runs::RunRecord],
    figures_in: Option<&std::path::Path>,
) -> anyhow::Result<String> {
    // The same grouping as the tables' (`runs::build`), computed once for the other parts.
    let (_, variants) = runs::variants(records);
    let mut md = runs::to_markdown(report);
    md.push_str(&paper::to_markdown(report, &variants)?);
    if let Some(dir) = figures_in {
        md.push_str(&figures::write_section(dir, &variants)?);
    }
    Ok(md)
}
