//! The HTML report as text: self-contained, escaped, complete, with the verdict.

mod common;

use rfog_report::{render_html, ReportModel};

#[test]
fn the_report_is_self_contained_and_complete() {
    let html = render_html(&common::paper_model());
    for id in [
        "verdict",
        "conditions",
        "results",
        "comparison",
        "table-2",
        "plots",
        "limits",
        "checks",
        "plateaus",
        "sequence",
        "definitions",
        "plot-time",
        "plot-fit",
        "plot-residual",
        "plot-allan",
        "plateaus-turntable-3",
    ] {
        assert!(html.contains(&format!("id=\"{id}\"")), "no element {id}");
    }
    assert!(html.contains("PASS"));
    assert!(
        html.contains("\u{2212}0.77 %"),
        "the deviation between methods"
    );
    assert!(
        html.contains("141526"),
        "Table 2's average K of the equivalent input"
    );
    // No network: the only URLs are the SVG namespace and data URIs.
    let without_ns = html.replace("http://www.w3.org/2000/svg", "");
    for needle in ["http:", "https:", "//cdn", "<script", "<link", "src=\""] {
        assert!(!without_ns.contains(needle), "found {needle}");
    }
    assert_eq!(
        html.matches("@font-face").count(),
        1,
        "the font once, in the page"
    );
}

#[test]
fn every_text_is_escaped() {
    let mut model = common::paper_model();
    model.title = "<script>alert(1)</script>".into();
    model.conditions.gyro_serial = "SN\"><img src=x onerror=alert(2)>".into();
    model.methods[0].method = "<b>eq</b>".into();
    let html = render_html(&model);
    assert!(!html.contains("<script>alert"));
    assert!(!html.contains("<img"));
    assert!(!html.contains("<b>eq"));
    assert!(html.contains("&lt;script&gt;alert(1)&lt;/script&gt;"));
}

/// The report shows the results' checks and verdict; it decides neither.
#[test]
fn the_verdict_and_checks_are_the_results_own() {
    let mut model = common::paper_model();
    let html = render_html(&model);
    assert!(html.contains(&format!(
        "id=\"verdict\">PASS: all {} checks passed",
        model.checks.len()
    )));
    // A check the results failed is shown failed, with the count; nothing is recomputed (the
    // value is within the limit the report would have applied).
    model.checks[2].pass = false;
    model.pass = Some(false);
    let html = render_html(&model);
    assert!(html.contains(&format!("FAIL: 1 of {} checks failed", model.checks.len())));
    assert_eq!(html.matches("<td class=\"fail\">FAIL</td>").count(), 1);
    // An incomplete run whose checks pass has not passed.
    model.checks[2].pass = true;
    model.conditions.status = Some("aborted: interrupted".into());
    assert!(render_html(&model).contains("NOT PASSED: the run did not complete"));
    // No verdict without a run's results.
    model.pass = None;
    model.checks.clear();
    let html = render_html(&model);
    assert!(html.contains("No verdict") && html.contains("Nothing was checked"));
}

#[test]
fn link_quality_is_shown_per_plateau() {
    let mut model = common::paper_model();
    let plateau = &mut model.methods[0].groups[0].plateaus[3];
    plateau.link = Some(rfog_report::model::LinkQuality {
        missing_samples: 4803,
        corrupt_frames: 17,
        resync_bytes: 255,
        retries: 2,
    });
    let html = render_html(&model);
    let at = html.find("id=\"plateaus-equivalent-1\"").unwrap();
    let table = &html[at..at + html[at..].find("</table>").unwrap()];
    assert!(table.contains("<th>missing samples</th>"), "{table}");
    assert!(
        table.contains("<td>4803</td><td>17</td><td>255</td><td>2</td>"),
        "{table}"
    );
    // Another group without link records has no such columns.
    let at = html.find("id=\"plateaus-equivalent-2\"").unwrap();
    let table = &html[at..at + html[at..].find("</table>").unwrap()];
    assert!(!table.contains("missing samples"), "{table}");
}

#[test]
fn the_model_round_trips_through_json_and_rejects_unknown_fields() {
    let model = common::paper_model();
    let json = serde_json::to_string(&model).unwrap();
    let back: ReportModel = serde_json::from_str(&json).unwrap();
    // (serde_json parses floats to the nearest value only with its float_roundtrip feature:
    // compare what the report shows instead.)
    assert!(
        render_html(&back) == render_html(&model),
        "the report changed"
    );
    assert_eq!(back.methods[1].groups[2].plateaus.len(), 11);
    let bad = json.replacen("\"title\"", "\"titel\"", 1);
    let err = serde_json::from_str::<ReportModel>(&bad).unwrap_err();
    assert!(err.to_string().contains("titel"), "{err}");
}

#[test]
fn a_model_without_data_still_renders() {
    let model: ReportModel = serde_json::from_str(
        r#"{"title": "empty", "methods": [],
            "conditions": {"gyro_serial": "X", "config_hash": "h", "rfog_version": "0",
                           "bench": "simulated", "output_unit": "LSB"}}"#,
    )
    .unwrap();
    let html = render_html(&model);
    assert!(html.contains("No data to plot."));
    assert!(html.contains("No verdict"));
}

#[test]
fn absent_noise_terms_show_their_bound_and_why() {
    let mut model = common::paper_model();
    let with_terms = model.static_readings[1].noise.clone();
    for reading in &mut model.static_readings[..1] {
        reading.noise = rfog_report::model::NoiseTerms {
            arw_bound_deg_sqrt_h: Some(0.0281),
            bias_instability_bound_deg_h: Some(1.63),
            rrw_bound_deg_h_sqrt_h: None,
            absent: vec![
                "ARW: no τ^−1/2 region".into(),
                "bias instability: record too short".into(),
                "RRW: record too short".into(),
            ],
            ..Default::default()
        };
    }
    let html = render_html(&model);
    let row = |label: &str| {
        let at = html
            .find(&format!("<td class=\"text\">{label}</td>"))
            .unwrap();
        html[at..at + html[at..].find("</tr>").unwrap()].to_owned()
    };
    let absent = row(&model.static_readings[0].label);
    assert!(
        absent.contains("≤ 0.028") && absent.contains("≤ 1.6") && absent.contains("\u{2014}"),
        "{absent}"
    );
    let present = row(&model.static_readings[1].label);
    let arw = with_terms.arw_deg_sqrt_h.unwrap();
    assert!(
        present.contains(&format!("{arw:.3}")) && !present.contains('≤'),
        "{present}"
    );
    assert!(
        html.contains(&format!(
            "<li><b>{}</b>: ARW: no τ^−1/2 region; bias instability: record too short; RRW: \
             record too short.</li>",
            model.static_readings[0].label
        )),
        "the reasons"
    );
}
