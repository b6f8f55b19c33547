//! The README's example output is what the binary prints.

use crate::util::{mixrl, stdout};

#[test]
fn readme_teams_excerpt_matches_the_binary() {
    let readme =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/README.md")).unwrap();
    let start = readme.find("<!-- teams-output -->").expect("README marker")
        + "<!-- teams-output -->".len();
    let block = &readme[start..];
    let block = &block[block.find("```text\n").unwrap() + 8..];
    let block = &block[..block.find("```").unwrap()];
    let o = mixrl(&["teams"]);
    assert_eq!(o.status.code(), Some(0));
    assert_eq!(stdout(&o), block);
}

/// `line` with a solver timing (`solve 1.2 ms`) masked: the one wall-clock figure a
/// planning command prints.
fn mask_timing(line: &str) -> String {
    match line.find("solve ") {
        Some(k) => match line[k..].find(" ms") {
            Some(e) => format!("{}solve X{}", &line[..k], &line[k + e..]),
            None => line.to_string(),
        },
        None => line.to_string(),
    }
}

/// Check every ```text block of `file` that starts with `$ mixrl CMD` (CMD one of
/// `commands`) against the first lines of the binary's real output; returns how many.
fn check_excerpts(file: &str, commands: &[&str]) -> usize {
    let text = std::fs::read_to_string(format!("{}/{file}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    let mut checked = 0;
    let mut rest = text.as_str();
    while let Some(k) = rest.find("```text\n$ mixrl ") {
        let block = &rest[k + "```text\n".len()..];
        let end = block.find("```").unwrap();
        let (block, tail) = (&block[..end], &block[end..]);
        rest = tail;
        let mut lines = block.lines();
        let cmd = lines.next().unwrap().strip_prefix("$ mixrl ").unwrap();
        let args: Vec<&str> = cmd.split_whitespace().collect();
        if !commands.contains(&args[0]) {
            continue;
        }
        let o = mixrl(&args);
        assert_eq!(o.status.code(), Some(0), "{file}: {cmd}");
        let out = stdout(&o);
        let shown: Vec<String> = lines.map(mask_timing).collect();
        let got: Vec<String> = out.lines().take(shown.len()).map(mask_timing).collect();
        assert_eq!(got, shown, "{file}: the excerpt of `mixrl {cmd}`");
        checked += 1;
    }
    checked
}

/// The README's and docs/cli.md's excerpts of the fast, deterministic commands show what
/// the binary prints (a block may stop before the lines it leaves out).
#[test]
fn command_excerpts_in_the_docs_match_the_binary() {
    let fast = ["teams", "plan", "travel", "whatif", "simulate"];
    assert!(check_excerpts("README.md", &fast) >= 3);
    assert!(check_excerpts("docs/cli.md", &fast) >= 5);
    assert_eq!(mask_timing("a; solve 1.4 ms; b"), "a; solve X ms; b");
}
