//! The report opened in headless Chromium (over WebDriver): every plot has axes, labels and
//! data as rendered, the embedded font is used, nothing is fetched, and the console has no
//! errors. Needs Debian's `chromium` and `chromium-driver`; without them the test fails, unless
//! `RFOG_SKIP_BROWSER_TESTS=1` opts out. The screenshot is left in the test's target directory.

mod common;

use rfog_test_support::webdriver::{browser, Session};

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
    assert_eq!(session.assert_plots_complete(), common::PLOT_IDS);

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
    let broken = session.check_plots();
    let fit = &broken["plots"][1];
    let problems = fit["problems"].to_string();
    assert!(problems.contains("no data drawn"), "{fit}");
    assert!(problems.contains("y axis has 0 tick labels"), "{fit}");
}
