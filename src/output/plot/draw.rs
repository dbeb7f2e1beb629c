//! Drawing panels with plotters: ticks, colours, frames, markers.

#[allow(unused_imports)]
use super::*;

/// A log-axis tick label: `1e6` for large and small values, `0.8`, `32` otherwise.
pub(super) fn tick(y: f64) -> String {
    if y == 0.0 {
        "0".to_string()
    } else if !(1e-2..1e4).contains(&y) {
        format!("{y:.0e}")
    } else {
        let t = format!("{y:.2}");
        t.trim_end_matches('0').trim_end_matches('.').to_string()
    }
}

/// The colour of the i-th series name of a figure.
pub(super) fn colour(i: usize) -> RGBColor {
    const PALETTE: [RGBColor; 10] = [
        RGBColor(31, 119, 180),
        RGBColor(214, 39, 40),
        RGBColor(44, 160, 44),
        RGBColor(255, 127, 14),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(23, 190, 207),
        RGBColor(127, 127, 127),
        RGBColor(188, 189, 34),
    ];
    PALETTE[i % PALETTE.len()]
}

type DrawResult<T, DB> = std::result::Result<T, DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Draws `panels` side by side on `root`, with the paper's values of `fig`.
/// One panel's contents, drawn on a chart of either y scale.
pub(super) struct Frame<'a> {
    pub(super) panel: &'a Panel,
    pub(super) theirs: &'a [(&'a String, &'a Vec<(f64, f64)>)],
    pub(super) colour_of: &'a dyn Fn(&str) -> RGBColor,
    pub(super) x: (f64, f64),
    pub(super) y0: f64,
}

impl Frame<'_> {
    /// The mesh, our series (lines, points, labels), the paper's points and the legend.
    pub(super) fn draw<'c, DB: DrawingBackend + 'c, Y>(
        &self,
        chart: &mut ChartContext<'c, DB, Cartesian2d<RangedCoordf64, Y>>,
    ) -> DrawResult<(), DB>
    where
        Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
    {
        let (panel, colour_of, (x0, x1), y0) = (self.panel, self.colour_of, self.x, self.y0);
        let theirs = self.theirs;
        chart
            .configure_mesh()
            .x_desc(panel.x_label)
            .y_desc(panel.y_label)
            .label_style(("sans-serif", 13))
            .x_label_formatter(&|x| {
                if (x - x.round()).abs() < 1e-6 {
                    format!("{x:.0}")
                } else {
                    String::new()
                }
            })
            .y_label_formatter(&|y| tick(*y))
            .draw()?;
        // Labels of the first labelled series go above its points, the next below.
        let mut labelled = 0;
        for s in panel.series.iter().filter(|s| !s.points.is_empty()) {
            let c = colour_of(&s.name);
            // A log axis cannot show 0; a linear one can.
            let shown = |y: f64| y > 0.0 || (panel.linear && y == 0.0);
            let positive: Vec<(f64, f64)> = s.points.iter().copied().filter(|p| shown(p.1)).collect();
            if s.level {
                let y = positive.first().map_or(y0, |p| p.1);
                chart
                    .draw_series(DashedLineSeries::new(vec![(x0, y), (x1, y)], 8, 5, c.stroke_width(2)))?
                    .label(format!("{} (isac)", s.name))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
            } else {
                let line = if s.scatter { Vec::new() } else { positive.clone() };
                chart
                    .draw_series(LineSeries::new(line, c.stroke_width(2)))?
                    .label(format!("{} (isac)", s.name))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
                if s.bare {
                    continue;
                }
                // Stable loops: filled markers; unstable ones (spectral radius >= 1): crosses.
                let marks: Vec<((f64, f64), bool)> = s
                    .points
                    .iter()
                    .copied()
                    .zip(s.unstable.iter().copied().chain(std::iter::repeat(false)))
                    .filter(|(p, _)| shown(p.1))
                    .collect();
                chart.draw_series(
                    marks
                        .iter()
                        .filter(|m| !m.1)
                        .map(|&(p, _)| Circle::new(p, 4, c.filled())),
                )?;
                chart.draw_series(
                    marks
                        .iter()
                        .filter(|m| m.1)
                        .map(|&(p, _)| Cross::new(p, 5, c.stroke_width(2))),
                )?;
                let labels = s.points.iter().zip(&s.labels).filter(|(p, _)| shown(p.1));
                let offset = if labelled % 2 == 0 { (-12, -18) } else { (-12, 8) };
                labelled += usize::from(!s.labels.is_empty());
                chart.draw_series(labels.map(|(&p, text)| {
                    EmptyElement::at(p) + Text::new(text.clone(), offset, ("sans-serif", 11).into_font().color(&c))
                }))?;
            }
        }
        for (name, points) in theirs {
            let c = colour_of(name);
            let inside: Vec<(f64, f64)> = points.iter().copied().filter(|p| p.1 > 0.0).collect();
            chart
                .draw_series(inside.iter().map(|&p| Circle::new(p, 6, c.stroke_width(2))))?
                .label(format!("{name} (paper)"))
                .legend(move |(x, y)| Circle::new((x + 9, y), 5, c.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 11))
            .position(if panel.linear {
                SeriesLabelPosition::LowerRight
            } else {
                SeriesLabelPosition::UpperRight
            })
            .draw()?;
        Ok(())
    }
}

pub(super) fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    fig: &str,
    panels: &[Panel],
) -> DrawResult<(), DB> {
    root.fill(&WHITE)?;
    let paper = paper::values(fig);
    let mut names: Vec<String> = Vec::new();
    for p in panels {
        for s in &p.series {
            if !names.contains(&s.name) {
                names.push(s.name.clone());
            }
        }
    }
    let colour_of = |name: &str| colour(names.iter().position(|n| n == name).unwrap_or(0));
    let areas = root.split_evenly((1, panels.len()));
    for (area, panel) in areas.iter().zip(panels) {
        let theirs: Vec<(&String, &Vec<(f64, f64)>)> = paper
            .iter()
            .filter(|((m, s), _)| m == panel.metric && names.contains(s))
            .map(|((_, s), v)| (s, v))
            .collect();
        let xs = panel
            .series
            .iter()
            .filter(|s| !s.level)
            .flat_map(|s| s.points.iter().map(|p| p.0))
            .chain(theirs.iter().flat_map(|(_, v)| v.iter().map(|p| p.0)));
        let (x0, x1) = xs.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| (a.min(x), b.max(x)));
        let (x0, x1) = if x0.is_finite() {
            (x0 - 0.5, x1 + 0.5)
        } else {
            (0.0, 1.0)
        };
        let ys = panel
            .series
            .iter()
            .flat_map(|s| s.points.iter().map(|p| p.1))
            .chain(theirs.iter().flat_map(|(_, v)| v.iter().map(|p| p.1)))
            .filter(|y| (*y > 0.0 || (panel.linear && *y == 0.0)) && y.is_finite());
        let (y0, y1) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), y| (a.min(y), b.max(y)));
        let (y0, y1) = if y0.is_finite() {
            (y0 / 2.0, y1 * 3.0)
        } else {
            (0.1, 10.0)
        };
        let builder = || {
            let mut b = ChartBuilder::on(area);
            b.caption(&panel.title, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(70);
            b
        };
        let frame = Frame {
            panel,
            theirs: &theirs,
            colour_of: &colour_of,
            x: (x0, x1),
            y0,
        };
        if panel.linear {
            // A linear axis, as the paper draws this panel, with a margin around the values.
            let pad = 0.1 * (y1 / 3.0 - y0 * 2.0).max(1e-9);
            let (lo, hi) = ((y0 * 2.0 - pad).max(0.0), y1 / 3.0 + pad);
            frame.draw(&mut builder().build_cartesian_2d(x0..x1, lo..hi)?)?;
        } else {
            frame.draw(&mut builder().build_cartesian_2d(x0..x1, (y0..y1).log_scale())?)?;
        }
    }
    root.present()?;
    Ok(())
}
