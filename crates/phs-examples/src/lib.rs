//! phs-examples
