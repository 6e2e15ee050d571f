//! The dashboard drawn with embedded-graphics on any RGB565 target, 480x272:
//!
//! ```text
//! +--------------------------------------------------------------+
//! | mode            fail-safe class                    recording |
//! |  88 km/h  (scooter velocity, green)              ( leaf )    |
//! |  set 45.0 (blue)        [CRUISE] 40                ( eco )    |
//! |  |======green=======|blue|....v cruise arrow...|   +12.3 %    |
//! |  rpm bar, injection and fuel rate                  saved ml   |
//! | fail-safe and HMI notes                                      |
//! +--------------------------------------------------------------+
//! ```
//!
//! The big velocity digits are drawn as seven segments: embedded-graphics' largest bundled
//! font is 20 px high, too small to read at a glance on a moving scooter.

use core::fmt::Write;

use embedded_graphics::mono_font::ascii::{FONT_10X20, FONT_9X15};
use embedded_graphics::mono_font::{MonoFont, MonoTextStyle};
use embedded_graphics::pixelcolor::{Rgb565, WebColors};
use embedded_graphics::prelude::*;
use embedded_graphics::primitives::{
    PrimitiveStyle, PrimitiveStyleBuilder, Rectangle, RoundedRectangle, Triangle,
};
use embedded_graphics::text::{Alignment, Baseline, Text, TextStyleBuilder};
use scooter_bus::enums::{
    CardState, CruiseState, DrivingMode, DrivingModeRequest, ErrorId, FailSafeClass, RecordingState,
};

use crate::screen::{HmiNote, Screen};
use crate::{HEIGHT, WIDTH};

/// Set velocity (paper: blue).
pub const SET_COLOR: Rgb565 = Rgb565::CSS_DODGER_BLUE;
/// Scooter velocity (paper: green).
pub const SCOOTER_COLOR: Rgb565 = Rgb565::CSS_LIME;
/// The eco leaf.
pub const LEAF_COLOR: Rgb565 = Rgb565::CSS_FOREST_GREEN;
const BACKGROUND: Rgb565 = Rgb565::BLACK;
const TEXT: Rgb565 = Rgb565::WHITE;
const DIM: Rgb565 = Rgb565::CSS_DIM_GRAY;
const WARNING: Rgb565 = Rgb565::CSS_GOLD;
const ALARM: Rgb565 = Rgb565::CSS_RED;

/// Full scale of the velocity bar, km/h.
const BAR_MAX_KMH: f32 = 60.0;
/// Full scale of the engine-speed bar, rpm.
const RPM_MAX: f32 = 10_000.0;

const BAR_X: i32 = 16;
const BAR_W: u32 = 288;

/// A short text on the stack (no allocator on the board).
struct Line {
    buf: [u8; 48],
    len: usize,
}

impl Line {
    fn new() -> Self {
        Self {
            buf: [0; 48],
            len: 0,
        }
    }

    fn as_str(&self) -> &str {
        core::str::from_utf8(&self.buf[..self.len]).unwrap_or("")
    }
}

impl Write for Line {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        // Truncates instead of failing: a clipped label is better than none.
        let n = s.len().min(self.buf.len() - self.len);
        self.buf[self.len..self.len + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n;
        Ok(())
    }
}

macro_rules! line {
    ($($arg:tt)*) => {{
        let mut l = Line::new();
        let _ = write!(l, $($arg)*);
        l
    }};
}

fn text<D: DrawTarget<Color = Rgb565>>(
    target: &mut D,
    s: &str,
    at: Point,
    font: &'static MonoFont<'static>,
    color: Rgb565,
    alignment: Alignment,
) -> Result<(), D::Error> {
    let style = TextStyleBuilder::new()
        .alignment(alignment)
        .baseline(Baseline::Top)
        .build();
    Text::with_text_style(s, at, MonoTextStyle::new(font, color), style).draw(target)?;
    Ok(())
}

/// Draws `screen` on `target` (480x272).
pub fn draw<D: DrawTarget<Color = Rgb565>>(
    screen: &Screen,
    target: &mut D,
) -> Result<(), D::Error> {
    target.clear(BACKGROUND)?;
    top_bar(screen, target)?;
    velocity(screen, target)?;
    engine(screen, target)?;
    leaf(screen, target)?;
    notes(screen, target)?;
    Ok(())
}

fn top_bar<D: DrawTarget<Color = Rgb565>>(s: &Screen, t: &mut D) -> Result<(), D::Error> {
    let (mode, color) = match s.mecu.map(|m| m.mode) {
        Some(DrivingMode::VelocityControl) => ("VC", SCOOTER_COLOR),
        Some(DrivingMode::Original) => ("ORIGINAL", TEXT),
        None => ("MECU ?", DIM),
    };
    text(
        t,
        mode,
        Point::new(8, 6),
        &FONT_10X20,
        color,
        Alignment::Left,
    )?;
    let pending = match (s.mode_request, s.mecu.map(|m| m.mode)) {
        (DrivingModeRequest::Original, Some(DrivingMode::VelocityControl)) => Some("> ORIGINAL"),
        (DrivingModeRequest::VelocityControl, Some(DrivingMode::Original)) => Some("> VC"),
        _ => None,
    };
    if let Some(p) = pending {
        let x = 8 + 10 * mode.len() as i32 + 8;
        text(t, p, Point::new(x, 9), &FONT_9X15, DIM, Alignment::Left)?;
    }
    if let Some(m) = s.mecu {
        let (label, color) = match m.fail_safe {
            FailSafeClass::None => ("", TEXT),
            FailSafeClass::Warning => ("CLASS 1", WARNING),
            FailSafeClass::CruiseDisabled => ("CLASS 2", WARNING),
            FailSafeClass::ThrottleReset => ("CLASS 3", ALARM),
            FailSafeClass::EngineShutdown => ("CLASS 4", ALARM),
        };
        text(
            t,
            label,
            Point::new(240, 6),
            &FONT_10X20,
            color,
            Alignment::Center,
        )?;
    }
    let (label, color) = match s.recording {
        None => ("MB ?", DIM),
        Some(r) => match (r.state, r.card) {
            (_, CardState::Absent) => ("NO CARD", WARNING),
            (_, CardState::Full) => ("CARD FULL", WARNING),
            (_, CardState::WriteError | CardState::Unsupported) => ("CARD ERROR", ALARM),
            (RecordingState::Recording, _) => ("REC", ALARM),
            (RecordingState::Stopping, _) => ("REC STOP", WARNING),
            (RecordingState::Error, _) => ("REC ERROR", ALARM),
            (RecordingState::Idle, _) => ("REC OFF", DIM),
        },
    };
    let right = WIDTH as i32 - 8;
    text(
        t,
        label,
        Point::new(right, 6),
        &FONT_10X20,
        color,
        Alignment::Right,
    )?;
    if matches!(
        s.recording.map(|r| r.state),
        Some(RecordingState::Recording)
    ) {
        let x = right - 10 * label.len() as i32 - 18;
        embedded_graphics::primitives::Circle::new(Point::new(x, 9), 14)
            .into_styled(PrimitiveStyle::with_fill(ALARM))
            .draw(t)?;
    }
    Rectangle::new(Point::new(0, 32), Size::new(WIDTH, 1))
        .into_styled(PrimitiveStyle::with_fill(DIM))
        .draw(t)?;
    Ok(())
}

/// Segments a..g of a seven-segment digit that lights each decimal digit, bit 0 = a.
const DIGIT_SEGMENTS: [u8; 10] = [
    0b011_1111, 0b000_0110, 0b101_1011, 0b100_1111, 0b110_0110, 0b110_1101, 0b111_1101, 0b000_0111,
    0b111_1111, 0b110_1111,
];

/// One digit `w` wide and `2 w` high, top left at `at`.
fn seven_segment<D: DrawTarget<Color = Rgb565>>(
    t: &mut D,
    digit: u8,
    at: Point,
    w: i32,
    color: Rgb565,
) -> Result<(), D::Error> {
    let (x, y, h, k) = (at.x, at.y, w, w / 5);
    // (left, top, width, height) of segments a..g.
    let segments = [
        (x, y, w, k),
        (x + w - k, y, k, h),
        (x + w - k, y + h, k, h),
        (x, y + 2 * h - k, w, k),
        (x, y + h, k, h),
        (x, y, k, h),
        (x, y + h - k / 2, w, k),
    ];
    let bits = DIGIT_SEGMENTS[usize::from(digit % 10)];
    for (i, (sx, sy, sw, sh)) in segments.iter().enumerate() {
        if bits & (1 << i) != 0 {
            Rectangle::new(Point::new(*sx, *sy), Size::new(*sw as u32, *sh as u32))
                .into_styled(PrimitiveStyle::with_fill(color))
                .draw(t)?;
        }
    }
    Ok(())
}

fn bar_x(kmh: f32) -> i32 {
    let f = (kmh / BAR_MAX_KMH).clamp(0.0, 1.0);
    BAR_X + (f * BAR_W as f32) as i32
}

fn velocity<D: DrawTarget<Color = Rgb565>>(s: &Screen, t: &mut D) -> Result<(), D::Error> {
    let Some(v) = s.velocity else {
        text(
            t,
            "no velocity from MECU",
            Point::new(BAR_X, 80),
            &FONT_10X20,
            DIM,
            Alignment::Left,
        )?;
        return Ok(());
    };
    let color = if v.valid { SCOOTER_COLOR } else { DIM };
    let kmh = (v.scooter_kmh.clamp(0.0, 199.0) + 0.5) as u32;
    let digits = [(kmh / 100) as u8, (kmh / 10 % 10) as u8, (kmh % 10) as u8];
    let first = if kmh >= 100 {
        0
    } else if kmh >= 10 {
        1
    } else {
        2
    };
    for (i, d) in digits.iter().enumerate().skip(first) {
        seven_segment(t, *d, Point::new(BAR_X + 56 * i as i32, 44), 40, color)?;
    }
    text(
        t,
        "km/h",
        Point::new(BAR_X + 170, 104),
        &FONT_10X20,
        color,
        Alignment::Left,
    )?;
    let set = line!("set {:.1}", v.set_kmh);
    text(
        t,
        set.as_str(),
        Point::new(BAR_X, 132),
        &FONT_10X20,
        SET_COLOR,
        Alignment::Left,
    )?;

    // The bar: scooter velocity filled green, the set velocity a blue mark.
    let y = 162;
    Rectangle::new(Point::new(BAR_X, y), Size::new(BAR_W, 16))
        .into_styled(PrimitiveStyle::with_stroke(DIM, 1))
        .draw(t)?;
    let w = (bar_x(v.scooter_kmh) - BAR_X).max(0) as u32;
    Rectangle::new(Point::new(BAR_X, y), Size::new(w, 16))
        .into_styled(PrimitiveStyle::with_fill(color))
        .draw(t)?;
    Rectangle::new(Point::new(bar_x(v.set_kmh) - 2, y - 4), Size::new(4, 24))
        .into_styled(PrimitiveStyle::with_fill(SET_COLOR))
        .draw(t)?;
    cruise(s, t, y)?;
    Ok(())
}

fn cruise<D: DrawTarget<Color = Rgb565>>(
    s: &Screen,
    t: &mut D,
    bar_y: i32,
) -> Result<(), D::Error> {
    let Some(m) = s.mecu else { return Ok(()) };
    let (label, color, filled) = match m.cruise {
        CruiseState::Off => return Ok(()),
        CruiseState::Ready => ("CRUISE", TEXT, false),
        CruiseState::Active => ("CRUISE", SCOOTER_COLOR, true),
        CruiseState::Suspended => ("CRUISE", DIM, false),
        CruiseState::Inhibited => ("NO CRUISE", ALARM, false),
    };
    // The cruise sign.
    let sign = Rectangle::new(
        Point::new(150, 124),
        Size::new(10 * label.len() as u32 + 12, 24),
    );
    let style = if filled {
        PrimitiveStyleBuilder::new().fill_color(color).build()
    } else {
        PrimitiveStyleBuilder::new()
            .stroke_color(color)
            .stroke_width(2)
            .build()
    };
    RoundedRectangle::with_equal_corners(sign, Size::new(6, 6))
        .into_styled(style)
        .draw(t)?;
    let text_color = if filled { BACKGROUND } else { color };
    text(
        t,
        label,
        Point::new(156, 126),
        &FONT_10X20,
        text_color,
        Alignment::Left,
    )?;
    if m.cruise_set_kmh > 0.0 && m.cruise != CruiseState::Inhibited {
        let set = line!("{:.0}", m.cruise_set_kmh);
        let x = sign.top_left.x + sign.size.width as i32 + 8;
        text(
            t,
            set.as_str(),
            Point::new(x, 126),
            &FONT_10X20,
            color,
            Alignment::Left,
        )?;
        // The small arrow above the bar at the cruise set speed.
        let ax = bar_x(m.cruise_set_kmh);
        Triangle::new(
            Point::new(ax - 6, bar_y - 12),
            Point::new(ax + 6, bar_y - 12),
            Point::new(ax, bar_y - 5),
        )
        .into_styled(PrimitiveStyle::with_fill(color))
        .draw(t)?;
    }
    Ok(())
}

fn engine<D: DrawTarget<Color = Rgb565>>(s: &Screen, t: &mut D) -> Result<(), D::Error> {
    let Some(e) = s.engine else {
        text(
            t,
            "no engine data from MB",
            Point::new(BAR_X, 192),
            &FONT_9X15,
            DIM,
            Alignment::Left,
        )?;
        return Ok(());
    };
    let rpm = line!("{} rpm", e.rpm);
    text(
        t,
        rpm.as_str(),
        Point::new(BAR_X, 190),
        &FONT_10X20,
        TEXT,
        Alignment::Left,
    )?;
    let x = BAR_X + 110;
    let w = 178u32;
    Rectangle::new(Point::new(x, 194), Size::new(w, 12))
        .into_styled(PrimitiveStyle::with_stroke(DIM, 1))
        .draw(t)?;
    let f = (f32::from(e.rpm) / RPM_MAX).clamp(0.0, 1.0);
    Rectangle::new(Point::new(x, 194), Size::new((f * w as f32) as u32, 12))
        .into_styled(PrimitiveStyle::with_fill(Rgb565::CSS_ORANGE))
        .draw(t)?;
    let fuel = line!(
        "inj {:.2} ms   {:.2} l/h",
        e.injection_ms,
        e.fuel_rate_l_per_h
    );
    text(
        t,
        fuel.as_str(),
        Point::new(BAR_X, 214),
        &FONT_9X15,
        TEXT,
        Alignment::Left,
    )?;
    Ok(())
}

/// Leaf geometry: the lens where two circles of radius `LEAF_R` overlap, their centres
/// `LEAF_OFFSET` left and right of the leaf's axis (80 px wide, 130 px high).
const LEAF_CX: i32 = 396;
const LEAF_CY: i32 = 112;
const LEAF_R: i32 = 73;
const LEAF_OFFSET: i32 = 33;
const LEAF_HALF_H: i32 = 65;

fn leaf<D: DrawTarget<Color = Rgb565>>(s: &Screen, t: &mut D) -> Result<(), D::Error> {
    let fill_top =
        LEAF_CY + LEAF_HALF_H - (s.eco.leaf.clamp(0.0, 1.0) * (2 * LEAF_HALF_H) as f32) as i32;
    let r2 = LEAF_R * LEAF_R;
    let inner2 = (LEAF_R - 3) * (LEAF_R - 3);
    let half_w = LEAF_R - LEAF_OFFSET;
    let pixels = (-LEAF_HALF_H..=LEAF_HALF_H).flat_map(move |dy| {
        (-half_w..=half_w).filter_map(move |dx| {
            let left = (dx + LEAF_OFFSET).pow(2) + dy * dy;
            let right = (dx - LEAF_OFFSET).pow(2) + dy * dy;
            if left > r2 || right > r2 {
                return None;
            }
            let y = LEAF_CY + dy;
            let color = if left > inner2 || right > inner2 {
                LEAF_COLOR
            } else if dx == 0 {
                // The midrib.
                Rgb565::CSS_DARK_GREEN
            } else if y >= fill_top {
                SCOOTER_COLOR
            } else {
                BACKGROUND
            };
            Some(Pixel(Point::new(LEAF_CX + dx, y), color))
        })
    });
    t.draw_iter(pixels)?;
    let score = match s.eco.score_percent {
        Some(p) if p.abs() < 0.05 => line!("0.0 %"),
        Some(p) => line!("{:+.1} %", p),
        None => line!("eco --"),
    };
    let y = LEAF_CY + LEAF_HALF_H + 8;
    text(
        t,
        score.as_str(),
        Point::new(LEAF_CX, y),
        &FONT_10X20,
        SCOOTER_COLOR,
        Alignment::Center,
    )?;
    let saved = line!("saved {:.1} ml", s.eco.saved_ml);
    text(
        t,
        saved.as_str(),
        Point::new(LEAF_CX, y + 22),
        &FONT_9X15,
        TEXT,
        Alignment::Center,
    )?;
    Ok(())
}

/// The notes at the bottom, most severe first.
fn notes<D: DrawTarget<Color = Rgb565>>(s: &Screen, t: &mut D) -> Result<(), D::Error> {
    let mut list: [(&str, Rgb565); 10] = [("", TEXT); 10];
    let mut n = 0;
    let mut add = |note: &'static str, color: Rgb565| {
        if n < list.len() {
            list[n] = (note, color);
            n += 1;
        }
    };
    if let Some(m) = s.mecu {
        for id in [
            ErrorId::TvaError,
            ErrorId::TpsError,
            ErrorId::WssInaccuracy,
            ErrorId::HmiCanError,
            ErrorId::TpsCalibrationRequired,
            ErrorId::TvaCalibrationRequired,
        ] {
            if m.errors.contains(id) {
                add(
                    error_note(id),
                    if id.class() as u8 >= FailSafeClass::ThrottleReset as u8 {
                        ALARM
                    } else {
                        WARNING
                    },
                );
            }
        }
    }
    if s.mecu_silent {
        add("MECU not answering", ALARM);
    }
    if s.mb_silent {
        add("measurement box not answering", WARNING);
    }
    if s.note == Some(HmiNote::StopToChangeMode) {
        add("stop to change the driving mode", TEXT);
    }
    let shown = n.min(2);
    for (i, (note, color)) in list[..shown].iter().enumerate() {
        let y = HEIGHT as i32 - 36 + 18 * i as i32;
        if i == 1 && n > 2 {
            let more = line!("{note} (+{})", n - 2);
            text(
                t,
                more.as_str(),
                Point::new(8, y),
                &FONT_9X15,
                *color,
                Alignment::Left,
            )?;
        } else {
            text(
                t,
                note,
                Point::new(8, y),
                &FONT_9X15,
                *color,
                Alignment::Left,
            )?;
        }
    }
    Ok(())
}

/// The rider's text for a fail-safe error (docs/design.md §3.7).
pub fn error_note(id: ErrorId) -> &'static str {
    match id {
        ErrorId::TpsCalibrationRequired => "TPS calibration required",
        ErrorId::TvaCalibrationRequired => "TVA calibration required",
        ErrorId::HmiCanError => "HMI CAN error: cruise control off",
        ErrorId::WssInaccuracy => "wheel speed sensor error: throttle reset",
        ErrorId::TpsError => "throttle grip error: throttle reset",
        ErrorId::TvaError => "throttle valve error: engine shut down",
    }
}
