//! The model's specification ships with the code (issue 26): every
//! `MODEL §n` or `MODEL §n.m` citation in the sources, shaders, configs,
//! tests and documents resolves to a heading of docs/MODEL.md (`## n.` or
//! `### n.m`), the nine sections keep the topics the citations were written
//! against, and nothing points at a MODEL.md other than docs/MODEL.md (such
//! as the copy outside the repository the project started from).

use std::collections::BTreeSet;
use std::path::{Component, Path, PathBuf};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const MODEL_MD: &str = "docs/MODEL.md";

/// Where citations are looked for: folders (walked) and single files.
const TREES: &[&str] = &[
    "src",
    "shaders",
    "docs",
    "python",
    "configs",
    "tests",
    "benches",
    "README.md",
    "DEVELOPERS.md",
];

/// The text files among them (figures and golden data are left out).
const EXTENSIONS: &[&str] = &["rs", "wgsl", "md", "toml", "py", "pyi", "sh", "sbatch"];

/// The sections' topics: a citation written against §n means this topic, so
/// a heading that renumbers them breaks every citation silently.
const TOPICS: &[(u32, &str)] = &[
    (1, "Geometry"),
    (2, "Forces"),
    (3, "Units"),
    (4, "Piston"),
    (5, "Integration"),
    (6, "topography"),
    (7, "Adhesion"),
    (8, "Measurements"),
    (9, "Studies"),
];

/// How the copy outside the repository is reached (split so that this
/// file does not match itself).
const SHARED: [&str; 2] = [concat!("..", "/shared"), concat!("shared", "/MODEL")];

/// A section number: n, or n.m.
type Section = (u32, Option<u32>);

fn show((n, m): Section) -> String {
    match m {
        Some(m) => format!("§{n}.{m}"),
        None => format!("§{n}"),
    }
}

/// A number `n` or `n.m` at `cs[i..]`, and the index after it. A full stop
/// not followed by a digit ends a sentence, not a number.
fn number(cs: &[char], i: usize) -> Option<(Section, usize)> {
    let digits = |from: usize| -> (Option<u32>, usize) {
        let end = (from..cs.len())
            .find(|&k| !cs[k].is_ascii_digit())
            .unwrap_or(cs.len());
        let s: String = cs[from..end].iter().collect();
        (s.parse().ok(), end)
    };
    let (n, end) = digits(i);
    let n = n?;
    if cs.get(end) == Some(&'.') && cs.get(end + 1).is_some_and(|c| c.is_ascii_digit()) {
        let (m, end2) = digits(end + 1);
        return Some(((n, m), end2));
    }
    Some(((n, None), end))
}

/// Skips blanks; after a line break also the comment leaders of the next
/// line (`//`, `///`, `//!`, `#`, `*`, `>`), so that a citation wrapped
/// across comment lines is still read as one.
fn gap(cs: &[char], mut i: usize) -> usize {
    let mut broke = false;
    while let Some(&c) = cs.get(i) {
        if c == '\n' {
            broke = true;
        } else if !(c.is_whitespace() || (broke && "/!#*>".contains(c))) {
            break;
        }
        i += 1;
    }
    i
}

fn starts_with(cs: &[char], i: usize, s: &str) -> bool {
    s.chars()
        .enumerate()
        .all(|(k, c)| cs.get(i + k) == Some(&c))
}

/// The index just past a list separator (`,` `;` `and` `or` `&`) at
/// `cs[i..]`, if there is one.
fn separator(cs: &[char], i: usize) -> Option<usize> {
    [",", ";", "&", "and ", "and\n", "or ", "or\n"]
        .iter()
        .find(|s| starts_with(cs, i, s))
        .map(|s| i + s.chars().count())
}

/// The sections cited, with their lines (1-based): `MODEL §n` or
/// `MODEL.md §n`, and what follows it as a list or a range: `MODEL §2, §5,
/// §8`, `MODEL §2–3`, `MODEL §1–§6`, `MODEL §4 [ext] and §7`. `seed §2.2`
/// and a bare `§n` are other documents' sections.
fn citations(text: &str) -> Vec<(Section, usize)> {
    let cs: Vec<char> = text.chars().collect();
    let mut line = Vec::with_capacity(cs.len());
    let mut l = 1;
    for &c in &cs {
        line.push(l);
        l += usize::from(c == '\n');
    }
    let word = |c: Option<&char>| c.is_some_and(|c| c.is_alphanumeric() || *c == '_');
    let mut out = vec![];
    for i in 0..cs.len() {
        if !starts_with(&cs, i, "MODEL") || (i > 0 && word(cs.get(i - 1))) {
            continue;
        }
        let mut j = i + "MODEL".len();
        if starts_with(&cs, j, ".md") {
            j += ".md".len();
        }
        if word(cs.get(j)) {
            continue;
        }
        let j = gap(&cs, j);
        if cs.get(j) == Some(&'§') {
            cited_list(&cs, j, &mut |s, k| out.push((s, line[k])));
        }
    }
    out
}

/// Reads the list of sections that starts with the `§` at `cs[j]`, giving
/// each section and the index it starts at to `push`.
fn cited_list(cs: &[char], j: usize, push: &mut dyn FnMut(Section, usize)) {
    let Some((mut prev, mut k)) = number(cs, j + 1) else {
        return;
    };
    push(prev, j + 1);
    loop {
        let mut after = k;
        let g = gap(cs, after);
        if starts_with(cs, g, "[ext]") {
            after = g + "[ext]".len();
        }
        if matches!(cs.get(after), Some('–') | Some('-')) {
            let r = after + 1 + usize::from(cs.get(after + 1) == Some(&'§'));
            if let Some((end, next)) = number(cs, r) {
                match (prev, end) {
                    ((a, None), (b, None)) => (a + 1..=b).for_each(|n| push((n, None), r)),
                    _ => push(end, r),
                }
                (prev, k) = (end, next);
                continue;
            }
        }
        let Some(s) = separator(cs, gap(cs, after)) else {
            return;
        };
        let g = gap(cs, s);
        match (cs.get(g) == Some(&'§'))
            .then(|| number(cs, g + 1))
            .flatten()
        {
            Some((sec, next)) => {
                push(sec, g + 1);
                (prev, k) = (sec, next);
            }
            None => return,
        }
    }
}

/// The sections of docs/MODEL.md: `## n. Title` and `### n.m Title`, with
/// their titles.
fn headings(model: &str) -> Vec<(Section, String)> {
    let mut out = vec![];
    for line in model.lines() {
        let (rest, sub) = match (line.strip_prefix("## "), line.strip_prefix("### ")) {
            (Some(r), _) => (r, false),
            (_, Some(r)) => (r, true),
            _ => continue,
        };
        let cs: Vec<char> = rest.chars().collect();
        let Some((sec, end)) = number(&cs, 0) else {
            continue;
        };
        let ends_right = match sec.1 {
            None => cs.get(end) == Some(&'.'),
            Some(_) => matches!(cs.get(end), Some(' ') | Some('.')),
        };
        if ends_right && sub == sec.1.is_some() {
            let title: String = cs[end + 1..].iter().collect();
            out.push((sec, title.trim().to_string()));
        }
    }
    out
}

/// `file:line: MODEL §n …` for each citation in `text` without a heading.
fn unresolved(file: &str, text: &str, have: &BTreeSet<Section>) -> Vec<String> {
    citations(text)
        .into_iter()
        .filter(|(s, _)| !have.contains(s))
        .map(|(s, l)| format!("{file}:{l}: MODEL {} has no heading in {MODEL_MD}", show(s)))
        .collect()
}

/// `rel` joined to `target` (a link relative to the file `rel`), with `.`
/// and `..` resolved.
fn resolve_link(rel: &Path, target: &str) -> PathBuf {
    let mut out = PathBuf::new();
    for c in rel
        .parent()
        .unwrap_or(Path::new(""))
        .join(target)
        .components()
    {
        match c {
            Component::ParentDir => {
                out.pop();
            }
            Component::Normal(p) => out.push(p),
            _ => {}
        }
    }
    out
}

/// `file:line: …` for each place in `text` (the file `rel`, relative to the
/// repository) that refers to a MODEL.md other than docs/MODEL.md: the
/// shared copy, a path whose folder is not docs/, or a Markdown link that
/// does not resolve to docs/MODEL.md.
fn bad_paths(rel: &Path, text: &str) -> Vec<String> {
    let file = rel.display();
    let markdown = rel.extension().is_some_and(|e| e == "md");
    let mut out = vec![];
    for (n, line) in text.lines().enumerate() {
        let l = n + 1;
        if SHARED.iter().any(|s| line.contains(s)) {
            out.push(format!(
                "{file}:{l}: refers to the shared folder outside the repository; cite {MODEL_MD}"
            ));
        }
        for (p, _) in line.match_indices("MODEL.md") {
            let start = line[..p]
                .rfind(|c: char| c.is_whitespace() || "([`\"'<>{}|,;".contains(c))
                .map_or(0, |k| {
                    k + line[k..].chars().next().map_or(1, char::len_utf8)
                });
            let token = &line[start..p + "MODEL.md".len()];
            let docs = token == MODEL_MD || token.ends_with("/docs/MODEL.md");
            if token.contains('/') && !docs && !token.contains("shared") {
                out.push(format!("{file}:{l}: `{token}` is not {MODEL_MD}"));
            }
        }
        if !markdown {
            continue;
        }
        for (p, _) in line.match_indices("](") {
            let rest = &line[p + 2..];
            let target = &rest[..rest.find(')').unwrap_or(rest.len())];
            let path = target.split('#').next().unwrap_or("");
            let url = path.contains("://");
            if path.ends_with("MODEL.md") && !url && resolve_link(rel, path) != Path::new(MODEL_MD)
            {
                out.push(format!(
                    "{file}:{l}: the link ({target}) goes to {}, not {MODEL_MD}",
                    resolve_link(rel, path).display()
                ));
            }
        }
    }
    out
}

fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
    let mut entries: Vec<_> = std::fs::read_dir(dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .flatten()
        .map(|e| e.path())
        .collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().unwrap_or_default().to_string_lossy();
        if name.starts_with('.') || name == "target" || name == "__pycache__" {
            continue;
        }
        if p.is_dir() {
            walk(&p, out);
        } else if p
            .extension()
            .is_some_and(|e| EXTENSIONS.contains(&&*e.to_string_lossy()))
        {
            out.push(p);
        }
    }
}

/// The files searched, relative to the repository, with their text.
fn project_files() -> Vec<(PathBuf, String)> {
    let root = Path::new(ROOT);
    let mut paths = vec![];
    for t in TREES {
        let p = root.join(t);
        if p.is_dir() {
            walk(&p, &mut paths);
        } else {
            paths.push(p);
        }
    }
    paths
        .into_iter()
        .filter_map(|p| {
            let text = std::fs::read_to_string(&p).ok()?;
            Some((p.strip_prefix(root).ok()?.to_path_buf(), text))
        })
        .collect()
}

fn model_sections() -> BTreeSet<Section> {
    let path = Path::new(ROOT).join(MODEL_MD);
    let text = std::fs::read_to_string(&path)
        .unwrap_or_else(|e| panic!("{}: {e} (the model's specification)", path.display()));
    headings(&text).into_iter().map(|(s, _)| s).collect()
}

#[test]
fn every_model_citation_has_its_section() {
    let have = model_sections();
    let files = project_files();
    let mut bad = vec![];
    let mut cited = 0;
    for (rel, text) in &files {
        cited += citations(text).len();
        bad.extend(unresolved(&rel.display().to_string(), text, &have));
    }
    assert!(
        files.len() > 50 && cited > 100,
        "only {} files and {cited} citations found: the search is broken",
        files.len()
    );
    assert!(
        bad.is_empty(),
        "citations without a section in {MODEL_MD}:\n{}",
        bad.join("\n")
    );
}

#[test]
fn sections_keep_their_topics() {
    let path = Path::new(ROOT).join(MODEL_MD);
    let text = std::fs::read_to_string(&path).expect("docs/MODEL.md exists");
    let hs = headings(&text);
    for &(n, topic) in TOPICS {
        let title = hs.iter().find(|(s, _)| *s == (n, None)).map(|(_, t)| t);
        assert!(
            title.is_some_and(|t| t.contains(topic)),
            "{MODEL_MD}: section {n} must be about {topic} (the code cites it so), found {title:?}"
        );
    }
    // A subsection n.m belongs to a section n.
    for (s, t) in &hs {
        assert!(
            hs.iter().any(|(p, _)| *p == (s.0, None)),
            "{MODEL_MD}: {} {t} has no section {}",
            show(*s),
            s.0
        );
    }
}

#[test]
fn nothing_points_at_another_model_md() {
    let bad: Vec<String> = project_files()
        .iter()
        .flat_map(|(rel, text)| bad_paths(rel, text))
        .collect();
    assert!(
        bad.is_empty(),
        "references to a MODEL.md other than {MODEL_MD}:\n{}",
        bad.join("\n")
    );
}

/// The checkers on crafted text, so that the tests above can fail: the
/// strings are built at run time so that this file does not itself hold a
/// bad citation or path.
#[test]
fn the_checkers_catch_what_they_are_for() {
    let s = '§';
    let sections = |t: &str| -> Vec<String> {
        citations(t)
            .into_iter()
            .map(|(x, l)| format!("{}@{l}", show(x)))
            .collect()
    };
    assert_eq!(
        sections(&format!("MODEL {s}2, {s}5, {s}8) and seed {s}2.2")),
        ["§2@1", "§5@1", "§8@1"]
    );
    assert_eq!(
        sections(&format!("MODEL {s}2–3; MODEL.md {s}1–{s}4.")),
        ["§2@1", "§3@1", "§1@1", "§2@1", "§3@1", "§4@1"]
    );
    assert_eq!(
        sections(&format!("x\n/// taken, MODEL\n    /// {s}7): the")),
        ["§7@3"]
    );
    assert_eq!(
        sections(&format!(
            "MODEL {s}4 [ext] and\n{s}7, MODEL {s}4.3 MODELS {s}1"
        )),
        ["§4@1", "§7@2", "§4.3@2"]
    );
    assert!(sections(&format!("MODEL.md; {s}3 and MODEL §x")).is_empty());

    let model = "## 1. Geometry\n### 1.1 Frame\n## 2. Forces\n## 3 no dot\n#### 2.2 too deep\n";
    let have: BTreeSet<Section> = headings(model).into_iter().map(|(x, _)| x).collect();
    assert_eq!(have, BTreeSet::from([(1, None), (1, Some(1)), (2, None)]));
    let text = format!("fine: MODEL {s}1.1, {s}2\n// bad: MODEL {s}12 and {s}1.2\n");
    assert_eq!(
        unresolved("src/x.rs", &text, &have),
        [
            format!("src/x.rs:2: MODEL {s}12 has no heading in docs/MODEL.md"),
            format!("src/x.rs:2: MODEL {s}1.2 has no heading in docs/MODEL.md"),
        ]
    );

    let slash = '/';
    let shared = format!(
        "ok: docs{slash}MODEL.md\nsee ..{slash}shared{slash}MODEL.md\nand notes{slash}MODEL.md"
    );
    assert_eq!(
        bad_paths(Path::new("src/a.rs"), &shared),
        [
            "src/a.rs:2: refers to the shared folder outside the repository; cite docs/MODEL.md"
                .to_string(),
            format!("src/a.rs:3: `notes{slash}MODEL.md` is not docs/MODEL.md"),
        ]
    );
    let link = "The physics: [MODEL.md](MODEL.md#2-forces).";
    assert_eq!(
        bad_paths(Path::new("docs/config.md"), link),
        Vec::<String>::new()
    );
    assert_eq!(
        bad_paths(Path::new("DEVELOPERS.md"), link),
        ["DEVELOPERS.md:1: the link (MODEL.md#2-forces) goes to MODEL.md, not docs/MODEL.md"]
    );
    let good = "[the model](docs/MODEL.md), MODEL.md, `../docs/MODEL.md`";
    assert_eq!(
        bad_paths(Path::new("README.md"), good),
        Vec::<String>::new()
    );
}
