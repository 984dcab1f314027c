//! ARCHITECTURE.md's code map is true (issue 9): every import goes down the layers.

use std::collections::BTreeMap;
use std::path::Path;

/// (layer, module) of every row `| N | \`module\` | ...` of the code map.
fn code_map() -> BTreeMap<String, u32> {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("ARCHITECTURE.md"))
        .expect("ARCHITECTURE.md");
    let mut map = BTreeMap::new();
    for line in text.lines() {
        let cols: Vec<&str> = line.split('|').map(str::trim).collect();
        if cols.len() < 3 {
            continue;
        }
        let (Ok(layer), Some(name)) = (cols[1].parse::<u32>(), cols[2].strip_prefix('`')) else {
            continue;
        };
        if let Some(name) = name.split('`').next() {
            map.insert(name.to_string(), layer);
        }
    }
    map
}

/// The source files of module `name` (`src/name.rs` and everything under `src/name/`).
fn files_of(src: &Path, name: &str) -> Vec<std::path::PathBuf> {
    let mut files = Vec::new();
    let single = src.join(format!("{name}.rs"));
    if single.exists() {
        files.push(single);
    }
    let mut dirs = vec![src.join(name)];
    while let Some(d) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                dirs.push(p);
            } else if p.extension().is_some_and(|x| x == "rs") {
                files.push(p);
            }
        }
    }
    files
}

/// The modules `crate::m` named in `text` before its test module.
fn imports(text: &str) -> Vec<String> {
    let code = text.split("#[cfg(test)]").next().unwrap_or("");
    code.match_indices("crate::")
        .map(|(i, _)| {
            code[i + 7..]
                .chars()
                .take_while(|c| c.is_ascii_lowercase() || *c == '_' || c.is_ascii_digit())
                .collect::<String>()
        })
        .filter(|m| !m.is_empty())
        .collect()
}

#[test]
fn every_import_goes_down_the_code_map_issue9() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let map = code_map();
    let lib = std::fs::read_to_string(src.join("lib.rs")).expect("lib.rs");
    let mut problems = Vec::new();
    for line in lib.lines().filter_map(|l| l.strip_prefix("pub mod ")) {
        let module = line.trim_end_matches(';');
        let Some(&layer) = map.get(module) else {
            problems.push(format!("module `{module}` has no row in ARCHITECTURE.md's code map"));
            continue;
        };
        for file in files_of(&src, module) {
            let text = std::fs::read_to_string(&file).expect("source file");
            for used in imports(&text) {
                if used == module {
                    continue;
                }
                match map.get(&used) {
                    Some(&l) if l < layer => {}
                    Some(&l) => problems.push(format!(
                        "{} (layer {layer}) uses crate::{used} (layer {l})",
                        file.display()
                    )),
                    None => problems.push(format!("{} uses crate::{used}, which has no row", file.display())),
                }
            }
        }
    }
    assert!(problems.is_empty(), "{}", problems.join("\n"));
}
