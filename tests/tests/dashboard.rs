//! The dashboard over plain HTTP (no browser): the login cookie, the redirect to the login page, refused tokens,
//! roles and cross-origin form posts, the cookie-authenticated live stream and the submit form.

use foldmold_daemon::model::Role;
use foldmold_tests::{box_obj, squares_pattern, Options, TestDaemon};
use serde_json::json;
use std::time::Duration;

mod common {
    pub mod browser_upload;
}

/// A client that follows no redirects and sends the dashboard's cookie, as a browser would.
struct Browserish {
    http: reqwest::Client,
    base: String,
    origin: String,
    cookie: Option<String>,
}

struct Answer {
    status: u16,
    location: String,
    set_cookie: Vec<String>,
    body: String,
}

impl Browserish {
    fn new(base: &str) -> Browserish {
        Browserish {
            http: reqwest::Client::builder()
                .redirect(reqwest::redirect::Policy::none())
                .build()
                .unwrap(),
            base: base.to_string(),
            origin: base.to_string(),
            cookie: None,
        }
    }

    fn with_token(base: &str, token: &str) -> Browserish {
        let mut b = Browserish::new(base);
        b.cookie = Some(format!("foldmold_token={token}"));
        b
    }

    fn req(&self, method: reqwest::Method, path: &str) -> reqwest::RequestBuilder {
        let r = self.http.request(method, format!("{}{path}", self.base));
        match &self.cookie {
            Some(c) => r.header("cookie", c),
            None => r,
        }
    }

    async fn send(r: reqwest::RequestBuilder) -> Answer {
        let resp = r.send().await.unwrap();
        let status = resp.status().as_u16();
        let location = resp
            .headers()
            .get("location")
            .and_then(|v| v.to_str().ok())
            .unwrap_or("")
            .to_string();
        let set_cookie = resp
            .headers()
            .get_all("set-cookie")
            .iter()
            .filter_map(|v| v.to_str().ok())
            .map(str::to_string)
            .collect();
        let body = resp.text().await.unwrap_or_default();
        Answer {
            status,
            location,
            set_cookie,
            body,
        }
    }

    async fn get(&self, path: &str) -> Answer {
        Self::send(self.req(reqwest::Method::GET, path)).await
    }

    /// A form post from the dashboard's own origin.
    async fn post(&self, path: &str, form: &[(&str, &str)]) -> Answer {
        Self::send(
            self.req(reqwest::Method::POST, path)
                .header("origin", &self.origin)
                .form(form),
        )
        .await
    }
}

async fn ready_job(d: &TestDaemon, maker: &str) -> i64 {
    let r = d
        .client(maker)
        .submit_pattern(squares_pattern(1, 40.0))
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    r.json["id"].as_i64().unwrap()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn logging_in_sets_an_http_only_strict_cookie_and_logging_out_clears_it() {
    let d = TestDaemon::start(Options::default()).await;
    let token = d.token("ana", Role::Maker).await;
    let b = Browserish::new(&d.base);
    let r = b
        .post("/login", &[("token", &token), ("next", "/devices")])
        .await;
    assert_eq!((r.status, r.location.as_str()), (303, "/devices"));
    assert_eq!(
        r.set_cookie,
        [format!(
            "foldmold_token={token}; HttpOnly; SameSite=Strict; Path=/; Max-Age=2592000"
        )]
    );
    // Behind a TLS proxy the cookie is also Secure.
    let tls = Browserish::send(
        b.req(reqwest::Method::POST, "/login")
            .header("origin", &b.origin)
            .header("x-forwarded-proto", "https")
            .form(&[("token", token.as_str())]),
    )
    .await;
    assert!(
        tls.set_cookie[0].ends_with("; Secure"),
        "{:?}",
        tls.set_cookie
    );
    // A login never sends anyone off the site.
    let r = b
        .post("/login", &[("token", &token), ("next", "//evil.example/")])
        .await;
    assert_eq!(r.location, "/");
    // Not by a tab or a line break a browser drops (`/%09/evil.example` is `//evil.example` to it), and a control
    // character is no 500.
    for next in [
        "/\t/evil.example",
        "/\n/evil.example",
        "/\r\nSet-Cookie: a=b",
        "/\0x",
    ] {
        let r = b.post("/login", &[("token", &token), ("next", next)]).await;
        assert_eq!((r.status, r.location.as_str()), (303, "/"), "{next:?}");
    }
    let r = b.get("/login?next=/%09/evil.example").await;
    assert_eq!(r.status, 200);
    assert!(!r.body.contains("evil.example"), "{}", r.body);
    // With the cookie the queue shows, with the person's name.
    let me = Browserish::with_token(&d.base, &token);
    let page = me.get("/").await;
    assert_eq!(page.status, 200);
    assert!(page.body.contains("<h1>Cut queue</h1>") && page.body.contains("<strong>ana</strong>"));
    let out = me.post("/logout", &[]).await;
    assert_eq!((out.status, out.location.as_str()), (303, "/login"));
    assert!(
        out.set_cookie[0].starts_with("foldmold_token=;")
            && out.set_cookie[0].contains("Max-Age=0"),
        "{:?}",
        out.set_cookie
    );
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn without_a_cookie_every_dashboard_page_redirects_to_the_login_page() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let id = ready_job(&d, &ana).await;
    let anonymous = Browserish::new(&d.base);
    for path in [
        "/".to_string(),
        "/?state=ready".into(),
        "/submit".into(),
        format!("/jobs/{id}"),
        format!("/jobs/{id}/sheets/1"),
        format!("/jobs/{id}/files/pattern.pdf"),
        "/devices".into(),
        "/dashboard/events".into(),
        "/dashboard/fragments/queue".into(),
        format!("/dashboard/fragments/jobs/{id}"),
        "/dashboard/fragments/devices".into(),
    ] {
        let r = anonymous.get(&path).await;
        assert_eq!(r.status, 303, "GET {path}");
        assert!(
            r.location.starts_with("/login"),
            "GET {path} → {}",
            r.location
        );
        assert!(
            !r.body.contains("squares"),
            "GET {path} shows nothing of the jobs"
        );
    }
    assert_eq!(
        anonymous.get(&format!("/jobs/{id}")).await.location,
        format!("/login?next=/jobs/{id}"),
        "the login page sends the person back where they were going"
    );
    for path in [
        format!("/jobs/{id}/cut"),
        format!("/jobs/{id}/cancel"),
        "/devices/sim-a/reset".into(),
    ] {
        let r = anonymous
            .post(&path, &[("device", "sim-a"), ("material_loaded", "1")])
            .await;
        assert_eq!(
            (r.status, r.location.as_str()),
            (303, "/login"),
            "POST {path}"
        );
    }
    assert_eq!(
        d.client(&ana).job(id).await["state"],
        "ready",
        "nothing changed"
    );
    // Only the login page, its assets and /healthz answer without a cookie.
    assert_eq!(anonymous.get("/login").await.status, 200);
    let css = anonymous.get("/dashboard/assets/app.css").await;
    assert_eq!(css.status, 200);
    assert!(css.body.contains(".badge"));
    assert_eq!(anonymous.get("/dashboard/assets/app.js").await.status, 200);
    assert_eq!(anonymous.get("/healthz").await.status, 200);
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_bad_token_gets_the_login_page_with_an_error_and_no_cookie() {
    let d = TestDaemon::start(Options::default()).await;
    let b = Browserish::new(&d.base);
    let r = b
        .post(
            "/login",
            &[(
                "token",
                "fm_0000000000000000000000000000000000000000000000000000000000000000",
            )],
        )
        .await;
    assert_eq!(r.status, 401);
    assert!(r.set_cookie.is_empty(), "{:?}", r.set_cookie);
    assert!(r.body.contains("id=\"login-error\""), "{}", r.body);
    assert!(r.body.contains("That token is not valid"), "{}", r.body);
    let empty = b.post("/login", &[("token", "  ")]).await;
    assert_eq!(empty.status, 401);
    assert!(empty.body.contains("Paste your token"));
    // A revoked token's cookie is forgotten on its next visit.
    let token = d.token("gone", Role::Maker).await;
    let admin = d.client(&d.token("root", Role::Admin).await);
    assert_eq!(admin.delete("/api/v1/tokens/gone").await.status, 204);
    let r = Browserish::with_token(&d.base, &token).get("/").await;
    assert_eq!((r.status, r.location.as_str()), (303, "/login"));
    assert!(r.set_cookie[0].contains("Max-Age=0"), "{:?}", r.set_cookie);
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_makers_cookie_is_refused_every_operator_action_and_nothing_changes() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let olga = d.token("olga", Role::Operator).await;
    let maker = Browserish::with_token(&d.base, &ana);
    let ready = ready_job(&d, &ana).await;

    let r = maker
        .post(
            &format!("/jobs/{ready}/cut"),
            &[("device", "sim-a"), ("material_loaded", "1")],
        )
        .await;
    assert_eq!(r.status, 403, "{}", r.body);
    assert!(
        r.body.contains("Not allowed") && r.body.contains("only an operator"),
        "{}",
        r.body
    );
    assert_eq!(d.client(&ana).job(ready).await["state"], "ready");
    assert!(d.sim("sim-a").last_cut().is_none(), "nothing was cut");

    // A cut the operator started: the maker may not pause or cancel it.
    let big = d
        .client(&ana)
        .submit_pattern(squares_pattern(1, 250.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let slow_cut = json!({"device": "sim-b", "material_loaded": true});
    assert_eq!(
        d.client(&olga)
            .post(&format!("/api/v1/jobs/{big}/cut"), slow_cut)
            .await
            .status,
        202
    );
    for action in ["pause", "cancel"] {
        let r = maker.post(&format!("/jobs/{big}/{action}"), &[]).await;
        assert_eq!(r.status, 403, "{action}: {}", r.body);
    }
    let job = d.client(&ana).job(big).await;
    assert_eq!(
        (job["state"].as_str(), job["paused"].as_bool()),
        (Some("cutting"), Some(false))
    );
    assert_eq!(maker.post("/devices/sim-a/reset", &[]).await.status, 403);
    // And the maker's pages offer none of these buttons.
    for path in [
        format!("/jobs/{ready}"),
        format!("/jobs/{big}"),
        "/devices".into(),
    ] {
        let page = maker.get(&path).await;
        assert_eq!(page.status, 200);
        assert!(
            !page.body.contains("op-action") && !page.body.contains("data-action"),
            "{path}"
        );
    }
    let op_page = Browserish::with_token(&d.base, &olga)
        .get(&format!("/jobs/{big}"))
        .await;
    assert!(
        op_page.body.contains("data-action=\"pause\""),
        "the operator does get them"
    );
    d.client(&olga)
        .post(&format!("/api/v1/jobs/{big}/cancel"), json!({}))
        .await;
    d.client(&ana).wait_state(big, "cancelled").await;
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cross_origin_form_post_is_refused() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let olga = d.token("olga", Role::Operator).await;
    let id = ready_job(&d, &ana).await;
    let mut op = Browserish::with_token(&d.base, &olga);
    let form = [("device", "sim-a"), ("material_loaded", "1")];
    op.origin = "http://evil.example".into();
    let r = op.post(&format!("/jobs/{id}/cut"), &form).await;
    assert_eq!(r.status, 403);
    assert!(r.body.contains("not from this dashboard"), "{}", r.body);
    // Neither Origin nor Referer: refused too.
    let bare = Browserish::send(
        op.req(reqwest::Method::POST, &format!("/jobs/{id}/cut"))
            .form(&form),
    )
    .await;
    assert_eq!(bare.status, 403);
    // A login form on another site cannot log a browser in either.
    let r = op.post("/login", &[("token", &olga)]).await;
    assert_eq!(r.status, 403);
    assert!(r.set_cookie.is_empty());
    assert_eq!(
        d.client(&ana).job(id).await["state"],
        "ready",
        "nothing changed"
    );

    // From the dashboard itself the same form starts the cut.
    op.origin = d.base.clone();
    let r = op.post(&format!("/jobs/{id}/cut"), &form).await;
    assert_eq!(
        (r.status, r.location.as_str()),
        (303, format!("/jobs/{id}").as_str()),
        "{}",
        r.body
    );
    d.client(&ana).wait_state(id, "done").await;
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_dashboard_stream_takes_the_cookie_and_replays_after_last_event_id() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let id = ready_job(&d, &ana).await;
    // The JSON API stays bearer-only: a cookie opens nothing there.
    let cookie_on_api = Browserish::with_token(&d.base, &ana)
        .get("/api/v1/jobs")
        .await;
    assert_eq!(cookie_on_api.status, 401);

    let resp = reqwest::Client::new()
        .get(format!("{}/dashboard/events", d.base))
        .header("cookie", format!("foldmold_token={ana}"))
        .header("last-event-id", "0")
        .send()
        .await
        .unwrap();
    assert_eq!(resp.status(), 200);
    assert!(resp.headers()["content-type"]
        .to_str()
        .unwrap()
        .starts_with("text/event-stream"));
    let mut stream = resp.bytes_stream();
    let mut text = String::new();
    let deadline = tokio::time::Instant::now() + Duration::from_secs(10);
    use futures::StreamExt;
    while !text.contains(&format!("\"subject_id\":\"{id}\"")) {
        match tokio::time::timeout_at(deadline, stream.next()).await {
            Ok(Some(Ok(chunk))) => text.push_str(&String::from_utf8_lossy(&chunk)),
            other => panic!("the replay never named job {id}: {other:?}; got {text}"),
        }
    }
    assert!(
        text.contains("id: 1\n") || text.contains("id:1\n"),
        "{text}"
    );
    assert!(
        text.contains("event: job") || text.contains("event:job"),
        "{text}"
    );
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_submit_form_queues_a_mesh_with_its_choices_and_names_a_bad_one() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let send = |sheet: &'static str, ribs: &'static str, fit: &'static str| {
        let form = reqwest::multipart::Form::new()
            .part(
                "mesh",
                reqwest::multipart::Part::bytes(box_obj(40.0, 40.0, 40.0)).file_name("cube.obj"),
            )
            .text("sheet", sheet)
            .text("material", "cardstock")
            .text("joint", "pin")
            .text("ribs_x", ribs)
            .text("ribs_y", "0")
            .text("ribs_z", "0")
            .text("fit_size", fit)
            .text("detail", "coarse");
        let b = Browserish::with_token(&d.base, &ana);
        async move {
            Browserish::send(
                b.req(reqwest::Method::POST, "/submit")
                    .header("origin", &b.origin)
                    .multipart(form),
            )
            .await
        }
    };
    let r = send("a4", "1", "").await;
    assert_eq!(r.status, 303, "{}", r.body);
    let id: i64 = r
        .location
        .strip_prefix("/jobs/")
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("not a job page: {}", r.location));
    let job = d.client(&ana).wait_state(id, "ready").await;
    assert_eq!(job["owner"], "ana");
    assert_eq!(job["mesh"]["file"], "cube.obj");
    assert_eq!(
        (
            &job["settings"]["sheet"],
            &job["settings"]["material"],
            &job["settings"]["joint"]
        ),
        (&json!("a4"), &json!("cardstock"), &json!("pin"))
    );
    assert_eq!(job["settings"]["ribs"], json!([1, 0, 0]));
    assert_eq!(job["settings"]["detail"], "coarse");
    // The job's page shows the sheet previews, which are PNGs behind the cookie.
    let me = Browserish::with_token(&d.base, &ana);
    let page = me.get(&format!("/jobs/{id}")).await;
    let pages = job["pages"].as_i64().unwrap();
    assert!(
        page.body.contains(&format!("/jobs/{id}/sheets/{pages}")),
        "{}",
        page.body
    );
    let png = me
        .http
        .get(format!("{}/jobs/{id}/sheets/1", d.base))
        .header("cookie", format!("foldmold_token={ana}"))
        .send()
        .await
        .unwrap();
    assert_eq!(png.headers()["content-type"], "image/png");
    assert!(png.bytes().await.unwrap().starts_with(b"\x89PNG"));
    assert_eq!(
        me.get(&format!("/jobs/{id}/sheets/{}", pages + 1))
            .await
            .status,
        404
    );

    let bad = send("a0-huge", "0", "").await;
    assert_eq!(bad.status, 422);
    assert!(bad.body.contains("Not submitted: Sheet"), "{}", bad.body);
    // A size that is no number is named, not dropped; the form allows the ribs the API does, no more.
    for fit in ["NaN", "inf"] {
        let bad = send("a4", "0", fit).await;
        assert_eq!(bad.status, 422, "{fit}");
        assert!(
            bad.body.contains("Not submitted: Fit to size (mm)"),
            "{}",
            bad.body
        );
    }
    let bad = send("a4", "21", "").await;
    assert_eq!(bad.status, 422);
    assert!(bad.body.contains("from 0 to 20"), "{}", bad.body);
    assert!(!bad.body.contains("max=\"50\""), "{}", bad.body);
    assert!(
        bad.body.contains("value=\"cardstock\" selected"),
        "the form keeps the choices"
    );
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_cut_asked_for_on_a_busy_device_waits_in_its_queue_shown_on_the_panel() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let olga = d.token("olga", Role::Operator).await;
    let op = Browserish::with_token(&d.base, &olga);
    let big = d
        .client(&ana)
        .submit_pattern(squares_pattern(1, 250.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let next = ready_job(&d, &ana).await;
    let r = op
        .post(
            &format!("/jobs/{big}/cut"),
            &[("device", "sim-a"), ("material_loaded", "1")],
        )
        .await;
    assert_eq!(r.status, 303, "{}", r.body);
    // sim-a is busy: the job page offers to queue the next job there, without the material checkbox.
    let page = op.get(&format!("/jobs/{next}")).await;
    assert!(page.body.contains("Queue on sim-a"), "{}", page.body);
    let r = op
        .post(&format!("/jobs/{next}/cut"), &[("device", "sim-a")])
        .await;
    assert_eq!(r.status, 303, "{}", r.body);
    let job = d.client(&ana).job(next).await;
    assert_eq!(job["state"], "ready");
    assert_eq!(job["queue"], json!({"device": "sim-a", "position": 1}));
    let panel = op.get("/devices").await;
    assert!(
        panel.body.contains(&format!("data-queued-job=\"{next}\"")),
        "{}",
        panel.body
    );
    let queue = op.get("/").await;
    assert!(
        queue.body.contains("waiting for sim-a (number 1)"),
        "{}",
        queue.body
    );
    // Taken out again from the panel.
    let r = op
        .post(&format!("/jobs/{next}/unqueue"), &[("back", "/devices")])
        .await;
    assert_eq!(
        (r.status, r.location.as_str()),
        (303, "/devices"),
        "{}",
        r.body
    );
    assert_eq!(d.client(&ana).job(next).await["queue"], json!(null));
    d.client(&olga)
        .post(&format!("/api/v1/jobs/{big}/cancel"), json!({}))
        .await;
    d.client(&ana).wait_state(big, "cancelled").await;
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_panel_shows_a_device_in_error_with_its_error_and_a_reset_for_operators() {
    let faults = foldmold_drivers::mock::grbl::Faults {
        alarm_at_line: Some((6, 1)),
        ..Default::default()
    };
    let d = TestDaemon::start(Options {
        sims: Vec::new(),
        grbl: true,
        grbl_faults: faults,
        ..Options::default()
    })
    .await;
    let ana = d.token("ana", Role::Maker).await;
    let olga = d.token("olga", Role::Operator).await;
    let id = ready_job(&d, &ana).await;
    let op = Browserish::with_token(&d.base, &olga);
    let r = op
        .post(
            &format!("/jobs/{id}/cut"),
            &[("device", "laser"), ("material_loaded", "1")],
        )
        .await;
    assert_eq!(r.status, 303, "{}", r.body);
    d.client(&olga)
        .wait_job(id, "the cut to end", |j| j["state"] != "cutting")
        .await;
    let error = d.client(&olga).get("/api/v1/devices/laser").await.json["last_error"]
        .as_str()
        .unwrap()
        .to_string();
    let panel = op.get("/devices").await;
    assert!(
        panel.body.contains("class=\"device is-error\""),
        "{}",
        panel.body
    );
    assert!(panel.body.contains("Device error"), "{}", panel.body);
    let shown = error.replace('"', "&quot;");
    assert!(
        panel.body.contains(&shown),
        "the panel shows {error:?}: {}",
        panel.body
    );
    assert!(panel.body.contains("action=\"/devices/laser/reset\""));
    let maker_panel = Browserish::with_token(&d.base, &ana).get("/devices").await;
    assert!(
        maker_panel.body.contains("Device error"),
        "makers see the error too"
    );
    assert!(
        !maker_panel.body.contains("/devices/laser/reset"),
        "but no reset button"
    );
    // A start on the device in error is refused with its reason; the reset from the panel clears it.
    let other = ready_job(&d, &ana).await;
    let r = op
        .post(
            &format!("/jobs/{other}/cut"),
            &[("device", "laser"), ("material_loaded", "1")],
        )
        .await;
    assert_eq!(r.status, 503, "{}", r.body);
    assert!(r.body.contains("Device not available"), "{}", r.body);
    let r = op.post("/devices/laser/reset", &[]).await;
    assert_eq!((r.status, r.location.as_str()), (303, "/devices"));
    let panel = op.get("/devices").await;
    assert!(
        panel.body.contains("class=\"device is-idle\""),
        "{}",
        panel.body
    );
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn an_operator_pauses_resumes_and_cancels_a_cut_from_the_forms() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let olga = d.token("olga", Role::Operator).await;
    let op = Browserish::with_token(&d.base, &olga);
    let big = d
        .client(&ana)
        .submit_pattern(squares_pattern(1, 250.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let r = op
        .post(
            &format!("/jobs/{big}/cut"),
            &[("device", "sim-b"), ("material_loaded", "1")],
        )
        .await;
    assert_eq!(r.status, 303, "{}", r.body);
    let r = op
        .post(&format!("/jobs/{big}/pause"), &[("back", "/devices")])
        .await;
    assert_eq!(
        (r.status, r.location.as_str()),
        (303, "/devices"),
        "{}",
        r.body
    );
    assert_eq!(d.client(&ana).job(big).await["paused"], true);
    let panel = op.get("/devices").await;
    assert!(
        panel.body.contains("data-action=\"resume\""),
        "{}",
        panel.body
    );
    let r = op.post(&format!("/jobs/{big}/resume"), &[]).await;
    assert_eq!(
        (r.status, r.location.as_str()),
        (303, format!("/jobs/{big}").as_str())
    );
    assert_eq!(d.client(&ana).job(big).await["paused"], false);
    // A cancel without the confirmation tick only asks again: nothing stops.
    let r = op.post(&format!("/jobs/{big}/cancel"), &[]).await;
    assert_eq!(r.status, 200, "{}", r.body);
    assert!(r.body.contains("Are you sure?"), "{}", r.body);
    assert_eq!(d.client(&ana).job(big).await["state"], "cutting");
    let r = op
        .post(
            &format!("/jobs/{big}/cancel"),
            &[("confirm", "1"), ("reason", "wrong paper loaded")],
        )
        .await;
    assert_eq!(r.status, 303, "{}", r.body);
    d.client(&ana).wait_state(big, "cancelled").await;
    let job = d.client(&ana).job(big).await;
    assert_eq!(job["stop"]["by"], "olga", "{job}");
    assert_eq!(job["stop"]["reason"], "wrong paper loaded");
    assert_eq!(job["stop"]["scope"], "job");
    let history = op.get(&format!("/jobs/{big}")).await.body;
    for what in [
        "paused",
        "resumed",
        "cancel requested",
        "cutting → cancelled",
        "Cancelled by olga",
        "Why: wrong paper loaded",
    ] {
        assert!(
            history.contains(what),
            "the history says {what:?}: {history}"
        );
    }
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_maker_over_the_job_limit_sending_a_large_mesh_gets_the_429_page_and_nothing_is_stored() {
    let d = TestDaemon::start(Options {
        toml: "[limits]\nmax_queued_jobs = 1\n".into(),
        ..Options::default()
    })
    .await;
    let ana = d.token("ana", Role::Maker).await;
    // One ready job: Ana is at her limit.
    ready_job(&d, &ana).await;
    // Within the 64 MiB upload limit, and far more than the sockets buffer: answered unread, the browser would
    // still be sending when the connection closes and see it reset instead of the page.
    let big = box_obj(40.0, 40.0, 40.0)
        .into_iter()
        .chain(std::iter::repeat_n(b'#', 24 << 20))
        .collect::<Vec<u8>>();
    let form = reqwest::multipart::Form::new()
        .part(
            "mesh",
            reqwest::multipart::Part::bytes(big).file_name("big.obj"),
        )
        .text("sheet", "a4")
        .text("material", "cardstock")
        .text("joint", "pin")
        .text("ribs_x", "0")
        .text("ribs_y", "0")
        .text("ribs_z", "0")
        .text("fit_size", "");
    let b = Browserish::with_token(&d.base, &ana);
    let resp = b
        .req(reqwest::Method::POST, "/submit")
        .header("origin", &b.origin)
        .multipart(form)
        .send()
        .await
        .expect("the answer arrives, not a broken connection");
    assert_eq!(resp.status(), 429);
    let body = resp.text().await.unwrap();
    assert!(
        body.contains("Not submitted: the form")
            && body.contains("ana has 1 jobs queued or ready, the limit is 1"),
        "{body}"
    );
    assert!(
        body.contains("action=\"/submit\""),
        "the form is shown again"
    );
    // The same form sent as a browser sends it, the whole body before reading the answer.
    let sent = common::browser_upload::post_form(
        &d.base,
        "/submit",
        &[
            format!("Cookie: foldmold_token={ana}"),
            format!("Origin: {}", d.base),
        ],
        "big.obj",
        vec![b'#'; 24 << 20],
        &[("sheet", "a4"), ("material", "cardstock")],
    )
    .await
    .expect("the browser reads the answer, not a reset connection");
    assert_eq!(sent.status, 429, "{}", sent.body);
    assert!(sent.body.contains("the limit is 1"), "{}", sent.body);
    let jobs = d.client(&ana).get("/api/v1/jobs").await;
    assert_eq!(jobs.json["total"], 1, "no job was added: {:?}", jobs.json);
    let uploads = std::fs::read_dir(d.dir.path().join("uploads"))
        .unwrap()
        .count();
    assert_eq!(uploads, 0, "the mesh was not stored");
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn stopping_a_sheet_keeps_the_job_interrupted_and_says_who_and_why() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let olga = d.token("olga", Role::Operator).await;
    let op = Browserish::with_token(&d.base, &olga);
    let big = d
        .client(&ana)
        .submit_pattern(squares_pattern(2, 250.0))
        .await
        .json["id"]
        .as_i64()
        .unwrap();
    let r = op
        .post(
            &format!("/jobs/{big}/cut"),
            &[("device", "sim-b"), ("material_loaded", "1")],
        )
        .await;
    assert_eq!(r.status, 303, "{}", r.body);
    // A maker may not stop someone's sheet, even to be asked to confirm.
    let maker = Browserish::with_token(&d.base, &ana);
    let r = maker
        .post(&format!("/jobs/{big}/cancel"), &[("only_sheet", "1")])
        .await;
    assert_eq!(r.status, 403, "{}", r.body);
    let r = op
        .post(
            &format!("/jobs/{big}/cancel"),
            &[
                ("only_sheet", "1"),
                ("confirm", "1"),
                ("reason", "the mat slipped"),
                ("back", "/devices"),
            ],
        )
        .await;
    assert_eq!(
        (r.status, r.location.as_str()),
        (303, "/devices"),
        "{}",
        r.body
    );
    d.client(&ana).wait_state(big, "interrupted").await;
    let job = d.client(&ana).job(big).await;
    assert_eq!(job["stop"]["by"], "olga", "{job}");
    assert_eq!(job["stop"]["reason"], "the mat slipped");
    assert_eq!(job["stop"]["scope"], "sheet");
    assert_eq!(job["pages_cut"], 0);
    let error = job["error"].as_str().unwrap_or_default();
    assert!(
        error.contains("sheet 1 of 2 was stopped by olga (the mat slipped)")
            && error.contains("partly cut"),
        "{error}"
    );
    let page = op.get(&format!("/jobs/{big}")).await.body;
    assert!(
        page.contains("Interrupted: sheet 1 of 2 is partly cut"),
        "{page}"
    );
    assert!(page.contains("Stopped by <strong>olga</strong>"), "{page}");
    // One statement of what happened and what to do: not "waiting", an error box and "load a sheet" beside it.
    assert!(
        page.contains("load a Cameo 12 × 12 in sheet of chipboard, then start sheet 1 again below; or cancel \
                       the job. It keeps its place: number 1 in sim-b's queue."),
        "the sheet of a submitted pattern is the pattern's own: {page}"
    );
    for other in [
        "Waiting for",
        "The last cut did not start",
        "Ready to cut",
        "a —",
    ] {
        assert!(
            !page.contains(other),
            "an interrupted job's page also says {other:?}: {page}"
        );
    }
    // The device panel marks it interrupted and says its sheet is partly cut.
    let panel = op.get("/devices").await.body;
    let section = panel
        .split("data-device=\"sim-b\"")
        .nth(1)
        .and_then(|s| s.split("data-device=").next())
        .unwrap_or_default();
    assert!(
        section.contains("<span class=\"badge s-interrupted\">interrupted</span>")
            && section.contains("Sheet 1 is partly cut: take it off, load a fresh sheet."),
        "{section}"
    );
    // The job goes on: sheet 1 again, then a cancel through the API with a reason.
    let r = op
        .post(
            &format!("/jobs/{big}/cut"),
            &[("device", "sim-b"), ("material_loaded", "1")],
        )
        .await;
    assert_eq!(r.status, 303, "{}", r.body);
    let job = d.client(&ana).job(big).await;
    assert_eq!(job["state"], "cutting");
    assert!(
        job.get("stop").is_none(),
        "a new cut clears the stop: {job}"
    );
    let r = d
        .client(&olga)
        .post(
            &format!("/api/v1/jobs/{big}/cancel"),
            json!({"reason": "enough for today"}),
        )
        .await;
    assert_eq!(r.status, 202, "{:?}", r.json);
    d.client(&ana).wait_state(big, "cancelled").await;
    let job = d.client(&ana).job(big).await;
    assert_eq!(job["stop"]["scope"], "job");
    assert_eq!(job["stop"]["reason"], "enough for today");
    // Stopping a sheet of a job that is not cutting says there is none.
    let r = d
        .client(&olga)
        .post(
            &format!("/api/v1/jobs/{big}/cancel"),
            json!({"only_sheet": true}),
        )
        .await;
    assert_eq!(r.status, 409, "{:?}", r.json);
    let _ = d.stop().await;
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn a_finished_job_is_edited_and_resubmitted_with_its_upload_retried_and_deleted() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let me = Browserish::with_token(&d.base, &ana);
    let first = d
        .client(&ana)
        .submit_mesh(
            "cube.obj",
            box_obj(40.0, 40.0, 40.0),
            r#"{"sheet": "a4", "material": "cardstock"}"#,
        )
        .await;
    assert_eq!(first.status, 202, "{:?}", first.json);
    let id = first.json["id"].as_i64().unwrap();
    let job = d.client(&ana).wait_state(id, "ready").await;
    let r = me
        .post(
            &format!("/jobs/{id}/cancel"),
            &[("confirm", "1"), ("reason", "wrong sheet")],
        )
        .await;
    assert_eq!(r.status, 303, "{}", r.body);
    let page = me.get(&format!("/jobs/{id}")).await.body;
    assert!(
        page.contains(&format!("href=\"/submit?from={id}\"")),
        "{page}"
    );
    // The form comes filled in, keeping the upload.
    let form = me.get(&format!("/submit?from={id}")).await.body;
    assert!(
        form.contains(&format!("name=\"from_job\" value=\"{id}\"")),
        "{form}"
    );
    assert!(form.contains("data-kept=\"cube.obj\""), "{form}");
    assert!(
        form.contains("<option value=\"cardstock\" selected"),
        "{form}"
    );
    let multipart = reqwest::multipart::Form::new()
        .part(
            "mesh",
            reqwest::multipart::Part::bytes(Vec::new()).file_name(""),
        )
        .text("from_job", id.to_string())
        .text("sheet", "a3")
        .text("material", "cardstock")
        .text("joint", "glue_tab")
        .text("ribs_x", "0")
        .text("ribs_y", "0")
        .text("ribs_z", "0")
        .text("fit_size", "");
    let r = Browserish::send(
        me.req(reqwest::Method::POST, "/submit")
            .header("origin", &me.origin)
            .multipart(multipart),
    )
    .await;
    assert_eq!(r.status, 303, "{}", r.body);
    let again: i64 = r
        .location
        .strip_prefix("/jobs/")
        .and_then(|n| n.parse().ok())
        .unwrap();
    assert_ne!(again, id);
    let resubmitted = d.client(&ana).job(again).await;
    assert_eq!(
        resubmitted["mesh"]["sha256"], job["mesh"]["sha256"],
        "the same upload"
    );
    assert_eq!(
        resubmitted["settings"]["sheet"], "a3",
        "with the edited settings"
    );
    // Someone else's upload is not theirs to resubmit.
    let bo = Browserish::with_token(&d.base, &d.token("bo", Role::Maker).await);
    assert_eq!(bo.get(&format!("/submit?from={id}")).await.status, 403);
    // Try again as it was: a new job of the same upload and settings.
    let r = me.post(&format!("/jobs/{id}/retry"), &[]).await;
    assert_eq!(r.status, 303, "{}", r.body);
    let retried: i64 = r
        .location
        .strip_prefix("/jobs/")
        .and_then(|n| n.parse().ok())
        .unwrap();
    let retried = d.client(&ana).job(retried).await;
    assert_eq!(retried["mesh"]["sha256"], job["mesh"]["sha256"]);
    assert_eq!(retried["settings"]["sheet"], "a4");
    // Delete: not without the tick, then gone.
    let r = me.post(&format!("/jobs/{id}/delete"), &[]).await;
    assert_eq!(r.status, 422, "{}", r.body);
    assert_eq!(
        d.client(&ana)
            .get(&format!("/api/v1/jobs/{id}"))
            .await
            .status,
        200
    );
    let r = me
        .post(&format!("/jobs/{id}/delete"), &[("confirm", "1")])
        .await;
    assert_eq!((r.status, r.location.as_str()), (303, "/"), "{}", r.body);
    assert_eq!(
        d.client(&ana)
            .get(&format!("/api/v1/jobs/{id}"))
            .await
            .status,
        404
    );
    let _ = d.stop().await;
}

/// A PNG's width and height, from its header.
fn png_size(bytes: &[u8]) -> (u32, u32) {
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "a PNG");
    let w = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    (w, h)
}

/// The queue's rows in the order shown: `(job, state)`.
fn rows(page: &str) -> Vec<(i64, String)> {
    page.split("<tr data-job=\"")
        .skip(1)
        .map(|rest| {
            let id = rest.split('"').next().unwrap().parse().unwrap();
            let state = rest
                .split("data-state=\"")
                .nth(1)
                .and_then(|s| s.split('"').next())
                .unwrap()
                .to_string();
            (id, state)
        })
        .collect()
}

#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_favicon_the_sheets_words_enlarged_previews_and_the_queues_order() {
    let d = TestDaemon::start(Options::default()).await;
    let ana = d.token("ana", Role::Maker).await;
    let olga = d.token("olga", Role::Operator).await;
    let op = Browserish::with_token(&d.base, &olga);
    let api = d.client(&olga);

    // The favicon: served without a cookie, and every page links it.
    for path in ["/favicon.ico", "/dashboard/assets/icon.svg"] {
        let r = Browserish::send(
            Browserish::new(&d.base)
                .req(reqwest::Method::GET, path)
                .header("accept", "image/*"),
        )
        .await;
        assert_eq!(r.status, 200, "{path}");
        assert!(
            r.body.starts_with("<svg") && r.body.contains("</svg>"),
            "{path}: {}",
            r.body
        );
    }
    for path in ["/", "/submit", "/devices", "/login"] {
        let page = op.get(path).await.body;
        assert!(
            page.contains(
                "<link rel=\"icon\" type=\"image/svg+xml\" href=\"/dashboard/assets/icon.svg\">"
            ),
            "{path} links the icon"
        );
    }

    // A cube with one rib: sheet 1 is the skin's chipboard, sheet 2 the rib's cardboard, and the page says so.
    let submit = |settings: &'static str| {
        let c = d.client(&ana);
        async move {
            let r = c
                .submit_mesh("cube.obj", box_obj(40.0, 40.0, 40.0), settings)
                .await;
            assert_eq!(r.status, 202, "{:?}", r.json);
            r.json["id"].as_i64().unwrap()
        }
    };
    let ribbed = submit(r#"{"sheet": "a4", "material": "chipboard", "ribs": [1, 0, 0]}"#).await;
    let job = api.wait_state(ribbed, "ready").await;
    assert_eq!(job["pages"], 2, "{job}");
    let page = op.get(&format!("/jobs/{ribbed}")).await.body;
    assert!(page.contains("Load an A4 sheet of chipboard"), "{page}");
    assert!(
        page.contains("data-sheet=\"2\" data-material=\"cardboard\""),
        "{page}"
    );
    let r = api
        .post(
            &format!("/api/v1/jobs/{ribbed}/cut"),
            json!({"device": "sim-a", "material_loaded": true}),
        )
        .await;
    assert!(r.status == 200 || r.status == 202, "{:?}", r.json);
    let start = std::time::Instant::now();
    while api.job(ribbed).await["pages_cut"] != 1 || api.job(ribbed).await["state"] == "cutting" {
        assert!(start.elapsed() < std::time::Duration::from_secs(60));
        tokio::time::sleep(std::time::Duration::from_millis(100)).await;
    }
    let page = op.get(&format!("/jobs/{ribbed}")).await.body;
    assert!(
        page.contains("Sheet <strong>2</strong> of 2 is next. <strong class=\"load\">Load an A4 sheet of cardboard</strong>"),
        "the rib sheet is loaded with the rib's material: {page}"
    );
    assert!(
        !page.contains("Load a a4") && !page.contains("sheet of kraft"),
        "{page}"
    );
    assert!(
        page.contains("the cardboard preset"),
        "and its cutter settings: {page}"
    );

    // Each preview links to an enlarged one, drawn at a higher resolution.
    assert!(
        page.contains(&format!("href=\"/jobs/{ribbed}/sheets/1?large=1\"")),
        "{page}"
    );
    let png = |path: String| {
        let r = op.req(reqwest::Method::GET, &path);
        async move {
            let resp = r.send().await.unwrap();
            assert_eq!(resp.status(), 200, "{path}");
            resp.bytes().await.unwrap().to_vec()
        }
    };
    let small = png_size(&png(format!("/jobs/{ribbed}/sheets/1")).await);
    let large = png_size(&png(format!("/jobs/{ribbed}/sheets/1?large=1")).await);
    assert!(
        large.0 >= small.0 * 2 && large.1 >= small.1 * 2,
        "the enlarged preview is {large:?}, the preview {small:?}"
    );
    assert!(
        (large.0 as f64 / large.1 as f64 - 210.0 / 297.0).abs() < 0.01,
        "an A4 sheet: {large:?}"
    );

    // The queue: the jobs still to do first, newest first, then the finished ones (failed, cancelled, done),
    // newest first, each group apart.
    let failed = submit(r#"{"sheet": "a4", "fit_size": 2000, "ribs": [0, 0, 0]}"#).await;
    api.wait_state(failed, "failed").await;
    let cancelled = submit(r#"{"sheet": "a4", "ribs": [0, 0, 0]}"#).await;
    api.wait_state(cancelled, "ready").await;
    let r = api
        .post(
            &format!("/api/v1/jobs/{cancelled}/cancel"),
            json!({"reason": "no"}),
        )
        .await;
    assert!(r.status == 200 || r.status == 202, "{:?}", r.json);
    api.wait_state(cancelled, "cancelled").await;
    let newest = submit(r#"{"sheet": "a4", "ribs": [0, 0, 0]}"#).await;
    api.wait_state(newest, "ready").await;
    let failed_again = submit(r#"{"sheet": "a4", "fit_size": 3000, "ribs": [0, 0, 0]}"#).await;
    api.wait_state(failed_again, "failed").await;
    let shown = rows(&op.get("/").await.body);
    assert_eq!(
        shown,
        vec![
            (newest, "ready".to_string()),
            (ribbed, "ready".to_string()),
            (failed_again, "failed".to_string()),
            (cancelled, "cancelled".to_string()),
            (failed, "failed".to_string()),
        ],
        "open jobs newest first, then the finished ones newest first"
    );
}
