//! Rate-table drivers against the emulated table over loopback, and identity checks.

mod common;

use std::net::TcpListener;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use common::{short_plan, tempdir, LineTwin, Recorder};
use rfog_station::emulator::table::{EmulatedTable, TableDialect};
use rfog_station::emulator::{serve_lines, Faults};
use rfog_station::runner::new_run;
use rfog_station::table::{CommandTemplate, LineTable, RateTable, TableLimits, TableProtocol};
use rfog_station::twin::{lock, SharedTwin};

fn table(
    dialect: TableDialect,
    protocol: TableProtocol,
    twin: SharedTwin,
) -> (rfog_station::emulator::EmulatorHandle, LineTable) {
    let device = EmulatedTable::new(dialect, twin);
    let emu = serve_lines(
        TcpListener::bind("127.0.0.1:0").unwrap(),
        Arc::new(Mutex::new(device)),
        Faults::default(),
    )
    .unwrap();
    let t = LineTable::connect(
        &emu.address().to_string(),
        protocol,
        TableLimits {
            max_rate_deg_s: 100.0,
        },
        Duration::from_millis(500),
    )
    .unwrap();
    (emu, t)
}

/// Commands a rate, lets the twin's table slew (by drawing samples), and reads it back.
fn reach(t: &mut LineTable, twin: &SharedTwin, rate: f64) -> f64 {
    t.command_rate(rate).unwrap();
    // The commands are processed once a query has come back.
    t.read_rate().unwrap();
    for _ in 0..200 {
        lock(twin).next_output();
    }
    t.read_rate().unwrap()
}

#[test]
fn each_protocol_commands_reads_and_stops() {
    let acl_template = CommandTemplate {
        identity: "*IDN?".into(),
        set_rate: vec![":mode:rate 1".into(), ":demand:rate 1,{rate_deg_s}".into()],
        read_rate: ":read:rate? 1".into(),
        stop: vec![":mode:off 1".into()],
    };
    for (dialect, protocol, idn) in [
        (
            TableDialect::Acutronic,
            TableProtocol::Acutronic,
            "ACUTRONIC",
        ),
        (
            TableDialect::Aerosmith,
            TableProtocol::Aerosmith,
            "AEROSMITH",
        ),
        (
            TableDialect::Acutronic,
            TableProtocol::Template(acl_template.clone()),
            "ACUTRONIC",
        ),
    ] {
        let twin = LineTwin::shared();
        let (emu, mut t) = table(dialect, protocol.clone(), twin.clone());
        assert!(t.identity().unwrap().contains(idn));
        let r = reach(&mut t, &twin, -30.0);
        assert!((r + 30.0).abs() < 1e-9, "{protocol:?}: {r}");
        t.stop().unwrap();
        let r = reach(&mut t, &twin, 0.0);
        assert!(r.abs() < 1e-9, "{protocol:?}: stopped at {r}");
        assert!(t.command_rate(150.0).is_err(), "beyond the limit");
        assert!(
            !emu.received().iter().any(|l| l.contains("150")),
            "{:?}",
            emu.received()
        );
    }
}

#[test]
fn an_unexpected_identity_refuses_to_run() {
    let twin = LineTwin::shared();
    let spec = rfog_station::emulator::bench::BenchEmulator {
        signal_generator: Some((
            "127.0.0.1:0".into(),
            rfog_station::sg::Dialect::Rigol,
            Faults::default(),
        )),
        ..Default::default()
    };
    let running = rfog_station::emulator::bench::start_bench(
        twin.clone(),
        rfog_physics::signal_generator::RampLimits {
            max_amplitude_vpp: 20.0,
            max_frequency_hz: 2e5,
            min_frequency_hz: 1e-6,
        },
        &spec,
    )
    .unwrap();
    let gyro = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let plan = short_plan(&[
        "plan.methods=[\"equivalent\"]",
        "plan.bench.kind=\"instruments\"",
        &format!(
            "plan.bench.signal_generator.address=\"{}\"",
            running.signal_generator.as_ref().unwrap().address()
        ),
        "plan.bench.signal_generator.dialect=\"rigol\"",
        "plan.bench.signal_generator.expect_idn=\"33522B\"",
        "plan.bench.gyro.transport=\"tcp\"",
        &format!("plan.bench.gyro.address=\"{}\"", gyro.local_addr().unwrap()),
    ]);
    let mut bench = rfog_station::bench_setup::instrument_bench(
        &plan,
        &rfog_station::bench_spec::BenchSpec::of(&plan).unwrap(),
    )
    .unwrap();
    let runs = tempdir("idn");
    let e = new_run(
        &plan,
        &mut bench,
        &runs,
        &mut Recorder::default(),
        &AtomicBool::new(false),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("33522B") && e.contains("refusing to run"), "{e}");
    assert_eq!(
        std::fs::read_dir(&runs).unwrap().count(),
        0,
        "no run directory"
    );
    let sent = running.signal_generator.as_ref().unwrap().received();
    assert_eq!(
        sent,
        vec!["*IDN?".to_string()],
        "nothing but the identity query was sent"
    );
}
