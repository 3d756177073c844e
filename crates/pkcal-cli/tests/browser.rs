//! The HTML report in a real browser: headless Chromium loads it with no console error,
//! every figure is present and drawn, and a screenshot is kept as a test artefact
//! (`target/test-artefacts/report.png`). `.ci/run` installs Debian's `chromium`; a
//! developer machine without it skips this test with a notice (CI never skips it).

use std::path::{Path, PathBuf};
use std::process::Command;

fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|dir| ["chromium", "chromium-browser"].map(|n| dir.join(n)))
        .find(|p| p.is_file())
}

fn headless(browser: &Path, profile: &Path) -> Command {
    let mut c = Command::new(browser);
    c.args([
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--enable-logging=stderr",
        "--v=0",
    ])
    .arg(format!("--user-data-dir={}", profile.display()));
    c
}

#[test]
fn the_report_renders_in_chromium_with_every_figure() {
    let Some(browser) = chromium() else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have chromium (.ci/run installs it)"
        );
        eprintln!("skipped: no chromium on PATH (apt-get install chromium)");
        return;
    };
    let dir = std::env::temp_dir().join(format!("pkcal-browser-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    let report = dir.join("report.html");
    let o = Command::new(env!("CARGO_BIN_EXE_pkcal"))
        .args(["report", "-o"])
        .arg(&report)
        .output()
        .expect("runs");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let url = format!("file://{}", report.display());

    let dom = headless(&browser, &dir.join("profile-dom"))
        .arg("--dump-dom")
        .arg(&url)
        .output()
        .expect("chromium runs");
    assert!(
        dom.status.success(),
        "chromium failed: {}",
        String::from_utf8_lossy(&dom.stderr)
    );
    let log = String::from_utf8_lossy(&dom.stderr);
    let console: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("CONSOLE") || l.contains("Uncaught"))
        .collect();
    assert!(console.is_empty(), "console messages: {console:?}");
    let html = String::from_utf8_lossy(&dom.stdout);
    let figures: Vec<&str> = html.split("<figure class=\"plot\"").skip(1).collect();
    // Workspace, the two paths, the error maps before and after, the singular values.
    assert_eq!(figures.len(), 6, "figures in the loaded page");
    for (k, f) in figures.iter().enumerate() {
        let body = f.split("</figure>").next().unwrap_or("");
        assert!(body.contains("<svg"), "figure {} has no svg", k + 1);
        let marks = body.matches("<polyline").count()
            + body.matches("<rect").count()
            + body.matches("<circle").count();
        assert!(marks > 10, "figure {} is nearly empty ({marks} marks)", k + 1);
        assert!(
            body.contains("(mm)") || body.contains("index"),
            "figure {} has no axis unit",
            k + 1
        );
    }

    let artefacts = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/test-artefacts");
    std::fs::create_dir_all(&artefacts).expect("artefact folder");
    let shot = artefacts.join("report.png");
    let _ = std::fs::remove_file(&shot);
    let s = headless(&browser, &dir.join("profile-shot"))
        .arg("--window-size=1100,6400")
        .arg(format!("--screenshot={}", shot.display()))
        .arg(&url)
        .output()
        .expect("chromium runs");
    assert!(s.status.success(), "{}", String::from_utf8_lossy(&s.stderr));
    let size = std::fs::metadata(&shot).expect("screenshot written").len();
    assert!(size > 50_000, "screenshot of {size} bytes");
}
