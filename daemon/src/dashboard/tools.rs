//! The tool settings a cut uses: the job material's preset (from the core material catalogue) for the device's
//! kind of machine, shown to the operator before they start it.

use crate::config::ToolDefaults;
use crate::devices::DeviceView;
use foldmold_core::material::{Machine, Materials};
use foldmold_core::pattern::PathKind;
use foldmold_drivers::ToolSettings;
use maud::{html, Markup};

/// The kind of machine a device model is: a laser for GRBL models, otherwise a blade cutter.
pub fn machine_of(model: &str) -> Machine {
    let m = model.to_ascii_lowercase();
    if m.contains("grbl") || m.contains("laser") {
        Machine::Laser
    } else {
        Machine::Cameo
    }
}

/// The preset tool settings of a material for a kind of machine, or `None` when the catalogue has no such material.
pub fn material_tools(material: &str, machine: Machine) -> Option<ToolDefaults> {
    let materials = Materials::builtin();
    let m = materials.get(material).ok()?;
    let one = |kind: PathKind| {
        let c = m.cutter_settings(machine, kind);
        ToolSettings {
            holder: c.holder,
            speed: c.speed,
            force: c.force,
            depth: c.depth,
            power_pct: c.power_pct,
            passes: c.passes,
            air_assist: c.air_assist,
        }
    };
    Some(ToolDefaults {
        draw: one(PathKind::Draw),
        score: one(PathKind::Score),
        cut: one(PathKind::Cut),
    })
}

fn num(v: f64) -> String {
    if v.fract() == 0.0 {
        format!("{v:.0}")
    } else {
        format!("{v}")
    }
}

/// A table of tool settings, one row per line kind.
pub fn table(tools: &ToolDefaults, caption: &str) -> Markup {
    let laser = tools.cut.power_pct.is_some();
    let rows = [
        ("Draw", &tools.draw),
        ("Score", &tools.score),
        ("Cut", &tools.cut),
    ];
    html! {
        table.tools {
            caption { (caption) }
            thead { tr {
                th scope="col" { "Line" }
                @if laser {
                    th scope="col" { "Power %" } th scope="col" { "Speed mm/min" } th scope="col" { "Passes" } th scope="col" { "Air" }
                } @else {
                    th scope="col" { "Holder" } th scope="col" { "Force" } th scope="col" { "Speed" } th scope="col" { "Depth" } th scope="col" { "Passes" }
                }
            } }
            tbody {
                @for (name, t) in rows {
                    tr {
                        th scope="row" { (name) }
                        @if laser {
                            td { (t.power_pct.map(num).unwrap_or_else(|| "—".into())) }
                            td { (num(t.speed)) }
                            td { (t.passes) }
                            td { @if t.air_assist { "on" } @else { "off" } }
                        } @else {
                            td { (t.holder) }
                            td { (t.force.map(|f| f.to_string()).unwrap_or_else(|| "—".into())) }
                            td { (num(t.speed)) }
                            td { (t.depth.map(|d| d.to_string()).unwrap_or_else(|| "—".into())) }
                            td { (t.passes) }
                        }
                    }
                }
            }
        }
    }
}

/// The table of the settings a cut of `material` on `device` uses by default (the material's preset), or a note
/// that the device's defaults are used when the catalogue does not know the material.
pub fn table_for(material: &str, device: &DeviceView) -> Markup {
    let machine = machine_of(&device.model);
    let family = match machine {
        Machine::Laser => "laser",
        Machine::Cameo => "blade cutter",
    };
    match material_tools(material, machine) {
        Some(t) => table(
            &t,
            &format!("Tool settings: the {material} preset for a {family}"),
        ),
        None => html! {
            p { "The material catalogue has no " (material) "; the device's defaults are used." }
            (table(&device.tools, "Device defaults"))
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_laser_gets_power_and_a_blade_gets_force() {
        assert_eq!(machine_of("GRBL 1.1h"), Machine::Laser);
        assert_eq!(machine_of("Cameo 4"), Machine::Cameo);
        let laser = material_tools("chipboard", Machine::Laser).unwrap();
        assert!(laser.cut.power_pct.unwrap() > laser.score.power_pct.unwrap());
        assert_eq!(laser.cut.force, None);
        let blade = material_tools("chipboard", Machine::Cameo).unwrap();
        assert!(blade.cut.force.unwrap() > blade.score.force.unwrap());
        assert!(material_tools("no-such-paper", Machine::Cameo).is_none());
    }
}
