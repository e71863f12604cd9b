//! The report opened in headless Chromium (over WebDriver): every plot has axes, labels and
//! data as rendered, the embedded font is used, nothing is fetched, and the console has no
//! errors. Needs Debian's `chromium` and `chromium-driver`; without them the test fails, unless
//! `RFOG_SKIP_BROWSER_TESTS=1` opts out. The screenshot is left in the test's target directory.

mod common;
mod webdriver;

use serde_json::Value;
use webdriver::{browser, Session};

const CHECK: &str = include_str!("check_plots.js");

fn check(session: &Session) -> Value {
    session.run_async(&format!(
        "{CHECK}\nconst done = arguments[arguments.length - 1];\n\
         document.fonts.ready.then(() => done(checkPlots()));"
    ))
}

#[test]
fn the_report_renders_in_chromium() {
    let Some((chromium, driver)) = browser() else {
        return;
    };
    // Left in the test's target directory, with the screenshot, for a look by eye.
    let page = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("report.html");
    std::fs::write(&page, rfog_report::render_html(&common::paper_model())).unwrap();

    let session = Session::start(&chromium, &driver);
    session.open(&format!("file://{}", page.display()));
    let result = check(&session);
    let plots = result["plots"].as_array().unwrap();
    let ids: Vec<&str> = plots.iter().map(|p| p["id"].as_str().unwrap()).collect();
    assert_eq!(ids, common::PLOT_IDS);
    for plot in plots {
        assert_eq!(plot["problems"], Value::Array(vec![]), "{plot}");
    }
    assert_eq!(result["fontLoaded"], true, "the embedded font is in use");
    assert_eq!(result["fetched"], Value::Array(vec![]), "nothing fetched");
    let errors: Vec<_> = session
        .console()
        .into_iter()
        .filter(|(level, _)| level == "SEVERE" || level == "WARNING")
        .collect();
    assert!(errors.is_empty(), "console: {errors:?}");

    session.run("document.getElementById('plots').scrollIntoView()");
    let png = session.screenshot_png();
    assert!(png.starts_with(b"\x89PNG\r\n\x1a\n") && png.len() > 10_000);
    let shot = page.with_file_name("report-plots.png");
    std::fs::write(&shot, png).unwrap();
    eprintln!("screenshot: {}", shot.display());

    // The checks can fail: a console error is seen, and so is a plot stripped of its data and
    // of its y tick labels.
    session.run("console.error('rfog probe')");
    assert!(session
        .console()
        .iter()
        .any(|(level, m)| level == "SEVERE" && m.contains("rfog probe")));
    session.run(
        "const s = document.getElementById('plot-fit');\
         s.querySelector('g.data').remove();\
         s.querySelectorAll('g.axis.y text.tick-label').forEach((t) => t.remove());",
    );
    let broken = check(&session);
    let fit = &broken["plots"][1];
    let problems = fit["problems"].to_string();
    assert!(problems.contains("no data drawn"), "{fit}");
    assert!(problems.contains("y axis has 0 tick labels"), "{fit}");
}
