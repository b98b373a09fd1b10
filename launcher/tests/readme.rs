//! The README's table of `./run.sh`'s options names exactly the flags of the launcher's
//! `--help` (which `./run.sh --help` prints): a flag added to one and not the other fails here.

use std::collections::BTreeSet;
use std::process::Command;

/// The `--flags` in `text`.
fn flags(text: &str) -> BTreeSet<String> {
    let mut found = BTreeSet::new();
    for (i, _) in text.match_indices("--") {
        let name: String =
            text[i + 2..].chars().take_while(|c| c.is_ascii_alphanumeric() || *c == '-').collect();
        if name.chars().next().is_some_and(|c| c.is_ascii_lowercase()) {
            found.insert(format!("--{name}"));
        }
    }
    found
}

#[test]
fn the_readme_options_table_equals_the_help() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md")).unwrap();
    let start = readme.find("Every option of `./run.sh`").expect("the README's options table");
    let table: String = readme[start..]
        .lines()
        .skip_while(|l| !l.starts_with('|'))
        .take_while(|l| l.starts_with('|'))
        // The first column: the options.
        .map(|l| l.split(" | ").next().unwrap_or("").to_owned() + "\n")
        .collect();
    let in_readme = flags(&table);

    let help = Command::new(env!("CARGO_BIN_EXE_puma-launch")).arg("--help").output().unwrap();
    assert!(help.status.success());
    let help = String::from_utf8(help.stdout).unwrap();
    // The options' lines (`      --scenario <SCENARIO>`), not the prose.
    let option_lines: String =
        help.lines().filter(|l| l.trim_start().starts_with('-')).map(|l| l.to_owned() + "\n").collect();
    let mut in_help = flags(&option_lines);
    in_help.remove("--help");

    let missing: Vec<_> = in_help.difference(&in_readme).collect();
    let stale: Vec<_> = in_readme.difference(&in_help).collect();
    assert!(
        missing.is_empty() && stale.is_empty(),
        "README's options table: missing {missing:?}, not in --help {stale:?}"
    );
    assert!(in_help.len() >= 20, "{in_help:?}");
}
