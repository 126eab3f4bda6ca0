//! phs-lmi
