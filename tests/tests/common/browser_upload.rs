//! A multipart upload sent the way a browser sends it: the whole body first, then the answer is read. A server
//! that answers and closes before reading the body makes the browser's writes fail and it shows a reset
//! connection instead of the answer; this client reports that as an error too.

use std::io::{Read, Write};

/// What a browser-like upload got: the status and the body of the answer.
#[derive(Debug)]
pub struct Answer {
    /// HTTP status.
    pub status: u16,
    /// The body (after the headers).
    pub body: String,
}

/// POSTs a multipart form with one file part `mesh` (`file_name`, `bytes`) and text fields to `base` + `path`,
/// with extra header lines (`Cookie: ...`), on a blocking thread: the whole request is written before anything is
/// read. A write or read error (the connection reset under the upload) is the `Err`.
pub async fn post_form(
    base: &str,
    path: &str,
    headers: &[String],
    file_name: &str,
    bytes: Vec<u8>,
    fields: &[(&str, &str)],
) -> std::io::Result<Answer> {
    let addr = base.trim_start_matches("http://").to_string();
    let boundary = "foldmold-browser-upload-7d2a";
    let mut body = Vec::with_capacity(bytes.len() + 4096);
    for (name, value) in fields {
        body.extend_from_slice(
            format!(
                "--{boundary}\r\nContent-Disposition: form-data; name=\"{name}\"\r\n\r\n{value}\r\n"
            )
            .as_bytes(),
        );
    }
    body.extend_from_slice(
        format!(
            "--{boundary}\r\nContent-Disposition: form-data; name=\"mesh\"; filename=\"{file_name}\"\r\n\
             Content-Type: application/octet-stream\r\n\r\n"
        )
        .as_bytes(),
    );
    body.extend_from_slice(&bytes);
    body.extend_from_slice(format!("\r\n--{boundary}--\r\n").as_bytes());
    let mut head = format!(
        "POST {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: multipart/form-data; boundary={boundary}\r\n\
         Content-Length: {}\r\nConnection: close\r\n",
        body.len()
    );
    for h in headers {
        head.push_str(h);
        head.push_str("\r\n");
    }
    head.push_str("\r\n");
    tokio::task::spawn_blocking(move || {
        let mut stream = std::net::TcpStream::connect(&addr)?;
        stream.set_read_timeout(Some(std::time::Duration::from_secs(30)))?;
        stream.write_all(head.as_bytes())?;
        stream.write_all(&body)?;
        stream.flush()?;
        let mut answer = Vec::new();
        stream.read_to_end(&mut answer)?;
        let text = String::from_utf8_lossy(&answer).to_string();
        let status = text
            .split_whitespace()
            .nth(1)
            .and_then(|s| s.parse().ok())
            .unwrap_or(0);
        let body = text
            .split_once("\r\n\r\n")
            .map(|(_, b)| b.to_string())
            .unwrap_or_default();
        Ok(Answer { status, body })
    })
    .await
    .expect("upload thread")
}
