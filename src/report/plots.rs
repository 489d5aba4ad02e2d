//! SVG plots (plotters, SVG backend, no system fonts): Gamma histograms per class,
//! FPR/TPR as the decision threshold shifts, a model comparison like the paper's
//! Fig. 9; the log-pdf histogram of a workspace model; LPV-DS demonstrations against
//! their reproductions (with streamlines for a 2-D first-order model); time traces
//! (distance and Gamma over a closed-loop run, Fig. 14 b/c).

use std::ops::Range;

use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

use super::lpv::LpvEvaluation;
use super::workspace::WorkspaceEvaluation;
use super::BoundaryEvaluation;
use crate::model::LpvDsModel;

/// Why a plot could not be drawn.
#[derive(Debug, thiserror::Error)]
#[error("plot: {0}")]
pub struct PlotError(String);

fn err<E: std::fmt::Debug>(e: E) -> PlotError {
    PlotError(format!("{e:?}"))
}

/// The legend every chart draws: framed, on translucent white, at `position`.
fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<(), PlotError> {
    chart
        .configure_series_labels()
        .position(position)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.9))
        .draw()
        .map_err(err)
}

/// A chart on f64 axes, the only kind drawn here.
type Chart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Draws `draw` on a white SVG canvas of `size` pixels and returns the document.
fn svg(
    size: (u32, u32),
    draw: impl FnOnce(&DrawingArea<SVGBackend<'_>, Shift>) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        draw(&root)?;
        root.present().map_err(err)?;
    }
    Ok(out)
}

/// A chart on `area` with the frame every plot uses (12 px margin, 36 px for the x
/// labels, 56 px for the y labels) and, when given, a caption.
fn axes<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    caption: Option<&str>,
    x: Range<f64>,
    y: Range<f64>,
) -> Result<Chart<'a, DB>, PlotError> {
    let mut builder = ChartBuilder::on(area);
    if let Some(title) = caption {
        builder.caption(title, ("sans-serif", 18));
    }
    builder
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(56)
        .build_cartesian_2d(x, y)
        .map_err(err)
}

/// The mesh with both axes described.
fn mesh<DB: DrawingBackend>(
    chart: &mut Chart<'_, DB>,
    x_desc: &str,
    y_desc: &str,
) -> Result<(), PlotError> {
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc(y_desc)
        .draw()
        .map_err(err)
}

/// The legend mark of a bar series: a filled 12 x 10 box.
fn box_mark(color: RGBColor) -> impl Fn((i32, i32)) -> Rectangle<(i32, i32)> {
    move |(x, y)| Rectangle::new([(x, y - 5), (x + 12, y + 5)], color.filled())
}

/// The legend mark of a line series: a 14 px stroke.
fn line_mark(style: impl Into<ShapeStyle>) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    let style = style.into();
    move |(x, y)| PathElement::new([(x, y), (x + 14, y)], style)
}

const SIZE: (u32, u32) = (720, 440);
const COLLIDED: RGBColor = RGBColor(200, 40, 40);
const FREE: RGBColor = RGBColor(30, 100, 200);
// The further colours of the palettes of `compare` and `traces`.
const GREEN: RGBColor = RGBColor(40, 150, 70);
const ORANGE: RGBColor = RGBColor(220, 140, 20);
const PURPLE: RGBColor = RGBColor(120, 60, 170);
const GREY: RGBColor = RGBColor(90, 90, 90);
const TEAL: RGBColor = RGBColor(20, 160, 160);
const PINK: RGBColor = RGBColor(180, 80, 140);

fn span(e: &BoundaryEvaluation) -> (f64, f64) {
    let lo = e
        .gamma
        .iter()
        .filter_map(|v| v.first())
        .fold(f32::INFINITY, |a, &b| a.min(b));
    let hi = e
        .gamma
        .iter()
        .filter_map(|v| v.last())
        .fold(f32::NEG_INFINITY, |a, &b| a.max(b));
    if lo.is_finite() && hi.is_finite() && lo < hi {
        (lo as f64, hi as f64)
    } else {
        (-1.0, 1.0)
    }
}

/// Bins of the histograms.
const BINS: usize = 60;

/// The fraction of `values` in each of [`BINS`] bins of `width` from `lo`; values below
/// the range go in the first bin, above it in the last.
fn fractions<T: Copy + Into<f64>>(values: &[T], lo: f64, width: f64) -> Vec<f64> {
    let mut h = vec![0.0; BINS];
    for v in values {
        let b = ((((*v).into() - lo) / width).max(0.0) as usize).min(BINS - 1);
        h[b] += 1.0 / values.len().max(1) as f64;
    }
    h
}

/// Two groups' histograms over `lo..hi` (fraction of each group per bin, translucent
/// bars, one legend entry each); `marker(chart, top)` draws a vertical line over them
/// before the legend goes at `legend`.
fn group_histograms<T: Copy + Into<f64>>(
    title: &str,
    (lo, hi): (f64, f64),
    groups: [(&[T], RGBColor, &str); 2],
    (x_desc, y_desc): (&str, &str),
    legend: SeriesLabelPosition,
    marker: impl FnOnce(&mut Chart<'_, SVGBackend<'_>>, f64) -> Result<(), PlotError>,
) -> Result<String, PlotError> {
    let width = (hi - lo) / BINS as f64;
    let bins = groups.map(|(v, _, _)| fractions(v, lo, width));
    let top = bins[0]
        .iter()
        .chain(&bins[1])
        .cloned()
        .fold(0.0, f64::max)
        .max(1e-9)
        * 1.1;
    svg(SIZE, |root| {
        let mut chart = axes(root, Some(title), lo..hi, 0.0..top)?;
        mesh(&mut chart, x_desc, y_desc)?;
        for (h, (_, color, name)) in bins.iter().zip(groups) {
            chart
                .draw_series(h.iter().enumerate().map(|(i, v)| {
                    let x0 = lo + i as f64 * width;
                    Rectangle::new([(x0, 0.0), (x0 + width, *v)], color.mix(0.45).filled())
                }))
                .map_err(err)?
                .label(name)
                .legend(box_mark(color));
        }
        marker(&mut chart, top)?;
        draw_legend(&mut chart, legend)
    })
}

/// Histogram of Gamma for collided and boundary pairs (fraction of each class per bin).
pub fn gamma_histogram(e: &BoundaryEvaluation, title: &str) -> Result<String, PlotError> {
    group_histograms(
        title,
        span(e),
        [
            (&e.gamma[0], COLLIDED, "collided (-1)"),
            (&e.gamma[1], FREE, "boundary (+1)"),
        ],
        ("Gamma(x)", "fraction of class"),
        SeriesLabelPosition::MiddleRight,
        |chart, top| {
            chart
                .draw_series(LineSeries::new([(0.0, 0.0), (0.0, top)], BLACK))
                .map_err(err)?;
            Ok(())
        },
    )
}

/// FPR and TPR when pairs are called free above a shifted threshold.
pub fn threshold_sweep(e: &BoundaryEvaluation, title: &str) -> Result<String, PlotError> {
    let (lo, hi) = span(e);
    let steps = 200;
    let points: Vec<(f64, f64, f64)> = (0..=steps)
        .map(|i| {
            let t = lo + (hi - lo) * i as f64 / steps as f64;
            let (fpr, tpr) = e.at_threshold(t);
            (t, fpr, tpr)
        })
        .collect();
    svg(SIZE, |root| {
        let mut chart = axes(root, Some(title), lo..hi, 0.0..1.0)?;
        mesh(&mut chart, "decision threshold on Gamma", "rate")?;
        for (rate, color, name) in [
            (
                points.iter().map(|p| (p.0, p.1)).collect::<Vec<_>>(),
                COLLIDED,
                "FPR (collided called free)",
            ),
            (points.iter().map(|p| (p.0, p.2)).collect(), FREE, "TPR"),
        ] {
            chart
                .draw_series(LineSeries::new(rate, color.stroke_width(2)))
                .map_err(err)?
                .label(name)
                .legend(line_mark(color));
        }
        draw_legend(&mut chart, SeriesLabelPosition::MiddleRight)
    })
}

/// Grouped bars of ACC, F1, 1 - FPR and TPR per model, and N_sv per model, as in the
/// paper's Fig. 9.
pub fn compare(models: &[(String, &BoundaryEvaluation)], title: &str) -> Result<String, PlotError> {
    let metrics = ["ACC", "F1", "1-FPR", "TPR"];
    let palette = [FREE, COLLIDED, GREEN, ORANGE, PURPLE, GREY];
    let m = models.len().max(1);
    let values = |e: &BoundaryEvaluation| [e.acc, e.f1, 1.0 - e.fpr, e.tpr];
    let floor = models
        .iter()
        .flat_map(|(_, e)| values(e))
        .filter(|v| v.is_finite())
        .fold(1.0, f64::min);
    // Zoom on the top of the scale, where these models differ.
    let lo = ((floor - 0.02).max(0.0) * 50.0).floor() / 50.0;
    let nsv_max = models.iter().map(|(_, e)| e.n_sv).max().unwrap_or(1).max(1) as f64 * 1.15;
    svg((900, 440), |root| {
        let (left, right) = root.split_horizontally(620);
        let mut chart = axes(&left, Some(title), 0.0..metrics.len() as f64, lo..1.0)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(metrics.len() * 2 + 1)
            .x_label_formatter(&|x| {
                let i = (*x - 0.5).round();
                if (x - 0.5 - i).abs() < 1e-6 && i >= 0.0 && (i as usize) < metrics.len() {
                    metrics[i as usize].to_string()
                } else {
                    String::new()
                }
            })
            .y_desc("rate")
            .draw()
            .map_err(err)?;
        let w = 0.8 / m as f64;
        for (k, (name, e)) in models.iter().enumerate() {
            let color = palette[k % palette.len()];
            let v = values(e);
            chart
                .draw_series((0..metrics.len()).map(|i| {
                    let x0 = i as f64 + 0.1 + k as f64 * w;
                    Rectangle::new([(x0, lo), (x0 + w * 0.9, v[i].max(lo))], color.filled())
                }))
                .map_err(err)?
                .label(name.as_str())
                .legend(box_mark(color));
        }
        draw_legend(&mut chart, SeriesLabelPosition::LowerLeft)?;
        let mut nsv = axes(&right, Some("N_sv"), 0.0..m as f64, 0.0..nsv_max)?;
        nsv.configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .draw()
            .map_err(err)?;
        nsv.draw_series(models.iter().enumerate().map(|(k, (_, e))| {
            Rectangle::new(
                [(k as f64 + 0.15, 0.0), (k as f64 + 0.85, e.n_sv as f64)],
                palette[k % palette.len()].filled(),
            )
        }))
        .map_err(err)?;
        Ok(())
    })
}

/// Histogram of the log pdf of the held-out reachable points and of the unreachable
/// probes (fraction of each group per bin), with the threshold log(delta). Far probes
/// have log pdfs of -1e3 and below: values under the plotted range go in its first bin.
pub fn log_pdf_histogram(e: &WorkspaceEvaluation, title: &str) -> Result<String, PlotError> {
    let thr = e.threshold_log_pdf;
    let all = e.log_pdf.iter().flatten().copied();
    let (min, max) = all.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let hi = if max.is_finite() {
        max.max(thr)
    } else {
        thr + 1.0
    };
    let floor = thr - 2.0 * (hi - thr).max(1.0);
    let lo = if min.is_finite() {
        min.max(floor)
    } else {
        floor
    };
    let (lo, hi) = if lo < hi {
        (lo, hi)
    } else {
        (lo - 1.0, hi + 1.0)
    };
    group_histograms(
        title,
        (lo, hi),
        [
            (&e.log_pdf[0], FREE, "held-out reachable"),
            (&e.log_pdf[1], COLLIDED, "unreachable probes"),
        ],
        (
            &format!("log pdf (below {lo:.1}: first bin)"),
            "fraction of group",
        ),
        SeriesLabelPosition::UpperLeft,
        |chart, top| {
            chart
                .draw_series(LineSeries::new(
                    [(thr, 0.0), (thr, top)],
                    BLACK.stroke_width(2),
                ))
                .map_err(err)?
                .label("threshold log(delta)")
                .legend(line_mark(BLACK));
            Ok(())
        },
    )
}

const DEMO: RGBColor = RGBColor(30, 100, 200);
const REPRO: RGBColor = RGBColor(200, 40, 40);
const STREAM: RGBColor = RGBColor(170, 170, 170);

/// Bounding box of the demonstrations and the target in dims `(i, j)`, padded.
fn panel_box(e: &LpvEvaluation, i: usize, j: usize) -> ((f64, f64), (f64, f64)) {
    let mut bx = (e.target[i], e.target[i]);
    let mut by = (e.target[j], e.target[j]);
    for p in &e.paths {
        for r in p.demo.outer_iter() {
            bx = (bx.0.min(r[i]), bx.1.max(r[i]));
            by = (by.0.min(r[j]), by.1.max(r[j]));
        }
    }
    let pad = |(a, b): (f64, f64)| {
        let w = (b - a).max(1e-9);
        (a - 0.1 * w, b + 0.1 * w)
    };
    (pad(bx), pad(by))
}

/// Points of a reproduction up to the first one far outside the box (a diverging
/// reproduction would otherwise stretch the axes to nothing).
fn clipped(
    path: &ndarray::Array2<f64>,
    i: usize,
    j: usize,
    bx: (f64, f64),
    by: (f64, f64),
) -> Vec<(f64, f64)> {
    let (wx, wy) = (bx.1 - bx.0, by.1 - by.0);
    path.outer_iter()
        .map(|r| (r[i], r[j]))
        .take_while(|&(x, y)| {
            x.is_finite()
                && y.is_finite()
                && x >= bx.0 - wx
                && x <= bx.1 + wx
                && y >= by.0 - wy
                && y <= by.1 + wy
        })
        .collect()
}

/// Streamlines of a 2-D first-order model over a 12 x 12 grid of starts: the
/// normalised field integrated (midpoint rule) for a fixed arc length.
fn streamlines(model: &LpvDsModel, bx: (f64, f64), by: (f64, f64)) -> Vec<Vec<(f64, f64)>> {
    const GRID: usize = 12;
    const STEPS: usize = 30;
    let h = ((bx.1 - bx.0).powi(2) + (by.1 - by.0).powi(2)).sqrt() / (6.0 * STEPS as f64);
    let mut theta = vec![0.0; model.n_components()];
    let mut v = [0.0; 2];
    let mut dir = |x: [f64; 2], theta: &mut [f64]| -> Option<[f64; 2]> {
        model.velocity(&x, theta, &mut v).ok()?;
        let n = (v[0] * v[0] + v[1] * v[1]).sqrt();
        (n > 1e-12 && n.is_finite()).then(|| [v[0] / n, v[1] / n])
    };
    let mut lines = Vec::new();
    for a in 0..GRID {
        for b in 0..GRID {
            let mut x = [
                bx.0 + (a as f64 + 0.5) / GRID as f64 * (bx.1 - bx.0),
                by.0 + (b as f64 + 0.5) / GRID as f64 * (by.1 - by.0),
            ];
            let mut line = vec![(x[0], x[1])];
            for _ in 0..STEPS {
                let Some(d1) = dir(x, &mut theta) else { break };
                let mid = [x[0] + 0.5 * h * d1[0], x[1] + 0.5 * h * d1[1]];
                let Some(d2) = dir(mid, &mut theta) else {
                    break;
                };
                x = [x[0] + h * d2[0], x[1] + h * d2[1]];
                line.push((x[0], x[1]));
            }
            if line.len() > 1 {
                lines.push(line);
            }
        }
    }
    lines
}

/// Demonstrations (blue) against their reproductions from the same start (red), the
/// target marked: one panel for d = 2 (with the streamlines of a first-order `model`),
/// the x1-x2, x1-x3 and x2-x3 projections for d >= 3, position against time for d = 1.
pub fn lpv_reproductions(
    e: &LpvEvaluation,
    model: Option<&LpvDsModel>,
    title: &str,
) -> Result<String, PlotError> {
    let panels: Vec<(usize, usize)> = match e.dim {
        0 | 1 => vec![],
        2 => vec![(0, 1)],
        _ => vec![(0, 1), (0, 2), (1, 2)],
    };
    let width = if panels.len() > 1 { 1200 } else { 720 };
    svg((width, 520), |root| {
        let root = root.titled(title, ("sans-serif", 18)).map_err(err)?;
        if panels.is_empty() {
            time_panel(&root, e)?;
        } else {
            let areas = root.split_evenly((1, panels.len()));
            for (area, &(i, j)) in areas.iter().zip(&panels) {
                let (bx, by) = panel_box(e, i, j);
                let mut chart = axes(area, None, bx.0..bx.1, by.0..by.1)?;
                mesh(&mut chart, &format!("x{}", i + 1), &format!("x{}", j + 1))?;
                if let Some(m) = model.filter(|m| m.order() == 1 && e.dim == 2) {
                    for line in streamlines(m, bx, by) {
                        let head = *line.last().expect("two points");
                        chart
                            .draw_series(LineSeries::new(line, STREAM.stroke_width(1)))
                            .map_err(err)?;
                        chart
                            .draw_series([Circle::new(head, 2, STREAM.filled())])
                            .map_err(err)?;
                    }
                }
                for (k, p) in e.paths.iter().enumerate() {
                    let demo = chart
                        .draw_series(LineSeries::new(
                            p.demo.outer_iter().map(|r| (r[i], r[j])),
                            DEMO.stroke_width(2),
                        ))
                        .map_err(err)?;
                    if k == 0 {
                        demo.label("demonstration")
                            .legend(line_mark(DEMO.stroke_width(2)));
                    }
                    let rep = chart
                        .draw_series(LineSeries::new(
                            clipped(&p.reproduction, i, j, bx, by),
                            REPRO.stroke_width(1),
                        ))
                        .map_err(err)?;
                    if k == 0 {
                        rep.label("reproduction")
                            .legend(line_mark(REPRO.stroke_width(1)));
                    }
                }
                chart
                    .draw_series([Cross::new(
                        (e.target[i], e.target[j]),
                        7,
                        BLACK.stroke_width(2),
                    )])
                    .map_err(err)?
                    .label("target")
                    .legend(|(x, y)| Cross::new((x + 7, y), 5, BLACK.stroke_width(2)));
                draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
            }
        }
        Ok(())
    })
}

fn time_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    e: &LpvEvaluation,
) -> Result<(), PlotError> {
    type Curve = Vec<(f64, f64)>;
    let series: Vec<(Curve, Curve)> = e
        .paths
        .iter()
        .map(|p| {
            let demo = p
                .demo_time
                .iter()
                .zip(p.demo.column(0))
                .map(|(t, x)| (*t, *x))
                .collect();
            let rep = p
                .reproduction
                .column(0)
                .iter()
                .enumerate()
                .map(|(k, x)| (k as f64 * e.dt, *x))
                .filter(|(_, x)| x.is_finite())
                .collect();
            (demo, rep)
        })
        .collect();
    let (mut t1, mut lo, mut hi) = (1e-9f64, e.target[0], e.target[0]);
    for (d, _) in &series {
        for &(t, x) in d {
            t1 = t1.max(t);
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    let pad = (hi - lo).max(1e-9) * 0.1;
    let mut chart = axes(area, None, 0.0..t1 * 1.5, lo - pad..hi + pad)?;
    mesh(&mut chart, "t (s)", "x1")?;
    for (demo, rep) in series {
        chart
            .draw_series(LineSeries::new(demo, DEMO.stroke_width(2)))
            .map_err(err)?;
        chart
            .draw_series(LineSeries::new(
                rep.into_iter()
                    .take_while(|(t, x)| *t <= t1 * 1.5 && (lo - pad..=hi + pad).contains(x)),
                REPRO.stroke_width(1),
            ))
            .map_err(err)?;
    }
    chart
        .draw_series(LineSeries::new(
            [(0.0, e.target[0]), (t1 * 1.5, e.target[0])],
            BLACK,
        ))
        .map_err(err)?;
    Ok(())
}

/// One curve of [`traces`]: `y` over `t`, same length. Non-finite samples are skipped.
#[derive(Debug, Clone, Copy)]
pub struct TraceSeries<'a> {
    pub label: &'a str,
    pub t: &'a [f64],
    pub y: &'a [f64],
}

/// Time traces of several runs in one chart, with dashed horizontal reference lines
/// (`(value, label)`, e.g. contact at 0 or the Gamma barrier). The y range covers every
/// finite sample and every reference line.
pub fn traces(
    title: &str,
    y_desc: &str,
    series: &[TraceSeries],
    references: &[(f64, &str)],
) -> Result<String, PlotError> {
    let palette = [COLLIDED, FREE, GREEN, ORANGE, PURPLE, GREY, TEAL, PINK];
    let finite = |v: &f64| v.is_finite();
    let t_hi = series
        .iter()
        .flat_map(|s| s.t.iter().copied().filter(finite))
        .fold(0.0f64, f64::max)
        .max(1e-3);
    let ys = series
        .iter()
        .flat_map(|s| s.y.iter().copied().filter(finite))
        .chain(references.iter().map(|r| r.0).filter(finite));
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if lo.is_finite() && hi > lo {
        let pad = 0.05 * (hi - lo);
        (lo - pad, hi + pad)
    } else if lo.is_finite() {
        (lo - 1.0, lo + 1.0)
    } else {
        (-1.0, 1.0)
    };
    svg(SIZE, |root| {
        let mut chart = axes(root, Some(title), 0.0..t_hi, lo..hi)?;
        mesh(&mut chart, "time (s)", y_desc)?;
        let greys = [BLACK, RGBColor(110, 110, 110), RGBColor(170, 170, 170)];
        for (k, &(value, label)) in references.iter().enumerate() {
            if !value.is_finite() {
                continue;
            }
            let grey = greys[k % greys.len()];
            chart
                .draw_series(DashedLineSeries::new(
                    [(0.0, value), (t_hi, value)],
                    6,
                    4,
                    grey.stroke_width(1),
                ))
                .map_err(err)?
                .label(label)
                .legend(line_mark(grey));
        }
        for (k, s) in series.iter().enumerate() {
            let color = palette[k % palette.len()];
            let points: Vec<(f64, f64)> =
                s.t.iter()
                    .zip(s.y)
                    .filter(|(t, y)| t.is_finite() && y.is_finite())
                    .map(|(t, y)| (*t, *y))
                    .collect();
            chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(err)?
                .label(s.label)
                .legend(line_mark(color));
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
    })
}
