//! The daemon's errors. Each says what is wrong and what to do; `api::error` maps them to HTTP statuses.

use crate::store::StoreError;

/// Why a request could not be done.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The request is malformed (not multipart, not JSON, a missing part).
    #[error("{0}")]
    BadRequest(String),
    /// No valid token.
    #[error("send a valid token as `Authorization: Bearer TOKEN` (make one with `foldmold token create`)")]
    Unauthorized,
    /// The person's role does not allow it.
    #[error("{0}")]
    Forbidden(String),
    /// No such thing.
    #[error("{0}")]
    NotFound(String),
    /// The job or device is not in a state that allows it.
    #[error("{0}")]
    Conflict(String),
    /// An upload over the person's limit.
    #[error("{0}")]
    TooLarge(String),
    /// A body of a type the endpoint does not take.
    #[error("{0}")]
    UnsupportedMediaType(String),
    /// A field with a bad value.
    #[error("{message}")]
    Invalid {
        /// The field's name.
        field: String,
        /// What is wrong and what is allowed.
        message: String,
    },
    /// Over the person's queued-jobs limit.
    #[error("{0}")]
    TooMany(String),
    /// The device is offline or in error.
    #[error("{0}")]
    DeviceUnavailable(String),
    /// Too many requests at once for the daemon.
    #[error("{0}")]
    Busy(String),
    /// A fault of the daemon (database, disk), not of the request.
    #[error("{0}")]
    Internal(String),
}

impl Error {
    /// A field with a bad value.
    pub fn invalid(field: &str, message: impl Into<String>) -> Error {
        // Both may quote the request (an unknown part's name, a number as long as the file): excerpts only.
        Error::Invalid {
            field: crate::limits::excerpt_to(field, 100),
            message: crate::limits::excerpt(&message.into()),
        }
    }
}

impl From<StoreError> for Error {
    fn from(e: StoreError) -> Self {
        match e {
            StoreError::NoJob(id) => Error::NotFound(format!("there is no job {id}")),
            StoreError::Conflict { .. } => Error::Conflict(e.to_string()),
            StoreError::PersonExists(_) => Error::Conflict(e.to_string()),
            StoreError::TooManyJobs { .. } => Error::TooMany(e.to_string()),
            other => Error::Internal(other.to_string()),
        }
    }
}

impl From<std::io::Error> for Error {
    fn from(e: std::io::Error) -> Self {
        Error::Internal(format!("file error: {e}"))
    }
}
