//! Lifecycle CO2 of a petrol scooter against an electric one (the paper's Discussion).
//!
//! Model (the paper's): a petrol scooter emits `consumption x CO2 per litre` per km and nothing
//! extra in production; an e-scooter emits `consumption x grid intensity` per km plus the battery
//! production `capacity x CO2 per kWh of battery` once. The footprint over a life of `L` km and
//! the break-even distance `d*` (where the e-scooter's lower running emissions have paid back
//! its battery) follow:
//!
//! ```text
//! petrol(L) = c_petrol [l/km] * co2_per_l * L
//! e(L)      = battery_kwh * co2_per_kwh_battery + c_e [kWh/km] * grid * L
//! d*        = battery_kwh * co2_per_kwh_battery / (c_petrol * co2_per_l - c_e * grid)
//! ```
//!
//! The average petrol scooter's row uses the emission the paper *states* for it,
//! [`LifecycleInputs::average_petrol_g_per_100km`] (5143 g/100 km), not `2.22 l/100 km x
//! 2280 g/l`: the paper's two figures disagree (2.22 x 2280 = 5061.6 g/100 km, 1012.3 kg over
//! 20000 km), and its 1028.6 kg only follows from the stated 5143 g/100 km x 200. The table
//! carries a note whenever the stated emission and `l/100 km x g/l` differ by more than
//! [`STATED_EMISSION_NOTE_PERCENT`]. Measured vehicles are always `l/100 km x g/l`.
//!
//! What reproduces the paper and what does not is established by the tests below and written
//! down in the crate README (section "Lifecycle").

use serde::Serialize;

/// Inputs of the lifecycle comparison. [`LifecycleInputs::paper`] has the paper's figures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LifecycleInputs {
    /// CO2 per litre of petrol, g/l (paper 2280).
    pub co2_g_per_litre: f64,
    /// Grid intensity, g CO2 per kWh (paper 226, EU average).
    pub grid_g_per_kwh: f64,
    /// Battery production, kg CO2 per kWh of capacity (paper 177).
    pub battery_kg_per_kwh: f64,
    /// Battery capacity, kWh (paper 4.88, average of the manufacturers it surveyed).
    pub battery_kwh: f64,
    /// E-scooter consumption, kWh/100 km (paper 4.11).
    pub e_kwh_per_100km: f64,
    /// Average petrol scooter consumption, l/100 km (paper 2.22); shown in its row's label and
    /// compared with the stated emission, not used for its footprint.
    pub petrol_l_per_100km: f64,
    /// Average petrol scooter emission as stated, g CO2/100 km (paper 5143, which is not
    /// 2.22 l/100 km x 2280 g/l = 5061.6): the footprint and break-even of its row.
    pub average_petrol_g_per_100km: f64,
    /// Service life, km (paper 20000).
    pub life_km: f64,
}

impl LifecycleInputs {
    /// The paper's figures.
    pub fn paper() -> LifecycleInputs {
        LifecycleInputs {
            co2_g_per_litre: 2280.0,
            grid_g_per_kwh: 226.0,
            battery_kg_per_kwh: 177.0,
            battery_kwh: 4.88,
            e_kwh_per_100km: 4.11,
            petrol_l_per_100km: 2.22,
            average_petrol_g_per_100km: 5143.0,
            life_km: 20000.0,
        }
    }

    /// Battery production offset, kg CO2.
    pub fn battery_offset_kg(&self) -> f64 {
        self.battery_kwh * self.battery_kg_per_kwh
    }

    /// Running emissions of the e-scooter, g/100 km.
    pub fn e_g_per_100km(&self) -> f64 {
        self.e_kwh_per_100km * self.grid_g_per_kwh
    }

    /// Running emissions of a petrol scooter using `l_per_100km`, g/100 km.
    pub fn petrol_g_per_100km(&self, l_per_100km: f64) -> f64 {
        l_per_100km * self.co2_g_per_litre
    }

    /// Life footprint of a petrol scooter using `l_per_100km`, kg.
    pub fn petrol_footprint_kg(&self, l_per_100km: f64) -> f64 {
        self.footprint_kg_at(self.petrol_g_per_100km(l_per_100km))
    }

    /// Life footprint of a vehicle without production offset emitting `g_per_100km`, kg.
    pub fn footprint_kg_at(&self, g_per_100km: f64) -> f64 {
        g_per_100km * self.life_km / 100.0 / 1000.0
    }

    /// `average_petrol_g_per_100km` against `petrol_l_per_100km x co2_g_per_litre`, % of the
    /// latter (paper: 5143 vs 5061.6 = +1.6 %); None when the litres give 0 g.
    pub fn stated_emission_discrepancy_percent(&self) -> Option<f64> {
        let from_litres = self.petrol_g_per_100km(self.petrol_l_per_100km);
        (from_litres > 0.0).then(|| (self.average_petrol_g_per_100km / from_litres - 1.0) * 100.0)
    }

    /// Life footprint of the e-scooter, kg.
    pub fn e_footprint_kg(&self) -> f64 {
        self.battery_offset_kg() + self.e_g_per_100km() * self.life_km / 100.0 / 1000.0
    }

    /// Distance after which the e-scooter has emitted less than a petrol scooter using
    /// `l_per_100km`, km; None when the petrol scooter's running emissions are not higher
    /// (the e-scooter never catches up).
    pub fn break_even_km(&self, l_per_100km: f64) -> Option<f64> {
        self.break_even_km_at(self.petrol_g_per_100km(l_per_100km))
    }

    /// As [`LifecycleInputs::break_even_km`] for a petrol vehicle emitting `g_per_100km`.
    pub fn break_even_km_at(&self, g_per_100km: f64) -> Option<f64> {
        let per_km_difference_g = (g_per_100km - self.e_g_per_100km()) / 100.0;
        (per_km_difference_g > 0.0).then(|| self.battery_offset_kg() * 1000.0 / per_km_difference_g)
    }
}

/// Above this |stated - l/100 km x g/l| (% of the latter) the table notes the discrepancy.
pub const STATED_EMISSION_NOTE_PERCENT: f64 = 0.5;

/// One vehicle's line of the lifecycle table.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VehicleFootprint {
    /// What the line is.
    pub vehicle: String,
    /// Running emissions, g CO2/100 km.
    pub g_per_100km: f64,
    /// Production offset counted (battery), kg.
    pub production_kg: f64,
    /// Footprint over the life, kg CO2.
    pub life_footprint_kg: f64,
    /// Footprint relative to the e-scooter's, % (negative = better than the e-scooter).
    pub versus_e_scooter_percent: f64,
    /// Break-even distance against the e-scooter, km (petrol vehicles only).
    pub break_even_km: Option<f64>,
}

/// The lifecycle table: the e-scooter, the average petrol scooter and each measured petrol
/// consumption.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LifecycleTable {
    /// The inputs used.
    pub inputs: LifecycleInputs,
    /// E-scooter first, then the average petrol scooter, then the measured ones.
    pub vehicles: Vec<VehicleFootprint>,
    /// Remarks on the inputs (the stated average emission against its l/100 km).
    pub notes: Vec<String>,
}

/// Builds the table for the average petrol scooter and each `(label, l/100 km)` measured.
pub fn lifecycle_table(inputs: &LifecycleInputs, measured: &[(String, f64)]) -> LifecycleTable {
    let e_kg = inputs.e_footprint_kg();
    let versus = |kg: f64| (kg / e_kg - 1.0) * 100.0;
    let mut vehicles = vec![VehicleFootprint {
        vehicle: "e-scooter".to_string(),
        g_per_100km: inputs.e_g_per_100km(),
        production_kg: inputs.battery_offset_kg(),
        life_footprint_kg: e_kg,
        versus_e_scooter_percent: 0.0,
        break_even_km: None,
    }];
    let average_g = inputs.average_petrol_g_per_100km;
    let average_kg = inputs.footprint_kg_at(average_g);
    vehicles.push(VehicleFootprint {
        vehicle: format!(
            "average petrol scooter ({} l/100 km, stated {} g/100 km)",
            inputs.petrol_l_per_100km, average_g
        ),
        g_per_100km: average_g,
        production_kg: 0.0,
        life_footprint_kg: average_kg,
        versus_e_scooter_percent: versus(average_kg),
        break_even_km: inputs.break_even_km_at(average_g),
    });
    for (label, l_per_100km) in measured {
        let kg = inputs.petrol_footprint_kg(*l_per_100km);
        vehicles.push(VehicleFootprint {
            vehicle: label.clone(),
            g_per_100km: inputs.petrol_g_per_100km(*l_per_100km),
            production_kg: 0.0,
            life_footprint_kg: kg,
            versus_e_scooter_percent: versus(kg),
            break_even_km: inputs.break_even_km(*l_per_100km),
        });
    }
    let mut notes = Vec::new();
    if let Some(d) = inputs
        .stated_emission_discrepancy_percent()
        .filter(|d| d.abs() > STATED_EMISSION_NOTE_PERCENT)
    {
        let from_litres = inputs.petrol_g_per_100km(inputs.petrol_l_per_100km);
        let paper = LifecycleInputs::paper();
        let papers_figures = inputs.petrol_l_per_100km == paper.petrol_l_per_100km
            && average_g == paper.average_petrol_g_per_100km;
        notes.push(format!(
            "the average petrol scooter's row uses its stated {average_g} g/100 km \
             (--petrol-g-per-100km), {d:+.1} % off {} l/100 km x {} g/l = {from_litres:.1} \
             g/100 km, which would give {:.1} kg over {:.0} km.{}",
            inputs.petrol_l_per_100km,
            inputs.co2_g_per_litre,
            inputs.footprint_kg_at(from_litres),
            inputs.life_km,
            if papers_figures {
                " The paper states both figures; its 1028.6 kg follows from the g/100 km only."
            } else {
                ""
            }
        ));
    }
    LifecycleTable {
        inputs: inputs.clone(),
        vehicles,
        notes,
    }
}

/// Plain-text rendering of the table.
pub fn render_text(table: &LifecycleTable) -> String {
    use std::fmt::Write;
    let i = &table.inputs;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Lifecycle CO2 over {:.0} km: petrol {} g/l; grid {} g/kWh; battery {} kWh x {} kg/kWh = {:.1} kg; e-scooter {} kWh/100 km",
        i.life_km, i.co2_g_per_litre, i.grid_g_per_kwh, i.battery_kwh, i.battery_kg_per_kwh,
        i.battery_offset_kg(), i.e_kwh_per_100km
    );
    let _ = writeln!(
        s,
        "{:<60} {:>12} {:>13} {:>14} {:>12} {:>14}",
        "vehicle", "g CO2/100km", "production kg", "life total kg", "vs e-scooter", "break-even km"
    );
    for v in &table.vehicles {
        let be = v
            .break_even_km
            .map_or("-".to_string(), |km| format!("{km:.0}"));
        let _ = writeln!(
            s,
            "{:<60} {:>12.1} {:>13.1} {:>14.1} {:>11.1}% {:>14}",
            v.vehicle,
            v.g_per_100km,
            v.production_kg,
            v.life_footprint_kg,
            v.versus_e_scooter_percent,
            be
        );
    }
    for n in &table.notes {
        let _ = writeln!(s, "note: {n}");
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    // Paper figures are targets: the tests compute them from the paper's inputs.

    #[test]
    fn e_scooter_reproduces_1049_6_kg() {
        let p = LifecycleInputs::paper();
        // 4.88 kWh x 177 kg/kWh = 863.76 kg (paper: "864 kg"); 4.11 x 226 = 928.9 g/100 km
        // (paper: 928); over 20000 km 185.8 kg. Total 1049.5 kg; the paper's 1049.6 is
        // 864 + 185.6 from its rounded intermediates.
        let kg = p.e_footprint_kg();
        assert!((kg - 1049.6).abs() < 0.15, "{kg}");
        assert!((p.battery_offset_kg() - 864.0).abs() < 0.5);
    }

    #[test]
    fn vc_scooter_reproduces_829_9_kg_with_1_82() {
        let p = LifecycleInputs::paper();
        // The paper writes "1.81 l/100 km" next to 829.9 kg, but 829.9 kg is 1.82 l/100 km
        // (the road-test average): 1.82 x 2280 x 200 = 829.92 kg. 1.81 gives 825.4 kg.
        assert!((p.petrol_footprint_kg(1.82) - 829.9).abs() < 0.05);
        assert!((p.petrol_footprint_kg(1.81) - 829.9).abs() > 4.0);
        // "20.9 % more environmentally friendly than average electric scooters".
        let better = (1.0 - p.petrol_footprint_kg(1.82) / p.e_footprint_kg()) * 100.0;
        assert!((better - 20.9).abs() < 0.05, "{better}");
    }

    #[test]
    fn break_even_reproduces_26800_km_against_the_vc_scooter() {
        let p = LifecycleInputs::paper();
        // 26800 km is the break-even of the e-scooter against the VC scooter at 1.82 l/100 km
        // (26819 km), not against the average petrol scooter (20900 km at 2.22 l/100 km, 20497 km
        // at its stated 5143 g/100 km).
        let vc = p.break_even_km(1.82).unwrap();
        assert!((vc - 26800.0).abs() < 50.0, "{vc}");
        let average = p.break_even_km(2.22).unwrap();
        assert!((average - 26800.0).abs() > 5000.0, "{average}");
    }

    #[test]
    fn petrol_1028_6_kg_needs_the_papers_5143_g_per_100km() {
        let p = LifecycleInputs::paper();
        // The paper's 1028.6 kg = 5143 g/100 km x 200; but 2.22 l/100 km x 2280 g/l is
        // 5061.6 g/100 km (1012.3 kg). 5143 g/100 km corresponds to 2.2557 l/100 km at 2280 g/l
        // (or 2316.7 g/l at 2.22): this figure does NOT reproduce from the l/100 km, only from
        // the stated g/100 km, which is why the average row uses the stated emission.
        let from_litres = p.petrol_footprint_kg(p.petrol_l_per_100km);
        assert!((from_litres - 1012.3).abs() < 0.05, "{from_litres}");
        assert!((from_litres - 1028.6).abs() > 10.0);
        let stated = p.footprint_kg_at(p.average_petrol_g_per_100km);
        assert!((stated - 1028.6).abs() < 0.05, "{stated}");
        let d = p.stated_emission_discrepancy_percent().unwrap();
        assert!((d - 1.61).abs() < 0.01, "{d}");
    }

    #[test]
    fn paper_table_reproduces_1028_6_1049_6_and_26800() {
        // The three headline figures as the table computes them from the paper's inputs.
        let p = LifecycleInputs::paper();
        let t = lifecycle_table(&p, &[("VC scooter".into(), 1.82)]);
        let [e, average, vc] = &t.vehicles[..] else {
            panic!("{} vehicles", t.vehicles.len())
        };
        assert!(
            (average.life_footprint_kg - 1028.6).abs() < 0.05,
            "{average:?}"
        );
        assert!((average.g_per_100km - 5143.0).abs() < 1e-9);
        assert!((e.life_footprint_kg - 1049.6).abs() < 0.15, "{e:?}");
        let be = vc.break_even_km.unwrap();
        assert!((be - 26800.0).abs() < 50.0, "{be}");
        // The average scooter's break-even uses its stated emission too: 863.76 kg /
        // (51.43 - 9.29) g/km = 20497 km (20900 km from 2.22 x 2280).
        let be_average = average.break_even_km.unwrap();
        let expected = p.battery_offset_kg() * 1000.0 / ((5143.0 - p.e_g_per_100km()) / 100.0);
        assert!((be_average - expected).abs() < 1e-6, "{be_average}");
        assert!((be_average - 26800.0).abs() > 5000.0);
        // The inconsistency is stated in the output.
        assert_eq!(t.notes.len(), 1, "{:?}", t.notes);
        assert!(t.notes[0].contains("5061.6"), "{}", t.notes[0]);
        assert!(render_text(&t).contains("note: "));
    }

    #[test]
    fn stated_emission_is_configurable_and_consistent_inputs_have_no_note() {
        let mut p = LifecycleInputs::paper();
        p.average_petrol_g_per_100km = p.petrol_g_per_100km(p.petrol_l_per_100km);
        let t = lifecycle_table(&p, &[]);
        assert!(t.notes.is_empty(), "{:?}", t.notes);
        assert!((t.vehicles[1].life_footprint_kg - 1012.3).abs() < 0.05);
        p.average_petrol_g_per_100km = 6000.0;
        let t = lifecycle_table(&p, &[]);
        assert!((t.vehicles[1].life_footprint_kg - 1200.0).abs() < 1e-9);
        assert_eq!(t.notes.len(), 1);
    }

    #[test]
    fn no_break_even_when_petrol_is_cleaner_per_km() {
        let p = LifecycleInputs::paper();
        assert_eq!(p.break_even_km(0.3), None);
    }

    #[test]
    fn table_lists_e_scooter_average_and_measured() {
        let p = LifecycleInputs::paper();
        let t = lifecycle_table(&p, &[("VC measured".into(), 1.82)]);
        assert_eq!(t.vehicles.len(), 3);
        assert!(t.vehicles[0].break_even_km.is_none());
        assert!(t.vehicles[2].versus_e_scooter_percent < -20.0);
        let text = render_text(&t);
        assert!(text.contains("VC measured"));
    }
}
