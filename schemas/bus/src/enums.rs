//! Enumerated signal values (DBC `VAL_` tables) and the fail-safe error-ID bitfield.

macro_rules! bus_enum {
    (
        $(#[$meta:meta])*
        $name:ident {
            $(#[$first_meta:meta])* $first:ident = $first_value:literal
            $(, $(#[$vmeta:meta])* $variant:ident = $value:literal)* $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
        #[repr(u8)]
        pub enum $name {
            $(#[$first_meta])*
            #[default]
            $first = $first_value,
            $($(#[$vmeta])* $variant = $value,)*
        }

        impl $name {
            /// The value table as in the DBC.
            pub const CHOICES: &'static [(u32, &'static str)] =
                &[($first_value, stringify!($first)) $(, ($value, stringify!($variant)))*];
            /// Every variant.
            pub const ALL: &'static [$name] = &[$name::$first $(, $name::$variant)*];

            /// Variant for a raw signal value, `None` when the value table has no entry.
            pub const fn from_raw(raw: i64) -> Option<Self> {
                match raw {
                    $first_value => Some(Self::$first),
                    $($value => Some(Self::$variant),)*
                    _ => None,
                }
            }

            /// Raw signal value.
            pub const fn raw(self) -> u8 {
                self as u8
            }

            /// Name as in the DBC value table.
            pub const fn name(self) -> &'static str {
                match self {
                    Self::$first => stringify!($first),
                    $(Self::$variant => stringify!($variant),)*
                }
            }
        }
    };
}

/// Value tables of the boolean signals.
pub const NO_YES: &[(u32, &str)] = &[(0, "No"), (1, "Yes")];
pub const INVALID_VALID: &[(u32, &str)] = &[(0, "Invalid"), (1, "Valid")];
pub const RELEASED_APPLIED: &[(u32, &str)] = &[(0, "Released"), (1, "Applied")];

bus_enum! {
    /// `TVA_Command.Request`: what the throttle-valve actuator shall do.
    TvaRequest {
        /// Follow `Position`.
        Position = 0,
        /// Drive to the idle stop (throttle closed), e.g. fail-safe class 3.
        Close = 1,
        /// Run the end-stop calibration.
        Calibrate = 2,
        /// De-energise the stepper.
        Disable = 3,
    }
}

bus_enum! {
    /// `TPS_Position.Status`: plausibility of the two AMR channels. Anything but `Ok` is
    /// fail-safe ID 5.
    TpsStatus {
        Ok = 0,
        ChannelMismatch = 1,
        ChannelAFault = 2,
        ChannelBFault = 3,
        SupplyFault = 4,
        Init = 5,
    }
}

bus_enum! {
    /// `TVA_Position.Status`.
    TvaStatus {
        Ready = 0,
        Calibrating = 1,
        Disabled = 2,
        Error = 3,
        Init = 4,
    }
}

bus_enum! {
    /// `TVA_Position.ErrorCode`: anything but `None` is fail-safe ID 6.
    TvaError {
        None = 0,
        HallSensorFault = 1,
        PositionDeviation = 2,
        Blocked = 3,
        OverCurrent = 4,
        OverTemperature = 5,
        SupplyVoltage = 6,
        CommandTimeout = 7,
        CommandE2E = 8,
    }
}

bus_enum! {
    /// `MECU_State.DrivingMode`.
    DrivingMode {
        /// Stock restriction: TSS passed through, no velocity control.
        Original = 0,
        /// Velocity control with emulated TSS.
        VelocityControl = 1,
    }
}

bus_enum! {
    /// `MECU_State.TssSource`: the transmission-speed signal the engine controller sees.
    TssSource {
        Original = 0,
        Emulated = 1,
    }
}

bus_enum! {
    /// `MECU_State.IgnitionRelay`: `Open` = engine shut down.
    IgnitionRelay {
        Open = 0,
        Closed = 1,
    }
}

bus_enum! {
    /// `MECU_State.FailSafeClass`: highest active class of the fail-safe table.
    FailSafeClass {
        None = 0,
        /// Class 1: warning on the HMI.
        Warning = 1,
        /// Class 2: cruise control disabled.
        CruiseDisabled = 2,
        /// Class 3: TVA and set velocity reset.
        ThrottleReset = 3,
        /// Class 4: ignition relay opened.
        EngineShutdown = 4,
    }
}

bus_enum! {
    /// `MECU_State.CruiseState`.
    CruiseState {
        Off = 0,
        /// Armed, no set speed engaged.
        Ready = 1,
        Active = 2,
        /// Cancelled with a stored set speed; `Resume` re-engages.
        Suspended = 3,
        /// Disabled by fail-safe class 2 or above.
        Inhibited = 4,
    }
}

bus_enum! {
    /// `HMI_Command.DrivingModeRequest` (a level: the mode the rider selected).
    DrivingModeRequest {
        None = 0,
        Original = 1,
        VelocityControl = 2,
    }
}

bus_enum! {
    /// `HMI_Command.CruiseRequest` (edge-triggered button).
    CruiseRequest {
        None = 0,
        Set = 1,
        Resume = 2,
        Cancel = 3,
    }
}

bus_enum! {
    /// `HMI_Command.RecordingRequest` (edge-triggered button).
    RecordingRequest {
        None = 0,
        Start = 1,
        Stop = 2,
    }
}

bus_enum! {
    /// `*_Heartbeat.NodeState`.
    NodeState {
        Init = 0,
        Operational = 1,
        Degraded = 2,
        Fault = 3,
        Calibration = 4,
        Shutdown = 5,
    }
}

bus_enum! {
    /// `MB_Status.RecordingState`.
    RecordingState {
        Idle = 0,
        Recording = 1,
        /// Flushing and closing the file.
        Stopping = 2,
        Error = 3,
    }
}

bus_enum! {
    /// `MB_Status.CardState`.
    CardState {
        Ready = 0,
        Absent = 1,
        Full = 2,
        WriteError = 3,
        /// No MBR FAT16/FAT32 volume.
        Unsupported = 4,
        /// A write is stalled right now (SD cards may stall for hundreds of ms).
        Stalled = 5,
    }
}

bus_enum! {
    /// Fail-safe error IDs of docs/design.md §3.7 (bit `id - 1` of `MECU_State.ActiveErrors`).
    ErrorId {
        TpsCalibrationRequired = 1,
        TvaCalibrationRequired = 2,
        HmiCanError = 3,
        WssInaccuracy = 4,
        TpsError = 5,
        TvaError = 6,
    }
}

impl ErrorId {
    /// Fail-safe class of this error (docs/design.md §3.7 table).
    pub const fn class(self) -> FailSafeClass {
        match self {
            ErrorId::TpsCalibrationRequired | ErrorId::TvaCalibrationRequired => {
                FailSafeClass::Warning
            }
            ErrorId::HmiCanError => FailSafeClass::CruiseDisabled,
            ErrorId::WssInaccuracy | ErrorId::TpsError => FailSafeClass::ThrottleReset,
            ErrorId::TvaError => FailSafeClass::EngineShutdown,
        }
    }

    const fn bit(self) -> u8 {
        1 << (self as u8 - 1)
    }
}

/// `MECU_State.ActiveErrors`: set of active fail-safe error IDs (bit 0 = ID 1 ... bit 5 = ID 6).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ActiveErrors(u8);

impl ActiveErrors {
    /// Bits that carry an error ID.
    pub const MASK: u8 = 0x3F;

    pub const fn empty() -> Self {
        Self(0)
    }

    /// From the raw 6-bit field; `None` if bits above bit 5 are set.
    pub const fn from_bits(bits: u8) -> Option<Self> {
        if bits & !Self::MASK == 0 {
            Some(Self(bits))
        } else {
            None
        }
    }

    pub const fn bits(self) -> u8 {
        self.0
    }

    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    pub const fn contains(self, id: ErrorId) -> bool {
        self.0 & id.bit() != 0
    }

    pub const fn with(self, id: ErrorId) -> Self {
        Self(self.0 | id.bit())
    }

    pub fn insert(&mut self, id: ErrorId) {
        self.0 |= id.bit();
    }

    pub fn remove(&mut self, id: ErrorId) {
        self.0 &= !id.bit();
    }

    /// Active IDs in ascending order.
    pub fn iter(self) -> impl Iterator<Item = ErrorId> {
        ErrorId::ALL
            .iter()
            .copied()
            .filter(move |id| self.contains(*id))
    }

    /// Highest fail-safe class among the active errors (`None` when empty).
    pub fn highest_class(self) -> FailSafeClass {
        self.iter()
            .map(ErrorId::class)
            .max_by_key(|c| c.raw())
            .unwrap_or(FailSafeClass::None)
    }
}
