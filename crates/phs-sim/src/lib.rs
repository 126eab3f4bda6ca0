//! phs-sim
