//! The report that `rfog report` writes from a real run directory, opened in headless Chromium
//! (over WebDriver): every plot has axes, labels and data as rendered, and the console has no
//! errors. Needs Debian's `chromium` and `chromium-driver`; `RFOG_SKIP_BROWSER_TESTS=1` opts
//! out. The report and its screenshot are left in the test's target directory.

mod common;
#[path = "../../rfog-report/tests/webdriver/mod.rs"]
mod webdriver;

use common::bench::{make_run, short_plan};
use common::{rfog, scratch};
use webdriver::{browser, Session};

#[test]
fn the_report_of_a_run_renders_in_chromium() {
    let Some((chromium, driver)) = browser() else {
        return;
    };
    let runs = scratch("report-browser");
    let plan = short_plan(&[]);
    let dir = make_run(&plan, &runs, 11, None);
    let other = make_run(&plan, &runs, 12, None);
    let out = rfog(&[
        "report",
        dir.to_str().unwrap(),
        "--compare",
        other.to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let page = dir.join("report.html");

    let session = Session::start(&chromium, &driver);
    session.open(&format!("file://{}", page.display()));
    let ids = session.assert_plots_complete();
    // Fig. 4b, Fig. 5, the residuals, and the Allan deviation of each of the four static
    // readings (two methods × two groups).
    assert_eq!(
        ids,
        [
            "plot-time",
            "plot-fit",
            "plot-residual",
            "plot-allan-0",
            "plot-allan-1",
            "plot-allan-2",
            "plot-allan-3"
        ]
    );
    let tables = session.run(
        "return ['table-2', 'table-2-runs', 'checks', 'steps']\
         .map((id) => document.getElementById(id).querySelectorAll('tbody tr').length)",
    );
    // Two groups and the average; two runs of three rows; 4 NL checks and the deviation;
    // 2 methods × 2 groups × (static + 5 rates).
    assert_eq!(tables, serde_json::json!([3, 6, 5, 24]));

    session.run("document.getElementById('plots').scrollIntoView()");
    let png = session.screenshot_png();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000);
    let shot = runs.join("report-plots.png");
    std::fs::write(&shot, png).unwrap();
    eprintln!("report: {}\nscreenshot: {}", page.display(), shot.display());
}

#[test]
fn the_report_of_the_papers_study_renders_in_chromium() {
    let Some((chromium, driver)) = browser() else {
        return;
    };
    let runs = scratch("paper-report-browser");
    let out = rfog(&[
        "test",
        "examples/paper.toml",
        "--quiet",
        "--runs-dir",
        runs.to_str().unwrap(),
        "--db",
        runs.join("history.sqlite").to_str().unwrap(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let dir = std::fs::read_dir(&runs)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.is_dir())
        .unwrap();
    let page = dir.join("report.html");
    assert!(page.exists(), "rfog test writes the report");

    let session = Session::start(&chromium, &driver);
    session.open(&format!("file://{}", page.display()));
    let ids = session.assert_plots_complete();
    // Fig. 4b, Fig. 5, the residuals, and the Allan deviation of each static reading
    // (two methods × three groups).
    assert_eq!(&ids[..3], ["plot-time", "plot-fit", "plot-residual"]);
    assert_eq!(ids.len(), 3 + 6, "{ids:?}");
    session.run("document.getElementById('plots').scrollIntoView()");
    let png = session.screenshot_png();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000);
    std::fs::write(runs.join("paper-report-plots.png"), png).unwrap();
}
