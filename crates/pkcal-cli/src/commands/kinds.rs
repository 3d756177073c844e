//! `pkcal kinds` and `pkcal machine`: the registered mechanism kinds and their machine files.

use anyhow::{Result, anyhow};
use pkcal_core::{AnyMachine, KINDS, KindInfo, Scissor};
use pkcal_io::machine_file::{any_machine_to_toml, kind_summary};

/// Lists the kinds, as text or JSON.
pub fn kinds(json: bool) -> Result<()> {
    let summaries: Vec<_> = KINDS.iter().map(|k| kind_summary(k)).collect();
    if json {
        println!("{}", serde_json::to_string(&summaries)?);
    } else {
        for summary in &summaries {
            print!("{}", summary.to_text());
        }
    }
    Ok(())
}

/// Prints a machine file: the paper-2015 real machine, or a kind's commented default.
pub fn machine(kind: Option<&KindInfo>) -> Result<()> {
    let Some(info) = kind else {
        print!("{}", pkcal_io::machine_to_toml(&Scissor::paper_2015()));
        return Ok(());
    };
    let machine =
        AnyMachine::default_of(info).ok_or_else(|| anyhow!("kind {} has no default machine", info.name))?;
    print!("{}", any_machine_to_toml(&machine));
    Ok(())
}
