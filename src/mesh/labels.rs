//! Class labels: the Princeton Shape Benchmark `.cla` format, or a regex on file stems.
use serde::{Deserialize, Serialize};
use std::collections::HashMap;

/// Class labels of a dataset: class names, and per model its class index.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ClassLabels {
    /// Class names in declaration (or first-appearance) order; a class index is a position here.
    pub class_names: Vec<String>,
    /// `(model id, class index)`, sorted by model id, ids unique.
    pub models: Vec<(u64, usize)>,
}

impl ClassLabels {
    /// The class index of model `id`, if it is labelled.
    pub fn class_of(&self, id: u64) -> Option<usize> {
        self.models
            .binary_search_by_key(&id, |&(m, _)| m)
            .ok()
            .and_then(|k| self.models.get(k))
            .map(|&(_, c)| c)
    }
}

/// Why labels could not be read. Line numbers are 1-based.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum LabelError {
    /// First line is not `PSB 1`.
    #[error("line {line}: expected \"PSB 1\", found {found:?}")]
    BadHeader { line: usize, found: String },
    /// Second line is not `NCLASSES NMODELS`.
    #[error(
        "line {line}: expected \"NCLASSES NMODELS\" (two non-negative integers), found {found:?}"
    )]
    BadCounts { line: usize, found: String },
    /// A class line is not `name [parent] count`.
    #[error("line {line}: expected \"name parent count\", found {found:?}")]
    BadClassLine { line: usize, found: String },
    /// The same class name declared twice.
    #[error("line {line}: class {name:?} is declared twice")]
    DuplicateClass { line: usize, name: String },
    /// A class is followed by fewer ids than its count.
    #[error("line {line}: class {class:?} declares {declared} models but {found} ids follow")]
    TooFewIds {
        line: usize,
        class: String,
        declared: u64,
        found: u64,
    },
    /// A class is followed by more ids than its count.
    #[error("line {line}: class {class:?} declares {declared} models but more ids follow (line {extra})")]
    TooManyIds {
        line: usize,
        class: String,
        declared: u64,
        extra: usize,
    },
    /// A model id that is not a non-negative integer.
    #[error("line {line}: model id {token:?} is not a non-negative integer")]
    NotAnInteger { line: usize, token: String },
    /// A model id listed twice.
    #[error("line {line}: model id {id} is listed twice (first on line {first})")]
    DuplicateId { line: usize, id: u64, first: usize },
    /// Sum of class counts differs from the header's model count.
    #[error("line {line}: header declares {declared} models but the classes list {found}")]
    TotalMismatch {
        line: usize,
        declared: u64,
        found: u64,
    },
    /// The file ends before all declared classes.
    #[error("line {line}: header declares {declared} classes but only {found} follow")]
    MissingClasses {
        line: usize,
        declared: u64,
        found: u64,
    },
    /// Content after the last declared class.
    #[error("line {line}: unexpected content after the last of the {declared} declared classes")]
    TrailingData { line: usize, declared: u64 },
    /// The label regex does not compile.
    #[error("invalid label regex: {0}")]
    BadRegex(String),
    /// The label regex has no capture group.
    #[error("label regex {0:?} has no capture group (the class is the first group)")]
    NoCaptureGroup(String),
    /// A file stem the regex does not match (or whose first group does not participate).
    #[error("file stem {stem:?} does not match the label regex {pattern:?}")]
    StemMismatch { stem: String, pattern: String },
    /// Two files with the same stem (e.g. `a.obj` and `a.off`).
    #[error("file stem {0:?} occurs twice")]
    DuplicateStem(String),
}

/// Parses a PSB `.cla` file:
/// `PSB 1`, then `NCLASSES NMODELS`, then per class a line `name parent count` (parent `0`
/// or omitted) followed by `count` lines of one integer model id each; blank lines anywhere.
/// Class indices are 0-based in declaration order; `models` is sorted by id.
pub fn parse_cla(text: &str) -> Result<ClassLabels, LabelError> {
    let text = text.strip_prefix('\u{FEFF}').unwrap_or(text);
    let last_line = text.lines().count().max(1);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());

    let (line, header) = lines.next().unwrap_or((1, ""));
    if header.split_whitespace().collect::<Vec<_>>() != ["PSB", "1"] {
        return Err(LabelError::BadHeader {
            line,
            found: clip(header),
        });
    }
    let (counts_line, counts) = lines.next().unwrap_or((line + 1, ""));
    let bad_counts = || LabelError::BadCounts {
        line: counts_line,
        found: clip(counts),
    };
    let parsed: Vec<u64> = counts
        .split_whitespace()
        .map(str::parse)
        .collect::<Result<_, _>>()
        .map_err(|_| bad_counts())?;
    let [n_classes, n_models] = parsed[..] else {
        return Err(bad_counts());
    };

    let mut class_names: Vec<String> = Vec::new();
    let mut class_index: HashMap<String, usize> = HashMap::new();
    let mut first_seen: HashMap<u64, usize> = HashMap::new();
    let mut models: Vec<(u64, usize)> = Vec::new();
    // The class being filled: (its line, declared count, ids still expected).
    let mut current: Option<(usize, u64, u64)> = None;
    for (line, l) in lines.by_ref() {
        let tokens: Vec<&str> = l.split_whitespace().collect();
        if let Some((class_line, declared, remaining)) = current.as_mut() {
            if *remaining > 0 {
                if tokens.len() != 1 {
                    return Err(LabelError::TooFewIds {
                        line: *class_line,
                        class: class_names.last().cloned().unwrap_or_default(),
                        declared: *declared,
                        found: *declared - *remaining,
                    });
                }
                let id: u64 = tokens[0].parse().map_err(|_| LabelError::NotAnInteger {
                    line,
                    token: clip(tokens[0]),
                })?;
                if let Some(&first) = first_seen.get(&id) {
                    return Err(LabelError::DuplicateId { line, id, first });
                }
                first_seen.insert(id, line);
                models.push((id, class_names.len() - 1));
                *remaining -= 1;
                continue;
            }
            // All ids read: a lone integer here is one id too many.
            if tokens.len() == 1 && tokens[0].parse::<u64>().is_ok() {
                return Err(LabelError::TooManyIds {
                    line: *class_line,
                    class: class_names.last().cloned().unwrap_or_default(),
                    declared: *declared,
                    extra: line,
                });
            }
        }
        if class_names.len() as u64 == n_classes {
            return Err(LabelError::TrailingData {
                line,
                declared: n_classes,
            });
        }
        let (name, count) = match tokens[..] {
            [name, count] | [name, _, count] => (name, count),
            _ => {
                return Err(LabelError::BadClassLine {
                    line,
                    found: clip(l),
                })
            }
        };
        let count: u64 = count.parse().map_err(|_| LabelError::BadClassLine {
            line,
            found: clip(l),
        })?;
        if class_index.contains_key(name) {
            return Err(LabelError::DuplicateClass {
                line,
                name: name.to_owned(),
            });
        }
        class_index.insert(name.to_owned(), class_names.len());
        class_names.push(name.to_owned());
        current = Some((line, count, count));
    }
    if let Some((class_line, declared, remaining)) = current {
        if remaining > 0 {
            return Err(LabelError::TooFewIds {
                line: class_line,
                class: class_names.last().cloned().unwrap_or_default(),
                declared,
                found: declared - remaining,
            });
        }
    }
    if (class_names.len() as u64) < n_classes {
        return Err(LabelError::MissingClasses {
            line: last_line,
            declared: n_classes,
            found: class_names.len() as u64,
        });
    }
    if models.len() as u64 != n_models {
        return Err(LabelError::TotalMismatch {
            line: counts_line,
            declared: n_models,
            found: models.len() as u64,
        });
    }
    models.sort_unstable();
    Ok(ClassLabels {
        class_names,
        models,
    })
}

/// Labels from file stems: the class is the first capture group of `pattern` (searched
/// anywhere in the stem; anchor it with `^...$` to match whole stems). Stems are sorted
/// (byte order); model id = 0-based position in that order; classes are numbered in order of
/// first appearance in the sorted stems.
pub fn labels_from_regex(stems: &[String], pattern: &str) -> Result<ClassLabels, LabelError> {
    let re = regex::Regex::new(pattern).map_err(|e| {
        LabelError::BadRegex(
            e.to_string()
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" "),
        )
    })?;
    if re.captures_len() < 2 {
        return Err(LabelError::NoCaptureGroup(pattern.to_owned()));
    }
    let mut sorted: Vec<&String> = stems.iter().collect();
    sorted.sort();
    if let Some(w) = sorted.windows(2).find(|w| w[0] == w[1]) {
        return Err(LabelError::DuplicateStem(w[0].clone()));
    }
    let mut class_names: Vec<String> = Vec::new();
    let mut class_index: HashMap<String, usize> = HashMap::new();
    let mut models = Vec::with_capacity(sorted.len());
    for (id, stem) in sorted.into_iter().enumerate() {
        let class = re
            .captures(stem)
            .and_then(|c| c.get(1))
            .ok_or_else(|| LabelError::StemMismatch {
                stem: stem.clone(),
                pattern: pattern.to_owned(),
            })?
            .as_str();
        let k = match class_index.get(class) {
            Some(&k) => k,
            None => {
                class_index.insert(class.to_owned(), class_names.len());
                class_names.push(class.to_owned());
                class_names.len() - 1
            }
        };
        models.push((id as u64, k));
    }
    Ok(ClassLabels {
        class_names,
        models,
    })
}

/// A line shortened for an error message (at most 60 characters).
fn clip(s: &str) -> String {
    match s.char_indices().nth(60) {
        Some((cut, _)) => format!("{}...", &s[..cut]),
        None => s.to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SMALL: &str =
        "PSB 1\n4 5\n\nchair 0 2\n12\n\n3\nanimal 1\n\n5\nfurniture 0\ntable furniture 2\n7\n0\n";

    #[test]
    fn parses_classes_and_sorts_models() {
        let l = parse_cla(SMALL).unwrap();
        assert_eq!(l.class_names, vec!["chair", "animal", "furniture", "table"]);
        assert_eq!(l.models, vec![(0, 3), (3, 0), (5, 1), (7, 3), (12, 0)]);
        assert_eq!(l.class_of(12), Some(0));
        assert_eq!(l.class_of(0), Some(3));
        assert_eq!(l.class_of(5), Some(1));
        assert_eq!(l.class_of(4), None);
    }

    #[test]
    fn errors_name_the_line() {
        let e = |s: &str| parse_cla(s).unwrap_err();
        assert_eq!(
            e("PSB 2\n0 0\n"),
            LabelError::BadHeader {
                line: 1,
                found: "PSB 2".into()
            }
        );
        assert_eq!(
            e(""),
            LabelError::BadHeader {
                line: 1,
                found: String::new()
            }
        );
        assert_eq!(
            e("PSB 1\n\n3\n"),
            LabelError::BadCounts {
                line: 3,
                found: "3".into()
            }
        );
        assert_eq!(
            e("PSB 1\nx 3\n"),
            LabelError::BadCounts {
                line: 2,
                found: "x 3".into()
            }
        );
        // Next class header arrives after one of two ids.
        assert_eq!(
            e("PSB 1\n2 3\na 0 2\n1\nb 0 1\n2\n"),
            LabelError::TooFewIds {
                line: 3,
                class: "a".into(),
                declared: 2,
                found: 1
            }
        );
        // File ends inside a class.
        assert_eq!(
            e("PSB 1\n1 2\na 0 2\n1\n"),
            LabelError::TooFewIds {
                line: 3,
                class: "a".into(),
                declared: 2,
                found: 1
            }
        );
        assert_eq!(
            e("PSB 1\n2 3\na 0 1\n1\n4\nb 0 1\n2\n"),
            LabelError::TooManyIds {
                line: 3,
                class: "a".into(),
                declared: 1,
                extra: 5
            }
        );
        assert_eq!(
            e("PSB 1\n1 1\na 0 1\n1\n2\n"),
            LabelError::TooManyIds {
                line: 3,
                class: "a".into(),
                declared: 1,
                extra: 5
            }
        );
        assert_eq!(
            e("PSB 1\n1 3\na 0 2\n1\n2\n"),
            LabelError::TotalMismatch {
                line: 2,
                declared: 3,
                found: 2
            }
        );
        assert_eq!(
            e("PSB 1\n2 3\na 0 2\n1\n2\nb 0 1\n\n2\n"),
            LabelError::DuplicateId {
                line: 8,
                id: 2,
                first: 5
            }
        );
        assert_eq!(
            e("PSB 1\n1 2\na 0 2\n1\nx7\n"),
            LabelError::NotAnInteger {
                line: 5,
                token: "x7".into()
            }
        );
        assert_eq!(
            e("PSB 1\n1 2\na 0 2\n1\n-7\n"),
            LabelError::NotAnInteger {
                line: 5,
                token: "-7".into()
            }
        );
        assert_eq!(
            e("PSB 1\n3 1\na 0 1\n1\nb 0 0\n\n"),
            LabelError::MissingClasses {
                line: 6,
                declared: 3,
                found: 2
            }
        );
        assert_eq!(
            e("PSB 1\n1 1\na 0 1\n1\nb 0 0\n"),
            LabelError::TrailingData {
                line: 5,
                declared: 1
            }
        );
        assert_eq!(
            e("PSB 1\n1 1\na 0 x\n1\n"),
            LabelError::BadClassLine {
                line: 3,
                found: "a 0 x".into()
            }
        );
        assert_eq!(
            e("PSB 1\n2 0\na 0 0\na 0 0\n"),
            LabelError::DuplicateClass {
                line: 4,
                name: "a".into()
            }
        );
        let msg = e("PSB 1\n2 3\na 0 2\n1\nb 0 1\n2\n").to_string();
        assert_eq!(
            msg,
            "line 3: class \"a\" declares 2 models but 1 ids follow"
        );
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(256))]
        #[test]
        fn arbitrary_text_never_panics(body in "[0-9a-z \n-]{0,120}", head in 0usize..3) {
            let text = format!("{}{body}", ["", "PSB 1\n", "PSB 1\n2 3\n"][head]);
            let _ = parse_cla(&text);
        }
    }

    #[test]
    fn humans_cla_parses() {
        let candidates = [
            std::path::PathBuf::from("/work/shared/data/humans/humans.cla"),
            std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shared/data/humans/humans.cla"),
        ];
        let Some(path) = candidates.iter().find(|p| p.exists()) else {
            println!("skipped: humans.cla not found in {candidates:?}");
            return;
        };
        let text = std::fs::read_to_string(path).unwrap();
        let l = parse_cla(&text).unwrap();
        assert_eq!(l.class_names.len(), 15);
        assert_eq!(l.models.len(), 300);
        for c in 0..15 {
            assert_eq!(l.models.iter().filter(|m| m.1 == c).count(), 20);
        }
        assert!(l.models.windows(2).all(|w| w[0].0 < w[1].0));
    }

    #[test]
    fn regex_labels() {
        let stems: Vec<String> = [
            "tr_reg_012",
            "tr_reg_003",
            "tr_reg_011",
            "tr_reg_000",
            "tr_reg_025",
        ]
        .map(String::from)
        .to_vec();
        let l = labels_from_regex(&stems, r"tr_reg_0(\d)\d").unwrap();
        // Sorted: 000, 003, 011, 012, 025.
        assert_eq!(l.class_names, vec!["0", "1", "2"]);
        assert_eq!(l.models, vec![(0, 0), (1, 0), (2, 1), (3, 1), (4, 2)]);
        assert_eq!(l.class_of(4), Some(2));

        // Class order is first appearance in sorted order, not alphabetical by class.
        let stems: Vec<String> = ["a_zebra", "b_ant", "c_zebra"].map(String::from).to_vec();
        let l = labels_from_regex(&stems, r"^._(\w+)$").unwrap();
        assert_eq!(l.class_names, vec!["zebra", "ant"]);
        assert_eq!(l.models, vec![(0, 0), (1, 1), (2, 0)]);

        assert_eq!(
            labels_from_regex(&["tr_reg_012".into(), "scan_1".into()], r"tr_reg_0(\d)\d")
                .unwrap_err(),
            LabelError::StemMismatch {
                stem: "scan_1".into(),
                pattern: r"tr_reg_0(\d)\d".into()
            }
        );
        assert_eq!(
            labels_from_regex(&["ab".into()], r"a(x)?b").unwrap_err(),
            LabelError::StemMismatch {
                stem: "ab".into(),
                pattern: "a(x)?b".into()
            }
        );
        assert_eq!(
            labels_from_regex(&["ab".into()], "ab").unwrap_err(),
            LabelError::NoCaptureGroup("ab".into())
        );
        let e = labels_from_regex(&["ab".into()], "(a").unwrap_err();
        assert!(matches!(e, LabelError::BadRegex(_)));
        assert!(!e.to_string().contains('\n'));
        assert_eq!(
            labels_from_regex(&["a1".into(), "a1".into()], "(a)").unwrap_err(),
            LabelError::DuplicateStem("a1".into())
        );
    }
}
