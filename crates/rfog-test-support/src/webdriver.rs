//! A minimal W3C WebDriver client for chromedriver over plain HTTP on loopback: enough to open
//! a page in headless Chromium, run a script, read the console log and take a screenshot.

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};

/// Checks every plot of a page as a reader sees it (see the script).
const CHECK_PLOTS: &str = include_str!("check_plots.js");

/// Opt-out: set to 1 to skip the browser tests on a machine without Chromium.
pub const SKIP_VAR: &str = "RFOG_SKIP_BROWSER_TESTS";

/// The flags that work in this sandboxed environment.
const CHROMIUM_FLAGS: [&str; 9] = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--window-size=1100,2200",
];

fn find(env: &str, names: &[&str]) -> Option<PathBuf> {
    if let Some(path) = std::env::var_os(env) {
        return Some(PathBuf::from(path)).filter(|p| p.is_file());
    }
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|dir| names.iter().map(move |n| dir.join(n)))
        .find(|p| p.is_file())
}

/// Chromium and chromedriver, or `None` when the opt-out is set; panics, saying how to install
/// them, when they are missing without it.
pub fn browser() -> Option<(PathBuf, PathBuf)> {
    let chromium = find(
        "RFOG_CHROMIUM",
        &["chromium", "chromium-browser", "google-chrome"],
    );
    let driver = find("RFOG_CHROMEDRIVER", &["chromedriver"]);
    match (chromium, driver) {
        (Some(c), Some(d)) => Some((c, d)),
        _ if std::env::var_os(SKIP_VAR).is_some_and(|v| v == "1") => {
            eprintln!("SKIPPED: Chromium or chromedriver not found and {SKIP_VAR}=1");
            None
        }
        (c, d) => panic!(
            "the browser test needs Chromium and chromedriver (found chromium: {c:?}, \
             chromedriver: {d:?}). Install them (Debian: apt-get install -y chromium \
             chromium-driver), point RFOG_CHROMIUM / RFOG_CHROMEDRIVER at them, or set \
             {SKIP_VAR}=1 to skip this test knowingly."
        ),
    }
}

/// A running chromedriver with one browser session; both end on drop.
pub struct Session {
    driver: Child,
    port: u16,
    id: String,
    _profile: tempfile::TempDir,
}

fn http(port: u16, method: &str, path: &str, body: Option<&Value>) -> std::io::Result<Value> {
    let mut stream = TcpStream::connect(("127.0.0.1", port))?;
    stream.set_read_timeout(Some(Duration::from_secs(60)))?;
    let body = body.map(Value::to_string).unwrap_or_default();
    write!(
        stream,
        "{method} {path} HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\n\r\n{body}",
        body.len()
    )?;
    // chromedriver keeps the connection open: read the head, then Content-Length bytes.
    let mut response = Vec::new();
    let mut byte = [0u8; 1];
    while !response.ends_with(b"\r\n\r\n") {
        if stream.read(&mut byte)? == 0 {
            break;
        }
        response.push(byte[0]);
    }
    let head = String::from_utf8_lossy(&response).to_ascii_lowercase();
    let length = head
        .lines()
        .find_map(|l| l.strip_prefix("content-length:"))
        .and_then(|n| n.trim().parse::<usize>().ok())
        .ok_or_else(|| std::io::Error::other(format!("{method} {path}: no length: {head}")))?;
    let mut payload = vec![0u8; length];
    stream.read_exact(&mut payload)?;
    serde_json::from_slice(&payload).map_err(|e| {
        std::io::Error::other(format!(
            "{method} {path}: bad JSON ({e}): {}",
            String::from_utf8_lossy(&payload)
        ))
    })
}

impl Session {
    /// Starts chromedriver on a free loopback port and opens a headless browser session.
    pub fn start(chromium: &Path, driver: &Path) -> Self {
        let port = TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .unwrap()
            .port();
        let child = Command::new(driver)
            .arg(format!("--port={port}"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {}: {e}", driver.display()));
        let profile = tempfile::tempdir().unwrap();
        let mut session = Session {
            driver: child,
            port,
            id: String::new(),
            _profile: profile,
        };
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            match http(port, "GET", "/status", None) {
                Ok(v) if v["value"]["ready"] == true => break,
                _ if Instant::now() > deadline => panic!("chromedriver did not become ready"),
                _ => std::thread::sleep(Duration::from_millis(100)),
            }
        }
        let mut args: Vec<String> = CHROMIUM_FLAGS.iter().map(|s| s.to_string()).collect();
        args.push(format!(
            "--user-data-dir={}",
            session._profile.path().display()
        ));
        let caps = json!({"capabilities": {"alwaysMatch": {
            "browserName": "chrome",
            "goog:chromeOptions": {"binary": chromium, "args": args},
            "goog:loggingPrefs": {"browser": "ALL"},
        }}});
        let v = http(port, "POST", "/session", Some(&caps)).unwrap();
        session.id = v["value"]["sessionId"]
            .as_str()
            .unwrap_or_else(|| panic!("no session: {v}"))
            .to_owned();
        session
    }

    fn command(&self, method: &str, what: &str, body: Option<&Value>) -> Value {
        let path = format!("/session/{}/{what}", self.id);
        let v = http(self.port, method, &path, body).unwrap();
        assert!(v["value"]["error"].is_null(), "{method} {what}: {v}");
        v["value"].clone()
    }

    /// Loads `url` (waits for the load event).
    pub fn open(&self, url: &str) {
        self.command("POST", "url", Some(&json!({ "url": url })));
    }

    /// Runs an asynchronous script (its last argument is the callback) and returns its result.
    pub fn run_async(&self, script: &str) -> Value {
        self.command(
            "POST",
            "execute/async",
            Some(&json!({"script": script, "args": []})),
        )
    }

    /// Runs a script and returns its result.
    pub fn run(&self, script: &str) -> Value {
        self.command(
            "POST",
            "execute/sync",
            Some(&json!({"script": script, "args": []})),
        )
    }

    /// The browser console entries since the last call, as (level, message).
    pub fn console(&self) -> Vec<(String, String)> {
        let v = self.command("POST", "se/log", Some(&json!({"type": "browser"})));
        v.as_array()
            .map(|entries| {
                entries
                    .iter()
                    .map(|e| {
                        (
                            e["level"].as_str().unwrap_or("").to_owned(),
                            e["message"].as_str().unwrap_or("").to_owned(),
                        )
                    })
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Runs `check_plots.js` on the open page once its fonts have loaded.
    pub fn check_plots(&self) -> Value {
        self.run_async(&format!(
            "{CHECK_PLOTS}\nconst done = arguments[arguments.length - 1];\n\
             document.fonts.ready.then(() => done(checkPlots()));"
        ))
    }

    /// Asserts that every plot of the open page has a title, axes with tick labels and a
    /// label with a unit, data and a legend, that the embedded font is in use, that nothing
    /// was fetched, and that the console has no error or warning; returns the plot ids.
    pub fn assert_plots_complete(&self) -> Vec<String> {
        let result = self.check_plots();
        let plots = result["plots"].as_array().unwrap();
        for plot in plots {
            assert_eq!(plot["problems"], Value::Array(vec![]), "{plot}");
        }
        assert_eq!(result["fontLoaded"], true, "the embedded font is in use");
        assert_eq!(result["fetched"], Value::Array(vec![]), "nothing fetched");
        let errors: Vec<_> = self
            .console()
            .into_iter()
            .filter(|(level, _)| level == "SEVERE" || level == "WARNING")
            .collect();
        assert!(errors.is_empty(), "console: {errors:?}");
        plots
            .iter()
            .map(|p| p["id"].as_str().unwrap().to_owned())
            .collect()
    }

    /// A PNG screenshot of the viewport.
    pub fn screenshot_png(&self) -> Vec<u8> {
        use base64::Engine;
        let v = self.command("GET", "screenshot", None);
        base64::engine::general_purpose::STANDARD
            .decode(v.as_str().unwrap())
            .unwrap()
    }
}

impl Drop for Session {
    fn drop(&mut self) {
        let _ = http(self.port, "DELETE", &format!("/session/{}", self.id), None);
        let _ = self.driver.kill();
        let _ = self.driver.wait();
    }
}
