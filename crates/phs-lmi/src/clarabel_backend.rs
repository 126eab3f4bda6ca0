//! clarabel_backend
