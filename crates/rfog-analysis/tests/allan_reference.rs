//! Agreement with an independent implementation of the Allan family (allantools 2024.6 with
//! scipy; see tests/fixtures/make_allan_fixtures.py, which wrote the fixture) to 1e-9 relative:
//! deviations, identified noise exponents, EDF and confidence intervals, chi-squared quantiles.

use rfog_analysis::allan::chi2_quantile;
use rfog_analysis::{allan, AllanOptions, Kind};
use serde_json::Value;

fn fixture() -> Value {
    let text = include_str!("fixtures/allan_reference.json");
    serde_json::from_str(text).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn close(what: &str, got: &[f64], want: &[f64], rel: f64) {
    assert_eq!(got.len(), want.len(), "{what}: lengths");
    for (i, (g, w)) in got.iter().zip(want).enumerate() {
        assert!(
            (g - w).abs() <= rel * w.abs(),
            "{what}[{i}]: {g} vs {w} (rel {:.2e})",
            (g - w).abs() / w.abs()
        );
    }
}

fn kind(name: &str) -> Kind {
    match name {
        "adev" => Kind::Adev,
        "mdev" => Kind::Mdev,
        "hdev" => Kind::Hdev,
        "tdev" => Kind::Tdev,
        "totdev" => Kind::Totdev,
        other => panic!("unknown kind {other}"),
    }
}

#[test]
fn allan_family_agrees_with_allantools() {
    let f = fixture();
    let fs = f["sample_rate_hz"].as_f64().unwrap();
    let confidence = f["confidence"].as_f64().unwrap();
    let mut compared = 0;
    for rec in f["records"].as_array().unwrap() {
        let name = rec["name"].as_str().unwrap();
        let data = floats(&rec["data"]);
        for k in rec["kinds"].as_array().unwrap() {
            let kn = k["kind"].as_str().unwrap();
            let what = |field: &str| format!("{name}/{kn}/{field}");
            let opts = AllanOptions {
                confidence,
                ..AllanOptions::new(kind(kn))
            };
            let r = allan(&data, fs, &opts).unwrap();
            let m: Vec<usize> = k["m"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as usize)
                .collect();
            assert_eq!(r.m, m, "{}", what("m"));
            let n_terms: Vec<usize> = k["n_terms"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_u64().unwrap() as usize)
                .collect();
            if kn != "totdev" {
                // allantools counts totdev terms as N - 2 of the frequency record.
                assert_eq!(r.n_terms, n_terms, "{}", what("n_terms"));
            }
            close(
                &what("deviation"),
                &r.deviation,
                &floats(&k["deviation"]),
                1e-9,
            );
            let alpha: Vec<i32> = k["noise_alpha"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_i64().unwrap() as i32)
                .collect();
            assert_eq!(r.noise_alpha, alpha, "{}", what("noise_alpha"));
            let ident: Vec<bool> = k["noise_identified"]
                .as_array()
                .unwrap()
                .iter()
                .map(|v| v.as_bool().unwrap())
                .collect();
            assert_eq!(r.noise_identified, ident, "{}", what("noise_identified"));
            close(&what("edf"), &r.edf, &floats(&k["edf"]), 1e-9);
            close(&what("ci_low"), &r.ci_low, &floats(&k["ci_low"]), 1e-9);
            close(&what("ci_high"), &r.ci_high, &floats(&k["ci_high"]), 1e-9);
            compared += r.m.len();
        }
    }
    assert!(compared > 150, "{compared} points compared");
}

#[test]
fn chi2_quantiles_agree_with_scipy() {
    let f = fixture();
    for q in f["chi2_quantiles"].as_array().unwrap() {
        let (p, k) = (q["p"].as_f64().unwrap(), q["dof"].as_f64().unwrap());
        let want = q["quantile"].as_f64().unwrap();
        let got = chi2_quantile(p, k);
        assert!(
            (got - want).abs() <= 1e-9 * want,
            "p={p} dof={k}: {got} vs {want} (rel {:.2e})",
            (got - want).abs() / want
        );
    }
}
