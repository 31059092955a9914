//! The documents a fresh clone reads: every citation of a page under docs/ names a page
//! that exists, and every section it cites (docs/model.md §4.1) is a heading of that page;
//! nothing cites a file outside the repository.

use std::path::{Path, PathBuf};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

/// The text files a reader or the code's help can cite from: sources, pages, problems.
fn cited_from() -> Vec<PathBuf> {
    let mut files = vec![root().join("README.md"), root().join("python/README.md")];
    for dir in [
        "src",
        "docs",
        "problems",
        "python/src",
        "python/kers_opt",
        "examples",
        "tests",
    ] {
        walk(&root().join(dir), &mut files);
    }
    // This file's own examples are not citations.
    files.retain(|f| !f.ends_with(file!()));
    files
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<_> = entries.flatten().map(|e| e.path()).collect();
    entries.sort();
    for p in entries {
        if p.is_dir() {
            walk(&p, out);
        } else if matches!(
            p.extension().and_then(|e| e.to_str()),
            Some("rs" | "md" | "json" | "py" | "pyi" | "ipynb")
        ) {
            out.push(p);
        }
    }
}

/// Every cited page under docs/ in `text`, with the section that follows as ` §N[.M]`, if any.
fn citations(text: &str) -> Vec<(String, Option<String>)> {
    let mut found = Vec::new();
    let mut rest = text;
    while let Some(i) = rest.find("docs/") {
        rest = &rest[i + 5..];
        let name: String = rest
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.' | '/'))
            .collect();
        let Some(page) = name.strip_suffix('.').map(str::to_string).or(Some(name)) else {
            continue;
        };
        if !page.ends_with(".md") {
            continue;
        }
        let after = &rest[page.len()..];
        let section = after.strip_prefix(" §").map(|s| {
            let n: String = s
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == '.')
                .collect();
            n.trim_end_matches('.').to_string()
        });
        found.push((page, section.filter(|s| !s.is_empty())));
    }
    found
}

/// The section numbers of a page's headings: "## 4. Dynamics" gives 4, "### 4.1 ..." 4.1.
fn sections(page: &str) -> Vec<String> {
    page.lines()
        .filter_map(|l| l.strip_prefix('#'))
        .map(|l| l.trim_start_matches('#').trim())
        .filter_map(|l| l.split_whitespace().next())
        .map(|n| n.trim_end_matches('.').to_string())
        .filter(|n| !n.is_empty() && n.chars().all(|c| c.is_ascii_digit() || c == '.'))
        .collect()
}

#[test]
fn every_cited_page_and_section_exists() {
    let mut missing = Vec::new();
    let mut count = 0;
    for file in cited_from() {
        let Ok(text) = std::fs::read_to_string(&file) else {
            continue;
        };
        for (page, section) in citations(&text) {
            count += 1;
            let where_ = file
                .strip_prefix(root())
                .unwrap_or(&file)
                .display()
                .to_string();
            let Ok(target) = std::fs::read_to_string(root().join("docs").join(&page)) else {
                missing.push(format!("{where_}: docs/{page} does not exist"));
                continue;
            };
            if let Some(s) = section {
                if !sections(&target).contains(&s) {
                    missing.push(format!("{where_}: docs/{page} has no section {s}"));
                }
            }
        }
    }
    assert!(
        count > 50,
        "only {count} citations found: the scan is broken"
    );
    missing.sort();
    missing.dedup();
    assert!(missing.is_empty(), "{}", missing.join("\n"));
}

#[test]
fn nothing_cites_a_file_outside_the_repository() {
    let mut outside = Vec::new();
    for file in cited_from() {
        let text = std::fs::read_to_string(&file).unwrap_or_default();
        for (n, line) in text.lines().enumerate() {
            // Spelled in two halves, so that this file does not find itself.
            if line.contains(concat!("MODEL", ".md")) || line.contains(concat!("../", "shared")) {
                let where_ = file
                    .strip_prefix(root())
                    .unwrap_or(&file)
                    .display()
                    .to_string();
                outside.push(format!("{where_}:{}: {}", n + 1, line.trim()));
            }
        }
    }
    assert!(outside.is_empty(), "{}", outside.join("\n"));
}

#[test]
fn the_scan_reads_sections_and_citations() {
    assert_eq!(
        sections("# T\n## 4. Dynamics\n### 4.1 The consistent\n## Notes\n"),
        vec!["4", "4.1"]
    );
    assert_eq!(
        citations("see docs/model.md §4.1, and docs/closed_loop.md."),
        vec![
            ("model.md".to_string(), Some("4.1".to_string())),
            ("closed_loop.md".to_string(), None)
        ]
    );
}

/// The relative link targets of a Markdown page: `[text](target)` and `![alt](target)`.
fn links(page: &str) -> Vec<String> {
    page.split("](")
        .skip(1)
        .filter_map(|rest| rest.split_once(')').map(|(t, _)| t.to_string()))
        .filter(|t| !t.contains("://") && !t.starts_with('#') && !t.starts_with("mailto:"))
        .map(|t| t.split('#').next().unwrap_or("").to_string())
        .filter(|t| !t.is_empty())
        .collect()
}

#[test]
fn every_link_of_every_page_resolves_in_the_repository() {
    let mut pages = vec![root().join("README.md"), root().join("python/README.md")];
    walk(&root().join("docs"), &mut pages);
    pages.push(root().join("results/README.md"));
    let mut broken = Vec::new();
    for page in pages
        .iter()
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
    {
        let text = std::fs::read_to_string(page).unwrap_or_default();
        let dir = page.parent().unwrap_or(root());
        for target in links(&text) {
            if !dir.join(&target).exists() {
                let where_ = page
                    .strip_prefix(root())
                    .unwrap_or(page)
                    .display()
                    .to_string();
                broken.push(format!("{where_}: {target}"));
            }
        }
    }
    assert!(
        broken.is_empty(),
        "links to nothing:\n{}",
        broken.join("\n")
    );
    assert_eq!(
        links("see [a](docs/a.md#x), ![p](../r/p.svg) and [w](https://x.org)"),
        vec!["docs/a.md", "../r/p.svg"]
    );
}

#[test]
fn the_readme_fits_a_newcomer_and_no_page_tells_history() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap_or_default();
    let n = readme.lines().count();
    assert!(
        n <= 250,
        "README.md has {n} lines: the rest belongs in docs/"
    );
    let mut pages = vec![root().join("README.md"), root().join("python/README.md")];
    walk(&root().join("docs"), &mut pages);
    let mut history = Vec::new();
    for page in &pages {
        let text = std::fs::read_to_string(page)
            .unwrap_or_default()
            .to_lowercase();
        for (i, line) in text.lines().enumerate() {
            let numbered_session = line
                .split("session ")
                .skip(1)
                .any(|r| r.starts_with(|c: char| c.is_ascii_digit()));
            if numbered_session || line.contains("now solves") || line.contains("as before") {
                let where_ = page
                    .strip_prefix(root())
                    .unwrap_or(page)
                    .display()
                    .to_string();
                history.push(format!("{where_}:{}: {}", i + 1, line.trim()));
            }
        }
    }
    assert!(
        history.is_empty(),
        "history belongs in git log:\n{}",
        history.join("\n")
    );
}
