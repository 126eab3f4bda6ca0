//! phs-discretize
