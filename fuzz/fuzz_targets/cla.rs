#![no_main]
//! The PSB .cla parser on arbitrary text: an error or labels consistent with themselves.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(cla) = csd::mesh::parse_cla(text) {
        let classes = cla.class_names.len();
        assert!(cla.models.iter().all(|&(_, c)| c < classes));
        let mut ids: Vec<u64> = cla.models.iter().map(|&(id, _)| id).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), cla.models.len(), "model ids are unique");
    }
});
