//! Plots (SVG and PNG, plotters): a ride at a glance, the compare bar chart, fuel vs speed.
//!
//! PNG text is rendered with the bundled DejaVu Sans (assets/, Bitstream Vera licence) through
//! plotters' `ab_glyph` feature, so no system font or fontconfig is needed.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Once;

use crate::error::{Error, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use crate::analysis::Mode;
use crate::compare::Comparison;
use crate::report::{AnalyzedRide, RideSummary};
use crate::stats::crank_angle;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

fn register_font() {
    REGISTER.call_once(|| {
        // The bundled font is valid; if registration ever failed, PNG text would be missing
        // but plotting would still work.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREEN: RGBColor = RGBColor(44, 160, 44);
const RED_LIMIT: RGBColor = RGBColor(214, 39, 40);
const PURPLE: RGBColor = RGBColor(148, 103, 189);
const GREY: RGBColor = RGBColor(127, 127, 127);

fn mode_color(m: Option<Mode>) -> RGBColor {
    match m {
        Some(Mode::Vc) => GREEN,
        Some(Mode::Original) => ORANGE,
        None => GREY,
    }
}

fn err<E: std::fmt::Debug>(e: E) -> Error {
    Error::Plot(format!("{e:?}"))
}

/// Min/max decimation into at most `buckets` time buckets: keeps the envelope of dense series.
pub fn decimate(points: &[(f64, f64)], buckets: usize) -> Vec<(f64, f64)> {
    if points.len() <= buckets * 2 || buckets == 0 {
        return points.to_vec();
    }
    let (t0, t1) = match (points.first(), points.last()) {
        (Some(a), Some(b)) if b.0 > a.0 => (a.0, b.0),
        _ => return points.to_vec(),
    };
    let width = (t1 - t0) / buckets as f64;
    let mut out = Vec::with_capacity(buckets * 2);
    // (bucket, lowest point, highest point) of the bucket being filled.
    type Bucket = (usize, (f64, f64), (f64, f64));
    let mut current: Option<Bucket> = None;
    for &p in points {
        let b = (((p.0 - t0) / width) as usize).min(buckets - 1);
        match &mut current {
            Some((cb, lo, hi)) if *cb == b => {
                if p.1 < lo.1 {
                    *lo = p;
                }
                if p.1 > hi.1 {
                    *hi = p;
                }
            }
            _ => {
                if let Some((_, lo, hi)) = current.take() {
                    push_pair(&mut out, lo, hi);
                }
                current = Some((b, p, p));
            }
        }
    }
    if let Some((_, lo, hi)) = current {
        push_pair(&mut out, lo, hi);
    }
    out
}

fn push_pair(out: &mut Vec<(f64, f64)>, lo: (f64, f64), hi: (f64, f64)) {
    if lo.0 <= hi.0 {
        out.push(lo);
        if hi != lo {
            out.push(hi);
        }
    } else {
        out.push(hi);
        out.push(lo);
    }
}

/// A time-series panel: f64 x and y.
type Panel<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// Tick labels.
const TICK_FONT: (&str, u32) = ("sans-serif", 14);
/// Axis titles.
const DESC_FONT: (&str, u32) = ("sans-serif", 16);

/// `p` moved onto the edges of the `x` and `y` ranges where it lies outside them: plotters maps
/// coordinates outside a chart's range to pixels outside its plot area without clipping, so every
/// series goes through this and stays inside the axes.
fn clamp_point(p: (f64, f64), x: &Range<f64>, y: &Range<f64>) -> (f64, f64) {
    (p.0.clamp(x.start, x.end), p.1.clamp(y.start, y.end))
}

/// Splits a polyline, given in pixels, into runs that turn by at most 120 degrees at each
/// vertex; returns the index ranges (neighbouring runs share their end vertex). The bitmap
/// backend fills a line wider than 1 px as one polygon whose inner edge, at a near-reversal
/// (a min/max-decimated signal zigzags), is offset far along the segments: spikes that leave
/// the plot area. Runs without sharp turns don't have them.
fn gentle_runs(px: &[(i32, i32)]) -> Vec<Range<usize>> {
    let mut runs = Vec::new();
    let mut start = 0;
    // Direction of the last non-zero segment of the current run.
    let mut last: Option<(f64, f64)> = None;
    for i in 1..px.len() {
        let d = (
            f64::from(px[i].0 - px[i - 1].0),
            f64::from(px[i].1 - px[i - 1].1),
        );
        let len = d.0.hypot(d.1);
        if len == 0.0 {
            continue;
        }
        let d = (d.0 / len, d.1 / len);
        if let Some(l) = last {
            if l.0 * d.0 + l.1 * d.1 < -0.5 {
                runs.push(start..i);
                start = i - 1;
            }
        }
        last = Some(d);
    }
    if px.len() > start + 1 {
        runs.push(start..px.len());
    }
    runs
}

/// Draws `points` (clamped to the chart's range) as a line in `style`, with a legend entry
/// `label` (same style) when given.
fn line<DB: DrawingBackend>(
    chart: &mut Panel<'_, DB>,
    points: &[(f64, f64)],
    style: ShapeStyle,
    label: Option<&str>,
) -> Result<()> {
    let (x, y) = (chart.x_range(), chart.y_range());
    let points: Vec<(f64, f64)> = points.iter().map(|p| clamp_point(*p, &x, &y)).collect();
    // 1-px lines are drawn segment by segment, without that polygon: one run.
    let runs: Vec<Range<usize>> = if style.stroke_width > 1 {
        let px: Vec<(i32, i32)> = points.iter().map(|p| chart.backend_coord(p)).collect();
        gentle_runs(&px)
    } else {
        std::iter::once(0..points.len()).collect()
    };
    let series = chart
        .draw_series(
            runs.into_iter()
                .map(|r| PathElement::new(points[r].to_vec(), style)),
        )
        .map_err(err)?;
    if let Some(label) = label {
        series
            .label(label)
            .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    }
    Ok(())
}

/// Width of the y label area of the ride panels, px: room for tick labels such as
/// `10 deg BTDC` plus the rotated axis title beside them, the same on every panel so the time
/// axes line up.
const RIDE_Y_LABEL_AREA: u32 = 125;

/// One panel of the ride plot: time on x, `y_desc` on y, both axes titled, tick labels and
/// titles apart; `y_labels` formats the y ticks when given.
fn ride_panel<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    x_max: f64,
    y: (f64, f64),
    x_desc: &str,
    y_desc: &str,
    y_labels: Option<&dyn Fn(&f64) -> String>,
) -> Result<Panel<'a, DB>> {
    let mut c = ChartBuilder::on(area)
        .margin_top(10)
        .margin_bottom(4)
        .margin_left(8)
        .margin_right(25)
        .x_label_area_size(48)
        .y_label_area_size(RIDE_Y_LABEL_AREA)
        .build_cartesian_2d(0.0..x_max, y.0..y.1)
        .map_err(err)?;
    let mut mesh = c.configure_mesh();
    mesh.x_desc(x_desc)
        .y_desc(y_desc)
        .label_style(TICK_FONT)
        .axis_desc_style(DESC_FONT)
        .light_line_style(WHITE);
    if let Some(f) = y_labels {
        mesh.y_label_formatter(f);
    }
    mesh.draw().map_err(err)?;
    Ok(c)
}

fn draw_legend<'a, DB: DrawingBackend + 'a>(chart: &mut Panel<'a, DB>) -> Result<()> {
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(TICK_FONT)
        .draw()
        .map_err(err)
}

fn range_of(values: impl Iterator<Item = f64>, min_span: f64) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, min_span);
    }
    if hi - lo < min_span {
        hi = lo + min_span;
    }
    let pad = (hi - lo) * 0.05;
    (lo - pad, hi + pad)
}

/// Draws the same body into `stem.svg` and `stem.png` in `dir`; evaluates to the paths.
macro_rules! render_both {
    ($dir:expr, $stem:expr, $size:expr, |$root:ident| $body:block) => {{
        register_font();
        let svg = $dir.join(format!("{}.svg", $stem));
        let png = $dir.join(format!("{}.png", $stem));
        {
            let $root = SVGBackend::new(&svg, $size).into_drawing_area();
            $body
            $root.present().map_err(err)?;
        }
        {
            let $root = BitMapBackend::new(&png, $size).into_drawing_area();
            $body
            $root.present().map_err(err)?;
        }
        Ok::<Vec<PathBuf>, Error>(vec![svg, png])
    }};
}

/// Velocity (set/measured), throttle, fuel per cycle and ignition advance over time.
pub fn ride_plot(
    ride: &AnalyzedRide,
    summary: &RideSummary,
    dir: &Path,
    stem: &str,
    limit_kmh: f64,
) -> Result<Vec<PathBuf>> {
    let s = &ride.series;
    let duration = summary.duration_s.max(1.0);
    let (scale, unit) = if duration > 600.0 {
        (60.0, "min")
    } else {
        (1.0, "s")
    };
    let x_max = duration / scale;
    let buckets = 1500;
    let measured = decimate(
        &s.velocity
            .iter()
            .map(|p| (p.0 / scale, p.2))
            .collect::<Vec<_>>(),
        buckets,
    );
    let set = decimate(
        &s.velocity
            .iter()
            .map(|p| (p.0 / scale, p.1))
            .collect::<Vec<_>>(),
        buckets,
    );
    let valve = decimate(
        &s.throttle
            .iter()
            .filter_map(|p| p.2.map(|v| (p.0 / scale, v)))
            .collect::<Vec<_>>(),
        buckets,
    );
    let grip = decimate(
        &s.throttle
            .iter()
            .filter_map(|p| p.1.map(|v| (p.0 / scale, v)))
            .collect::<Vec<_>>(),
        buckets,
    );
    let fuel = decimate(
        &s.cycles
            .iter()
            .map(|c| (c.t_s / scale, c.fuel_ul))
            .collect::<Vec<_>>(),
        buckets,
    );
    let advance = decimate(
        &s.ignition
            .iter()
            .map(|p| (p.0 / scale, p.1))
            .collect::<Vec<_>>(),
        buckets,
    );
    let v_max = range_of(
        measured
            .iter()
            .chain(set.iter())
            .map(|p| p.1)
            .chain([limit_kmh + 3.0]),
        10.0,
    )
    .1;
    let fuel_range = range_of(fuel.iter().map(|p| p.1).chain([0.0]), 1.0);
    let adv_range = range_of(advance.iter().map(|p| p.1).chain([0.0]), 5.0);
    let opt = |x: Option<f64>, d: usize| x.map_or("n/a".to_string(), |v| format!("{v:.d$}"));
    let title = format!(
        "{} [{}]   {} km   {} ml   {} l/100 km   at the limit {} % of the time",
        summary.file,
        summary.mode.map_or("unknown", Mode::name),
        opt(summary.distance_km, 2),
        opt(summary.fuel_ml, 1),
        opt(summary.l_per_100km, 2),
        opt(summary.at_limit_share_percent, 0)
    );
    render_both!(dir, stem, (1400, 1100), |root| {
        root.fill(&WHITE).map_err(err)?;
        let (head, body) = root.split_vertically(40);
        head.draw(&Text::new(
            title.clone(),
            (20, 10),
            ("sans-serif", 22).into_font(),
        ))
        .map_err(err)?;
        let panels = body.split_evenly((4, 1));
        let x_desc = format!("time ({unit})");
        // 1: velocity.
        {
            let mut c = ride_panel(
                &panels[0],
                x_max,
                (0.0, v_max),
                &x_desc,
                "velocity (km/h)",
                None,
            )?;
            line(
                &mut c,
                &[(0.0, limit_kmh), (x_max, limit_kmh)],
                RED_LIMIT.stroke_width(1),
                Some(&format!("limit {limit_kmh} km/h")),
            )?;
            // Original mode has no set velocity (logged as 0): no line for it then.
            if set.iter().any(|p| p.1 > 0.0) {
                line(&mut c, &set, ORANGE.stroke_width(2), Some("set"))?;
            }
            line(
                &mut c,
                &measured,
                BLUE.stroke_width(2),
                Some("measured (front wheel)"),
            )?;
            draw_legend(&mut c)?;
        }
        // 2: throttle.
        {
            let mut c = ride_panel(
                &panels[1],
                x_max,
                (0.0, 105.0),
                &x_desc,
                "throttle (%)",
                None,
            )?;
            line(&mut c, &grip, GREY.stroke_width(1), Some("grip"))?;
            line(&mut c, &valve, GREEN.stroke_width(2), Some("valve"))?;
            draw_legend(&mut c)?;
        }
        // 3: fuel per cycle.
        {
            let mut c = ride_panel(
                &panels[2],
                x_max,
                (fuel_range.0.max(0.0), fuel_range.1),
                &x_desc,
                "fuel per cycle (µl)",
                None,
            )?;
            line(&mut c, &fuel, BLUE.stroke_width(1), None)?;
        }
        // 4: ignition timing, signed deg BTDC, ticks printed as BTDC / ATDC.
        {
            let ticks = |deg: &f64| crank_angle(*deg, 0);
            let mut c = ride_panel(
                &panels[3],
                x_max,
                adv_range,
                &x_desc,
                "ignition timing",
                Some(&ticks),
            )?;
            line(
                &mut c,
                &[(0.0, 0.0), (x_max, 0.0)],
                BLACK.mix(0.5).stroke_width(1),
                Some("TDC"),
            )?;
            line(&mut c, &advance, PURPLE.stroke_width(2), Some("ignition"))?;
            draw_legend(&mut c)?;
        }
    })
}

/// Bar chart of l/100 km per mode (mean, error bar = standard deviation, dots = rides): the
/// modes are named under their bars, with the number of rides; the bars carry their value.
pub fn compare_plot(c: &Comparison, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    let modes = [
        (Mode::Original, &c.original, "original"),
        (Mode::Vc, &c.vc, "velocity control (VC)"),
    ];
    let y_max = c
        .rows
        .iter()
        .filter_map(|r| r.l_per_100km)
        .chain(modes.iter().filter_map(|(_, s, _)| {
            s.l_per_100km
                .mean
                .map(|m| m + s.l_per_100km.std_dev.unwrap_or(0.0))
        }))
        .fold(0.5f64, f64::max)
        * 1.2;
    let title = format!(
        "Fuel consumption per mode: saving {} %, CO2 saved {} g/100 km",
        c.saving_percent.map_or("n/a".into(), |v| format!("{v:.1}")),
        c.co2_saved_g_per_100km
            .map_or("n/a".into(), |v| format!("{v:.0}"))
    );
    let rides_of = |mode: Mode| c.rows.iter().filter(|r| r.mode == mode).count();
    // Bar i is centred on x = i; the x range -0.5..1.5 puts the axis's key points (3 at most) on
    // 0 and 1, where the formatter names the modes.
    let mode_label = |x: &f64| {
        modes
            .iter()
            .enumerate()
            .find(|(i, _)| (*x - *i as f64).abs() < 0.25)
            .map_or(String::new(), |(_, (mode, _, name))| {
                let n = rides_of(*mode);
                format!("{name}, {n} ride{}", if n == 1 { "" } else { "s" })
            })
    };
    render_both!(dir, stem, (800, 600), |root| {
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title.as_str(), ("sans-serif", 20))
            .margin(15)
            .margin_right(25)
            .x_label_area_size(60)
            .y_label_area_size(80)
            .build_cartesian_2d(-0.5..1.5, 0.0..y_max)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(3)
            .x_label_formatter(&mode_label)
            .x_desc("driving mode")
            .y_desc("fuel consumption (l/100 km)")
            .label_style(("sans-serif", 16))
            .axis_desc_style(DESC_FONT)
            .light_line_style(WHITE)
            .draw()
            .map_err(err)?;
        let y_range = 0.0..y_max;
        let inside = |y: f64| y.clamp(y_range.start, y_range.end);
        // Legend entries (bar, error bar, ride dot) once each, from the first mode that has one.
        let mut legend = [false; 3];
        for (i, (mode, st, _)) in modes.iter().enumerate() {
            let x = i as f64;
            if let Some(mean) = st.l_per_100km.mean {
                let color = mode_color(Some(*mode));
                let bar = chart
                    .draw_series([Rectangle::new(
                        [(x - 0.3, 0.0), (x + 0.3, inside(mean))],
                        color.mix(0.6).filled(),
                    )])
                    .map_err(err)?;
                if !std::mem::replace(&mut legend[0], true) {
                    bar.label("mean per mode").legend(|(x, y)| {
                        Rectangle::new([(x, y - 6), (x + 20, y + 6)], GREY.mix(0.6).filled())
                    });
                }
                chart
                    .draw_series([Text::new(
                        format!("{mean:.2} l/100 km"),
                        (x, inside(mean * 0.5)),
                        ("sans-serif", 18)
                            .into_font()
                            .into_text_style(&root)
                            .pos(Pos::new(HPos::Center, VPos::Center)),
                    )])
                    .map_err(err)?;
                if let Some(sd) = st.l_per_100km.std_dev {
                    let bar = chart
                        .draw_series([ErrorBar::new_vertical(
                            x,
                            inside(mean - sd),
                            inside(mean),
                            inside(mean + sd),
                            BLACK.stroke_width(2),
                            20,
                        )])
                        .map_err(err)?;
                    if !std::mem::replace(&mut legend[1], true) {
                        bar.label("± 1 standard deviation of the rides")
                            .legend(|(x, y)| {
                                PathElement::new([(x + 10, y - 6), (x + 10, y + 6)], BLACK)
                            });
                    }
                }
            }
            let dots: Vec<f64> = c
                .rows
                .iter()
                .filter(|r| r.mode == *mode)
                .filter_map(|r| r.l_per_100km)
                .collect();
            let k = dots.len().max(1) as f64;
            let drawn = chart
                .draw_series(dots.iter().enumerate().map(|(j, v)| {
                    Circle::new(
                        (x - 0.15 + 0.3 * (j as f64 + 0.5) / k, inside(*v)),
                        5,
                        BLACK.filled(),
                    )
                }))
                .map_err(err)?;
            if !dots.is_empty() && !std::mem::replace(&mut legend[2], true) {
                drawn
                    .label("one ride")
                    .legend(|(x, y)| Circle::new((x + 10, y), 5, BLACK.filled()));
            }
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.9))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(err)?;
    })
}

/// Fuel per cycle against velocity, coloured by mode.
pub fn fuel_vs_speed_plot(rides: &[AnalyzedRide], dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    let total: usize = rides.iter().map(|r| r.series.cycles.len()).sum();
    let step = (total / 20_000).max(1);
    let mut points: Vec<(f64, f64, Option<Mode>)> = Vec::new();
    for r in rides {
        for c in r.series.cycles.iter().step_by(step) {
            if let Some(v) = c.velocity_kmh {
                points.push((v, c.fuel_ul, c.mode));
            }
        }
    }
    let x_max = range_of(points.iter().map(|p| p.0).chain([50.0]), 10.0).1;
    let y_max = range_of(points.iter().map(|p| p.1).chain([0.0]), 1.0).1;
    render_both!(dir, stem, (900, 650), |root| {
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption("Fuel per cycle vs velocity", ("sans-serif", 20))
            .margin(15)
            .margin_right(25)
            .x_label_area_size(55)
            .y_label_area_size(75)
            .build_cartesian_2d(0.0..x_max, 0.0..y_max)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("velocity (km/h)")
            .y_desc("fuel per cycle (µl)")
            .label_style(("sans-serif", 16))
            .axis_desc_style(DESC_FONT)
            .light_line_style(WHITE)
            .draw()
            .map_err(err)?;
        let (xr, yr) = (chart.x_range(), chart.y_range());
        for mode in [Some(Mode::Original), Some(Mode::Vc), None] {
            let color = mode_color(mode);
            let series: Vec<(f64, f64)> = points
                .iter()
                .filter(|p| p.2 == mode)
                .map(|p| (p.0, p.1))
                .collect();
            if series.is_empty() {
                continue;
            }
            chart
                .draw_series(
                    series.iter().map(|p| {
                        Circle::new(clamp_point(*p, &xr, &yr), 2, color.mix(0.5).filled())
                    }),
                )
                .map_err(err)?
                .label(mode.map_or("unknown", Mode::name))
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, color.filled()));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 16))
            .draw()
            .map_err(err)?;
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimation_keeps_envelope() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, if i == 5000 { 100.0 } else { (i % 7) as f64 }))
            .collect();
        let d = decimate(&pts, 100);
        assert!(d.len() <= 200);
        assert!(d.iter().any(|p| p.1 == 100.0));
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
        assert_eq!(decimate(&pts[..10], 100).len(), 10);
    }

    #[test]
    fn runs_split_at_reversals_only() {
        // Straight, a right angle, then back down the same way (a reversal).
        let px = [(0, 0), (10, 0), (10, 10), (10, 10), (10, 0), (20, 0)];
        assert_eq!(gentle_runs(&px), vec![0..4, 3..6]);
        assert_eq!(gentle_runs(&px[..3]), vec![0..3]);
        assert_eq!(gentle_runs(&[(1, 1)]), Vec::<Range<usize>>::new());
        assert!(gentle_runs(&[(1, 1), (1, 1)]).len() <= 1);
    }

    #[test]
    fn points_are_clamped_into_the_chart() {
        let (x, y) = (0.0..10.0, -5.0..5.0);
        assert_eq!(clamp_point((11.0, 7.0), &x, &y), (10.0, 5.0));
        assert_eq!(clamp_point((-1.0, -9.0), &x, &y), (0.0, -5.0));
        assert_eq!(clamp_point((3.0, 1.0), &x, &y), (3.0, 1.0));
    }
}
