//! Thumbnails through the binary: the report's gallery (one picture per slot, values as in
//! summary.json), the thumbnail stage's caching (only with `--report`), the E-measure
//! ceiling against hand-computed values, `csd render` and `csd query --report`.
mod common;
use common::*;
use std::collections::BTreeSet;
use std::path::Path;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// The `<figure class="slot…">…</figure>` elements of a page.
fn slots(html: &str) -> Vec<&str> {
    html.match_indices("<figure class=\"slot")
        .map(|(i, _)| {
            let end = html[i..].find("</figure>").unwrap();
            &html[i..i + end]
        })
        .collect()
}

/// Ids of the sprite's symbols, each defined once.
fn symbols(html: &str) -> BTreeSet<String> {
    let ids: Vec<String> = html
        .match_indices("<symbol id=\"")
        .map(|(i, m)| {
            let rest = &html[i + m.len()..];
            rest[..rest.find('"').unwrap()].to_string()
        })
        .collect();
    let set: BTreeSet<String> = ids.iter().cloned().collect();
    assert_eq!(set.len(), ids.len(), "a symbol is defined twice");
    set
}

/// Every slot shows exactly one picture, and it is one of the page's symbols.
fn assert_one_picture_per_slot(html: &str) -> usize {
    let defined = symbols(html);
    let slots = slots(html);
    for sl in &slots {
        let uses: Vec<&str> = sl
            .match_indices("<use href=\"#")
            .map(|(i, m)| {
                let rest = &sl[i + m.len()..];
                &rest[..rest.find('"').unwrap()]
            })
            .collect();
        assert_eq!(uses.len(), 1, "slot without exactly one picture: {sl}");
        assert!(defined.contains(uses[0]), "slot refers to no symbol: {sl}");
    }
    slots.len()
}

#[test]
fn report_gallery_has_one_picture_per_slot_and_the_summary_values() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    let out = dir.path().join("out");
    // A plain build draws no thumbnail.
    let plain = json(&csd(&build_args(&p, &cache, &out)));
    assert!(plain["stages"].get("thumbnail").is_none());
    assert!(!cache.join("thumbnail").exists());
    // E ceiling by hand: all 18 shapes, classes of 6: L = 17, P = 5/17, R = 1 → 5/11;
    // test parts of 3 per class (n = 9): L = 8, P = 2/8, R = 1 → 2/5.
    let c = &plain["em_ceiling"];
    assert!((c["baseline"].as_f64().unwrap() - 5.0 / 11.0).abs() < 1e-12);
    assert!((c["learned"]["mean"].as_f64().unwrap() - 0.4).abs() < 1e-12);
    assert!(c["learned"]["std"].as_f64().unwrap().abs() < 1e-12);
    // E never exceeds its ceiling.
    assert!(plain["baseline"]["em"].as_f64().unwrap() <= 5.0 / 11.0 + 1e-12);
    assert!(plain["learned"]["em"]["mean"].as_f64().unwrap() <= 0.4 + 1e-12);

    let mut args = build_args(&p, &cache, &out);
    args.push("--report");
    let v = json(&csd(&args));
    assert_eq!(stage(&v, "thumbnail"), (18, 0));
    let saved: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(saved["stages"]["thumbnail"], v["stages"]["thumbnail"]);
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    // One picture per shape, inline; every slot shows one of them.
    assert_eq!(symbols(&html).len(), 18);
    assert_eq!(html.matches("href=\"data:image/png;base64,").count(), 18);
    let n = assert_one_picture_per_slot(&html);
    // Slots: 3 examples; 3 queries (one per class) × (query + 5 results); each misclassified
    // test shape of split 1 with 3 training neighbours.
    let acc0 = v["learned"]["per_split_accuracy"][0].as_f64().unwrap();
    let wrong = ((1.0 - acc0) * 9.0).round() as usize;
    assert_eq!(n, 3 + 3 * 6 + wrong * 4, "{n} slots");
    assert_eq!(
        html.matches("<figure class=\"slot query\">").count(),
        3 + wrong
    );
    // Hovering any point of either scatter shows its picture.
    assert_eq!(html.matches("<g class=\"pop\">").count(), 2 * 18);
    // The ceiling row carries summary.json's values.
    let row = format!(
        "<th class=\"l\">E-measure ceiling (a perfect ranking on the same set)</th><td>{}</td><td>{} ± {}</td>",
        n4(&v["em_ceiling"]["baseline"]),
        n4(&v["em_ceiling"]["learned"]["mean"]),
        n4(&v["em_ceiling"]["learned"]["std"])
    );
    assert!(html.contains(&row), "missing {row}");
    // A warm report reuses every thumbnail and writes the same pictures.
    let again = json(&csd(&args));
    assert_eq!(stage(&again, "thumbnail"), (0, 18));
    let html2 = std::fs::read_to_string(out.join("report.html")).unwrap();
    let gallery = |h: &str| {
        h[h.find("2. Shapes</h2>").unwrap()..h.find("Precision–recall</h2>").unwrap()].to_string()
    };
    assert_eq!(gallery(&html), gallery(&html2));
    assert_eq!(symbols(&html), symbols(&html2));
    // `cache gc --keep` keeps what the pipeline's report reaches, thumbnails included.
    let gc = csd(&["cache", "gc", "--keep", s(&p), "--cache", s(&cache)]);
    assert!(
        gc.status.success(),
        "{}",
        String::from_utf8_lossy(&gc.stderr)
    );
    assert_eq!(stage(&json(&csd(&args)), "thumbnail"), (0, 18));
}

#[test]
fn render_writes_a_png_and_rejects_bad_input_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 2, 5);
    json(&csd(&build_args(
        &p,
        &dir.path().join("cache"),
        &dir.path().join("out"),
    )));
    let mesh = std::fs::read_dir(dir.path().join("data"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "obj"))
        .unwrap();
    let png = dir.path().join("shape.png");
    let out = csd(&["render", s(&mesh), "-o", s(&png), "--size", "80"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let img = csd::render::decode_png(&std::fs::read(&png).unwrap()).unwrap();
    assert_eq!((img.width, img.height), (80, 80));
    assert!(
        img.covered() > 80 * 80 / 20,
        "{} pixels drawn",
        img.covered()
    );
    // Deterministic: a second run writes the same bytes.
    let png2 = dir.path().join("again.png");
    assert!(csd(&["render", s(&mesh), "-o", s(&png2), "--size", "80"])
        .status
        .success());
    assert_eq!(std::fs::read(&png).unwrap(), std::fs::read(&png2).unwrap());

    let bad = dir.path().join("bad.obj");
    std::fs::write(&bad, "v 0 0 0\nv 1 0 0\nf 1 2 7\n").unwrap();
    let small = ["--size", "4"];
    for (file, extra) in [(&bad, &[][..]), (&mesh, &small[..])] {
        let mut a = vec!["render", s(file), "-o", s(&png)];
        a.extend_from_slice(extra);
        let out = csd(&a);
        assert!(!out.status.success());
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(err.contains(s(file)) && !err.contains("panicked"), "{err}");
    }
}

#[test]
fn query_report_shows_the_query_and_its_top_n() {
    let dir = tempfile::tempdir().unwrap();
    let p = small_demo(dir.path(), 3, 6);
    let cache = dir.path().join("cache");
    let mesh = dir.path().join("data").join("0004.obj");
    let page = dir.path().join("q").join("query.html");
    let v = json(&csd(&[
        "query",
        s(&p),
        s(&mesh),
        "--top",
        "4",
        "--cache",
        s(&cache),
        "--json",
        "--quiet",
        "--report",
        s(&page),
    ]));
    let html = std::fs::read_to_string(&page).unwrap();
    assert_eq!(assert_one_picture_per_slot(&html), 5);
    assert_eq!(symbols(&html).len(), 5);
    // The JSON contract is unchanged, and the page lists the same shapes and distances.
    let results = v["results"].as_array().unwrap();
    assert_eq!(results.len(), 4);
    for (r, hit) in results.iter().enumerate() {
        assert_eq!(hit.as_object().unwrap().len(), 3);
        let cell = format!(
            "<th class=\"l\">{}</th><td>{}</td><td>{}</td><td>{}</td>",
            r + 1,
            hit["shape"].as_str().unwrap(),
            hit["class"].as_str().unwrap(),
            n4(&hit["distance"])
        );
        assert!(html.contains(&cell), "missing {cell}");
    }
    // The query itself is in the dataset: its nearest shape is itself, framed green.
    assert_eq!(results[0]["shape"], "0004");
    assert!(results[0]["distance"].as_f64().unwrap() < 1e-9);
    assert!(slots(&html)[1].starts_with("<figure class=\"slot ok\">"));
}
