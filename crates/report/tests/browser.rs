//! The report in a real browser: headless Chromium (Debian's `chromium` package) opens
//! `index.html` from disk and a probe script, inserted into a copy of the page before its
//! Content-Security-Policy, checks that every image loaded (`naturalWidth > 0`) and that no
//! error, CSP violation or `console.error` happened; the result lands in `document.title`,
//! read back with `--dump-dom`. Console messages Chromium logs to stderr also fail the test.
//!
//! Without Chromium the test prints one line saying what it skipped and how to enable it, and
//! passes — unless `EVADE_REQUIRE_EXTERNAL=1` (set by `.ci/run`), which makes a missing
//! browser a failure. `EVADE_CHROMIUM` overrides the browser path.

mod synthetic;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const BROWSER_TIMEOUT: Duration = Duration::from_secs(60);

fn chromium() -> Option<PathBuf> {
    if let Ok(path) = std::env::var("EVADE_CHROMIUM") {
        return Some(PathBuf::from(path)).filter(|p| p.exists());
    }
    ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .iter()
        .map(PathBuf::from)
        .find(|p| p.exists())
}

fn temp_dir(tag: &str) -> PathBuf {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    let dir =
        std::env::temp_dir().join(format!("evade-report-{tag}-{}-{nanos}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("create temp dir");
    dir
}

/// What Chromium printed, after at most [`BROWSER_TIMEOUT`].
struct BrowserRun {
    stdout: String,
    stderr: String,
}

/// Runs Chromium headless on `url` with `extra` flags, killing its process group on timeout.
fn run_chromium(browser: &Path, work: &Path, url: &str, extra: &[String]) -> BrowserRun {
    use std::os::unix::process::CommandExt;
    let profile = work.join("profile");
    let stdout_path = work.join("chromium.stdout");
    let stderr_path = work.join("chromium.stderr");
    let mut child = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-dev-shm-usage",
            "--enable-logging=stderr",
            "--v=0",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(extra)
        .arg(url)
        .stdin(Stdio::null())
        .stdout(std::fs::File::create(&stdout_path).expect("stdout file"))
        .stderr(std::fs::File::create(&stderr_path).expect("stderr file"))
        .process_group(0)
        .spawn()
        .unwrap_or_else(|e| panic!("cannot start {}: {e}", browser.display()));
    let started = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().expect("wait for chromium") {
            break status;
        }
        if started.elapsed() > BROWSER_TIMEOUT {
            // Kill the whole group we created (browser + its helpers), by its id.
            let _ = Command::new("kill")
                .arg("-KILL")
                .arg(format!("-{}", child.id()))
                .status();
            let _ = child.wait();
            panic!(
                "chromium did not finish within {BROWSER_TIMEOUT:?}; stderr:\n{}",
                std::fs::read_to_string(&stderr_path).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let run = BrowserRun {
        stdout: std::fs::read_to_string(&stdout_path).unwrap_or_default(),
        stderr: std::fs::read_to_string(&stderr_path).unwrap_or_default(),
    };
    assert!(
        status.success(),
        "chromium exited with {status}; stderr:\n{}",
        run.stderr
    );
    run
}

/// Watches for errors from the very start of the page (it runs before the page's own CSP
/// meta element, so the policy does not block it) and reports on `load`.
const PROBE: &str = r#"<script>
window.__probe_errors = [];
window.addEventListener('error', function (e) {
  var t = e.target;
  window.__probe_errors.push('error: ' + (e.message || (t && (t.src || t.href)) || 'unknown'));
}, true);
document.addEventListener('securitypolicyviolation', function (e) {
  window.__probe_errors.push('csp: ' + e.blockedURI + ' (' + e.violatedDirective + ')');
});
(function () {
  var original = console.error;
  console.error = function () {
    window.__probe_errors.push('console.error: ' + Array.prototype.join.call(arguments, ' '));
    original.apply(console, arguments);
  };
})();
window.addEventListener('load', function () {
  var images = Array.prototype.slice.call(document.images);
  var bad = images.filter(function (i) { return !(i.complete && i.naturalWidth > 0); })
    .map(function (i) { return i.getAttribute('src'); });
  var sections = document.querySelectorAll('section').length;
  document.title = (bad.length === 0 && window.__probe_errors.length === 0)
    ? 'PROBE ok ' + images.length + ' images ' + sections + ' sections'
    : 'PROBE FAIL ' + JSON.stringify({ images_not_loaded: bad, errors: window.__probe_errors });
});
</script>
"#;

fn title_of(dom: &str) -> Option<&str> {
    let start = dom.find("<title>")? + "<title>".len();
    let end = dom[start..].find("</title>")? + start;
    Some(&dom[start..end])
}

#[test]
fn report_loads_in_headless_chromium_with_all_images_and_no_errors() {
    let Some(browser) = chromium() else {
        let how = "install it with `apt-get install -y chromium` or set EVADE_CHROMIUM=path";
        if std::env::var("EVADE_REQUIRE_EXTERNAL").as_deref() == Ok("1") {
            panic!(
                "EVADE_REQUIRE_EXTERNAL=1 but headless Chromium was not found (looked at \
                 $EVADE_CHROMIUM, /usr/bin/chromium, /usr/bin/chromium-browser): {how}"
            );
        }
        // Straight to the stderr handle, not through the test harness's captured macros,
        // so that the line shows in a passing run.
        let _ = writeln!(
            std::io::stderr(),
            "skipped: the report's headless-Chromium check (no Chromium found; {how}; \
             EVADE_REQUIRE_EXTERNAL=1 makes this a failure)"
        );
        return;
    };
    let work = temp_dir("browser");
    let report_dir = work.join("report");
    let page = synthetic::page(4);
    let written = evade_report::write_report(&report_dir, &page).expect("write report");
    assert_eq!(
        written.images.len(),
        4 * 6 + 1,
        "pictures per scene + one extra"
    );

    let html = std::fs::read_to_string(&written.index).expect("read index.html");
    for forbidden in ["http://", "https://", "<script", "//cdn", "src=\"/"] {
        assert!(
            !html.contains(forbidden),
            "index.html contains `{forbidden}`"
        );
    }
    assert!(!html.contains("<with>"), "scene text must be escaped");

    let probed = report_dir.join("index.probe.html");
    let with_probe = html.replacen("<head>\n", &format!("<head>\n{PROBE}"), 1);
    assert_ne!(with_probe, html, "probe not inserted");
    std::fs::write(&probed, with_probe).expect("write probe page");

    let url = format!("file://{}", probed.display());
    let run = run_chromium(&browser, &work, &url, &["--dump-dom".to_string()]);
    let title = title_of(&run.stdout)
        .unwrap_or_else(|| panic!("no <title> in the dumped DOM:\n{}", run.stdout));
    assert_eq!(
        title,
        format!("PROBE ok {} images 4 sections", written.images.len()),
        "page check failed"
    );
    let console: Vec<&str> = run
        .stderr
        .lines()
        .filter(|l| l.contains(":CONSOLE"))
        .collect();
    assert!(
        console.is_empty(),
        "console messages:\n{}",
        console.join("\n")
    );

    // A page that references a missing and an external image must fail the probe, so the
    // check above cannot pass vacuously.
    let broken = report_dir.join("index.broken.html");
    std::fs::write(
        &broken,
        html.replacen("<head>\n", &format!("<head>\n{PROBE}"), 1).replacen(
            "</body>",
            "<img src=\"missing.png\" alt=\"\"><img src=\"https://example.invalid/x.png\" alt=\"\"></body>",
            1,
        ),
    )
    .expect("write broken page");
    let run = run_chromium(
        &browser,
        &work,
        &format!("file://{}", broken.display()),
        &["--dump-dom".to_string()],
    );
    let title = title_of(&run.stdout).unwrap_or_default();
    assert!(
        title.starts_with("PROBE FAIL"),
        "broken page passed: {title}"
    );
    assert!(
        title.contains("missing.png") && title.contains("csp: https://example.invalid"),
        "{title}"
    );

    std::fs::remove_dir_all(&work).ok();
}
