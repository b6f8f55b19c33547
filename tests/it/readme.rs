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
