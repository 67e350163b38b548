//! The report's figures (plotters; PNG and SVG in a `figures/` folder beside `report.md`, linked
//! from it), the paper's Figures 3–4 and what a reader looks at next, one set per env:
//! - greedy evaluation return against env steps and against wall time, one line per variant,
//!   the mean over its runs with a ± std band (`eval.csv`);
//! - the variant's mean ε and, for RBE-Softmax variants, mean Δr = |r_LT − r_MT| over training
//!   (`metrics.csv`; a report with none has no Δr figure);
//! - the converged scores of every run, per variant, as a box (quartiles, median) with the
//!   runs' points beside it.
//!
//! Runs of a variant are averaged where every one of them has data: a curve runs from the
//! latest first x to the earliest last x of its runs, at the union of their x values, each run
//! interpolated linearly between its own points (runs of one config evaluate at the same env
//! steps, so the steps curves use the points as they are).

use super::runs::{RunRecord, Variant};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The typeface of every label: embedded, so the PNGs do not depend on the machine's fonts
/// (DejaVu Sans; its licence is beside it in `assets/fonts/`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
const FAMILY: &str = "sans-serif";

/// Line colours, one per variant in report order (matplotlib's tab10, colour-blind aware).
const COLOURS: [RGBColor; 8] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
];

const SIZE: (u32, u32) = (1000, 620);

/// One run's curve: x ascending, y at each x.
#[derive(Clone, Debug, Default)]
pub struct Series {
    pub x: Vec<f64>,
    pub y: Vec<f64>,
}

impl Series {
    /// y at `x` by linear interpolation (x within the series' range).
    fn at(&self, x: f64) -> f64 {
        let i = self.x.partition_point(|&v| v < x);
        if i == 0 {
            return self.y[0];
        }
        if i >= self.x.len() {
            return self.y[self.x.len() - 1];
        }
        let (x0, x1) = (self.x[i - 1], self.x[i]);
        let (y0, y1) = (self.y[i - 1], self.y[i]);
        if x1 == x0 {
            y1
        } else {
            y0 + (y1 - y0) * (x - x0) / (x1 - x0)
        }
    }
}

/// The curves one run folder gives the figures.
#[derive(Clone, Debug, Default)]
pub struct RunCurves {
    pub eval_vs_steps: Series,
    pub eval_vs_wall: Series,
    pub epsilon: Series,
    pub delta_r: Series,
}

/// Columns `names` of a CSV file with a header, rows where every asked column has a value (a
/// metrics row before the first evaluation has an empty `eval_return`, for example). A cell
/// that is neither empty nor a finite number, or a row short of a column, is a damaged file:
/// an error naming its line, not a row left out of the figures without a word.
pub(crate) fn read_columns(path: &Path, names: &[&str]) -> anyhow::Result<Vec<Vec<f64>>> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| anyhow::anyhow!("cannot read `{}`: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| anyhow::anyhow!("`{}` is empty", path.display()))?
        .split(',')
        .collect();
    let idx = names
        .iter()
        .map(|n| {
            header
                .iter()
                .position(|h| h == n)
                .ok_or_else(|| anyhow::anyhow!("`{}` has no column \"{n}\"", path.display()))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut cols = vec![Vec::new(); names.len()];
    for (n, line) in lines.enumerate().filter(|(_, l)| !l.trim().is_empty()) {
        let cells: Vec<&str> = line.split(',').collect();
        let mut row = Vec::with_capacity(idx.len());
        for (&i, name) in idx.iter().zip(names) {
            let cell = cells.get(i).map(|c| c.trim()).ok_or_else(|| {
                anyhow::anyhow!(
                    "line {} of `{}` has no \"{name}\" cell: a damaged file",
                    n + 2,
                    path.display()
                )
            })?;
            if cell.is_empty() {
                break;
            }
            let v = cell.parse::<f64>().ok().filter(|x| x.is_finite());
            row.push(v.ok_or_else(|| {
                anyhow::anyhow!(
                    "line {} of `{}`: \"{name}\" = `{cell}` is not a finite number",
                    n + 2,
                    path.display()
                )
            })?);
        }
        if row.len() == idx.len() {
            for (c, v) in cols.iter_mut().zip(row) {
                c.push(v);
            }
        }
    }
    Ok(cols)
}

fn series(x: &[f64], y: &[f64]) -> Series {
    let mut pts: Vec<(f64, f64)> = x.iter().copied().zip(y.iter().copied()).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    Series {
        x: pts.iter().map(|p| p.0).collect(),
        y: pts.iter().map(|p| p.1).collect(),
    }
}

/// Read a run folder's `eval.csv` and `metrics.csv`.
pub fn read_run(dir: &Path) -> anyhow::Result<RunCurves> {
    let ev = read_columns(
        &dir.join("eval.csv"),
        &["env_steps", "wall_seconds", "mean"],
    )?;
    anyhow::ensure!(
        !ev[0].is_empty(),
        "`{}` has no evaluation rows",
        dir.join("eval.csv").display()
    );
    let m = read_columns(
        &dir.join("metrics.csv"),
        &["env_steps", "mean_epsilon", "mean_delta_r"],
    )?;
    Ok(RunCurves {
        eval_vs_steps: series(&ev[0], &ev[2]),
        eval_vs_wall: series(&ev[1], &ev[2]),
        epsilon: series(&m[0], &m[1]),
        delta_r: series(&m[0], &m[2]),
    })
}

/// Mean and std over `runs` at every x where all of them have data (the module docs).
pub fn band(runs: &[&Series]) -> Vec<(f64, f64, f64)> {
    let runs: Vec<&&Series> = runs.iter().filter(|s| !s.x.is_empty()).collect();
    if runs.is_empty() {
        return Vec::new();
    }
    let lo = runs.iter().map(|s| s.x[0]).fold(f64::MIN, f64::max);
    let hi = runs
        .iter()
        .map(|s| s.x[s.x.len() - 1])
        .fold(f64::MAX, f64::min);
    let mut xs: Vec<f64> = runs
        .iter()
        .flat_map(|s| s.x.iter().copied())
        .filter(|&x| x >= lo && x <= hi)
        .collect();
    xs.sort_by(|a, b| a.total_cmp(b));
    xs.dedup();
    xs.into_iter()
        .map(|x| {
            let ys: Vec<f64> = runs.iter().map(|s| s.at(x)).collect();
            let (m, sd) = super::stats::mean_std(&ys);
            (x, m, if sd.is_finite() { sd } else { 0.0 })
        })
        .collect()
}

/// One figure file pair, for the report's links.
#[derive(Clone, Debug)]
pub struct Figure {
    pub title: String,
    /// The PNG's path relative to the report's folder (the SVG is beside it).
    pub png: String,
    pub svg: String,
}

/// Register the embedded font with plotters (once per process).
pub(crate) fn font_once() -> anyhow::Result<()> {
    static DONE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *DONE
        .get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    anyhow::ensure!(ok, "the embedded figure font could not be loaded");
    Ok(())
}

fn slug(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect::<String>()
        .split('-')
        .filter(|p| !p.is_empty())
        .collect::<Vec<_>>()
        .join("-")
}

/// One variant's line.
struct Line {
    /// The variant's place in the report: its colour, the same in every figure.
    colour: usize,
    label: String,
    /// (x, mean, std) points.
    points: Vec<(f64, f64, f64)>,
}

/// What one line figure shows.
struct LinePlot<'a> {
    title: String,
    x_label: &'a str,
    y_label: &'a str,
    /// Per variant: its label and its (x, mean, std) points.
    lines: Vec<Line>,
}

fn plot_err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow::anyhow!("drawing a figure: {e:?}")
}

fn draw_lines<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    p: &LinePlot<'_>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let pts = p.lines.iter().flat_map(|l| l.points.iter());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &(x, m, s) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(m - s);
        y1 = y1.max(m + s);
    }
    if x0 > x1 {
        (x0, x1, y0, y1) = (0.0, 1.0, 0.0, 1.0);
    }
    if x1 - x0 < 1e-12 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-6);
    let (y_lo, y_hi) = (y0 - pad, y1 + pad);
    let mut chart = ChartBuilder::on(root)
        .caption(&p.title, (FAMILY, 24))
        .margin(16)
        // Room for half of the last x tick's label, which sits on the plot's right edge.
        .margin_right(40)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y_lo..y_hi)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc(p.x_label)
        .y_desc(p.y_label)
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .x_label_formatter(&tick_labels(x0, x1))
        .y_label_formatter(&tick_labels(y_lo, y_hi))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plot_err)?;
    let plot_height = chart.plotting_area().dim_in_pixel().1;
    for Line {
        colour,
        label,
        points: v,
    } in &p.lines
    {
        let colour = COLOURS[colour % COLOURS.len()];
        let mut poly: Vec<(f64, f64)> = v.iter().map(|&(x, m, s)| (x, m + s)).collect();
        poly.extend(v.iter().rev().map(|&(x, m, s)| (x, m - s)));
        chart
            .draw_series(std::iter::once(Polygon::new(
                poly,
                colour.mix(0.18).filled(),
            )))
            .map_err(plot_err)?;
        chart
            .draw_series(LineSeries::new(
                v.iter().map(|&(x, m, _)| (x, m)),
                colour.stroke_width(2),
            ))
            .map_err(plot_err)?
            .label(label.clone())
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 22, y)], colour.stroke_width(3))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(180, 180, 180))
        .label_font((FAMILY, 15))
        .position(legend_corner(&p.lines, (x0, x1), (y_lo, y_hi), plot_height))
        .draw()
        .map_err(plot_err)?;
    root.present().map_err(plot_err)?;
    Ok(())
}

/// Where on the right the legend covers the least of the lines: of the lower, upper and middle
/// bands as tall as the legend and its gap to the frame (24 px and 20 px a line, out of the
/// plotting area's `plot_height` px), across the right 30 % of the x range, the one the fewest
/// bands of mean ± std cross, the lower on a tie.
fn legend_corner(
    lines: &[Line],
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    plot_height: u32,
) -> SeriesLabelPosition {
    let right = x0 + 0.7 * (x1 - x0);
    let legend_px = (24 + 20 * lines.len()) as f64;
    let h = (y1 - y0) * (legend_px / plot_height.max(1) as f64).min(1.0);
    let mid = 0.5 * (y0 + y1);
    let bands = [
        (SeriesLabelPosition::LowerRight, y0, y0 + h),
        (SeriesLabelPosition::UpperRight, y1 - h, y1),
        (
            SeriesLabelPosition::MiddleRight,
            mid - 0.5 * h,
            mid + 0.5 * h,
        ),
    ];
    let covered = |lo: f64, hi: f64| {
        lines
            .iter()
            .flat_map(|l| l.points.iter())
            .filter(|&&(x, m, s)| x >= right && m + s >= lo && m - s <= hi)
            .count()
    };
    let mut best = (usize::MAX, SeriesLabelPosition::LowerRight);
    for (pos, lo, hi) in bands {
        let c = covered(lo, hi);
        if c < best.0 {
            best = (c, pos);
        }
    }
    best.1
}

/// Tick labels for an axis spanning `lo..hi`: one scale for the whole axis (M or k when its
/// largest value is that large) and as many decimals as ticks about a twentieth of the span
/// apart need to read apart, trailing zeros dropped ("0.15", "0.2", "2M", "2.5M", "-80").
fn tick_labels(lo: f64, hi: f64) -> impl Fn(&f64) -> String {
    let big = lo.abs().max(hi.abs());
    let (scale, suffix) = if big >= 1e6 {
        (1e6, "M")
    } else if big >= 1e4 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    let step = (hi - lo).abs() / 20.0 / scale;
    let decimals = if step >= 1.0 || step <= 0.0 || !step.is_finite() {
        0
    } else {
        (-step.log10()).ceil().min(6.0) as usize
    };
    move |x| {
        let mut t = format!("{:.*}", decimals, x / scale);
        if t.contains('.') {
            t = t.trim_end_matches('0').trim_end_matches('.').to_string();
        }
        if t == "0" || t == "-0" {
            return "0".into();
        }
        t + suffix
    }
}

/// A variant's runs' converged scores, for the strip/box plot.
struct StripPlot {
    title: String,
    variants: Vec<(String, Vec<f64>)>,
}

fn quartiles(v: &[f64]) -> (f64, f64, f64) {
    let mut s = v.to_vec();
    s.sort_by(|a, b| a.total_cmp(b));
    let q = |p: f64| {
        let pos = p * (s.len() - 1) as f64;
        let (i, f) = (pos.floor() as usize, pos.fract());
        if i + 1 < s.len() {
            s[i] + f * (s[i + 1] - s[i])
        } else {
            s[i]
        }
    };
    (q(0.25), q(0.5), q(0.75))
}

fn draw_strip<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    p: &StripPlot,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE).map_err(plot_err)?;
    let all: Vec<f64> = p
        .variants
        .iter()
        .flat_map(|(_, v)| v.iter().copied())
        .collect();
    let (mut y0, mut y1) = all
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &y| (a.min(y), b.max(y)));
    if y0 > y1 {
        (y0, y1) = (0.0, 1.0);
    }
    let pad = ((y1 - y0) * 0.08).max(1.0);
    let (y_lo, y_hi) = (y0 - pad, y1 + pad);
    let n = p.variants.len();
    let names: Vec<String> = p.variants.iter().map(|(l, _)| l.clone()).collect();
    let mut chart = ChartBuilder::on(root)
        .caption(&p.title, (FAMILY, 24))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), y_lo..y_hi)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(n.max(1) * 2 + 1)
        .x_label_formatter(&|x| {
            let i = x.round();
            if (x - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < names.len() {
                names[i as usize].clone()
            } else {
                String::new()
            }
        })
        .y_label_formatter(&tick_labels(y_lo, y_hi))
        .x_desc("variant")
        .y_desc("converged score (mean of the last evaluations)")
        .label_style((FAMILY, 15))
        .axis_desc_style((FAMILY, 17))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plot_err)?;
    for (k, (_, v)) in p.variants.iter().enumerate() {
        if v.is_empty() {
            continue;
        }
        let colour = COLOURS[k % COLOURS.len()];
        let c = k as f64;
        let (q1, med, q3) = quartiles(v);
        let w = 0.18;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(c - w, q1), (c + w, q3)],
                colour.mix(0.25).filled(),
            )))
            .map_err(plot_err)?;
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [(c - w, q1), (c + w, q3)],
                colour.stroke_width(1),
            )))
            .map_err(plot_err)?;
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(c - w, med), (c + w, med)],
                colour.stroke_width(3),
            )))
            .map_err(plot_err)?;
        // The runs' points to the right of the box, spread by a fixed low-discrepancy offset
        // (reproducible figures).
        chart
            .draw_series(v.iter().enumerate().map(|(j, &y)| {
                let jitter = ((j as f64 * 0.618_034) % 1.0) * 0.16;
                Circle::new((c + w + 0.04 + jitter, y), 4, colour.filled())
            }))
            .map_err(plot_err)?;
    }
    root.present().map_err(plot_err)?;
    Ok(())
}

/// Draw a figure into `<dir>/<stem>.png` and `<dir>/<stem>.svg`.
fn render(
    dir: &Path,
    stem: &str,
    png: impl FnOnce(&DrawingArea<BitMapBackend<'_>, Shift>) -> anyhow::Result<()>,
    svg: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<(PathBuf, PathBuf)> {
    let (p, s) = (
        dir.join(format!("{stem}.png")),
        dir.join(format!("{stem}.svg")),
    );
    {
        let root = BitMapBackend::new(&p, SIZE).into_drawing_area();
        png(&root)?;
    }
    {
        let root = SVGBackend::new(&s, SIZE).into_drawing_area();
        svg(&root)?;
    }
    Ok((p, s))
}

/// Write every figure of `variants` into `dir` (created), returning them in report order.
/// `rel` is `dir` as the report's links name it (e.g. `figures`).
pub fn write_all(dir: &Path, rel: &str, variants: &[Variant<'_>]) -> anyhow::Result<Vec<Figure>> {
    font_once()?;
    let mut envs: Vec<&str> = variants.iter().map(|v| v.env.as_str()).collect();
    envs.sort();
    envs.dedup();
    // Every run's curves are read before anything is written, so a run with a bad eval.csv
    // leaves no figures folder (and no half of the figures) behind.
    let per_env = envs
        .into_iter()
        .map(|env| {
            let vs: Vec<&Variant<'_>> = variants.iter().filter(|v| v.env == env).collect();
            let curves: Vec<Vec<RunCurves>> = vs
                .iter()
                .map(|v| {
                    v.runs
                        .iter()
                        .map(|r: &&RunRecord| read_run(Path::new(&r.dir)))
                        .collect::<anyhow::Result<Vec<_>>>()
                })
                .collect::<anyhow::Result<_>>()?;
            Ok((env, vs, curves))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    std::fs::create_dir_all(dir)
        .map_err(|e| anyhow::anyhow!("cannot create `{}`: {e}", dir.display()))?;
    let mut out = Vec::new();
    let figure = |title: &str, stem: &str| Figure {
        title: title.to_string(),
        png: format!("{rel}/{stem}.png"),
        svg: format!("{rel}/{stem}.svg"),
    };
    for (env, vs, curves) in per_env {
        // Only RBE-Softmax keeps the reward traces of Δr (Eqs. 3–5); the other strategies log
        // 0 there, which is "none", not a level, so their lines are left out of that figure.
        let lines = |pick: fn(&RunCurves) -> &Series, only_rbe: bool| -> Vec<Line> {
            vs.iter()
                .zip(&curves)
                .enumerate()
                .filter(|(_, (v, _))| !only_rbe || v.strategy == "rbe-softmax")
                .map(|(colour, (v, cs))| {
                    let s: Vec<&Series> = cs.iter().map(pick).collect();
                    Line {
                        colour,
                        label: format!("{} ({} runs)", v.label, cs.len()),
                        points: band(&s),
                    }
                })
                .collect()
        };
        let e = slug(env);
        const STEPS: &str = "env steps (all instances)";
        const EVAL: &str = "greedy eval return (mean over episodes)";
        type Pick = fn(&RunCurves) -> &Series;
        let specs: [(&str, String, &str, &str, Pick); 4] = [
            (
                "eval-vs-steps",
                format!("{env}: greedy evaluation, mean ± std over runs"),
                STEPS,
                EVAL,
                |c| &c.eval_vs_steps,
            ),
            (
                "eval-vs-wall",
                format!("{env}: greedy evaluation against wall time"),
                "wall time (s)",
                EVAL,
                |c| &c.eval_vs_wall,
            ),
            (
                "epsilon",
                format!("{env}: mean ε over the instances"),
                STEPS,
                "mean ε",
                |c| &c.epsilon,
            ),
            (
                "delta-r",
                format!("{env}: RBE-Softmax's mean Δr = |r_LT − r_MT| over the instances"),
                STEPS,
                "mean Δr (reward units)",
                |c| &c.delta_r,
            ),
        ];
        for (suffix, title, x_label, y_label, pick) in specs {
            let stem = format!("{e}-{suffix}");
            let drawn = lines(pick, suffix == "delta-r");
            if drawn.is_empty() {
                continue; // Δr of a report without RBE-Softmax runs
            }
            let plot = LinePlot {
                title,
                x_label,
                y_label,
                lines: drawn,
            };
            render(
                dir,
                &stem,
                |r| draw_lines(r, &plot),
                |r| draw_lines(r, &plot),
            )?;
            out.push(figure(&plot.title, &stem));
        }
        let strip = StripPlot {
            title: format!("{env}: converged score of each run, per variant"),
            variants: vs
                .iter()
                .map(|v| (v.label.clone(), v.runs.iter().map(|r| r.score).collect()))
                .collect(),
        };
        let stem = format!("{e}-converged");
        render(
            dir,
            &stem,
            |r| draw_strip(r, &strip),
            |r| draw_strip(r, &strip),
        )?;
        out.push(figure(&strip.title, &stem));
    }
    Ok(out)
}

/// Draw the figures of `variants` into `<report_dir>/figures/` and give the report's figure
/// section.
pub fn write_section(report_dir: &Path, variants: &[Variant<'_>]) -> anyhow::Result<String> {
    let figures = write_all(&report_dir.join("figures"), "figures", variants)?;
    Ok(to_markdown(&figures))
}

/// The report's figure section: each PNG inline, its SVG linked.
pub fn to_markdown(figures: &[Figure]) -> String {
    let mut s = String::from("\n## Figures\n\n");
    for f in figures {
        s.push_str(&format!(
            "![{}]({})\n\n{} ([SVG]({}))\n\n",
            f.title, f.png, f.title, f.svg
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The legend goes where the lines are not: lines ending low push it to the top, lines at
    /// the top and the bottom to the middle.
    #[test]
    fn the_legend_takes_the_corner_the_lines_leave_free() {
        let line = |ys: &[f64]| -> Line {
            let v = ys.iter().enumerate().map(|(i, &y)| (i as f64, y, 0.0));
            Line {
                colour: 0,
                label: "a".into(),
                points: v.collect(),
            }
        };
        let falling = [line(&[0.5, 0.3, 0.16, 0.16, 0.16])];
        let rising = [line(&[-500.0, -100.0, -80.0, -80.0, -80.0])];
        assert!(matches!(
            legend_corner(&falling, (0.0, 4.0), (0.15, 0.55), 490),
            SeriesLabelPosition::UpperRight
        ));
        assert!(matches!(
            legend_corner(&rising, (0.0, 4.0), (-520.0, -60.0), 490),
            SeriesLabelPosition::LowerRight
        ));
        let both = [line(&[1.0; 5]), line(&[0.5, 0.3, 0.1, 0.1, 0.1])];
        assert!(matches!(
            legend_corner(&both, (0.0, 4.0), (0.05, 1.05), 490),
            SeriesLabelPosition::MiddleRight
        ));
    }

    /// Ticks a twentieth of the span apart read apart: the ε figure's 0.15..0.55 axis read
    /// "0.2, 0.2, 0.3, ..." when every label had one decimal.
    #[test]
    fn tick_labels_tell_neighbouring_ticks_apart() {
        let f = tick_labels(0.15, 0.55);
        let ticks: Vec<String> = (3..=11).map(|i| f(&(i as f64 * 0.05))).collect();
        assert_eq!(ticks[..3], ["0.15", "0.2", "0.25"]);
        let mut unique = ticks.clone();
        unique.dedup();
        assert_eq!(unique, ticks);
        let steps = tick_labels(0.0, 12e6);
        assert_eq!(
            [steps(&0.0), steps(&2e6), steps(&2.5e6)],
            ["0", "2M", "2.5M"]
        );
        let returns = tick_labels(-262.0, -58.0);
        assert_eq!([returns(&-260.0), returns(&-80.0)], ["-260", "-80"]);
        assert_eq!(tick_labels(-1.0, 1.0)(&-0.0001), "0");
        assert_eq!(tick_labels(0.0, 40_000.0)(&20_000.0), "20k");
    }

    /// Empty cells leave their row out (a metrics row before the first evaluation); anything
    /// else that is not a number is a damaged file, named with its line.
    #[test]
    fn columns_skip_empty_cells_and_refuse_damaged_ones() {
        let p = std::env::temp_dir().join(format!("vt-columns-{}.csv", std::process::id()));
        std::fs::write(&p, "a,b,c\n1,,3\n4,5,6\n\n7,8,9\n").unwrap();
        let cols = read_columns(&p, &["a", "b"]).unwrap();
        assert_eq!(cols, vec![vec![4.0, 7.0], vec![5.0, 8.0]]);
        for (text, want) in [
            ("a,b\n1,2\n3,x\n", "line 3 of"),
            ("a,b\n1,2\n3,inf\n", "\"b\" = `inf` is not a finite number"),
            ("a,b\n1\n", "line 2 of"),
        ] {
            std::fs::write(&p, text).unwrap();
            let e = read_columns(&p, &["a", "b"]).unwrap_err().to_string();
            assert!(e.contains(want), "{text:?}: {e}");
        }
        std::fs::remove_file(&p).unwrap();
    }

    #[test]
    fn band_averages_where_every_run_has_data() {
        let a = Series {
            x: vec![0.0, 10.0, 20.0],
            y: vec![0.0, 10.0, 20.0],
        };
        let b = Series {
            x: vec![5.0, 15.0, 30.0],
            y: vec![5.0, 15.0, 30.0],
        };
        let v = band(&[&a, &b]);
        // Common range [5, 20]; points at the union of the x values inside it.
        let xs: Vec<f64> = v.iter().map(|p| p.0).collect();
        assert_eq!(xs, vec![5.0, 10.0, 15.0, 20.0]);
        for &(x, m, s) in &v {
            assert!((m - x).abs() < 1e-12 && s.abs() < 1e-12, "{x} {m} {s}");
        }
        let c = Series {
            x: vec![0.0, 20.0],
            y: vec![2.0, 2.0],
        };
        let d = Series {
            x: vec![0.0, 20.0],
            y: vec![4.0, 4.0],
        };
        let v = band(&[&c, &d]);
        assert!((v[0].1 - 3.0).abs() < 1e-12);
        // Sample std of {2, 4}.
        assert!((v[0].2 - 2f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn quartiles_interpolate() {
        assert_eq!(quartiles(&[1.0, 2.0, 3.0, 4.0, 5.0]), (2.0, 3.0, 4.0));
        assert_eq!(quartiles(&[7.0]), (7.0, 7.0, 7.0));
    }
}
