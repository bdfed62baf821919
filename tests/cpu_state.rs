//! The vector registers' state after faer's dense kernels.
//!
//! faer's x86 matrix products run hand-written AVX kernels from inline
//! assembly; if they return with the upper halves of the vector registers
//! in use, every SSE-encoded instruction the thread runs afterwards (libm's
//! trigonometry, hypot and pow, called at every speed and time step) pays
//! the AVX-SSE transition penalty, and threads spawned from it inherit the
//! state. vendor/private-gemm-x86 adds the `vzeroupper` the kernels lack.
//! The check reads the processor's own record of which state components
//! are in use (XGETBV with ECX = 1, XINUSE; Intel SDM vol. 1, 13.6).

#[cfg(target_arch = "x86_64")]
mod x86 {
    use std::arch::x86_64::{__cpuid_count, _xgetbv};

    /// XINUSE bit 2: the upper halves of YMM0-15; bit 6: the upper
    /// 256 bits of ZMM0-15. Both are what `vzeroupper` clears.
    const UPPER: u64 = (1 << 2) | (1 << 6);

    /// XINUSE, where the processor reports it.
    fn in_use() -> Option<u64> {
        let leaf1 = __cpuid_count(1, 0);
        let osxsave = leaf1.ecx & (1 << 27) != 0;
        let avx = leaf1.ecx & (1 << 28) != 0;
        if !(osxsave && avx) {
            return None;
        }
        let xsave = __cpuid_count(0xd, 1);
        if xsave.eax & (1 << 2) == 0 {
            return None;
        }
        Some(unsafe { read() })
    }

    #[target_feature(enable = "xsave")]
    unsafe fn read() -> u64 {
        _xgetbv(1)
    }

    #[target_feature(enable = "avx")]
    unsafe fn dirty_upper() {
        std::arch::asm!("vpcmpeqd ymm0, ymm0, ymm0", out("ymm0") _);
    }

    #[target_feature(enable = "avx")]
    unsafe fn clean_upper() {
        std::arch::asm!("vzeroupper");
    }

    // Truth: the processor's XINUSE record. First the probe itself: an
    // all-ones YMM register sets the upper-state bit and `vzeroupper`
    // clears it (so the check below can fail); then lp_rotor's model and
    // its dense modal basis (faer's eigen-solution and products, the calls
    // that left the state dirty before the patch), a Campbell diagram and a
    // dense complex LU leave it clear.
    #[test]
    fn dense_kernels_leave_the_upper_vector_state_clean() {
        if in_use().is_none() {
            eprintln!("XINUSE not reported by this processor: nothing to check");
            return;
        }
        unsafe { dirty_upper() };
        let dirty = in_use().unwrap();
        unsafe { clean_upper() };
        let clean = in_use().unwrap();
        assert_ne!(
            dirty & UPPER,
            0,
            "an all-ones YMM register not seen as in use"
        );
        assert_eq!(clean & UPPER, 0, "vzeroupper did not clear the upper state");

        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("problems/lp_rotor.toml");
        let p = samd_opt::input::Problem::from_file(&path).unwrap();
        let b = samd_opt::study::build(&p).unwrap();
        let cutoff = Some(2.0 * std::f64::consts::PI * samd_opt::study::MODAL_CUTOFF_HZ);
        let sys =
            samd_opt::analysis::LinearSystem::with_cutoff(b.model.clone(), vec![], cutoff).unwrap();
        let after = in_use().unwrap();
        assert_eq!(
            after & UPPER,
            0,
            "the dense modal basis left the upper vector state in use (XINUSE {after:#x})"
        );
        // the other dense kernels of a run on this thread: a Campbell
        // diagram (eigen-solutions, products) and the full complex
        // system's dense LU
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let speeds: Vec<f64> = (0..5).map(|k| 200.0 * k as f64).collect();
        let campbell_state = pool.install(|| {
            samd_opt::analysis::campbell::campbell(&sys, &speeds, Default::default()).unwrap();
            in_use().unwrap()
        });
        let mut general = sys.clone();
        general.harmonic = samd_opt::analysis::unbalance::HarmonicSolver::General;
        samd_opt::analysis::unbalance::response_at(&general, &p.cases, 300.0).unwrap();
        let lu_state = in_use().unwrap();
        assert_eq!(
            campbell_state & UPPER,
            0,
            "Campbell diagram: XINUSE {campbell_state:#x}"
        );
        assert_eq!(
            lu_state & UPPER,
            0,
            "dense complex LU: XINUSE {lu_state:#x}"
        );
    }
}
