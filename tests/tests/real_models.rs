//! A daemon with the default limits makes every real model of the shared corpus (`shared/meshes/real`) at every
//! detail the submit form offers, with the form's other defaults and a 150 mm fit size: the limits bound hostile
//! requests, not the workshop's own models (the ogre with every face has 117,918 paths; the limit was 100,000).

use foldmold_daemon::config::Limits;
use foldmold_daemon::model::Role;
use foldmold_tests::{Options, TestDaemon};
use std::path::Path;
use std::time::{Duration, Instant};

const MODELS: [&str; 7] = [
    "beetle.obj",
    "cheburashka.obj",
    "fandisk.obj",
    "homer.obj",
    "ogre.obj",
    "rocker-arm.obj",
    "spot.obj",
];

/// The `detail` values the submit form's "Detail" choice offers, read from the form itself.
async fn form_details(d: &TestDaemon, token: &str) -> Vec<String> {
    let page = reqwest::Client::new()
        .get(format!("{}/submit", d.base))
        .header("cookie", format!("foldmold_token={token}"))
        .send()
        .await
        .expect("the submit form")
        .text()
        .await
        .expect("its text");
    let select = page
        .split("<select id=\"detail\"")
        .nth(1)
        .and_then(|t| t.split("</select>").next())
        .expect("the form's Detail choice");
    select
        .split("<option value=\"")
        .skip(1)
        .filter_map(|o| o.split('"').next())
        .map(str::to_string)
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_default_limits_make_every_real_model_at_every_detail_the_form_offers() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/meshes/real");
    let d = TestDaemon::start(Options::default()).await;
    let maker = d.token("ana", Role::Maker).await;
    let ana = d.client(&maker);
    let details = form_details(&d, &maker).await;
    assert_eq!(
        details,
        ["standard", "fine", "coarse", "as_modelled"],
        "the form's detail choices"
    );
    let limit = Limits::default().max_pattern_paths;
    let mut most = (0u64, String::new());
    for model in MODELS {
        let bytes = std::fs::read(dir.join(model))
            .unwrap_or_else(|e| panic!("{}: {e}", dir.join(model).display()));
        for detail in &details {
            let settings = format!(r#"{{"fit_size": 150, "detail": "{detail}"}}"#);
            let r = ana.submit_mesh(model, bytes.clone(), &settings).await;
            assert_eq!(r.status, 202, "{model} ({detail}): {:?}", r.json);
            let id = r.json["id"].as_i64().expect("job id");
            let started = Instant::now();
            let job = loop {
                let j = ana.job(id).await;
                if j["state"] != "queued" && j["state"] != "generating" {
                    break j;
                }
                // The daemon's own time limit (generation_seconds, 300 s) comes first.
                assert!(
                    started.elapsed() < Duration::from_secs(330),
                    "{model} ({detail}): {j}"
                );
                tokio::time::sleep(Duration::from_millis(200)).await;
            };
            assert_eq!(
                job["state"], "ready",
                "{model} at detail {detail} with the default limits: {}",
                job["error"]
            );
            let file = ana.get(&format!("/api/v1/jobs/{id}/pattern.json")).await;
            let pattern = file.json;
            let paths = pattern["paths"].as_array().map_or(0, Vec::len) as u64;
            let points: usize = pattern["paths"]
                .as_array()
                .into_iter()
                .flatten()
                .map(|p| p["points"].as_array().map_or(0, Vec::len))
                .sum();
            assert!(paths > 0 && paths <= limit, "{model} ({detail}): {paths}");
            eprintln!(
                "{model:16} {detail:12} {:>7} faces {paths:>7} paths {points:>8} points {:>3} sheets {:>6.1} MB {:>6.1} s",
                job["report"]["faces"],
                job["pages"],
                file.bytes.len() as f64 / 1e6,
                started.elapsed().as_secs_f64()
            );
            if paths > most.0 {
                most = (paths, format!("{model} ({detail})"));
            }
            // Each job's files count against the person's storage: keep only what the next job needs.
            let gone = ana.delete(&format!("/api/v1/jobs/{id}")).await;
            assert_eq!(gone.status, 204, "{:?}", gone.json);
        }
    }
    // The largest is the ogre with every face, over the old limit of 100,000 and within the new one.
    assert_eq!(most.1, "ogre.obj (as_modelled)");
    assert!(most.0 > 100_000, "{most:?}");
}
