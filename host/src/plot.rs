//! SVG figures: line charts with the min–max range over runs shaded, and policy arrow grids.

use crate::grid_view::arrows;
use crate::stats::{Spread, spread};
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;
use tinyrl::env::{Cell, CellKind, GridWorld};
use tinyrl::model::{ActionSet, TabularModel};

/// One series: its mean over runs at each x, and the smallest and largest run.
#[derive(Clone, Debug)]
pub(crate) struct Band {
    /// Legend text.
    pub(crate) label: String,
    /// The x values.
    pub(crate) x: Vec<f64>,
    /// Mean over runs at each x.
    pub(crate) mean: Vec<f64>,
    /// Smallest run at each x.
    pub(crate) min: Vec<f64>,
    /// Largest run at each x.
    pub(crate) max: Vec<f64>,
}

impl Band {
    /// Summarises `runs[run][i]`, the value of each run at `x[i]`. Runs shorter than `x`
    /// contribute where they have values.
    pub(crate) fn from_runs(label: impl Into<String>, x: Vec<f64>, runs: &[Vec<f64>]) -> Band {
        let at: Vec<Spread> = (0..x.len())
            .map(|i| spread(runs.iter().filter_map(|r| r.get(i).copied())))
            .collect();
        Band {
            label: label.into(),
            x,
            mean: at.iter().map(|s| s.mean).collect(),
            min: at.iter().map(|s| s.min).collect(),
            max: at.iter().map(|s| s.max).collect(),
        }
    }
}

/// A chart of one or more [`Band`]s.
#[derive(Clone, Debug)]
pub(crate) struct BandChart {
    /// Caption above the plot.
    pub(crate) title: String,
    /// X axis description.
    pub(crate) x_label: String,
    /// Y axis description.
    pub(crate) y_label: String,
    /// Plot x on a log10 scale (budgets).
    pub(crate) log_x: bool,
    /// The series.
    pub(crate) series: Vec<Band>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(23, 190, 207),
];

fn padded_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let pad = if hi > lo {
        (hi - lo) * 0.05
    } else {
        lo.abs().max(1.0) * 0.05
    };
    lo - pad..hi + pad
}

/// A tick label: whole numbers without a decimal point (budgets, depths, episodes and pool
/// sizes count something), others with at most three decimals.
fn tick(x: &f64) -> String {
    if (x - x.round()).abs() < 1e-9 {
        format!("{:.0}", x.round() + 0.0)
    } else {
        let text = format!("{x:.3}");
        text.trim_end_matches('0').to_string()
    }
}

/// Renders `chart` as an SVG document.
pub(crate) fn band_chart_svg(chart: &BandChart) -> anyhow::Result<String> {
    let all_x = || chart.series.iter().flat_map(|s| s.x.iter().copied());
    let ys = padded_range(
        chart
            .series
            .iter()
            .flat_map(|s| s.min.iter().chain(&s.max).copied()),
    );
    if chart.log_x {
        // Ticks at the measured points only: a log axis's own ticks (…, 50, 60, 70, 80, 90,
        // 100, …) crowd into each other.
        let mut points: Vec<f64> = all_x().filter(|&x| x > 0.0).collect();
        points.sort_by(f64::total_cmp);
        points.dedup();
        let (lo, hi) = match (points.first(), points.last()) {
            (Some(&lo), Some(&hi)) => (lo / 1.2, hi * 1.2),
            _ => (1.0, 10.0),
        };
        draw(chart, (lo..hi).log_scale().with_key_points(points), ys)
    } else {
        draw(chart, padded_range(all_x()), ys)
    }
}

/// Width of the figure, and of the legend column beside the plot (so it hides no data).
const WIDTH: u32 = 940;
const LEGEND: u32 = 250;

fn draw<X>(chart: &BandChart, x: X, y: std::ops::Range<f64>) -> anyhow::Result<String>
where
    X: AsRangedCoord<Value = f64>,
    X::CoordDescType: ValueFormatter<f64>,
{
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (WIDTH, 440)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(&chart.title, ("sans-serif", 18))?;
        let (area, legend) = root.split_horizontally(WIDTH - LEGEND);
        let mut plot = ChartBuilder::on(&area)
            .margin(8)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(x, y)?;
        plot.configure_mesh()
            .x_desc(&chart.x_label)
            .y_desc(&chart.y_label)
            .x_label_formatter(&tick)
            .y_label_formatter(&tick)
            .light_line_style(WHITE.mix(0.0))
            .draw()?;
        for (i, (series, color)) in chart.series.iter().zip(COLORS.iter().cycle()).enumerate() {
            let upper = series.x.iter().zip(&series.max);
            let lower = series.x.iter().zip(&series.min).rev();
            let outline: Vec<(f64, f64)> = upper
                .chain(lower)
                .map(|(&x, &y)| (x, y))
                .filter(|p| p.1.is_finite())
                .collect();
            plot.draw_series(std::iter::once(Polygon::new(
                outline,
                color.mix(0.2).filled(),
            )))?;
            let line = series.x.iter().zip(&series.mean).map(|(&x, &y)| (x, y));
            plot.draw_series(LineSeries::new(line, color.stroke_width(2)))?;
            // The legend entry: a swatch of band and line, then the label.
            let top = 20 + 22 * i as i32;
            legend.draw(&Rectangle::new(
                [(6, top - 6), (30, top + 6)],
                color.mix(0.2).filled(),
            ))?;
            legend.draw(&PathElement::new(
                vec![(6, top), (30, top)],
                color.stroke_width(2),
            ))?;
            legend.draw(&Text::new(
                series.label.as_str(),
                (36, top - 6),
                ("sans-serif", 13),
            ))?;
        }
        root.present()?;
    }
    Ok(svg)
}

/// Renders `chart` and writes it to `path` atomically.
pub(crate) fn write_band_chart(path: &Path, chart: &BandChart) -> anyhow::Result<()> {
    crate::output::write_atomic(path, band_chart_svg(chart)?.as_bytes())
}

/// One arrow grid of a policy figure.
pub(crate) struct PolicyPanel<'a> {
    /// Title above the grid (e.g. "value iteration", "MCTS").
    pub(crate) title: String,
    /// The world drawn.
    pub(crate) world: &'a GridWorld,
    /// The actions drawn in each state, by state index.
    pub(crate) actions: Vec<ActionSet>,
    /// States drawn with a warning background (e.g. where the policy is not optimal).
    pub(crate) flagged: Vec<bool>,
}

impl<'a> PolicyPanel<'a> {
    /// A deterministic policy, `chosen(state)` (`None` where it has no action), drawn with
    /// the states where it is not among `optimal`'s actions flagged. Terminal states draw
    /// no action.
    pub(crate) fn judged(
        title: String,
        world: &'a GridWorld,
        chosen: impl Fn(usize) -> Option<usize>,
        optimal: &[ActionSet],
    ) -> Self {
        let action = |s: usize| chosen(s).filter(|_| !world.is_terminal_index(s));
        let states = 0..world.num_states();
        PolicyPanel {
            title,
            world,
            actions: states
                .clone()
                .map(|s| ActionSet(action(s).map_or(0, |a| 1 << a)))
                .collect(),
            flagged: states
                .map(|s| action(s).is_some_and(|a| !optimal[s].contains(a)))
                .collect(),
        }
    }
}

/// `text` safe inside SVG text and attribute values (the report page escapes with maud).
pub(crate) fn escape(text: &str) -> String {
    text.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Arrow grids side by side as an SVG document, with a caption.
pub(crate) fn policy_svg(caption: &str, panels: &[PolicyPanel<'_>]) -> String {
    const SIDE: usize = 36;
    const GAP: usize = 30;
    /// Panels wrap onto a new row past this width, so wide worlds stay readable.
    const MAX_WIDTH: usize = 1400;
    let width_of = |p: &PolicyPanel<'_>| usize::from(p.world.cols()) * SIDE;
    let band = panels
        .iter()
        .map(|p| usize::from(p.world.rows()) * SIDE)
        .max()
        .unwrap_or(0)
        + 40;
    // Place the panels left to right, wrapping: (left, top) of each.
    let mut places = Vec::with_capacity(panels.len());
    let (mut left, mut top, mut width) = (GAP, 60, 0);
    for panel in panels {
        if left > GAP && left + width_of(panel) > MAX_WIDTH {
            left = GAP;
            top += band;
        }
        places.push((left, top));
        left += width_of(panel) + GAP;
        width = width.max(left);
    }
    let height = top + band;
    let mut svg = String::new();
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" font-family="sans-serif">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let _ = writeln!(
        svg,
        r#"<text x="{GAP}" y="22" font-size="15">{}</text>"#,
        escape(caption)
    );
    for (panel, &(left, top)) in panels.iter().zip(&places) {
        let _ = writeln!(
            svg,
            r#"<text x="{left}" y="{}" font-size="13">{}</text>"#,
            top - 8,
            escape(&panel.title)
        );
        for row in 0..panel.world.rows() {
            for col in 0..panel.world.cols() {
                let cell = Cell::new(row, col);
                let (x, y) = (
                    left + usize::from(col) * SIDE,
                    top + usize::from(row) * SIDE,
                );
                let index = panel.world.index_of(cell);
                let flagged = index.is_some_and(|i| panel.flagged.get(i).copied().unwrap_or(false));
                let fill = match panel.world.kind(cell) {
                    Some(CellKind::Wall) => "#555555",
                    Some(CellKind::Goal) => "#b7e4b0",
                    Some(CellKind::Hazard) => "#f4c2c2",
                    Some(CellKind::Cliff) => "#c9b18b",
                    _ if flagged => "#ffe08a",
                    _ => "#f8f8f8",
                };
                let _ = writeln!(
                    svg,
                    r##"<rect x="{x}" y="{y}" width="{SIDE}" height="{SIDE}" fill="{fill}" stroke="#999"/>"##
                );
                let label = match (panel.world.kind(cell), index) {
                    (Some(CellKind::Goal), _) => "G".to_string(),
                    (_, Some(i)) => arrows(panel.actions.get(i).copied().unwrap_or_default()),
                    _ => String::new(),
                };
                if !label.is_empty() {
                    let _ = writeln!(
                        svg,
                        r#"<text x="{}" y="{}" font-size="16" text-anchor="middle">{}</text>"#,
                        x + SIDE / 2,
                        y + SIDE / 2 + 6,
                        escape(&label)
                    );
                }
            }
        }
    }
    svg.push_str("</svg>\n");
    svg
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_summarises_runs_per_x() {
        let band = Band::from_runs("r", vec![1.0, 2.0], &[vec![1.0, 4.0], vec![3.0, 0.0]]);
        assert_eq!(band.mean, [2.0, 2.0]);
        assert_eq!(band.min, [1.0, 0.0]);
        assert_eq!(band.max, [3.0, 4.0]);
    }

    #[test]
    fn charts_are_svg_documents() {
        let chart = BandChart {
            title: "t <&>".into(),
            x_label: "budget".into(),
            y_label: "return".into(),
            log_x: true,
            series: vec![Band::from_runs("a", vec![10.0, 100.0], &[vec![1.0, 2.0]])],
        };
        let svg = band_chart_svg(&chart).unwrap();
        assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    }
}
