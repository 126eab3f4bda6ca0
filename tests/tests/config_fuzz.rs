//! Property test of the config reader: mutated configs (characters replaced, inserted or
//! deleted; values swapped for hostile numbers) are accepted or rejected, never a panic.
//! Bounded to a few hundred cases so it runs in seconds.

use std::path::Path;

use phs_pipeline::load::parse_config;
use phs_pipeline::setup::Setup;
use proptest::prelude::*;

const SMALL: &str = include_str!("../data/small.toml");

const HOSTILE: [&str; 14] = [
    "nan",
    "inf",
    "-inf",
    "0",
    "-1",
    "1e308",
    "1e-308",
    "1e300",
    "18446744073709551615",
    "-9223372036854775808",
    "\"\"",
    "[]",
    "{}",
    "[[1e308, -1e308]]",
];

#[derive(Debug, Clone)]
enum Edit {
    Replace(usize, char),
    Insert(usize, char),
    Delete(usize, usize),
    Value(usize, usize),
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for e in edits {
        let n = chars.len().max(1);
        match *e {
            Edit::Replace(i, c) => {
                if !chars.is_empty() {
                    chars[i % n] = c;
                }
            }
            Edit::Insert(i, c) => chars.insert(i % (chars.len() + 1), c),
            Edit::Delete(i, len) => {
                let start = i % n;
                let end = (start + len).min(chars.len());
                chars.drain(start..end);
            }
            Edit::Value(line, h) => {
                let s: String = chars.iter().collect();
                let mut lines: Vec<String> = s.lines().map(str::to_string).collect();
                if lines.is_empty() {
                    continue;
                }
                let k = line % lines.len();
                if let Some(eq) = lines[k].find(" = ") {
                    lines[k] = format!("{} = {}", &lines[k][..eq], HOSTILE[h % HOSTILE.len()]);
                }
                chars = lines.join("\n").chars().collect();
            }
        }
    }
    chars.into_iter().collect()
}

fn edit() -> impl Strategy<Value = Edit> {
    let c = prop_oneof![
        Just('['),
        Just(']'),
        Just('='),
        Just('"'),
        Just('.'),
        Just('\n'),
        Just('0'),
        Just('-'),
        Just('{'),
        any::<char>()
    ];
    prop_oneof![
        (any::<usize>(), c.clone()).prop_map(|(i, c)| Edit::Replace(i, c)),
        (any::<usize>(), c).prop_map(|(i, c)| Edit::Insert(i, c)),
        (any::<usize>(), 1usize..20).prop_map(|(i, l)| Edit::Delete(i, l)),
        (any::<usize>(), any::<usize>()).prop_map(|(l, h)| Edit::Value(l, h)),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn mutated_configs_never_panic(edits in proptest::collection::vec(edit(), 1..6)) {
        let text = apply(SMALL, &edits);
        let file = Path::new("tests/data/small.toml");
        if let Ok(loaded) = parse_config(&text, file) {
            if let Ok(setup) = Setup::new(loaded) {
                let _ = setup.plant(None);
            }
        } else {
            let e = parse_config(&text, file).unwrap_err().to_string();
            prop_assert!(e.starts_with("tests/data/small.toml"), "{}", e);
        }
    }
}
