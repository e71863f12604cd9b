//! Snapshot tests of the SVG plots (standalone, font embedded), against the committed files in
//! `tests/snapshots/`. After an intended change: `UPDATE_SNAPSHOTS=1 cargo test -p rfog-report
//! --test snapshots`, then review the diff (open the SVGs in a browser).

mod common;

use std::path::PathBuf;

use rfog_report::chart::{FontEmbedding, Size};
use rfog_report::plots::all_plots;

fn check_snapshot(name: &str, actual: &str) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/snapshots")
        .join(format!("{name}.svg"));
    if std::env::var_os("UPDATE_SNAPSHOTS").is_some_and(|v| v == "1") {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, actual).unwrap();
        return;
    }
    let expected = std::fs::read_to_string(&path).unwrap_or_else(|e| {
        panic!(
            "{}: {e}; create it with UPDATE_SNAPSHOTS=1 cargo test -p rfog-report --test snapshots",
            path.display()
        )
    });
    if expected != actual {
        let at = expected
            .bytes()
            .zip(actual.bytes())
            .position(|(a, b)| a != b)
            .unwrap_or(expected.len().min(actual.len()));
        let context = |s: &str| {
            s.get(at.saturating_sub(60)..(at + 60).min(s.len()))
                .unwrap_or("")
                .to_owned()
        };
        panic!(
            "{} differs from the output at byte {at}:\n  expected …{}…\n  actual   …{}…\n\
             If the change is intended: UPDATE_SNAPSHOTS=1 cargo test -p rfog-report --test snapshots",
            path.display(),
            context(&expected),
            context(actual)
        );
    }
}

#[test]
fn plots_of_the_paper_model_match_their_snapshots() {
    let model = common::paper_model();
    let plots = all_plots(&model);
    let ids: Vec<&str> = plots.iter().map(|p| p.id.as_str()).collect();
    assert_eq!(ids, common::PLOT_IDS);
    for plot in &plots {
        let svg = plot.to_svg(Size::default(), FontEmbedding::Embedded);
        assert!(
            svg.contains("@font-face{font-family:rfog-sans;"),
            "{}",
            plot.id
        );
        check_snapshot(&plot.id, &svg);
    }
}

#[test]
fn rendering_is_deterministic() {
    let a = all_plots(&common::paper_model());
    let b = all_plots(&common::paper_model());
    for (a, b) in a.iter().zip(&b) {
        let size = Size::default();
        assert_eq!(
            a.to_svg(size, FontEmbedding::FromPage),
            b.to_svg(size, FontEmbedding::FromPage)
        );
    }
}
