//! Throwaway PostgreSQL databases for tests: each test makes its own (random name) on the server named by
//! `FOLDMOLD_TEST_POSTGRES` and drops it when done, so tests run in parallel.
//!
//! When the variable is unset, [`TestDatabase::create`] answers `None` after printing that the test was skipped,
//! unless `CI` is set: then it panics, so a CI run without its PostgreSQL server fails instead of passing quietly.

use sqlx::postgres::PgConnectOptions;
use sqlx::{ConnectOptions, Connection};

use std::str::FromStr;

/// The variable naming the test server, e.g. `postgres://foldmold:foldmold@127.0.0.1:5432/postgres`.
pub const ENV: &str = "FOLDMOLD_TEST_POSTGRES";

/// A database made for one test, dropped (with its connections) when this is dropped.
#[derive(Debug)]
pub struct TestDatabase {
    server: String,
    name: String,
    /// The URL of the new database.
    pub url: String,
}

impl TestDatabase {
    /// Makes a new empty database; `None` (test skipped) when `FOLDMOLD_TEST_POSTGRES` is unset outside CI.
    ///
    /// # Panics
    /// When the variable is unset and `CI` is set, or the server cannot be reached: a test must not pass
    /// without having run.
    pub async fn create(test: &str) -> Option<TestDatabase> {
        let Ok(server) = std::env::var(ENV) else {
            if std::env::var_os("CI").is_some() {
                panic!(
                    "{test}: {ENV} is not set, and CI is: PostgreSQL tests must run in CI. Start a server and set \
                     {ENV}=postgres://USER:PASSWORD@127.0.0.1:5432/postgres (.ci/run does both)"
                );
            }
            eprintln!("{test}: skipped on PostgreSQL ({ENV} is not set)");
            return None;
        };
        let mut bytes = [0u8; 6];
        rand::RngCore::fill_bytes(&mut rand::rng(), &mut bytes);
        let name = format!("foldmold_test_{}", hex::encode(bytes));
        let options = PgConnectOptions::from_str(&server)
            .unwrap_or_else(|e| panic!("{ENV} is not a PostgreSQL URL: {e}"));
        let mut conn = options
            .connect()
            .await
            .unwrap_or_else(|e| panic!("cannot reach the test PostgreSQL server ({ENV}): {e}"));
        sqlx::query(&format!("CREATE DATABASE {name}"))
            .execute(&mut conn)
            .await
            .unwrap_or_else(|e| {
                panic!("cannot create a test database (does the role have CREATEDB?): {e}")
            });
        let _ = conn.close().await;
        let url = with_database(&server, &name);
        Some(TestDatabase { server, name, url })
    }
}

/// The server URL with its database (the path) replaced by `name`, query kept.
fn with_database(server: &str, name: &str) -> String {
    let (base, query) = match server.split_once('?') {
        Some((b, q)) => (b, Some(q)),
        None => (server, None),
    };
    let after_scheme = base.find("://").map_or(0, |i| i + 3);
    let host_end = base[after_scheme..]
        .find('/')
        .map_or(base.len(), |i| after_scheme + i);
    let mut url = format!("{}/{name}", &base[..host_end]);
    if let Some(q) = query {
        url.push('?');
        url.push_str(q);
    }
    url
}

impl Drop for TestDatabase {
    fn drop(&mut self) {
        let (server, name) = (self.server.clone(), self.name.clone());
        // A thread of its own: Drop may run inside (or outside) a runtime, and dropping needs one.
        let dropped = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()
                .map_err(|e| e.to_string())?;
            rt.block_on(async move {
                let options = PgConnectOptions::from_str(&server).map_err(|e| e.to_string())?;
                let mut conn = options.connect().await.map_err(|e| e.to_string())?;
                sqlx::query(&format!("DROP DATABASE IF EXISTS {name} WITH (FORCE)"))
                    .execute(&mut conn)
                    .await
                    .map_err(|e| e.to_string())?;
                let _ = conn.close().await;
                Ok::<_, String>(())
            })
        })
        .join();
        if let Ok(Err(e)) = dropped {
            eprintln!("could not drop the test database {}: {e}", self.name);
        }
    }
}
