//! The charts (plotters, DejaVu Sans embedded): bar charts beside the paper's values, line charts.

use super::*;

/// One grouped bar chart: per group, one bar per series, and the paper's value of that series
/// (where it has one) as a black tick across the bar.
pub(super) struct Bars {
    title: String,
    groups: Vec<String>,
    /// (legend, colour, per group: this run's value and the paper's).
    series: Vec<(String, [u8; 3], Vec<Cell>)>,
}

/// One bar: this run's value and the paper's.
type Cell = (Option<f64>, Option<f64>);

pub(super) const BASELINE_RGB: [u8; 3] = [150, 150, 160];
pub(super) const OURS_RGB: [u8; 3] = [40, 110, 200];

pub(super) fn series_colour(m: Method) -> [u8; 3] {
    match m {
        Method::Distance => BASELINE_RGB,
        Method::Ours => OURS_RGB,
    }
}

/// The fonts the charts use, from the `dejavu` crate (no system fonts needed).
pub(super) fn register_fonts() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            dejavu::sans::regular(),
        )
        .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(ExperimentError::Font)
    }
}

pub(super) fn plot_err(path: &Path, e: impl std::fmt::Display) -> ExperimentError {
    ExperimentError::Drawing {
        path: path.display().to_string(),
        problem: e.to_string(),
    }
}

/// One line of a [`line_chart`]: its legend, colour and points.
pub type Line = (String, [u8; 3], Vec<(f64, f64)>);

/// Draws `lines` (x, y points) into the PNG `path`, with dots on the points; `y_max` the top
/// of the y axis.
pub fn line_chart(
    path: &Path,
    title: &str,
    (x_desc, y_desc): (&str, &str),
    y_max: f64,
    lines: &[Line],
) -> Result<()> {
    use plotters::prelude::*;
    register_fonts()?;
    let (w, h) = (640u32, 420u32);
    let x_max = lines
        .iter()
        .flat_map(|l| l.2.iter().map(|p| p.0))
        .fold(1.0, f64::max);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 17))
            .margin(12)
            .x_label_area_size(44)
            .y_label_area_size(56)
            .build_cartesian_2d(0f64..x_max * 1.04, 0f64..y_max)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .x_desc(x_desc)
            .y_desc(y_desc)
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        for (legend, rgb, pts) in lines {
            let colour = RGBColor(rgb[0], rgb[1], rgb[2]);
            chart
                .draw_series(LineSeries::new(pts.iter().copied(), colour.stroke_width(2)))
                .map_err(|e| plot_err(path, e))?
                .label(legend.as_str())
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 14, y)], colour.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 3, colour.filled())))
                .map_err(|e| plot_err(path, e))?;
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        root.present().map_err(|e| plot_err(path, e))?;
    }
    let img = RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| plot_err(path, "the chart's buffer has another size"))?;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| ExperimentError::io(d, e))?;
    }
    save_png(img, path)
}

/// Draws `b` into the PNG `path`.
pub(super) fn bar_chart(path: &Path, b: &Bars) -> Result<()> {
    use plotters::prelude::*;
    register_fonts()?;
    let (w, h) = (160 + 110 * b.groups.len() as u32, 480u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(path, e))?;
        let n = b.groups.len() as f64;
        let mut chart = ChartBuilder::on(&root)
            .caption(&b.title, ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(56)
            .y_label_area_size(48)
            // Headroom above 100 for the legend.
            .build_cartesian_2d(0f64..n, 0f64..122f64)
            .map_err(|e| plot_err(path, e))?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .disable_x_axis()
            .y_desc("mAP@0.5 (%)")
            .label_style(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        let k = b.series.len().max(1) as f64;
        let width = 0.8 / k;
        for (si, (legend, rgb, values)) in b.series.iter().enumerate() {
            let colour = RGBColor(rgb[0], rgb[1], rgb[2]);
            let bars = values.iter().enumerate().filter_map(|(g, (v, _))| {
                let x0 = g as f64 + 0.1 + si as f64 * width;
                v.map(|v| Rectangle::new([(x0, 0.0), (x0 + width * 0.92, v)], colour.filled()))
            });
            chart
                .draw_series(bars)
                .map_err(|e| plot_err(path, e))?
                .label(legend.as_str())
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 14, y + 5)], colour.filled())
                });
            let ticks = values.iter().enumerate().filter_map(|(g, (_, paper))| {
                let x0 = g as f64 + 0.1 + si as f64 * width;
                paper.map(|p| {
                    PathElement::new(vec![(x0, p), (x0 + width * 0.92, p)], BLACK.stroke_width(3))
                })
            });
            chart.draw_series(ticks).map_err(|e| plot_err(path, e))?;
        }
        chart
            .draw_series(std::iter::once(PathElement::new(
                vec![(0.0, -10.0), (0.0, -10.0)],
                BLACK.stroke_width(3),
            )))
            .map_err(|e| plot_err(path, e))?
            .label("the paper")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 14, y)], BLACK.stroke_width(3)));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 13))
            .draw()
            .map_err(|e| plot_err(path, e))?;
        // Group names under the axis, centred on their groups.
        for (g, name) in b.groups.iter().enumerate() {
            let (px, py) = chart.backend_coord(&(g as f64 + 0.5, 0.0));
            for (line, text) in name.split('\n').enumerate() {
                root.draw(&Text::new(
                    text.to_string(),
                    (
                        px - 4 * text.chars().count() as i32 + 4,
                        py + 8 + 16 * line as i32,
                    ),
                    ("sans-serif", 13),
                ))
                .map_err(|e| plot_err(path, e))?;
            }
        }
        root.present().map_err(|e| plot_err(path, e))?;
    }
    let img = RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| plot_err(path, "the chart's buffer has another size"))?;
    if let Some(d) = path.parent() {
        std::fs::create_dir_all(d).map_err(|e| ExperimentError::io(d, e))?;
    }
    save_png(img, path)
}

/// Bar charts of the tables as PNG (plotters, DejaVu Sans from the `dejavu` crate): Table I,
/// and detection on `test` and on `test-shifted` by training scenario and object size. The
/// bars are this run; black ticks are the paper's numbers. Returns paths relative to `dir`.
pub fn plots(dir: &Path, r: &DemoResults) -> Result<Vec<String>> {
    let mut out = Vec::new();
    let table1 =
        Bars {
            title: "Table I: annotation mAP@0.5 per training scenario".into(),
            groups: TRAIN_SCENARIOS
                .iter()
                .map(|s| s.name().to_string())
                .collect(),
            series: METHODS
                .iter()
                .enumerate()
                .map(|(mi, m)| {
                    let values =
                        TRAIN_SCENARIOS
                            .iter()
                            .map(|s| {
                                let ours = r
                                    .annotation_map
                                    .get(s.name())
                                    .and_then(|x| x.get(m.name()))
                                    .copied();
                                let paper = PAPER_TABLE_I
                                    .iter()
                                    .find(|p| p.0 == s.name())
                                    .map(|p| if mi == 0 { p.1 } else { p.2 });
                                (ours, paper)
                            })
                            .collect();
                    (m.name().to_string(), series_colour(*m), values)
                })
                .collect(),
        };
    let rel = "plots/table-1-annotation.png".to_string();
    bar_chart(&dir.join(&rel), &table1)?;
    out.push(rel);
    for (test, title) in [
        ("test", "Tables II-III: detection mAP@0.5 on test"),
        (
            "test-shifted",
            "Table IV: detection mAP@0.5 on test-shifted",
        ),
    ] {
        let mut groups = Vec::new();
        let mut cells: Vec<Vec<Cell>> = vec![Vec::new(); METHODS.len()];
        for s in TRAIN_SCENARIOS {
            for (zi, z) in SIZES.iter().enumerate() {
                groups.push(format!("{}\n{}", s.name(), crate::demo::size_name(*z)));
                for (mi, m) in METHODS.iter().enumerate() {
                    let ours = r
                        .detection_map
                        .get(test)
                        .and_then(|x| x.get(s.name()))
                        .and_then(|x| x.get(m.name()))
                        .and_then(|x| x.get(crate::demo::size_name(*z)))
                        .copied();
                    let paper = paper_detection(test, s.name(), *m).map(|p| p[zi]);
                    cells[mi].push((ours, paper));
                }
            }
        }
        let bars = Bars {
            title: title.into(),
            groups,
            series: METHODS
                .iter()
                .zip(cells)
                .map(|(m, v)| (m.name().to_string(), series_colour(*m), v))
                .collect(),
        };
        let rel = format!("plots/detection-{test}.png");
        bar_chart(&dir.join(&rel), &bars)?;
        out.push(rel);
    }
    Ok(out)
}
