//! Who may do what: 401 without a valid token everywhere but `/healthz`, 403 for each role's forbidden actions.

use foldmold_daemon::model::Role;
use foldmold_tests::{squares_pattern, Api, Options, TestDaemon};
use serde_json::json;

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn every_endpoint_but_healthz_needs_a_valid_token() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let id = ana.submit_pattern(squares_pattern(1, 50.0)).await.json["id"]
        .as_i64()
        .unwrap();
    let anonymous = Api::new(&d.base, None);
    let forged = Api::new(
        &d.base,
        Some("fm_0000000000000000000000000000000000000000000000000000000000000000"),
    );
    assert_eq!(anonymous.get("/healthz").await.status, 200);
    let gets = [
        "/metrics".to_string(),
        "/api/v1/openapi.json".into(),
        "/api/v1/me".into(),
        "/api/v1/jobs".into(),
        format!("/api/v1/jobs/{id}"),
        format!("/api/v1/jobs/{id}/events"),
        format!("/api/v1/jobs/{id}/pattern.json"),
        "/api/v1/devices".into(),
        "/api/v1/devices/sim-a".into(),
        "/api/v1/events".into(),
        "/api/v1/tokens".into(),
    ];
    let posts = [
        "/api/v1/jobs".to_string(),
        format!("/api/v1/jobs/{id}/cut"),
        format!("/api/v1/jobs/{id}/pause"),
        format!("/api/v1/jobs/{id}/resume"),
        format!("/api/v1/jobs/{id}/cancel"),
        "/api/v1/devices/sim-a/reset".into(),
        "/api/v1/tokens".into(),
    ];
    for client in [&anonymous, &forged] {
        for path in &gets {
            let r = client.get(path).await;
            assert_eq!((r.status, r.code()), (401, "unauthorized"), "GET {path}");
        }
        for path in &posts {
            assert_eq!(
                client.post(path, json!({})).await.status,
                401,
                "POST {path}"
            );
        }
        assert_eq!(
            client.delete(&format!("/api/v1/jobs/{id}")).await.status,
            401
        );
        assert_eq!(client.delete("/api/v1/tokens/ana").await.status, 401);
    }
    assert_eq!(
        ana.job(id).await["state"],
        "ready",
        "nothing happened to the job"
    );
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn each_role_is_refused_what_it_may_not_do() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let bo = d.client(&d.token("bo", Role::Maker).await);
    let op = d.client(&d.token("olga", Role::Operator).await);
    let admin = d.client(&d.token("root", Role::Admin).await);
    let id = ana.submit_pattern(squares_pattern(1, 50.0)).await.json["id"]
        .as_i64()
        .unwrap();
    let cut = json!({"device": "sim-a", "material_loaded": true});

    // A maker: no cuts, no device management, no tokens, nothing of other people's jobs.
    for (path, body) in [
        (format!("/api/v1/jobs/{id}/cut"), cut.clone()),
        (format!("/api/v1/jobs/{id}/pause"), json!({})),
        (format!("/api/v1/jobs/{id}/resume"), json!({})),
        ("/api/v1/devices/sim-a/reset".to_string(), json!({})),
        (
            "/api/v1/tokens".to_string(),
            json!({"name": "eve", "role": "admin"}),
        ),
    ] {
        let r = ana.post(&path, body).await;
        assert_eq!(
            (r.status, r.code()),
            (403, "forbidden"),
            "maker POST {path}: {:?}",
            r.json
        );
    }
    assert_eq!(ana.get("/api/v1/tokens").await.status, 403);
    assert_eq!(
        bo.post(&format!("/api/v1/jobs/{id}/cancel"), json!({}))
            .await
            .status,
        403,
        "not her job"
    );
    assert_eq!(
        bo.delete(&format!("/api/v1/jobs/{id}")).await.status,
        403,
        "not her job"
    );
    // But a maker sees everything.
    assert_eq!(bo.get("/api/v1/jobs").await.json["total"], 1);
    assert_eq!(
        bo.get(&format!("/api/v1/jobs/{id}/pattern.json"))
            .await
            .status,
        200
    );

    // An operator: no tokens.
    assert_eq!(
        op.post("/api/v1/tokens", json!({"name": "eve", "role": "admin"}))
            .await
            .status,
        403
    );
    assert_eq!(op.delete("/api/v1/tokens/ana").await.status, 403);
    assert_eq!(
        op.post("/api/v1/devices/sim-a/reset", json!({}))
            .await
            .status,
        200
    );

    // An admin makes a token that works at once, and revokes one so it stops working.
    let made = admin
        .post("/api/v1/tokens", json!({"name": "cy", "role": "maker"}))
        .await;
    assert_eq!(made.status, 201, "{:?}", made.json);
    let cy = Api::new(&d.base, made.json["token"].as_str());
    assert_eq!(cy.get("/api/v1/me").await.json["role"], "maker");
    assert_eq!(
        admin
            .post("/api/v1/tokens", json!({"name": "cy", "role": "maker"}))
            .await
            .status,
        409
    );
    assert_eq!(admin.delete("/api/v1/tokens/cy").await.status, 204);
    assert_eq!(cy.get("/api/v1/me").await.status, 401);
    let people = admin.get("/api/v1/tokens").await.json;
    let names: Vec<&str> = people["people"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["ana", "bo", "cy", "olga", "root"]);
    assert!(
        people.to_string().find("fm_").is_none(),
        "no token or hash is listed"
    );

    // The owner may cancel her own job before it is cut.
    let r = ana
        .post(&format!("/api/v1/jobs/{id}/cancel"), json!({}))
        .await;
    assert_eq!(
        (r.status, r.json["state"].as_str()),
        (202, Some("cancelled"))
    );
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_openapi_document_describes_every_endpoint() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.client(&d.token("ana", Role::Maker).await);
    let doc = ana.get("/api/v1/openapi.json").await.json;
    assert!(doc["openapi"].as_str().unwrap().starts_with("3."));
    let paths: Vec<&str> = doc["paths"]
        .as_object()
        .unwrap()
        .keys()
        .map(|k| k.as_str())
        .collect();
    for p in [
        "/api/v1/jobs",
        "/api/v1/jobs/{id}",
        "/api/v1/jobs/{id}/{file}",
        "/api/v1/jobs/{id}/events",
        "/api/v1/jobs/{id}/cut",
        "/api/v1/jobs/{id}/pause",
        "/api/v1/jobs/{id}/resume",
        "/api/v1/jobs/{id}/cancel",
        "/api/v1/devices",
        "/api/v1/devices/{id}",
        "/api/v1/devices/{id}/reset",
        "/api/v1/events",
        "/api/v1/tokens",
        "/api/v1/tokens/{name}",
        "/healthz",
        "/metrics",
    ] {
        assert!(paths.contains(&p), "{p} is described: {paths:?}");
    }
    for schema in [
        "Job",
        "JobState",
        "Event",
        "ErrorBody",
        "CutRequest",
        "DeviceView",
    ] {
        assert!(
            doc["components"]["schemas"][schema].is_object(),
            "schema {schema}"
        );
    }
    assert_eq!(
        doc["components"]["securitySchemes"]["bearer"]["scheme"],
        "bearer"
    );
    let _ = d.stop().await;
}
