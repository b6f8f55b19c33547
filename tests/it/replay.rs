//! `mixrl replay`: animated SVG and HTML viewers of a recorded episode; the HTML page in
//! headless Chromium when it is installed (Debian's `chromium`).

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::util::{assert_error, mixrl, record_episode, stderr};

/// `mixrl replay JSON --out OUT`, which must succeed; the text of what it wrote.
fn replay_to(json: &Path, out: &Path) -> String {
    let o = mixrl(&[
        "replay",
        json.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    std::fs::read_to_string(out).unwrap()
}

/// Chromium (its path) and its DOM of `html` once the page's script has run, after
/// checking that the script ran to its end (it sets data-ready there, and data-error
/// from window.onerror). `None` only off CI without chromium: in CI (.ci/run installs
/// Debian's chromium) a missing browser is a failure, not a skip.
fn script_ran_in_chromium(html: &Path) -> Option<PathBuf> {
    let Ok(chromium) = which("chromium") else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI is set but chromium is not installed (.ci/run installs Debian's chromium)"
        );
        eprintln!(
            "chromium is not installed (apt-get install chromium): the browser check is skipped"
        );
        return None;
    };
    let dom = Command::new(&chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--virtual-time-budget=3000",
            "--dump-dom",
        ])
        .arg(format!("file://{}", html.display()))
        .output()
        .unwrap();
    let dom = String::from_utf8_lossy(&dom.stdout);
    assert!(
        dom.contains("data-ready=\"1\""),
        "the script did not finish: {}",
        &dom[..dom.len().min(400)]
    );
    assert!(!dom.contains("data-error"), "a script error: {dom}");
    Some(chromium)
}

#[test]
fn replay_writes_an_animated_svg_and_an_html_page_that_loads_in_chromium() {
    let tmp = tempfile::tempdir().unwrap();
    let json = record_episode(tmp.path());
    let text = replay_to(&json, &tmp.path().join("ep.svg"));
    let doc = roxmltree::Document::parse(&text).unwrap();
    let robots: Vec<_> = doc
        .descendants()
        .filter(|n| n.attribute("class") == Some("robot"))
        .collect();
    assert_eq!(robots.len(), 3, "two police and the criminal");
    // Each robot moves along x and y; each sensing circle also changes radius.
    for r in &robots {
        let anims: Vec<&str> = r
            .children()
            .filter(|c| c.has_tag_name("animate"))
            .filter_map(|c| c.attribute("attributeName"))
            .collect();
        assert_eq!(anims, ["cx", "cy"]);
        let values = r
            .children()
            .find(|c| c.has_tag_name("animate"))
            .unwrap()
            .attribute("values")
            .unwrap();
        assert!(values.split(';').count() > 10);
    }
    assert!(
        text.contains("captured at")
            || text.contains("reached a site")
            || text.contains("no capture")
    );

    let html = tmp.path().join("ep.html");
    let page = replay_to(&json, &html);
    assert!(page.contains("<input id=\"t\" type=\"range\"") && page.contains("id=\"play\""));
    assert!(
        !page.contains("http://") || !page.contains("<script src"),
        "self-contained"
    );

    let Some(chromium) = script_ran_in_chromium(&html) else {
        return;
    };
    let url = format!("file://{}", html.display());
    let shot = tmp.path().join("shot.png");
    let o = Command::new(&chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--window-size=900,1000",
            &format!("--screenshot={}", shot.display()),
            &url,
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = std::fs::read(&shot).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // A blank page compresses to a few kB; the map's terrain and robots do not.
    assert!(
        png.len() > 20_000,
        "screenshot of {} bytes looks empty",
        png.len()
    );
}

fn which(name: &str) -> Result<std::path::PathBuf, ()> {
    std::env::var_os("PATH")
        .and_then(|paths| {
            std::env::split_paths(&paths)
                .map(|d| d.join(name))
                .find(|p| p.is_file())
        })
        .ok_or(())
}

#[test]
fn bad_replays_are_one_line_errors() {
    let tmp = tempfile::tempdir().unwrap();
    let bad = tmp.path().join("bad.json");
    std::fs::write(&bad, "{\"version\": 1,\n \"map\": 3}").unwrap();
    let out = tmp.path().join("x.svg");
    let o = mixrl(&[
        "replay",
        bad.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_error(&o, &["bad.json:2:"]);
    assert!(!out.exists());
    let o = mixrl(&["replay", bad.to_str().unwrap(), "--out", "x.txt"]);
    assert_error(&o, &["--out", ".svg or .html"]);
}

#[test]
fn a_crafted_agent_id_stays_text_in_the_html_viewer() {
    let tmp = tempfile::tempdir().unwrap();
    let json = record_episode(tmp.path());
    let evil = "<img src=x onerror=alert(1)></script><script>alert(2)</script>";
    // An HTML comment opener with a script tag (it would switch the parser into the
    // script's "double escaped" state, so the real </script> would not close it) and a
    // NUL (which XML cannot hold) in the other ids.
    let text = std::fs::read_to_string(&json)
        .unwrap()
        .replace("\"police1\"", &serde_json::to_string(evil).unwrap())
        .replace(
            "\"police2\"",
            &serde_json::to_string("<!--<script>").unwrap(),
        )
        .replace(
            "\"id\":\"criminal\"",
            &format!("\"id\":{}", serde_json::to_string("c\u{0}x").unwrap()),
        );
    assert!(
        text.contains("onerror") && text.contains("<!--<script>"),
        "the ids were replaced"
    );
    std::fs::write(&json, text).unwrap();
    let html = tmp.path().join("ep.html");
    let page = replay_to(&json, &html);
    // No markup is built from data, and the data cannot close its script element.
    assert!(!page.contains("innerHTML"));
    assert!(!page.contains("</script><script>alert"));
    assert!(!page.contains("<!--<script>"));
    assert!(page.contains("createTextNode(a.id"));
    // The SVG is well-formed XML holding every id as text.
    let svg = replay_to(&json, &tmp.path().join("ep.svg"));
    roxmltree::Document::parse(&svg).expect("the SVG is well-formed XML");
    assert!(
        svg.contains("c\u{FFFD}x"),
        "the NUL's replacement is missing"
    );
    assert!(svg.contains("&lt;!--&lt;script&gt;"));
    // And the page's script still runs to its end in a browser.
    script_ran_in_chromium(&html);
}
