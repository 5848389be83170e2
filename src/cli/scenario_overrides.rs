//! The scenario settings `simulate` and `compare` both let the command line override.

use sins_align::ranges;
use sins_align::sim::Scenario;

/// `--rate` and `--latitude`: flattened into each command's arguments.
#[derive(clap::Args)]
pub struct ScenarioOverrides {
    #[arg(
        long,
        allow_negative_numbers = true,
        value_parser = ranges::RATE_HZ.parser(),
        help = ranges::RATE_HZ.help("Sample rate, Hz (default: the scenario's 200 Hz)")
    )]
    rate: Option<f64>,
    #[arg(
        long,
        allow_negative_numbers = true,
        value_parser = ranges::LATITUDE_DEG.parser(),
        help = ranges::LATITUDE_DEG.help("Site latitude, deg north (default: the scenario's; a sea state's other draws stay as its seed gives them)")
    )]
    latitude: Option<f64>,
}

impl ScenarioOverrides {
    /// Sets in `scenario` what was given.
    pub fn apply(&self, scenario: &mut Scenario) {
        if let Some(r) = self.rate {
            scenario.rate_hz = r;
        }
        if let Some(l) = self.latitude {
            scenario.latitude_deg = l;
        }
    }

    /// The flags as given (` --rate R --latitude L`, each only if given), for a report's heading.
    pub fn flags(&self) -> String {
        let rate = self.rate.map(|r| format!(" --rate {r}"));
        let latitude = self.latitude.map(|l| format!(" --latitude {l}"));
        rate.unwrap_or_default() + &latitude.unwrap_or_default()
    }
}
