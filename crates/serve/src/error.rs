//! API errors: every failure is a JSON body `{"error": "..."}` with an HTTP status.

use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use serde::Serialize;

/// An error answered to a client: a status code and a one-line message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ApiError {
    /// HTTP status.
    pub status: StatusCode,
    /// One line saying what is wrong and, where possible, what to do.
    pub message: String,
}

impl ApiError {
    /// An error with `status`.
    pub fn new(status: StatusCode, message: impl Into<String>) -> Self {
        let message: String = message.into();
        Self {
            status,
            message: message.replace('\n', " "),
        }
    }
    /// 400: the request is malformed or names something invalid.
    pub fn bad(message: impl Into<String>) -> Self {
        Self::new(StatusCode::BAD_REQUEST, message)
    }
    /// 404.
    pub fn not_found(message: impl Into<String>) -> Self {
        Self::new(StatusCode::NOT_FOUND, message)
    }
    /// 409: the session is not in a state where this can be done.
    pub fn conflict(message: impl Into<String>) -> Self {
        Self::new(StatusCode::CONFLICT, message)
    }
    /// 403: a path outside the working directory.
    pub fn forbidden(message: impl Into<String>) -> Self {
        Self::new(StatusCode::FORBIDDEN, message)
    }
    /// 500.
    pub fn internal(message: impl Into<String>) -> Self {
        Self::new(StatusCode::INTERNAL_SERVER_ERROR, message)
    }
    /// 422: valid JSON, but the pipeline rejects the input (a spec value, an image, a model).
    pub fn unprocessable(message: impl Into<String>) -> Self {
        Self::new(StatusCode::UNPROCESSABLE_ENTITY, message)
    }
}

impl std::fmt::Display for ApiError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} {}", self.status.as_u16(), self.message)
    }
}

impl std::error::Error for ApiError {}

impl From<eyeforge_pipeline::Error> for ApiError {
    fn from(e: eyeforge_pipeline::Error) -> Self {
        use eyeforge_pipeline::Error as E;
        match &e {
            E::Image(eyeforge_pipeline::imageio::ImageError::TooLarge { .. }) => {
                Self::new(StatusCode::PAYLOAD_TOO_LARGE, e.to_string())
            }
            E::Cancelled => Self::conflict("cancelled"),
            // The pipeline's own split: a failed write or a mesher bug is the server's.
            _ if !e.is_bad_input() => Self::internal(e.to_string()),
            _ => Self::unprocessable(e.to_string()),
        }
    }
}

impl From<eyeforge_pipeline::imageio::ImageError> for ApiError {
    fn from(e: eyeforge_pipeline::imageio::ImageError) -> Self {
        eyeforge_pipeline::Error::Image(e).into()
    }
}

/// The JSON body of every error reply (`components/schemas/Error` of `assets/openapi.json`).
#[derive(Clone, Debug, Serialize)]
pub struct ErrorBody {
    /// What is wrong, one line.
    pub error: String,
    /// The HTTP status again, for clients that see only the body.
    pub status: u16,
}

impl IntoResponse for ApiError {
    fn into_response(self) -> Response {
        let body = ErrorBody {
            error: self.message,
            status: self.status.as_u16(),
        };
        (self.status, axum::Json(body)).into_response()
    }
}

/// Result of an API operation.
pub type ApiResult<T> = Result<T, ApiError>;
