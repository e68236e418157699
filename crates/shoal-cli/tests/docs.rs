//! The documentation stands on its own: every relative link of README.md, ARCHITECTURE.md,
//! CHANGELOG.md and docs/ resolves (to a file, and to a heading when it names one), README stays
//! a page for users (≤ 12 KB), nothing in the repository cites a file outside it, and the
//! command line's help is self-contained.

use std::path::{Path, PathBuf};
use std::process::Command;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// The Markdown files users read.
fn documents() -> Vec<PathBuf> {
    let root = root();
    let mut docs: Vec<PathBuf> = ["README.md", "ARCHITECTURE.md", "CHANGELOG.md"]
        .iter()
        .map(|f| root.join(f))
        .collect();
    for entry in std::fs::read_dir(root.join("docs")).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "md") {
            docs.push(path);
        }
    }
    docs.sort();
    docs
}

/// The targets of `[text](target)` and `![alt](target)` outside code blocks and code spans.
fn links(text: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut in_block = false;
    for line in text.lines() {
        if line.trim_start().starts_with("```") {
            in_block = !in_block;
            continue;
        }
        if in_block {
            continue;
        }
        // drop code spans: a link inside backticks is an example, not a link
        let mut plain = String::new();
        for (i, part) in line.split('`').enumerate() {
            if i % 2 == 0 {
                plain.push_str(part);
            }
        }
        let mut rest = plain.as_str();
        while let Some(i) = rest.find("](") {
            let after = &rest[i + 2..];
            let Some(end) = after.find(')') else { break };
            out.push(after[..end].to_string());
            rest = &after[end..];
        }
    }
    out
}

/// GitHub's anchor of a heading: lower case, spaces to '-', punctuation dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

fn anchors(text: &str) -> Vec<String> {
    text.lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| slug(l.trim_start_matches('#')))
        .collect()
}

#[test]
fn every_relative_link_resolves() {
    let mut checked = 0;
    let mut broken = Vec::new();
    for doc in documents() {
        let text = std::fs::read_to_string(&doc).unwrap();
        for target in links(&text) {
            if target.contains("://") || target.starts_with("mailto:") {
                continue;
            }
            let (file, anchor) = match target.split_once('#') {
                Some((f, a)) => (f, Some(a)),
                None => (target.as_str(), None),
            };
            let path = if file.is_empty() {
                doc.clone()
            } else {
                doc.parent().unwrap().join(file)
            };
            checked += 1;
            if !path.exists() {
                broken.push(format!("{}: {target} (no such file)", doc.display()));
                continue;
            }
            if let Some(a) = anchor {
                let heads = anchors(&std::fs::read_to_string(&path).unwrap_or_default());
                if !heads.iter().any(|h| h == a) {
                    broken.push(format!("{}: {target} (no such heading)", doc.display()));
                }
            }
        }
    }
    assert!(broken.is_empty(), "broken links:\n{}", broken.join("\n"));
    // the check itself must have seen links: README alone has a dozen
    assert!(
        checked > 20,
        "only {checked} links found: the link reader is broken"
    );
}

#[test]
fn the_link_reader_finds_links_and_skips_code() {
    let text = "see [a](docs/a.md) and ![b](fig.png#x)\n`[c](not.md)`\n```\n[d](e.md)\n```\n";
    assert_eq!(links(text), vec!["docs/a.md", "fig.png#x"]);
    assert_eq!(
        slug("## 5.1 α as printed chatters".trim_start_matches('#')),
        "51-α-as-printed-chatters"
    );
}

#[test]
fn readme_is_a_page_for_users() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    assert!(
        readme.len() <= 12 * 1024,
        "README.md is {} bytes",
        readme.len()
    );
    // the two commands a newcomer needs
    assert!(
        readme.contains("cargo run --release -- run "),
        "the main command"
    );
    assert!(
        readme.contains("cargo test --workspace"),
        "the test command"
    );
    let ci = std::fs::read_to_string(root().join(".ci/run")).unwrap();
    assert!(
        ci.contains("cargo test --workspace"),
        "CI runs README's test command"
    );
}

/// Text files of the repository (what git would track: no build output, no .git).
fn repository_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if path.is_dir() {
            if !matches!(
                name.as_str(),
                "target" | ".git" | "results" | "corpus" | "artifacts"
            ) {
                repository_files(&path, out);
            }
        } else if let Ok(text) = std::fs::read_to_string(&path) {
            if !text.contains('\0') {
                out.push(path);
            }
        }
    }
}

#[test]
fn nothing_cites_a_file_outside_the_repository() {
    let mut files = Vec::new();
    repository_files(&root(), &mut files);
    assert!(files.len() > 50, "{} files", files.len());
    let this_file = Path::new(file!()).file_name().unwrap().to_owned();
    let needles = [
        "shared/paper",
        "shared/design",
        "SPEC.md",
        "SPEC §",
        "../shared",
    ];
    let mut hits = Vec::new();
    for f in &files {
        if f.file_name() == Some(&this_file) {
            continue; // the needles themselves
        }
        let text = std::fs::read_to_string(f).unwrap();
        for (n, line) in text.lines().enumerate() {
            if needles.iter().any(|needle| line.contains(needle)) {
                hits.push(format!("{}:{}: {line}", f.display(), n + 1));
            }
        }
    }
    assert!(
        hits.is_empty(),
        "references outside the repository:\n{}",
        hits.join("\n")
    );
}

#[test]
fn the_command_line_help_is_self_contained() {
    let help = |args: &[&str]| {
        let o = Command::new(env!("CARGO_BIN_EXE_shoal"))
            .args(args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{args:?}");
        String::from_utf8(o.stdout).unwrap()
    };
    let top = help(&["--help"]);
    let commands = [
        "run", "check", "gen", "sweep", "compare", "plot", "scenario", "agent", "leaders",
        "router", "fleet",
    ];
    for c in commands {
        assert!(top.contains(c), "{c} missing from --help");
        let text = help(&[c, "--help"]);
        for bad in ["SPEC", "issue", "session"] {
            assert!(
                !text.contains(bad),
                "`shoal {c} --help` mentions {bad:?}:\n{text}"
            );
        }
    }
}
