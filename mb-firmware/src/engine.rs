//! Engine signals: crank speed and position from a missing-tooth trigger wheel,
//! injection pulses from the injector line, ignition angle relative to TDC, and
//! battery voltage from the ADC.
//!
//! Timestamps are microseconds of the box's monotonic clock (`u64`, never wraps
//! in practice). The board's input-capture timers run at 1 MHz and are extended
//! to 64 bits by [`crate::time::MonotonicExtender`], so 1 µs is the resolution:
//! 0.06 crank degrees at 10 000 rpm.
//!
//! # Trigger wheel
//! We assume a **24-1 missing-tooth wheel** on the flywheel/alternator rotor
//! (15 degrees per tooth, one gap per revolution), read by a variable-reluctance
//! or Hall pickup and conditioned to one edge per tooth. This is the common
//! pattern on small EFI four-strokes of the Kisbee's class (Delphi MT05-style
//! controllers take a 24-1 crank wheel). The tooth count, the number of missing
//! teeth and the TDC position are parameters ([`TriggerWheel`]), so a 12-1 or
//! 36-2 wheel is a configuration change.
//!
//! The decoder finds the gap from the ratio of consecutive tooth periods: the
//! period spanning the gap is `missing + 1` times the nominal one; a period more
//! than 1.5x (for one missing tooth) the previous one marks the gap. The first
//! tooth after the gap is tooth 0 at crank angle 0; TDC lies
//! [`TriggerWheel::tdc_after_tooth0_deg`] degrees after it. A single-cylinder
//! four-stroke without a cam sensor cannot tell the compression TDC from the
//! exchange TDC, so every TDC is reported and ignition angles are given relative
//! to the nearest one (what a timing light on the flywheel mark shows).

/// Geometry of the crank trigger wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TriggerWheel {
    /// Teeth positions on the wheel, counting the missing ones (24 for 24-1).
    pub positions: u16,
    /// Missing teeth forming the gap (1 for 24-1).
    pub missing: u16,
    /// Crank angle from tooth 0 (first tooth after the gap) to TDC, degrees.
    pub tdc_after_tooth0_deg: f32,
}

impl TriggerWheel {
    /// The assumed Kisbee-class wheel: 24-1, TDC 60 degrees (4 teeth) after the
    /// first tooth past the gap.
    pub const KISBEE_24_1: TriggerWheel = TriggerWheel {
        positions: 24,
        missing: 1,
        tdc_after_tooth0_deg: 60.0,
    };

    /// Degrees between two tooth positions.
    pub fn tooth_pitch_deg(&self) -> f32 {
        360.0 / f32::from(self.positions.max(1))
    }

    /// Teeth that actually produce an edge per revolution.
    pub fn real_teeth(&self) -> u16 {
        self.positions.saturating_sub(self.missing)
    }

    /// Period ratio above which a tooth period is taken as the gap: half-way
    /// between a normal period (1) and the gap period (`missing + 1`).
    fn gap_ratio(&self) -> f32 {
        1.0 + 0.5 * f32::from(self.missing.max(1))
    }
}

/// Synchronisation state of the crank decoder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CrankSync {
    /// No gap seen yet (or sync lost): speed may be known, position is not.
    Searching,
    /// Gap found; `tooth` is the index of the last tooth seen (0 = first after the gap).
    Synced { tooth: u16 },
}

/// One engine revolution completed: the speed averaged over it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CrankRevolution {
    /// Timestamp of tooth 0 that completed the revolution.
    pub t_us: u64,
    /// Duration of the revolution.
    pub period_us: u32,
    /// Engine speed averaged over the revolution.
    pub rpm: f32,
}

/// What one tooth edge produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ToothOutcome {
    /// Nothing to log.
    None,
    /// The wheel passed tooth 0 and the revolution before it was complete.
    Revolution(CrankRevolution),
    /// The gap was not where the tooth count said: synchronisation lost.
    SyncLost,
}

/// Decodes tooth edges into speed, position and TDC.
#[derive(Debug, Clone)]
pub struct CrankDecoder {
    wheel: TriggerWheel,
    last_edge_us: Option<u64>,
    last_period_us: u32,
    sync: CrankSync,
    tooth0_us: Option<u64>,
    sync_losses: u32,
}

/// Engine stopped: no tooth for this long resets the decoder (a 50 cc engine
/// cranks at > 300 rpm, i.e. < 9 ms per 24-1 tooth; 100 ms is far beyond).
pub const STALL_TIMEOUT_US: u64 = 100_000;

impl CrankDecoder {
    pub fn new(wheel: TriggerWheel) -> Self {
        CrankDecoder {
            wheel,
            last_edge_us: None,
            last_period_us: 0,
            sync: CrankSync::Searching,
            tooth0_us: None,
            sync_losses: 0,
        }
    }

    pub fn wheel(&self) -> &TriggerWheel {
        &self.wheel
    }

    pub fn sync(&self) -> CrankSync {
        self.sync
    }

    /// How many times the gap was not where expected since start.
    pub fn sync_losses(&self) -> u32 {
        self.sync_losses
    }

    /// Feed one tooth edge (timestamps must not go backwards; a backwards or
    /// equal stamp is ignored).
    pub fn on_tooth(&mut self, t_us: u64) -> ToothOutcome {
        let Some(prev) = self.last_edge_us else {
            self.last_edge_us = Some(t_us);
            return ToothOutcome::None;
        };
        if t_us <= prev {
            return ToothOutcome::None;
        }
        let dt = t_us - prev;
        self.last_edge_us = Some(t_us);
        if dt > STALL_TIMEOUT_US {
            // Engine stopped and restarted: start over.
            self.last_period_us = 0;
            self.sync = CrankSync::Searching;
            self.tooth0_us = None;
            return ToothOutcome::None;
        }
        let period = u32::try_from(dt).unwrap_or(u32::MAX);
        let prev_period = self.last_period_us;
        self.last_period_us = period;
        if prev_period == 0 {
            return ToothOutcome::None;
        }
        let is_gap = period as f32 > prev_period as f32 * self.wheel.gap_ratio();
        // The period right after the gap is short relative to the gap period; only
        // the gap itself is used.
        let last_tooth = self.wheel.real_teeth().saturating_sub(1);
        match self.sync {
            CrankSync::Searching => {
                if is_gap {
                    self.sync = CrankSync::Synced { tooth: 0 };
                    self.tooth0_us = Some(t_us);
                }
                ToothOutcome::None
            }
            CrankSync::Synced { tooth } => {
                if is_gap {
                    if tooth != last_tooth {
                        return self.lose_sync(t_us);
                    }
                    self.sync = CrankSync::Synced { tooth: 0 };
                    let outcome = match self.tooth0_us {
                        Some(t0) => {
                            let rev = u32::try_from(t_us - t0).unwrap_or(u32::MAX);
                            ToothOutcome::Revolution(CrankRevolution {
                                t_us,
                                period_us: rev,
                                rpm: 60.0e6 / rev as f32,
                            })
                        }
                        None => ToothOutcome::None,
                    };
                    self.tooth0_us = Some(t_us);
                    outcome
                } else if tooth >= last_tooth {
                    // Expected the gap here and it did not come.
                    self.lose_sync(t_us)
                } else {
                    self.sync = CrankSync::Synced { tooth: tooth + 1 };
                    ToothOutcome::None
                }
            }
        }
    }

    fn lose_sync(&mut self, _t_us: u64) -> ToothOutcome {
        self.sync = CrankSync::Searching;
        self.tooth0_us = None;
        self.sync_losses = self.sync_losses.saturating_add(1);
        ToothOutcome::SyncLost
    }

    /// Instantaneous speed from the last tooth period (none before two edges
    /// or across the gap's long period it is corrected by the gap length).
    pub fn instantaneous_rpm(&self) -> Option<f32> {
        if self.last_period_us == 0 {
            return None;
        }
        let teeth_spanned = match self.sync {
            CrankSync::Synced { tooth: 0 } => f32::from(self.wheel.missing + 1),
            _ => 1.0,
        };
        let rev_us = self.last_period_us as f32 * f32::from(self.wheel.positions) / teeth_spanned;
        Some(60.0e6 / rev_us)
    }

    /// Crank angle (degrees after tooth 0, in `[0, 360)`) at time `t_us`,
    /// extrapolated from the last tooth with the last tooth period. `None`
    /// until synchronised or when `t_us` is before the last tooth or more than
    /// one gap-period after it.
    pub fn angle_at(&self, t_us: u64) -> Option<f32> {
        let CrankSync::Synced { tooth } = self.sync else {
            return None;
        };
        let last = self.last_edge_us?;
        if t_us < last || self.last_period_us == 0 {
            return None;
        }
        let pitch = self.wheel.tooth_pitch_deg();
        // The period just measured ended at `tooth`; it spanned the gap when tooth == 0.
        let period_per_pitch = if tooth == 0 {
            self.last_period_us as f32 / f32::from(self.wheel.missing + 1)
        } else {
            self.last_period_us as f32
        };
        let since = (t_us - last) as f32;
        // Beyond the gap's length the engine has slowed or stopped: no position.
        let max_pitches = f32::from(self.wheel.missing + 1);
        let pitches = since / period_per_pitch;
        if pitches > max_pitches {
            return None;
        }
        let angle = f32::from(tooth) * pitch + pitches * pitch;
        Some(libm::fmodf(angle, 360.0))
    }

    /// Angle of `t_us` relative to the nearest TDC, degrees, **positive before
    /// TDC** (ignition advance convention), in `[-180, 180)`.
    pub fn advance_at(&self, t_us: u64) -> Option<f32> {
        let angle = self.angle_at(t_us)?;
        Some(wrap_deg(self.wheel.tdc_after_tooth0_deg - angle))
    }
}

/// Wrap an angle into `[-180, 180)`.
pub fn wrap_deg(a: f32) -> f32 {
    let w = libm::fmodf(a + 180.0, 360.0);
    if w < 0.0 {
        w + 180.0
    } else {
        w - 180.0
    }
}

/// One injection pulse: the injector was driven open from `start_us` for `width_us`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct InjectionPulse {
    pub start_us: u64,
    pub width_us: u32,
}

/// Turns injector-line edges into pulses.
///
/// The injector is switched low-side by the engine controller; the board's
/// comparator inverts that so `active = true` means "injector open". Pulses
/// longer than [`InjectionDecoder::MAX_WIDTH_US`] (stuck line) or shorter than
/// [`InjectionDecoder::MIN_WIDTH_US`] (ringing) are discarded and counted.
#[derive(Debug, Clone, Default)]
pub struct InjectionDecoder {
    open_since: Option<u64>,
    rejected: u32,
}

impl InjectionDecoder {
    /// Below the injector's own opening time nothing is injected: an edge pair
    /// closer than this is ringing on the line.
    pub const MIN_WIDTH_US: u32 = 50;
    /// A 4-stroke injects once per 2 revolutions; at 1500 rpm that is 80 ms.
    /// A pulse longer than that is a stuck line, not fuel.
    pub const MAX_WIDTH_US: u32 = 80_000;

    pub fn new() -> Self {
        Self::default()
    }

    /// Pulses discarded as implausible.
    pub fn rejected(&self) -> u32 {
        self.rejected
    }

    /// Feed an edge. Returns the pulse when the injector closes.
    pub fn on_edge(&mut self, t_us: u64, active: bool) -> Option<InjectionPulse> {
        if active {
            // A second opening edge without a close: keep the first (missed close
            // edge counts as a reject when the pulse becomes too long).
            if self.open_since.is_none() {
                self.open_since = Some(t_us);
            }
            return None;
        }
        let start = self.open_since.take()?;
        let width = t_us.checked_sub(start)?;
        match u32::try_from(width) {
            Ok(w) if (Self::MIN_WIDTH_US..=Self::MAX_WIDTH_US).contains(&w) => {
                Some(InjectionPulse {
                    start_us: start,
                    width_us: w,
                })
            }
            _ => {
                self.rejected = self.rejected.saturating_add(1);
                None
            }
        }
    }
}

/// One spark with its position relative to TDC.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IgnitionEvent {
    pub t_us: u64,
    /// Crank degrees relative to the nearest TDC, positive = before TDC.
    pub advance_deg: f32,
    /// Engine speed at the spark, from the last tooth period.
    pub rpm: f32,
}

/// Ignition events: the spark is the end of the coil's dwell (the primary
/// current is cut); the board captures that edge.
pub fn ignition_event(crank: &CrankDecoder, spark_us: u64) -> Option<IgnitionEvent> {
    Some(IgnitionEvent {
        t_us: spark_us,
        advance_deg: crank.advance_at(spark_us)?,
        rpm: crank.instantaneous_rpm()?,
    })
}

/// One spark with the coil's dwell before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Spark {
    /// The primary current was cut (the spark), µs.
    pub t_us: u64,
    /// How long the coil was energised before it, µs (0: the charging edge was not seen).
    pub dwell_us: u16,
}

/// Turns the ignition coil's primary line into sparks with their dwell.
///
/// `energised = true` is the coil switched on (charging), `false` the cut that
/// fires the plug. A cut without a charging edge (the box started mid-dwell, or
/// the charging edge is not wired) is still a spark, with dwell 0; a dwell
/// longer than [`CoilDecoder::MAX_DWELL_US`] is a stuck line and saturates.
#[derive(Debug, Clone, Default)]
pub struct CoilDecoder {
    charging_since: Option<u64>,
}

impl CoilDecoder {
    /// Longer than any small engine's dwell (2-5 ms); also the field's range limit.
    pub const MAX_DWELL_US: u16 = u16::MAX;

    pub fn new() -> Self {
        Self::default()
    }

    /// Feed an edge of the coil line. Returns the spark at the cut.
    pub fn on_edge(&mut self, t_us: u64, energised: bool) -> Option<Spark> {
        if energised {
            if self.charging_since.is_none() {
                self.charging_since = Some(t_us);
            }
            return None;
        }
        let dwell = self
            .charging_since
            .take()
            .map_or(0, |start| t_us.saturating_sub(start));
        Some(Spark {
            t_us,
            dwell_us: u16::try_from(dwell).unwrap_or(Self::MAX_DWELL_US),
        })
    }
}

/// Battery voltage measurement: a resistor divider into a 12-bit ADC.
///
/// Board divider: 100 kΩ from the battery to the pin, 22 kΩ from the pin to
/// ground, so the pin sees `V_batt * 22 / 122`; with the 3.3 V reference the
/// full scale is 18.3 V, above a 12 V system's 14.8 V charging and load-dump
/// clamp (a TVS diode at the input limits transients).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BatteryDivider {
    pub r_top_ohm: f32,
    pub r_bottom_ohm: f32,
    pub vref_mv: f32,
    pub adc_full_scale: u16,
}

impl BatteryDivider {
    pub const BOARD: BatteryDivider = BatteryDivider {
        r_top_ohm: 100_000.0,
        r_bottom_ohm: 22_000.0,
        vref_mv: 3300.0,
        adc_full_scale: 4095,
    };

    /// Battery voltage in millivolts for an ADC reading (clamped to full scale).
    pub fn millivolts(&self, counts: u16) -> u16 {
        let counts = counts.min(self.adc_full_scale);
        let pin_mv = f32::from(counts) * self.vref_mv / f32::from(self.adc_full_scale.max(1));
        let mv = pin_mv * (self.r_top_ohm + self.r_bottom_ohm) / self.r_bottom_ohm;
        libm::roundf(mv).clamp(0.0, f32::from(u16::MAX)) as u16
    }
}
