//! Pictures of runs, checked for real: the HTML player in a headless browser (Debian's
//! chromium) loads without console errors and its step control advances the frame; SVG output
//! is well-formed. Skips, saying so, only on a developer's machine without a browser; in CI
//! (`CI=true`) a missing browser fails.

use std::ffi::OsStr;
use std::path::PathBuf;
use std::process::Command;
use swarm_tests::*;

fn browser() -> Option<PathBuf> {
    [
        "chromium",
        "chromium-browser",
        "google-chrome",
        "google-chrome-stable",
    ]
    .iter()
    .find_map(|name| {
        let out = Command::new("sh")
            .args(["-c", &format!("command -v {name}")])
            .output()
            .ok()?;
        let p = String::from_utf8_lossy(&out.stdout).trim().to_string();
        (out.status.success() && !p.is_empty()).then(|| PathBuf::from(p))
    })
}

/// A recorded in-process run, rendered.
fn rendered(robots: usize, apf: usize, seed: u64) -> (TempFile, TempFile, TempFile) {
    let scn = scenario(robots, apf, seed);
    let log = TempFile::empty(&format!("pictures-{seed}.log"));
    let out = launch([
        OsStr::new("sim"),
        scn.0.as_os_str(),
        OsStr::new("--log"),
        log.0.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let html = TempFile::empty(&format!("pictures-{seed}.html"));
    let svg = TempFile::empty(&format!("pictures-{seed}.svg"));
    let out = launch([
        OsStr::new("render"),
        log.0.as_os_str(),
        OsStr::new("--out"),
        html.0.as_os_str(),
        OsStr::new("--svg"),
        svg.0.as_os_str(),
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    (log, html, svg)
}

/// Loads `html` in the headless browser with the page's self-test: the step control must
/// advance the frame, and the console must hold no error.
fn player_passes_its_self_test(html: &std::path::Path) {
    let Some(chromium) = browser() else {
        // In CI the check must run: a missing browser is a failure there.
        assert!(
            !in_ci(),
            "no headless browser found in CI: .ci/run installs Debian's chromium"
        );
        eprintln!(
            "SKIPPED: no headless browser found (install Debian's chromium: \
             apt-get install chromium); .ci/run installs it"
        );
        return;
    };
    let profile = TempFile::empty("pictures-chromium-profile");
    let out = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=3000",
        ])
        .arg(format!("--user-data-dir={}", profile.0.display()))
        .arg("--dump-dom")
        .arg(format!("file://{}#selftest", html.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&out.stdout);
    let log = String::from_utf8_lossy(&out.stderr);
    let _ = std::fs::remove_dir_all(&profile.0);
    // The page's self-test pressed the step button: frame 0 became frame 1.
    assert!(
        dom.contains("PASS step 0-&gt;1 of"),
        "the step control did not advance the frame:\n{}\n{log}",
        dom.lines()
            .filter(|l| l.contains("selftest"))
            .collect::<Vec<_>>()
            .join("\n")
    );
    let console_errors: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("CONSOLE") && (l.contains("Uncaught") || l.contains("Error")))
        .collect();
    assert!(
        console_errors.is_empty(),
        "console errors: {console_errors:?}"
    );
}

#[test]
fn html_player_loads_in_a_headless_browser_and_steps() {
    let (_log, html, _svg) = rendered(10, 3, 6);
    player_passes_its_self_test(&html.0);
}

#[test]
fn html_player_draws_a_graph_in_a_headless_browser() {
    // The generator's own graph (a 10-node spider), 4 robots gathering on it.
    let out = launch_ok([
        "gen",
        "--algorithm",
        "graph-center-gathering",
        "--robots",
        "4",
    ]);
    let scn = TempFile::with("pictures-graph.toml", &out.stdout);
    let log = TempFile::empty("pictures-graph.log");
    launch_ok([
        OsStr::new("sim"),
        scn.0.as_os_str(),
        OsStr::new("--log"),
        log.0.as_os_str(),
    ]);
    let html = TempFile::empty("pictures-graph.html");
    launch_ok([
        OsStr::new("render"),
        log.0.as_os_str(),
        OsStr::new("--out"),
        html.0.as_os_str(),
    ]);
    player_passes_its_self_test(&html.0);
}

#[test]
fn svg_frame_is_well_formed_and_bad_frames_are_refused() {
    let (log, _html, svg) = rendered(8, 2, 9);
    let text = std::fs::read_to_string(&svg.0).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("well-formed SVG");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    // A frame past the end is a clear input error (exit 2), and nothing is written.
    let other = TempFile::empty("pictures-bad.svg");
    let out = launch([
        OsStr::new("render"),
        log.0.as_os_str(),
        OsStr::new("--svg"),
        other.0.as_os_str(),
        OsStr::new("--frame"),
        OsStr::new("999999"),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--frame 999999"));
    assert!(!other.0.exists());
    // So is a file that is not a run log.
    let out = launch([
        OsStr::new("render"),
        svg.0.as_os_str(),
        OsStr::new("--out"),
        other.0.as_os_str(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("not a run log"));
}

#[test]
fn plots_from_batch_results_and_a_trace_are_valid_svg() {
    let sweep = TempFile::with(
        "pictures-sweep.toml",
        b"replicates = 2\nrobots = [8, 10]\napf = [2]\npolicy = [\"async\", \"ssync\"]\n",
    );
    let results = TempFile::empty("pictures-results.csv");
    let o = launch([
        OsStr::new("batch"),
        sweep.0.as_os_str(),
        OsStr::new("--out"),
        results.0.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let scn = scenario(8, 2, 5);
    let trace = TempFile::empty("pictures-trace.json");
    run_with(&scn.0, &["--trace".into(), trace.0.clone().into()]);
    let dir = TempFile::empty("pictures-plots");
    let o = launch([
        OsStr::new("plot"),
        results.0.as_os_str(),
        OsStr::new("--out"),
        dir.0.as_os_str(),
        OsStr::new("--trace"),
        trace.0.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for name in [
        "moves_vs_n.svg",
        "epochs_vs_n.svg",
        "success_rate.svg",
        "latency_cdf.svg",
    ] {
        let text = std::fs::read_to_string(dir.0.join(name)).unwrap();
        let doc = roxmltree::Document::parse(&text).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(doc.root_element().tag_name().name(), "svg", "{name}");
        assert!(
            doc.descendants().filter(|n| n.is_element()).count() > 20,
            "{name} draws something"
        );
    }
    let _ = std::fs::remove_dir_all(&dir.0);
    // Several algorithms: one panel each (named), and moves over the lower bound beside the
    // moves where the problem has a bound.
    let sweep = TempFile::with(
        "pictures-sweep-2.toml",
        b"replicates = 2\nrobots = [4, 6]\nalgorithm = [\"compass-gathering\", \"bose-apf\"]\n",
    );
    let two = TempFile::empty("pictures-results-2.csv");
    let o = launch([
        OsStr::new("batch"),
        sweep.0.as_os_str(),
        OsStr::new("--out"),
        two.0.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let panels = TempFile::empty("pictures-panels");
    let o = launch([
        OsStr::new("plot"),
        two.0.as_os_str(),
        OsStr::new("--out"),
        panels.0.as_os_str(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = std::fs::read_to_string(panels.0.join("moves_vs_n.svg")).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let texts: Vec<&str> = doc.descendants().filter_map(|n| n.text()).collect();
    for caption in ["compass-gathering", "bose-apf", "lower bound"] {
        assert!(
            texts.iter().any(|t| t.trim() == caption),
            "{caption}: {texts:?}"
        );
    }
    assert!(panels.0.join("moves_over_bound_vs_n.svg").is_file());
    let _ = std::fs::remove_dir_all(&panels.0);
    // A bad trace: exit 2, and not one plot written (the results were good).
    let bad = TempFile::with("pictures-bad-trace.json", b"{\"traceEvents\": 7}");
    let o = launch([
        OsStr::new("plot"),
        results.0.as_os_str(),
        OsStr::new("--out"),
        dir.0.as_os_str(),
        OsStr::new("--trace"),
        bad.0.as_os_str(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!dir.0.exists(), "plots were written for a bad trace");
    // Results that are not batch results: a clear input error.
    let o = launch([
        OsStr::new("plot"),
        scn.0.as_os_str(),
        OsStr::new("--out"),
        dir.0.as_os_str(),
    ]);
    assert_eq!(
        o.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
