//! The host's calibration: injector, fuel, CO2 factor and vehicle constants, read from a TOML
//! file.
//!
//! One file describes everything the report needs to turn logged injection pulses into litres and
//! grams of CO2. [`Calibration::default`] is the documented default below
//! ([`default_toml`]); a user file must give every key (nothing is silently defaulted, so a
//! typo or a forgotten key is an error naming the key, never a wrong report).
//!
//! Sources of the defaults are written next to each key in [`default_toml`]; the report's
//! README repeats them.

use std::path::{Path, PathBuf};

use serde::Deserialize;

/// The whole calibration. Field names are the TOML keys.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    /// `[injector]`: the fuel injector.
    pub injector: InjectorCalibration,
    /// `[fuel]`: the petrol's physical properties.
    pub fuel: FuelProperties,
    /// `[co2]`: CO2 emitted per litre burnt.
    pub co2: Co2Calibration,
    /// `[vehicle]`: vehicle constants.
    pub vehicle: VehicleCalibration,
    /// `[report]`: thresholds the report uses to classify samples.
    pub report: ReportThresholds,
}

/// `[injector]`: static flow, pressure and dead time (rusEFI's injector model).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InjectorCalibration {
    /// Static (fully open) mass flow at `reference_delta_p_kpa`, g/min.
    pub static_flow_g_per_min: f64,
    /// Pressure difference across the injector at which the static flow was rated, kPa.
    pub reference_delta_p_kpa: f64,
    /// Pressure difference across the injector in service (rail minus manifold), kPa.
    pub delta_p_kpa: f64,
    /// Battery voltages of the dead-time table, V, strictly increasing.
    pub dead_time_battery_v: Vec<f64>,
    /// Dead time at each voltage of `dead_time_battery_v`, ms.
    pub dead_time_ms: Vec<f64>,
    /// Battery voltage used for pulses logged before any battery-voltage record, V.
    pub default_battery_v: f64,
}

/// `[fuel]`: density and thermal expansion of the petrol.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuelProperties {
    /// Density at the +15 C reference temperature, kg/l (= g/ml = mg/ul).
    pub density_15c_kg_per_l: f64,
    /// Volumetric thermal expansion coefficient, 1/K.
    pub thermal_expansion_per_k: f64,
    /// Fuel temperature assumed when the volume at fuel temperature is asked for, C.
    pub temperature_c: f64,
}

/// `[co2]`: tank-to-wheel CO2 per litre of petrol.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Co2Calibration {
    /// Grams of CO2 per litre burnt (litre referenced to +15 C).
    pub grams_per_litre: f64,
}

/// `[vehicle]`: constants of the scooter.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleCalibration {
    /// Distance of one front-wheel revolution, m.
    pub wheel_circumference_m: f64,
    /// Legal speed limit, km/h.
    pub speed_limit_kmh: f64,
}

/// `[report]`: how the report classifies samples.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReportThresholds {
    /// A sample is "at the limit" when the measured velocity is at least
    /// `speed_limit_kmh - at_limit_tolerance_kmh`, km/h.
    pub at_limit_tolerance_kmh: f64,
    /// Front-wheel and rear (TSS) distances that differ by more than this are flagged, %.
    pub distance_disagreement_percent: f64,
}

/// Common CO2-per-litre figures for petrol. The paper's figure is the default. With the `clap`
/// feature this is a `clap::ValueEnum` named as [`Co2Preset::name`] (`mb-host report --co2`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Co2Preset {
    /// 2280 g/l, the paper's figure (its reference "G_CO2").
    #[cfg_attr(feature = "clap", value(name = "paper"))]
    Paper,
    /// 2348 g/l: US EPA, 8,887 g CO2 per US gallon of pure gasoline (EPA-420-F-18-008).
    #[cfg_attr(feature = "clap", value(name = "epa"))]
    Epa,
    /// About 2310 g/l: EU E5 petrol by carbon balance (5 % ethanol; biogenic part counted).
    #[cfg_attr(feature = "clap", value(name = "eu-e5"))]
    EuE5,
    /// About 2260 g/l: EU E10 petrol by carbon balance.
    #[cfg_attr(feature = "clap", value(name = "e10"))]
    E10,
}

impl Co2Preset {
    /// Every preset, for help texts.
    pub const ALL: [Co2Preset; 4] = [
        Co2Preset::Paper,
        Co2Preset::Epa,
        Co2Preset::EuE5,
        Co2Preset::E10,
    ];

    /// CO2 per litre in grams.
    pub fn grams_per_litre(self) -> f64 {
        match self {
            Co2Preset::Paper => 2280.0,
            Co2Preset::Epa => 2348.0,
            Co2Preset::EuE5 => 2310.0,
            Co2Preset::E10 => 2260.0,
        }
    }

    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Co2Preset::Paper => "paper",
            Co2Preset::Epa => "epa",
            Co2Preset::EuE5 => "eu-e5",
            Co2Preset::E10 => "e10",
        }
    }

    /// Parses a name given by [`Co2Preset::name`].
    pub fn from_name(name: &str) -> Option<Co2Preset> {
        Co2Preset::ALL.into_iter().find(|p| p.name() == name)
    }
}

/// What went wrong with a calibration file. Every variant names the file and, where it applies,
/// the key.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The file could not be read.
    #[error("reading calibration file {}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The TOML is malformed, a key is missing, unknown, or of the wrong type.
    #[error("calibration {origin}: key `{key}`: {message}")]
    Parse {
        /// The file (or `<default>` / `<string>`).
        origin: String,
        /// Dotted key path, e.g. `injector.static_flow_g_per_min`, or `.` for the top level.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A key has a value outside its physical range.
    #[error("calibration {origin}: key `{key}`: {message}")]
    Invalid {
        /// The file (or `<default>` / `<string>`).
        origin: String,
        /// Dotted key path.
        key: String,
        /// What is wrong, with the value.
        message: String,
    },
}

impl CalibrationError {
    /// The dotted key the error is about, if any.
    pub fn key(&self) -> Option<&str> {
        match self {
            CalibrationError::Io { .. } => None,
            CalibrationError::Parse { key, .. } | CalibrationError::Invalid { key, .. } => {
                Some(key)
            }
        }
    }
}

/// The default calibration as a commented TOML document (what `--print-calibration` shows and
/// the template for a user's file). Vehicle constants come from `vc_ecu::params`, so the
/// firmware, the simulator and the report share one wheel circumference and one speed limit.
pub fn default_toml() -> String {
    format!(
        r#"# mb-host calibration. Every key is required; unknown keys are errors.

[injector]
# Static mass flow at reference_delta_p_kpa, g/min. Choice for a 50 cc four-stroke scooter
# injector (~54 cc/min of petrol). Plausibility (docs/design.md §8): 2.11 l/100 km at 45 km/h
# and ~7000 rpm is ~3.4 mg per cycle; at 40 g/min that is 5.1 ms open + ~0.86 ms dead time, i.e.
# ~35 % duty of the 17.1 ms four-stroke cycle, leaving headroom for full load. A "2-3 g/min"
# injector could not deliver 3.4 mg in a 17 ms cycle at all.
static_flow_g_per_min = 40.0
# Pressure difference at which the static flow is rated, kPa (3 bar, the usual rating point;
# rusEFI's default fuelReferencePressure is 300 kPa too).
reference_delta_p_kpa = 300.0
# Pressure difference in service, kPa (returnless 3 bar system, manifold pressure neglected).
# Flow scales with sqrt(delta_p_kpa / reference_delta_p_kpa).
delta_p_kpa = 300.0
# Dead time over battery voltage: rusEFI's default table (firmware/controllers/algo/defaults/
# default_fuel.cpp, setBosch02880155868, from Bosch 0 280 155 868's data sheet): 3.371 ms at
# 6 V, 1.974 at 8 V, 1.383 at 10 V, continuing to 0.726 ms at 15 V. Linear interpolation between
# points, held constant outside the table.
dead_time_battery_v = [6.0, 8.0, 10.0, 11.0, 12.0, 13.0, 14.0, 15.0]
dead_time_ms = [3.371, 1.974, 1.383, 1.194, 1.040, 0.914, 0.797, 0.726]
# Battery voltage for pulses logged before the first battery-voltage record, V (a running
# 12 V system with the alternator charging).
default_battery_v = 13.5

[fuel]
# Density at +15 C, kg/l. EN 228 allows 0.720-0.775; 0.745 is typical of E5 pump petrol.
density_15c_kg_per_l = 0.745
# Volumetric thermal expansion of petrol, 1/K (~0.00095; e.g. ASTM D1250 / API tables for
# gasoline near 15 C).
thermal_expansion_per_k = 0.00095
# Fuel temperature for the "volume at fuel temperature" figure, C.
temperature_c = 20.0

[co2]
# CO2 per litre of petrol, g/l. 2280 is the paper's figure. Other common figures (presets of
# `--co2`): epa 2348 (pure gasoline), eu-e5 ~2310, e10 ~2260.
grams_per_litre = 2280.0

[vehicle]
# From vc_ecu::params: 2 pi r with r = 0.226 m (paper).
wheel_circumference_m = {circumference}
# From vc_ecu::params: the legal limit (paper).
speed_limit_kmh = {limit}

[report]
# "At the limit" = measured velocity >= speed_limit_kmh - at_limit_tolerance_kmh, km/h.
at_limit_tolerance_kmh = 1.5
# Flag a ride when front-wheel and rear (TSS) distance differ by more than this, %.
distance_disagreement_percent = 3.0
"#,
        circumference = vc_ecu::params::WHEEL_CIRCUMFERENCE_M as f64,
        limit = vc_ecu::params::V_MAX_KMH as f64,
    )
}

impl Default for Calibration {
    /// The documented defaults of [`default_toml`].
    fn default() -> Self {
        match Calibration::from_toml_str(&default_toml(), "<default>") {
            Ok(c) => c,
            // The default document is a constant checked by the unit tests.
            Err(e) => unreachable!("default calibration is invalid: {e}"),
        }
    }
}

impl Calibration {
    /// Reads and validates a calibration file.
    pub fn from_file(path: &Path) -> Result<Calibration, CalibrationError> {
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Calibration::from_toml_str(&text, &path.display().to_string())
    }

    /// Parses and validates a calibration document; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Calibration, CalibrationError> {
        let deserializer =
            toml::Deserializer::parse(text).map_err(|e| CalibrationError::Parse {
                origin: origin.to_string(),
                key: ".".to_string(),
                message: one_line(&e.to_string()),
            })?;
        let calibration: Calibration =
            serde_path_to_error::deserialize(deserializer).map_err(|e| {
                let path = e.path().to_string();
                let inner = e.into_inner();
                let message = one_line(inner.message());
                // For a missing field the path is its table; name the field itself.
                let key = match missing_field_name(&message) {
                    Some(field) if path == "." => field.to_string(),
                    Some(field) => format!("{path}.{field}"),
                    None => path,
                };
                CalibrationError::Parse {
                    origin: origin.to_string(),
                    key,
                    message,
                }
            })?;
        calibration.validate(origin)?;
        Ok(calibration)
    }

    /// Checks every value against its physical range.
    pub fn validate(&self, origin: &str) -> Result<(), CalibrationError> {
        let invalid = |key: &str, message: String| CalibrationError::Invalid {
            origin: origin.to_string(),
            key: key.to_string(),
            message,
        };
        let range = |key: &str, value: f64, min: f64, max: f64| {
            if value.is_finite() && value > min && value < max {
                Ok(())
            } else {
                Err(invalid(
                    key,
                    format!("must be between {min} and {max} (exclusive), got {value}"),
                ))
            }
        };
        let inj = &self.injector;
        range(
            "injector.static_flow_g_per_min",
            inj.static_flow_g_per_min,
            0.0,
            2000.0,
        )?;
        range(
            "injector.reference_delta_p_kpa",
            inj.reference_delta_p_kpa,
            0.0,
            50_000.0,
        )?;
        range("injector.delta_p_kpa", inj.delta_p_kpa, 0.0, 50_000.0)?;
        range(
            "injector.default_battery_v",
            inj.default_battery_v,
            0.0,
            60.0,
        )?;
        if inj.dead_time_battery_v.is_empty() {
            return Err(invalid(
                "injector.dead_time_battery_v",
                "must have at least one entry".into(),
            ));
        }
        if inj.dead_time_battery_v.len() != inj.dead_time_ms.len() {
            return Err(invalid(
                "injector.dead_time_ms",
                format!(
                    "has {} entries but injector.dead_time_battery_v has {}",
                    inj.dead_time_ms.len(),
                    inj.dead_time_battery_v.len()
                ),
            ));
        }
        for (i, v) in inj.dead_time_battery_v.iter().enumerate() {
            range(&format!("injector.dead_time_battery_v[{i}]"), *v, 0.0, 60.0)?;
        }
        for pair in inj.dead_time_battery_v.windows(2).enumerate() {
            if let (i, [a, b]) = pair {
                if b <= a {
                    return Err(invalid(
                        &format!("injector.dead_time_battery_v[{}]", i + 1),
                        format!("voltages must be strictly increasing, got {a} then {b}"),
                    ));
                }
            }
        }
        for (i, t) in inj.dead_time_ms.iter().enumerate() {
            if !(t.is_finite() && *t >= 0.0 && *t < 20.0) {
                return Err(invalid(
                    &format!("injector.dead_time_ms[{i}]"),
                    format!("must be in 0..20 ms, got {t}"),
                ));
            }
        }
        range(
            "fuel.density_15c_kg_per_l",
            self.fuel.density_15c_kg_per_l,
            0.5,
            1.0,
        )?;
        let beta = self.fuel.thermal_expansion_per_k;
        if !(beta.is_finite() && (0.0..0.01).contains(&beta)) {
            return Err(invalid(
                "fuel.thermal_expansion_per_k",
                format!("must be in 0..0.01 1/K, got {beta}"),
            ));
        }
        range("fuel.temperature_c", self.fuel.temperature_c, -60.0, 100.0)?;
        range(
            "co2.grams_per_litre",
            self.co2.grams_per_litre,
            500.0,
            5000.0,
        )?;
        range(
            "vehicle.wheel_circumference_m",
            self.vehicle.wheel_circumference_m,
            0.1,
            10.0,
        )?;
        range(
            "vehicle.speed_limit_kmh",
            self.vehicle.speed_limit_kmh,
            0.0,
            400.0,
        )?;
        let tol = self.report.at_limit_tolerance_kmh;
        if !(tol.is_finite() && tol >= 0.0 && tol < self.vehicle.speed_limit_kmh) {
            return Err(invalid(
                "report.at_limit_tolerance_kmh",
                format!("must be in 0..vehicle.speed_limit_kmh, got {tol}"),
            ));
        }
        range(
            "report.distance_disagreement_percent",
            self.report.distance_disagreement_percent,
            0.0,
            100.0,
        )?;
        Ok(())
    }

    /// The same calibration with another CO2 factor (for `--co2 PRESET|G_PER_L`).
    pub fn with_co2_grams_per_litre(
        mut self,
        grams_per_litre: f64,
    ) -> Result<Calibration, CalibrationError> {
        self.co2.grams_per_litre = grams_per_litre;
        self.validate("<command line>")?;
        Ok(self)
    }
}

/// Log headers (`mb_log::header::Calibration`) carry the calibration the box knew, in integer
/// units, with 0 meaning "unknown". These two conversions keep the host and the box consistent.
impl Calibration {
    /// The header fields this calibration fills (injector, fuel density, wheel). Crank and CAN
    /// fields are left 0 (unknown) for the writer to fill.
    pub fn to_log_header(&self) -> mb_log::header::Calibration {
        let inj = &self.injector;
        let points: Vec<mb_log::header::DeadTimePoint> = inj
            .dead_time_battery_v
            .iter()
            .zip(&inj.dead_time_ms)
            .take(mb_log::header::DEAD_TIME_POINTS)
            .map(|(v, t)| mb_log::header::DeadTimePoint {
                battery_mv: (v * 1000.0).round().clamp(0.0, f64::from(u16::MAX)) as u16,
                dead_time_us: (t * 1000.0).round().clamp(0.0, f64::from(u16::MAX)) as u16,
            })
            .collect();
        mb_log::header::Calibration {
            // g/min -> ug/s: 1e6 / 60.
            injector_flow_ug_per_s: (inj.static_flow_g_per_min * 1e6 / 60.0)
                .round()
                .clamp(0.0, f64::from(u32::MAX)) as u32,
            injector_ref_pressure_kpa: inj.reference_delta_p_kpa.round().clamp(0.0, 65535.0) as u16,
            fuel_pressure_kpa: inj.delta_p_kpa.round().clamp(0.0, 65535.0) as u16,
            fuel_density_15c_g_per_m3: (self.fuel.density_15c_kg_per_l * 1e6)
                .round()
                .clamp(0.0, f64::from(u32::MAX)) as u32,
            dead_time: mb_log::header::DeadTimeTable::new(&points).unwrap_or_default(),
            wheel_circumference_um: (self.vehicle.wheel_circumference_m * 1e6)
                .round()
                .clamp(0.0, f64::from(u32::MAX)) as u32,
            ..Default::default()
        }
    }

    /// This calibration with every value the log header knows (non-zero) taken from the
    /// header. Errors name the header field that is out of range.
    pub fn with_log_header(
        &self,
        header: &mb_log::header::Calibration,
    ) -> Result<Calibration, CalibrationError> {
        let mut c = self.clone();
        if header.injector_flow_ug_per_s != 0 {
            c.injector.static_flow_g_per_min =
                f64::from(header.injector_flow_ug_per_s) * 60.0 / 1e6;
        }
        if header.injector_ref_pressure_kpa != 0 {
            c.injector.reference_delta_p_kpa = f64::from(header.injector_ref_pressure_kpa);
        }
        if header.fuel_pressure_kpa != 0 {
            c.injector.delta_p_kpa = f64::from(header.fuel_pressure_kpa);
        }
        if header.fuel_density_15c_g_per_m3 != 0 {
            c.fuel.density_15c_kg_per_l = f64::from(header.fuel_density_15c_g_per_m3) / 1e6;
        }
        let points = header.dead_time.points();
        if !points.is_empty() {
            c.injector.dead_time_battery_v = points
                .iter()
                .map(|p| f64::from(p.battery_mv) / 1000.0)
                .collect();
            c.injector.dead_time_ms = points
                .iter()
                .map(|p| f64::from(p.dead_time_us) / 1000.0)
                .collect();
        }
        if header.wheel_circumference_um != 0 {
            c.vehicle.wheel_circumference_m = f64::from(header.wheel_circumference_um) / 1e6;
        }
        c.validate("log header")?;
        Ok(c)
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Extracts `x` from serde's "missing field `x`".
fn missing_field_name(message: &str) -> Option<&str> {
    let rest = message.strip_prefix("missing field `")?;
    rest.split('`').next()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_document_parses_and_matches_sources() {
        let c = Calibration::default();
        assert_eq!(c.co2.grams_per_litre, 2280.0);
        assert_eq!(c.injector.dead_time_ms.first(), Some(&3.371));
        assert_eq!(
            c.injector.dead_time_battery_v.len(),
            c.injector.dead_time_ms.len()
        );
        let expected_circumference = 2.0 * std::f64::consts::PI * 0.226;
        assert!((c.vehicle.wheel_circumference_m - expected_circumference).abs() < 1e-5);
        assert_eq!(c.vehicle.speed_limit_kmh, 45.0);
    }

    fn replace(key_line: &str, with: &str) -> String {
        let doc = default_toml();
        let line = doc
            .lines()
            .find(|l| l.starts_with(key_line))
            .unwrap_or_else(|| panic!("no line {key_line}"))
            .to_string();
        doc.replace(&line, with)
    }

    #[test]
    fn missing_key_is_named() {
        let doc = replace("static_flow_g_per_min", "");
        let err = Calibration::from_toml_str(&doc, "test.toml").unwrap_err();
        assert_eq!(err.key(), Some("injector.static_flow_g_per_min"), "{err}");
        assert!(err.to_string().contains("test.toml"), "{err}");
    }

    #[test]
    fn missing_table_is_named() {
        let doc = default_toml().replace("[co2]", "[co2_typo]");
        let err = Calibration::from_toml_str(&doc, "t").unwrap_err();
        // Unknown top-level table is reported first.
        assert!(err.to_string().contains("co2"), "{err}");
    }

    #[test]
    fn wrong_type_is_named() {
        let doc = replace("density_15c_kg_per_l", "density_15c_kg_per_l = \"heavy\"");
        let err = Calibration::from_toml_str(&doc, "t").unwrap_err();
        assert_eq!(err.key(), Some("fuel.density_15c_kg_per_l"), "{err}");
    }

    #[test]
    fn unknown_key_is_an_error() {
        let doc = default_toml().replace("[fuel]", "[fuel]\ndensity = 0.7");
        let err = Calibration::from_toml_str(&doc, "t").unwrap_err();
        assert!(err.to_string().contains("density"), "{err}");
        assert!(err.key().is_some_and(|k| k.starts_with("fuel")), "{err}");
    }

    #[test]
    fn out_of_range_values_are_named() {
        let cases = [
            (
                "static_flow_g_per_min",
                "static_flow_g_per_min = -1.0",
                "injector.static_flow_g_per_min",
            ),
            (
                "density_15c_kg_per_l",
                "density_15c_kg_per_l = 7.45",
                "fuel.density_15c_kg_per_l",
            ),
            (
                "grams_per_litre",
                "grams_per_litre = 0.0",
                "co2.grams_per_litre",
            ),
            (
                "dead_time_ms",
                "dead_time_ms = [1.0, 2.0]",
                "injector.dead_time_ms",
            ),
            (
                "dead_time_battery_v",
                "dead_time_battery_v = [6.0, 8.0, 8.0, 11.0, 12.0, 13.0, 14.0, 15.0]",
                "injector.dead_time_battery_v[2]",
            ),
            (
                "wheel_circumference_m",
                "wheel_circumference_m = nan",
                "vehicle.wheel_circumference_m",
            ),
        ];
        for (line, with, key) in cases {
            let err = Calibration::from_toml_str(&replace(line, with), "t").unwrap_err();
            assert_eq!(err.key(), Some(key), "{with}: {err}");
        }
    }

    #[test]
    fn malformed_toml_is_an_error() {
        let err = Calibration::from_toml_str("[injector\nx=", "bad.toml").unwrap_err();
        assert!(matches!(err, CalibrationError::Parse { .. }));
        assert!(err.to_string().contains("bad.toml"));
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = Calibration::from_file(Path::new("/nonexistent/cal.toml")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/cal.toml"));
        // The OS error is the source, not repeated in the message.
        let source = std::error::Error::source(&err).expect("the io error is the source");
        assert!(source.downcast_ref::<std::io::Error>().is_some());
        assert!(!err.to_string().contains(&source.to_string()), "{err}");
    }

    #[test]
    fn co2_preset_command_line_names_are_its_names() {
        use clap::ValueEnum;
        for p in Co2Preset::ALL {
            assert_eq!(Co2Preset::from_str(p.name(), false), Ok(p));
        }
        assert!(Co2Preset::from_str("diesel", false).is_err());
    }

    #[test]
    fn co2_presets() {
        assert_eq!(
            Co2Preset::from_name("epa").map(Co2Preset::grams_per_litre),
            Some(2348.0)
        );
        assert_eq!(Co2Preset::from_name("nope"), None);
        let c = Calibration::default()
            .with_co2_grams_per_litre(2310.0)
            .unwrap();
        assert_eq!(c.co2.grams_per_litre, 2310.0);
        assert!(Calibration::default()
            .with_co2_grams_per_litre(-3.0)
            .is_err());
    }

    #[test]
    fn log_header_round_trip() {
        let c = Calibration::default();
        let h = c.to_log_header();
        assert_eq!(h.injector_flow_ug_per_s, 666_667);
        assert_eq!(h.fuel_density_15c_g_per_m3, 745_000);
        assert_eq!(h.dead_time.points().len(), 8);
        assert_eq!(h.dead_time.dead_time_us_at(6000), Some(3371));
        let back = c.with_log_header(&h).unwrap();
        assert!((back.injector.static_flow_g_per_min - 40.0).abs() < 1e-4);
        assert_eq!(back.injector.dead_time_ms, c.injector.dead_time_ms);
        assert_eq!(back.fuel, c.fuel);
        // An empty header changes nothing.
        let unchanged = c
            .with_log_header(&mb_log::header::Calibration::default())
            .unwrap();
        assert_eq!(unchanged, c);
    }

    #[test]
    fn bad_log_header_value_is_named() {
        let h = mb_log::header::Calibration {
            fuel_density_15c_g_per_m3: 7_450_000, // 7.45 kg/l
            ..Default::default()
        };
        let err = Calibration::default().with_log_header(&h).unwrap_err();
        assert_eq!(err.key(), Some("fuel.density_15c_kg_per_l"));
        assert!(err.to_string().contains("log header"));
    }
}
