//! Daemon load: 200 job submissions from 20 concurrent clients while generation runs; prints every latency's
//! count, errors and p50/p95/p99/max.
//!
//! Run it in release: `cargo run --release -p foldmold-tests --bin load [-- --clients 20 --jobs 200]`.
//!
//! The daemon runs in this process on a runtime of its own (multi-threaded, as `foldmold serve` builds it) with a
//! temporary data directory, the default configuration (one generation worker, one simulated cutter) and one
//! maker token per client. The clients run on a second, single-threaded runtime; each submits its share of small
//! box meshes (each a different file, so every upload is stored and fsynced) one after the other, with a
//! multipart upload as a browser sends it. Before the clients start, a large sphere is submitted so that
//! generation runs during the whole measurement (and every small job is generated after it).

/// The `foldmold` binary's allocator: the daemon here is the one `foldmold serve` runs.
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

use foldmold_daemon::model::Role;
use foldmold_daemon::Config;
use std::time::{Duration, Instant};

struct Args {
    clients: usize,
    jobs: usize,
    /// Submit the sphere that keeps generation busy (`--no-generation` leaves it out, for comparison).
    generation: bool,
    /// Send `GET /api/v1/me` (token check only) instead of submissions: the floor of the HTTP stack here.
    floor: bool,
}

fn args() -> Args {
    let mut a = Args {
        clients: 20,
        jobs: 200,
        generation: true,
        floor: false,
    };
    let argv: Vec<String> = std::env::args().skip(1).collect();
    let mut it = argv.iter();
    while let Some(k) = it.next() {
        if k == "--no-generation" {
            a.generation = false;
            continue;
        }
        if k == "--floor" {
            a.floor = true;
            continue;
        }
        let v = it.next().and_then(|v| v.parse().ok());
        match (k.as_str(), v) {
            ("--clients", Some(v)) => a.clients = v,
            ("--jobs", Some(v)) => a.jobs = v,
            _ => {
                eprintln!("usage: load [--clients N] [--jobs N] [--no-generation] [--floor]");
                std::process::exit(2);
            }
        }
    }
    a
}

fn sphere_obj(rings: usize, segments: usize) -> Vec<u8> {
    let mut s = String::new();
    for i in 0..=rings {
        let t = std::f64::consts::PI * i as f64 / rings as f64;
        for j in 0..segments {
            let p = 2.0 * std::f64::consts::PI * j as f64 / segments as f64;
            s.push_str(&format!(
                "v {:.5} {:.5} {:.5}\n",
                50.0 * t.sin() * p.cos(),
                50.0 * t.sin() * p.sin(),
                50.0 * t.cos()
            ));
        }
    }
    let at = |i: usize, j: usize| i * segments + j % segments + 1;
    for i in 0..rings {
        for j in 0..segments {
            let (a, b, c, d) = (at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j));
            s.push_str(&format!("f {a} {b} {c}\nf {a} {c} {d}\n"));
        }
    }
    s.into_bytes()
}

fn percentile(sorted: &[Duration], p: f64) -> Duration {
    if sorted.is_empty() {
        return Duration::ZERO;
    }
    let rank = ((p / 100.0) * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

async fn submit(
    http: &reqwest::Client,
    base: &str,
    token: &str,
    name: String,
    bytes: Vec<u8>,
) -> Result<(), String> {
    let form = reqwest::multipart::Form::new()
        .part(
            "mesh",
            reqwest::multipart::Part::bytes(bytes).file_name(name),
        )
        .text("settings", "{\"fit_size\": 60}");
    let resp = http
        .post(format!("{base}/api/v1/jobs"))
        .bearer_auth(token)
        .multipart(form)
        .send()
        .await
        .map_err(|e| e.to_string())?;
    let status = resp.status();
    let body = resp.bytes().await.map_err(|e| e.to_string())?;
    if status.as_u16() == 202 {
        Ok(())
    } else {
        Err(format!("{status}: {}", String::from_utf8_lossy(&body)))
    }
}

async fn me(http: &reqwest::Client, base: &str, token: &str) -> Result<(), String> {
    let resp = http
        .get(format!("{base}/api/v1/me"))
        .bearer_auth(token)
        .send()
        .await
        .map_err(|e| e.to_string())?;
    let status = resp.status();
    resp.bytes().await.map_err(|e| e.to_string())?;
    if status.as_u16() == 200 {
        Ok(())
    } else {
        Err(status.to_string())
    }
}

fn main() {
    let args = args();
    let dir = tempfile::tempdir().expect("temp dir");
    let mut config = Config::from_toml("").expect("default configuration");
    config.data_dir = dir.path().to_path_buf();
    config.generator = Some(foldmold_tests::generator());

    // The daemon, on its own runtime as `foldmold serve` runs it.
    let daemon_rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("daemon runtime");
    let listener = daemon_rt
        .block_on(tokio::net::TcpListener::bind("127.0.0.1:0"))
        .expect("bind");
    let base = format!("http://{}", listener.local_addr().expect("addr"));
    let (stop_tx, stop_rx) = tokio::sync::oneshot::channel::<()>();
    let served = daemon_rt.spawn(foldmold_daemon::serve(listener, config, async move {
        let _ = stop_rx.await;
    }));

    let clients_rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .expect("client runtime");
    let dir_path = dir.path().to_path_buf();
    let report = clients_rt.block_on(async move {
        foldmold_tests::wait_healthy(&base).await;
        let mut tokens = Vec::new();
        for i in 0..args.clients {
            tokens.push(foldmold_tests::make_token(&dir_path, &format!("maker{i:02}"), Role::Maker).await);
        }
        let http = reqwest::Client::new();
        // Keep generation busy for the whole run.
        if args.generation {
            let heavy = submit(&http, &base, &tokens[0], "sphere.obj".into(), sphere_obj(60, 120)).await;
            assert!(heavy.is_ok(), "the sphere was refused: {heavy:?}");
        }
        let status = |state: &'static str| {
            let (http, base, token) = (http.clone(), base.clone(), tokens[0].clone());
            async move {
                let v: serde_json::Value = http
                    .get(format!("{base}/api/v1/jobs?state={state}&limit=1"))
                    .bearer_auth(&token)
                    .send()
                    .await
                    .ok()?
                    .json()
                    .await
                    .ok()?;
                v["total"].as_i64()
            }
        };
        let wait = Instant::now();
        while args.generation
            && status("generating").await != Some(1)
            && wait.elapsed() < Duration::from_secs(10)
        {
            tokio::time::sleep(Duration::from_millis(10)).await;
        }
        let generating_at_start = status("generating").await;

        let started = Instant::now();
        let mut tasks = Vec::new();
        let floor = args.floor;
        for (c, token) in tokens.iter().enumerate() {
            let (http, base, token) = (http.clone(), base.clone(), token.clone());
            let share = args.jobs / args.clients + usize::from(c < args.jobs % args.clients);
            tasks.push(tokio::spawn(async move {
                let mut out = Vec::new();
                for k in 0..share {
                    let mut mesh = foldmold_tests::box_obj(20.0 + c as f64, 15.0 + k as f64, 10.0);
                    mesh.extend_from_slice(format!("# client {c} job {k}\n").as_bytes());
                    let t = Instant::now();
                    let r = if floor {
                        me(&http, &base, &token).await
                    } else {
                        submit(&http, &base, &token, format!("box-{c}-{k}.obj"), mesh).await
                    };
                    out.push((t.elapsed(), r));
                }
                out
            }));
        }
        let mut latencies = Vec::new();
        let mut firsts = Vec::new();
        let mut errors = Vec::new();
        for t in tasks {
            for (k, (d, r)) in t.await.expect("client task").into_iter().enumerate() {
                latencies.push(d);
                if k == 0 {
                    firsts.push(d);
                }
                if let Err(e) = r {
                    errors.push(e);
                }
            }
        }
        let wall = started.elapsed();
        let generating_at_end = status("generating").await;
        let ready = status("ready").await;
        latencies.sort();
        let ms = |d: Duration| d.as_secs_f64() * 1000.0;
        let mut text = format!(
            "{} {} from {} clients in {:.2} s ({:.0}/s): {} errors; latency ms p50 {:.1}, p95 {:.1}, p99 {:.1}, \
             max {:.1}; generating at start {:?}, at end {:?}, ready at end {:?}",
            latencies.len(),
            if args.floor { "GET /api/v1/me" } else { "submissions" },
            args.clients,
            wall.as_secs_f64(),
            latencies.len() as f64 / wall.as_secs_f64(),
            errors.len(),
            ms(percentile(&latencies, 50.0)),
            ms(percentile(&latencies, 95.0)),
            ms(percentile(&latencies, 99.0)),
            ms(latencies.last().copied().unwrap_or_default()),
            generating_at_start,
            generating_at_end,
            ready,
        );
        firsts.sort();
        text.push_str(&format!(
            "\n  each client's first submission (new connection): p50 {:.1} ms, max {:.1} ms",
            ms(percentile(&firsts, 50.0)),
            ms(firsts.last().copied().unwrap_or_default())
        ));
        for e in errors.iter().take(5) {
            text.push_str(&format!("\n  error: {e}"));
        }
        (text, errors.is_empty())
    });
    let _ = stop_tx.send(());
    let _ =
        daemon_rt.block_on(async { tokio::time::timeout(Duration::from_secs(10), served).await });
    println!("{}", report.0);
    // A generation may still run on a blocking thread: do not wait for it.
    daemon_rt.shutdown_timeout(Duration::from_millis(100));
    std::process::exit(if report.1 { 0 } else { 1 });
}
