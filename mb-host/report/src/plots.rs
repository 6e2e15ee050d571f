//! Plots (SVG and PNG, plotters): a ride at a glance, the compare bar chart, fuel vs speed.
//!
//! PNG text is rendered with the bundled DejaVu Sans (assets/, Bitstream Vera licence) through
//! plotters' `ab_glyph` feature, so no system font or fontconfig is needed.

use std::path::{Path, PathBuf};
use std::sync::Once;

use anyhow::{anyhow, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::analysis::Mode;
use crate::compare::Comparison;
use crate::report::{AnalyzedRide, RideSummary};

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

fn err<E: std::fmt::Debug>(e: E) -> anyhow::Error {
    anyhow!("plot: {e:?}")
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

/// Draws `points` as a line in `style` with a legend entry `label` (same style).
fn line<DB: DrawingBackend>(
    chart: &mut Panel<'_, DB>,
    points: &[(f64, f64)],
    style: ShapeStyle,
    label: &str,
) -> Result<()> {
    chart
        .draw_series(LineSeries::new(points.iter().copied(), style))
        .map_err(err)?
        .label(label)
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], style));
    Ok(())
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
        Ok::<Vec<PathBuf>, anyhow::Error>(vec![svg, png])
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
        "{} [{}]  {} km  {} ml  {} l/100 km  at limit {} %",
        summary.file.rsplit('/').next().unwrap_or(&summary.file),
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
        let x_label = format!("time ({unit})");
        // 1: velocity.
        {
            let mut c = ChartBuilder::on(&panels[0])
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..x_max, 0.0..v_max)
                .map_err(err)?;
            c.configure_mesh()
                .y_desc("velocity km/h")
                .x_desc(x_label.as_str())
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            line(
                &mut c,
                &[(0.0, limit_kmh), (x_max, limit_kmh)],
                RED_LIMIT.stroke_width(1),
                &format!("limit {limit_kmh} km/h"),
            )?;
            line(&mut c, &set, ORANGE.stroke_width(2), "set")?;
            line(&mut c, &measured, BLUE.stroke_width(2), "measured (front)")?;
            c.configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(err)?;
        }
        // 2: throttle.
        {
            let mut c = ChartBuilder::on(&panels[1])
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..x_max, 0.0..105.0)
                .map_err(err)?;
            c.configure_mesh()
                .y_desc("throttle %")
                .x_desc(x_label.as_str())
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            line(&mut c, &grip, GREY.stroke_width(1), "grip")?;
            line(&mut c, &valve, GREEN.stroke_width(2), "valve")?;
            c.configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(err)?;
        }
        // 3: fuel per cycle.
        {
            let mut c = ChartBuilder::on(&panels[2])
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..x_max, fuel_range.0.max(0.0)..fuel_range.1)
                .map_err(err)?;
            c.configure_mesh()
                .y_desc("fuel per cycle ul")
                .x_desc(x_label.as_str())
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            c.draw_series(LineSeries::new(fuel.iter().copied(), BLUE.stroke_width(1)))
                .map_err(err)?;
        }
        // 4: ignition advance.
        {
            let mut c = ChartBuilder::on(&panels[3])
                .margin(8)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(0.0..x_max, adv_range.0..adv_range.1)
                .map_err(err)?;
            c.configure_mesh()
                .y_desc("ignition deg BTDC")
                .x_desc(x_label.as_str())
                .label_style(("sans-serif", 14))
                .draw()
                .map_err(err)?;
            c.draw_series(LineSeries::new([(0.0, 0.0), (x_max, 0.0)], BLACK.mix(0.5)))
                .map_err(err)?;
            c.draw_series(LineSeries::new(
                advance.iter().copied(),
                PURPLE.stroke_width(2),
            ))
            .map_err(err)?;
        }
    })
}

/// Bar chart of l/100 km per mode (mean, error bar = standard deviation, dots = rides).
pub fn compare_plot(c: &Comparison, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    let modes = [(Mode::Original, &c.original), (Mode::Vc, &c.vc)];
    let y_max = c
        .rows
        .iter()
        .filter_map(|r| r.l_per_100km)
        .chain(modes.iter().filter_map(|(_, s)| {
            s.l_per_100km
                .mean
                .map(|m| m + s.l_per_100km.std_dev.unwrap_or(0.0))
        }))
        .fold(0.5f64, f64::max)
        * 1.2;
    let title = format!(
        "Consumption per mode: saving {} %, CO2 saved {} g/100 km",
        c.saving_percent.map_or("n/a".into(), |v| format!("{v:.1}")),
        c.co2_saved_g_per_100km
            .map_or("n/a".into(), |v| format!("{v:.0}"))
    );
    render_both!(dir, stem, (800, 600), |root| {
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(title.as_str(), ("sans-serif", 20))
            .margin(15)
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..2.0, 0.0..y_max)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(3)
            .x_label_formatter(&|x: &f64| {
                if (*x - 0.5).abs() < 0.26 {
                    "original".to_string()
                } else if (*x - 1.5).abs() < 0.26 {
                    "VC".to_string()
                } else {
                    String::new()
                }
            })
            .y_desc("l/100 km")
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
        for (i, (mode, st)) in modes.iter().enumerate() {
            let x = i as f64 + 0.5;
            if let Some(mean) = st.l_per_100km.mean {
                let color = mode_color(Some(*mode));
                chart
                    .draw_series([Rectangle::new(
                        [(x - 0.3, 0.0), (x + 0.3, mean)],
                        color.mix(0.6).filled(),
                    )])
                    .map_err(err)?;
                chart
                    .draw_series([Text::new(
                        format!("{mean:.2}"),
                        (x - 0.08, mean * 0.5),
                        ("sans-serif", 18).into_font(),
                    )])
                    .map_err(err)?;
                if let Some(sd) = st.l_per_100km.std_dev {
                    chart
                        .draw_series([ErrorBar::new_vertical(
                            x,
                            mean - sd,
                            mean,
                            mean + sd,
                            BLACK.stroke_width(2),
                            20,
                        )])
                        .map_err(err)?;
                }
            }
            let dots: Vec<f64> = c
                .rows
                .iter()
                .filter(|r| r.mode == *mode)
                .filter_map(|r| r.l_per_100km)
                .collect();
            let k = dots.len().max(1) as f64;
            chart
                .draw_series(dots.iter().enumerate().map(|(j, v)| {
                    Circle::new(
                        (x - 0.15 + 0.3 * (j as f64 + 0.5) / k, *v),
                        5,
                        BLACK.filled(),
                    )
                }))
                .map_err(err)?;
        }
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
            .x_label_area_size(40)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0..x_max, 0.0..y_max)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("velocity km/h")
            .y_desc("fuel per cycle ul")
            .label_style(("sans-serif", 16))
            .draw()
            .map_err(err)?;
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
                    series
                        .iter()
                        .map(|p| Circle::new(*p, 2, color.mix(0.5).filled())),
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
}
