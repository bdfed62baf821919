//! Set-up shared by the profiling examples: lp_rotor's problem, its
//! optimiser (evaluator and design specification) and the hand design.

use samd_opt::damper::DamperDesign;
use samd_opt::input::Problem;
use samd_opt::optimise::evaluator::Evaluator;
use samd_opt::optimise::spec::DesignSpec;

/// lp_rotor as `run` optimises it: the problem, the evaluator, the design
/// specification and the paper's hand design.
pub fn lp_rotor_optimiser() -> (Problem, Evaluator, DesignSpec, Vec<DamperDesign>) {
    let p = Problem::from_file(std::path::Path::new("problems/lp_rotor.toml")).unwrap();
    let b = samd_opt::study::build(&p).unwrap();
    let base = samd_opt::study::base_system(&b).unwrap();
    let (ev, spec) = samd_opt::study::optimisation::optimiser_setup(&p, &b, &base)
        .unwrap()
        .unwrap();
    let hand: Vec<_> = p.dampers.iter().map(|d| d.hand.unwrap()).collect();
    (p, ev, spec, hand)
}
