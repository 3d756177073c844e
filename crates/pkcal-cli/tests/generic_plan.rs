//! `plan --optimal` for the linear delta and the Stewart platform: a D-optimal subset of
//! the candidates, better than evenly spaced candidates, and bad candidates refused.

mod common;

use std::collections::HashSet;

use common::{ok, pkcal, refused, write};

fn rows(text: &str) -> Vec<String> {
    text.lines().skip(1).map(str::to_owned).collect()
}

/// ln det of the optimal and of the evenly spaced plan, from `plan --optimal`'s report.
fn log_dets(stderr: &str) -> (f64, f64) {
    let value = |label: &str| -> f64 {
        let line = stderr.lines().find(|l| l.contains(label)).expect(label);
        line.split_whitespace()
            .last()
            .expect("value")
            .parse()
            .expect("number")
    };
    (value("optimal plan"), value("evenly spaced"))
}

#[test]
fn optimal_plans_are_subsets_of_the_candidates_and_beat_even_spacing() {
    let dir = common::setup("plan", "optimal");
    for (kind, candidates, n, header, parameters) in [
        ("linear-delta", "200", "30", "x,y,z", "21"),
        ("stewart", "300", "20", "x,y,z,a,b,c", "48"),
    ] {
        let machine = format!("{kind}.toml");
        write(&dir, &machine, &ok(&dir, &["machine", "--kind", kind]));
        let cand = ok(
            &dir,
            &[
                "plan",
                "--machine",
                &machine,
                "--random",
                candidates,
                "--seed",
                "4",
            ],
        );
        write(&dir, "cand.csv", &cand);
        let o = pkcal(
            &dir,
            &[
                "plan",
                "--machine",
                &machine,
                "--optimal",
                n,
                "--from",
                "cand.csv",
            ],
        );
        let (out, err) = (
            String::from_utf8_lossy(&o.stdout),
            String::from_utf8_lossy(&o.stderr),
        );
        assert!(o.status.success(), "{kind}: {err}");
        assert!(out.starts_with(&format!("{header}\n")), "{kind}: {out}");
        let chosen = rows(&out);
        let all: HashSet<String> = rows(&cand).into_iter().collect();
        assert_eq!(chosen.len(), n.parse::<usize>().expect("n"), "{kind}");
        assert!(
            chosen.iter().all(|r| all.contains(r)),
            "{kind}: a pose not among the candidates"
        );
        assert_eq!(
            chosen.iter().collect::<HashSet<_>>().len(),
            chosen.len(),
            "{kind}: a pose twice"
        );
        assert!(
            err.contains(&format!("D-optimal for the {parameters} parameters")),
            "{kind}: {err}"
        );
        let (optimal, even) = log_dets(&err);
        assert!(
            optimal > even,
            "{kind}: ln det {optimal} not above even spacing's {even}"
        );
    }
}

#[test]
fn bad_candidates_and_counts_are_refused_by_line() {
    let dir = common::setup("plan", "bad");
    write(
        &dir,
        "delta.toml",
        &ok(&dir, &["machine", "--kind", "linear-delta"]),
    );
    write(&dir, "far.csv", "x,y,z\n0,0,100\n10,0,100\n900,0,100\n");
    refused(
        &dir,
        &[
            "plan",
            "--machine",
            "delta.toml",
            "--optimal",
            "2",
            "--from",
            "far.csv",
        ],
        &["far.csv:4", "candidate"],
    );
    write(&dir, "few.csv", "x,y,z\n0,0,100\n10,0,100\n");
    refused(
        &dir,
        &[
            "plan",
            "--machine",
            "delta.toml",
            "--optimal",
            "3",
            "--from",
            "few.csv",
        ],
        &["--optimal 3", "2 candidates"],
    );
    refused(
        &dir,
        &[
            "plan",
            "--machine",
            "delta.toml",
            "--optimal",
            "1",
            "--from",
            "few.csv",
        ],
        &["identifiable parameters need more measured coordinates than 1 poses give (3)"],
    );
}
