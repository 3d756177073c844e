//! `plan` never writes over the machine file it reads: `-o` or `--object` naming it,
//! directly or through a link, is refused and the folder is left as it was (both helpers'
//! hostile passes found `plan --machine m.toml -o m.toml --force` replacing it).

mod common;

use common::{ok, refused, write};

#[test]
fn plan_refuses_to_write_over_its_machine_file() {
    let dir = common::setup("plan-inputs", "own");
    for kind in ["linear-delta", "stewart", "scissor-2015"] {
        write(&dir, "m.toml", &ok(&dir, &["machine", "--kind", kind]));
        let plan = ["plan", "--machine", "m.toml", "--random", "3", "--force", "-o"];
        refused(
            &dir,
            &[&plan[..], &["m.toml"]].concat(),
            &["m.toml is also an input"],
        );
    }
    write(&dir, "m.toml", &ok(&dir, &["machine", "--kind", "linear-delta"]));
    std::os::unix::fs::symlink("m.toml", dir.join("link.toml")).expect("link");
    refused(
        &dir,
        &[
            "plan",
            "--machine",
            "m.toml",
            "--random",
            "3",
            "--force",
            "-o",
            "link.toml",
        ],
        &["link.toml is also an input"],
    );
    for (object, machine) in [
        ("m.toml", "m.toml"),
        ("link.toml", "m.toml"),
        ("m.toml", "link.toml"),
    ] {
        refused(
            &dir,
            &["plan", "--machine", machine, "--object", object, "--force"],
            &["is also an input"],
        );
    }
    ok(&dir, &["plan", "--machine", "m.toml", "--object", "obj.scad"]);
    assert!(dir.join("obj.distances.csv").is_file() && dir.join("obj.heights.csv").is_file());
}
