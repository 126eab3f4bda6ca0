//! The CPU features the simulation kernels use on this machine.
//!
//! The banded solves, the pair-diagonal products and the controller's dense products pick AVX / FMA
//! kernels at run time when the CPU has them. The FMA kernels round differently from the
//! portable ones, so closed-loop trajectories are bit-identical only between machines that
//! report the same string here.

/// `"x86_64+avx+fma"`, `"x86_64+avx"`, `"x86_64"` (SSE2 kernels) or the target architecture
/// (portable kernels).
pub fn kernel_features() -> String {
    #[cfg(target_arch = "x86_64")]
    {
        let mut s = String::from("x86_64");
        if std::arch::is_x86_feature_detected!("avx") {
            s.push_str("+avx");
            if std::arch::is_x86_feature_detected!("fma") {
                s.push_str("+fma");
            }
        }
        s
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        std::env::consts::ARCH.to_string()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn names_the_architecture() {
        let f = super::kernel_features();
        assert!(f.starts_with(std::env::consts::ARCH), "{f}");
        #[cfg(target_arch = "x86_64")]
        assert_eq!(
            f.contains("+fma"),
            std::arch::is_x86_feature_detected!("avx")
                && std::arch::is_x86_feature_detected!("fma")
        );
    }
}
