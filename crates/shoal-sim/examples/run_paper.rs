//! The paper scenario from the library: resolve the embedded scenario, run it into a CSV file,
//! print the claims table.
//!
//! `cargo run --release -p shoal-sim --example run_paper [HORIZON_SECONDS]`

use shoal_sim::{claims_table, run, CsvSink, Scenario};
use std::io::BufWriter;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut scenario = Scenario::paper();
    if let Some(horizon) = std::env::args().nth(1) {
        scenario.simulation.horizon = horizon.parse()?;
    }
    let model = scenario.validate()?;
    let file = std::fs::File::create("paper-timeseries.csv")?;
    let mut sink = CsvSink::new(BufWriter::new(file));
    let metrics = run(&model, &mut sink, &mut |_step, _steps| {})?;
    for row in claims_table(&model, &metrics) {
        println!(
            "{:<46} {:<18} {:<10} {:?}",
            row.quantity, row.expected, row.measured, row.status
        );
    }
    println!("wrote paper-timeseries.csv ({} steps)", metrics.steps);
    Ok(())
}
