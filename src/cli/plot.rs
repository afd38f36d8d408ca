//! PNG charts of benchmark reports (plotters, bitmap backend, text through `ab_glyph`).
//!
//! The font is read at run time from `CLUSTRAY_FONT` or the DejaVu Sans of Debian's
//! `fonts-dejavu-core`; without a font the charts cannot be labelled and plotting fails with a
//! message that says so.

use clustray::bench::BenchReport;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// Font files tried in order after `CLUSTRAY_FONT`.
const FONT_PATHS: [&str; 3] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Registers a sans-serif font once; `Err` names where it looked.
fn ensure_font() -> Result<(), String> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let mut paths: Vec<PathBuf> = Vec::new();
        if let Some(p) = std::env::var_os("CLUSTRAY_FONT") {
            paths.push(PathBuf::from(p));
        }
        paths.extend(FONT_PATHS.iter().map(PathBuf::from));
        for p in &paths {
            if let Ok(bytes) = std::fs::read(p) {
                // The font table wants 'static bytes: one font, leaked once per process.
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                if register_font("sans-serif", FontStyle::Normal, bytes).is_ok() {
                    return Ok(());
                }
            }
        }
        Err(format!(
            "no usable TrueType font for the plots (looked at $CLUSTRAY_FONT and {}; install fonts-dejavu-core)",
            FONT_PATHS.join(", ")
        ))
    })
    .clone()
}

/// One line of a chart.
#[derive(Clone, Debug)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// Points (x, y), drawn in x order.
    pub points: Vec<(f64, f64)>,
}

/// Axes and title of a chart.
#[derive(Clone, Debug)]
pub struct Chart {
    /// Title on top.
    pub title: String,
    /// X axis label.
    pub x_label: String,
    /// Y axis label.
    pub y_label: String,
    /// Logarithmic x axis.
    pub log_x: bool,
    /// Draw a dashed horizontal line at y = 1 (the baseline).
    pub unit_line: bool,
}

const W: u32 = 900;
const H: u32 = 560;

fn palette(i: usize) -> RGBColor {
    const C: [RGBColor; 8] = [
        RGBColor(31, 119, 180),
        RGBColor(255, 127, 14),
        RGBColor(44, 160, 44),
        RGBColor(214, 39, 40),
        RGBColor(148, 103, 189),
        RGBColor(140, 86, 75),
        RGBColor(227, 119, 194),
        RGBColor(127, 127, 127),
    ];
    C[i % C.len()]
}

/// Draws `series` into a PNG at `path` (temp file + rename).
pub fn line_chart(path: &Path, chart: &Chart, series: &[Series]) -> Result<(), String> {
    ensure_font()?;
    let pts = series.iter().flat_map(|s| s.points.iter());
    let (mut x0, mut x1, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    for &(x, y) in pts {
        if x.is_finite() && y.is_finite() {
            x0 = x0.min(x);
            x1 = x1.max(x);
            y1 = y1.max(y);
        }
    }
    if !(x0.is_finite() && x1.is_finite()) {
        return Err(format!("{}: nothing to plot", path.display()));
    }
    if chart.log_x {
        x0 = x0.max(1e-9);
    }
    if x1 <= x0 {
        x1 = x0 * 2.0 + 1.0;
    }
    let y1 = if chart.unit_line { y1.max(1.0) } else { y1 } * 1.15 + 1e-9;
    let mut buf = vec![255u8; (W * H * 3) as usize];
    let err = |e: &dyn std::fmt::Display| format!("{}: {e}", path.display());
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let mut b = ChartBuilder::on(&root);
        b.caption(&chart.title, ("sans-serif", 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(70);
        macro_rules! draw {
            ($ctx:expr) => {{
                let mut ctx = $ctx;
                ctx.configure_mesh()
                    .x_desc(chart.x_label.as_str())
                    .y_desc(chart.y_label.as_str())
                    .label_style(("sans-serif", 16))
                    .axis_desc_style(("sans-serif", 18))
                    .draw()
                    .map_err(|e| err(&e))?;
                if chart.unit_line {
                    ctx.draw_series(LineSeries::new(
                        vec![(x0, 1.0), (x1, 1.0)],
                        BLACK.mix(0.4).stroke_width(1),
                    ))
                    .map_err(|e| err(&e))?;
                }
                for (i, s) in series.iter().enumerate() {
                    let c = palette(i);
                    let mut p = s.points.clone();
                    p.sort_by(|a, b| a.0.total_cmp(&b.0));
                    ctx.draw_series(LineSeries::new(p.clone(), c.stroke_width(2)))
                        .map_err(|e| err(&e))?
                        .label(s.label.as_str())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(3))
                        });
                    ctx.draw_series(p.iter().map(|&(x, y)| Circle::new((x, y), 4, c.filled())))
                        .map_err(|e| err(&e))?;
                }
                ctx.configure_series_labels()
                    .background_style(WHITE.mix(0.85))
                    .border_style(BLACK.mix(0.5))
                    .label_font(("sans-serif", 15))
                    .position(SeriesLabelPosition::UpperLeft)
                    .draw()
                    .map_err(|e| err(&e))?;
            }};
        }
        if chart.log_x {
            draw!(b
                .build_cartesian_2d((x0 * 0.8..x1 * 1.25).log_scale(), 0.0..y1)
                .map_err(|e| err(&e))?);
        } else {
            let pad = (x1 - x0) * 0.05;
            draw!(b
                .build_cartesian_2d(x0 - pad..x1 + pad, 0.0..y1)
                .map_err(|e| err(&e))?);
        }
        root.present().map_err(|e| err(&e))?;
    }
    let img = image::RgbImage::from_raw(W, H, buf).ok_or_else(|| err(&"bad image buffer"))?;
    let tmp = path.with_extension("png.tmp");
    img.save_with_format(&tmp, image::ImageFormat::Png)
        .map_err(|e| err(&e))?;
    std::fs::rename(&tmp, path).map_err(|e| err(&e))
}

fn label(backend: &str, mode: &str, order: &str) -> String {
    format!("{backend} {mode} ({order})")
}

/// Writes every chart the report has data for into `dir`; returns the files written.
///
/// - `threads.png`: throughput including ordering vs thread count (if several counts ran);
/// - `sweep-angle.png`, `sweep-cells.png`: speed-up vs Embree random vs epsilon / cells.
pub fn plot_report(report: &BenchReport, dir: &Path) -> Result<Vec<PathBuf>, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut out = Vec::new();
    let mut threads: Vec<usize> = report.results.iter().map(|r| r.threads).collect();
    threads.sort_unstable();
    threads.dedup();
    if threads.len() > 1 {
        let mut series: Vec<Series> = Vec::new();
        for r in &report.results {
            if r.order == "generation" {
                continue;
            }
            let l = label(&r.backend, &r.mode, &r.order);
            let pt = (r.threads as f64, r.mrays_per_s_incl_order);
            match series.iter_mut().find(|s| s.label == l) {
                Some(s) => s.points.push(pt),
                None => series.push(Series {
                    label: l,
                    points: vec![pt],
                }),
            }
        }
        let p = dir.join("threads.png");
        line_chart(
            &p,
            &Chart {
                title: format!("Thread scaling: {}", short(&report.scene)),
                x_label: "threads".into(),
                y_label: "Mrays/s including ordering".into(),
                log_x: false,
                unit_line: false,
            },
            &series,
        )?;
        out.push(p);
    }
    for param in ["angle", "cells"] {
        let pts: Vec<_> = report.sweeps.iter().filter(|p| p.param == param).collect();
        if pts.is_empty() {
            continue;
        }
        let mut series: Vec<Series> = Vec::new();
        for p in &pts {
            for r in &p.results {
                let l = label(&r.backend, &r.mode, "clustered");
                let pt = (p.value, r.ratio_vs_embree_random);
                match series.iter_mut().find(|s| s.label == l) {
                    Some(s) => s.points.push(pt),
                    None => series.push(Series {
                        label: l,
                        points: vec![pt],
                    }),
                }
            }
        }
        let file = dir.join(format!("sweep-{param}.png"));
        line_chart(
            &file,
            &Chart {
                title: format!(
                    "Speed-up vs {}: {}",
                    if param == "angle" {
                        "epsilon"
                    } else {
                        "origin cells"
                    },
                    short(&report.scene)
                ),
                x_label: if param == "angle" {
                    "epsilon (direction cell width, degrees)".into()
                } else {
                    "origin cells per axis".into()
                },
                y_label: "x Embree rtcIntersect1 random (incl. ordering)".into(),
                log_x: true,
                unit_line: true,
            },
            &series,
        )?;
        out.push(file);
    }
    Ok(out)
}

/// `ladder.png` in `dir`: speed-up vs Embree random (including ordering) against the scene's
/// triangle count, one line per (backend, mode, order), from several reports (one per scene).
/// Uses each report's largest thread count.
pub fn plot_ladder(reports: &[BenchReport], dir: &Path) -> Result<PathBuf, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let mut series: Vec<Series> = Vec::new();
    for rep in reports {
        let t = rep.results.iter().map(|r| r.threads).max().unwrap_or(1);
        for r in rep.results.iter().filter(|r| r.threads == t) {
            if r.order == "generation" || r.is_baseline() {
                continue;
            }
            let l = label(&r.backend, &r.mode, &r.order);
            let pt = (rep.triangles.max(1) as f64, r.ratio_vs_embree_random);
            match series.iter_mut().find(|s| s.label == l) {
                Some(s) => s.points.push(pt),
                None => series.push(Series {
                    label: l,
                    points: vec![pt],
                }),
            }
        }
    }
    // Keep the chart readable: the rows that matter for the question asked.
    series
        .retain(|s| s.label.contains("(clustered)") || s.label.starts_with("bvh single (random)"));
    let p = dir.join("ladder.png");
    line_chart(
        &p,
        &Chart {
            title: "Speed-up vs scene size".into(),
            x_label: "triangles".into(),
            y_label: "x Embree rtcIntersect1 random (incl. ordering)".into(),
            log_x: true,
            unit_line: true,
        },
        &series,
    )?;
    Ok(p)
}

fn short(scene: &str) -> String {
    Path::new(scene)
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| scene.to_string())
}
