//! Every parser on arbitrary bytes and on mangled valid files: an error or a value, never
//! a panic (the fuzz targets in `fuzz/` explore the same entry points by coverage).

use pkcal_core::Scissor;
use pkcal_io::frame::parse_frame;
use pkcal_io::map::load_map;
use pkcal_io::points::{parse_commands, parse_measurements, parse_poses};
use pkcal_io::tolerances::parse_tolerances;
use pkcal_io::{machine_to_toml, parse_machine, parse_scenario, scenario_to_toml};
use proptest::prelude::*;

fn all_parsers(text: &str) {
    let _ = parse_machine("f", text);
    let _ = parse_scenario("f", text);
    let _ = parse_measurements("f", text);
    let _ = parse_poses("f", text);
    let _ = parse_commands("f", text);
    let _ = parse_tolerances("f", text);
    let _ = parse_frame("f", text);
    let _ = load_map("f", text, &Scissor::paper_2015().to_nominal());
}

/// A valid file with one byte range replaced.
fn mangled(base: String) -> impl Strategy<Value = String> {
    let len = base.len();
    (0..len, 0..16usize, proptest::collection::vec(any::<u8>(), 0..12)).prop_map(move |(at, cut, insert)| {
        let mut bytes = base.clone().into_bytes();
        let end = (at + cut).min(bytes.len());
        bytes.splice(at..end, insert);
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(1500))]

    #[test]
    fn arbitrary_text_never_panics(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        all_parsers(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn mangled_machine_files_never_panic(text in mangled(machine_to_toml(&Scissor::paper_2015()))) {
        all_parsers(&text);
    }

    #[test]
    fn mangled_scenarios_never_panic(text in mangled(scenario_to_toml(&pkcal_sim::Scenario::paper_2015()))) {
        all_parsers(&text);
    }

    #[test]
    fn mangled_measurements_never_panic(text in mangled("d1,d2,x,y,x_target,y_target\n1.5,300,300.1,303.7,300,300\n# c\n2,301,300.2,303.8,301,300\n".into())) {
        all_parsers(&text);
    }
}
