#![no_main]
//! The pipeline (TOML) loader on arbitrary text: the first line, when it holds `=`, is also
//! applied as a `--set KEY=VALUE` override. An error is one line; an accepted pipeline
//! validates again after a round trip through TOML.
use libfuzzer_sys::fuzz_target;
use std::path::Path;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let (first, rest) = text.split_once('\n').unwrap_or((text, ""));
    let sets: Vec<String> = if first.contains('=') && !first.trim_start().starts_with('[') {
        vec![first.to_string()]
    } else {
        Vec::new()
    };
    let body = if sets.is_empty() { text } else { rest };
    for s in [&sets[..], &[]] {
        match csd::engine::config::parse(body, "fuzz.toml", Path::new("/base"), s) {
            Ok(p) => {
                p.validate("again")
                    .expect("an accepted pipeline stays valid");
                let again = toml::to_string(&p).expect("serialises");
                let back = csd::engine::config::parse(&again, "again", Path::new("/"), &[])
                    .expect("its own TOML parses");
                assert_eq!(back, p);
            }
            Err(e) => {
                let msg = e.to_string();
                assert!(!msg.contains('\n'), "errors are one line: {msg:?}");
            }
        }
    }
});
