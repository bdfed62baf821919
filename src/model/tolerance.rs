//! Manufacturing tolerances of a rotor and its dampers: which parameters
//! scatter, over which range and with which distribution; their scenarios
//! (one factor per parameter and item, 1 at the nominal rotor) and how a
//! scenario changes the model and the damper designs.
//!
//! Draws are counter-based: sample `i` of seed `s` comes from its own
//! SplitMix64 stream seeded from `(s, i)`, so a sample's parameters do not
//! depend on which thread draws it or in which order.

use super::{Model, Point};
use serde::Serialize;

/// A parameter that scatters, as a factor on its nominal value.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Parameter {
    /// A support's spring to the casing (both axes).
    SupportStiffness,
    /// A support's mass.
    SupportMass,
    /// A support's viscous damping to the casing.
    SupportDamping,
    /// A bearing's linear (linearised Hertz, or given) stiffness.
    BearingStiffness,
    /// A disk's mass eccentricity.
    Eccentricity,
    /// A damper's mechanical spring k_m (manufacturing).
    DamperKm,
    /// A damper's air gap G (manufacturing).
    DamperGap,
    /// A damper's circuit resistance R (manufacturing, temperature).
    DamperResistance,
}

impl Parameter {
    /// Every parameter, in the order of the names.
    pub const ALL: [Parameter; 8] = [
        Parameter::SupportStiffness,
        Parameter::SupportMass,
        Parameter::SupportDamping,
        Parameter::BearingStiffness,
        Parameter::Eccentricity,
        Parameter::DamperKm,
        Parameter::DamperGap,
        Parameter::DamperResistance,
    ];

    /// The name in problem files and reports.
    pub fn name(self) -> &'static str {
        match self {
            Parameter::SupportStiffness => "support_stiffness",
            Parameter::SupportMass => "support_mass",
            Parameter::SupportDamping => "support_damping",
            Parameter::BearingStiffness => "bearing_stiffness",
            Parameter::Eccentricity => "eccentricity",
            Parameter::DamperKm => "damper_k_m",
            Parameter::DamperGap => "damper_gap",
            Parameter::DamperResistance => "damper_resistance",
        }
    }

    /// The parameter of a name.
    pub fn from_name(name: &str) -> Option<Parameter> {
        Self::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Whether it scatters a damper (as built) rather than the rotor.
    pub fn is_damper_side(self) -> bool {
        matches!(
            self,
            Parameter::DamperKm | Parameter::DamperGap | Parameter::DamperResistance
        )
    }
}

/// How a factor is distributed over its range.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Distribution {
    /// Uniform over the range.
    Uniform,
    /// Normal about 1 with this standard deviation (of the factor),
    /// truncated to the range.
    Normal {
        /// Standard deviation of the factor.
        sigma: f64,
    },
}

/// One tolerance: a parameter of some items, each item's factor drawn
/// independently from the same distribution over `[low, high]`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tolerance {
    /// The parameter.
    pub parameter: Parameter,
    /// The items (support, model bearing, disk or damper indices).
    pub items: Vec<usize>,
    /// Their names, for reports.
    pub item_names: Vec<String>,
    /// Smallest factor (e.g. 0.9 for -10 %).
    pub low: f64,
    /// Largest factor.
    pub high: f64,
    /// The distribution over `[low, high]`.
    pub distribution: Distribution,
}

/// One factor per coordinate (per tolerance and item, in order).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario(pub Vec<f64>);

/// Every tolerance of a problem.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct Tolerances(pub Vec<Tolerance>);

impl Tolerances {
    /// `(tolerance, item)` of each coordinate.
    pub fn coordinates(&self) -> impl Iterator<Item = (&Tolerance, usize)> {
        self.0
            .iter()
            .flat_map(|t| t.items.iter().map(move |&i| (t, i)))
    }

    /// Number of coordinates of a scenario.
    pub fn dim(&self) -> usize {
        self.0.iter().map(|t| t.items.len()).sum()
    }

    /// `parameter:item` of each coordinate.
    pub fn coordinate_names(&self) -> Vec<String> {
        self.0
            .iter()
            .flat_map(|t| {
                t.item_names
                    .iter()
                    .map(move |n| format!("{}:{n}", t.parameter.name()))
            })
            .collect()
    }

    /// The nominal rotor: every factor 1.
    pub fn nominal(&self) -> Scenario {
        Scenario(vec![1.0; self.dim()])
    }

    /// Whether no tolerance has a range (every scenario is the nominal one).
    pub fn is_empty(&self) -> bool {
        self.dim() == 0
    }

    /// Sample `index` of the tolerance distributions for `seed`.
    pub fn sample(&self, seed: u64, index: u64) -> Scenario {
        let mut g = SplitMix64::stream(seed, index);
        Scenario(
            self.coordinates()
                .map(|(t, _)| match t.distribution {
                    Distribution::Uniform => t.low + (t.high - t.low) * g.next_f64(),
                    Distribution::Normal { sigma } => g.truncated_normal(1.0, sigma, t.low, t.high),
                })
                .collect(),
        )
    }

    /// Scenario `index` of the worst-case search for `seed`: uniform in the
    /// tolerance box for even indices, a random corner of it for odd ones
    /// (the box's worst point is often a corner, never outside it).
    pub fn search_point(&self, seed: u64, index: u64) -> Scenario {
        let mut g = SplitMix64::stream(seed ^ 0x5EA7_C4ED_0000_0000, index);
        Scenario(
            self.coordinates()
                .map(|(t, _)| {
                    let u = g.next_f64();
                    if index.is_multiple_of(2) {
                        t.low + (t.high - t.low) * u
                    } else if u < 0.5 {
                        t.low
                    } else {
                        t.high
                    }
                })
                .collect(),
        )
    }

    /// The corner with coordinate `k` at its high end where `high[k]`.
    pub fn corner(&self, high: &[bool]) -> Scenario {
        Scenario(
            self.coordinates()
                .zip(high)
                .map(|((t, _), &h)| if h { t.high } else { t.low })
                .collect(),
        )
    }

    /// The scenario with coordinate `k` at `factor`, the rest nominal.
    pub fn axis(&self, k: usize, factor: f64) -> Scenario {
        let mut s = self.nominal();
        s.0[k] = factor;
        s
    }

    /// The ends `(low, high)` of each coordinate.
    pub fn ends(&self) -> Vec<(f64, f64)> {
        self.coordinates().map(|(t, _)| (t.low, t.high)).collect()
    }

    /// Whether the scenario leaves the rotor as it is (only damper factors
    /// differ from 1): its evaluator is the nominal one.
    pub fn rotor_is_nominal(&self, s: &Scenario) -> bool {
        self.coordinates()
            .zip(&s.0)
            .all(|((t, _), &f)| t.parameter.is_damper_side() || f == 1.0)
    }

    /// The model of scenario `s`: each rotor-side factor applied to its item.
    pub fn apply(&self, model: &Model, s: &Scenario) -> Model {
        let mut m = model.clone();
        for ((t, item), &f) in self.coordinates().zip(&s.0) {
            let link = m
                .links
                .iter_mut()
                .find(|l| l.a == Point::Support(item) && l.b.is_none());
            match (t.parameter, link) {
                (Parameter::SupportStiffness, Some(l)) => {
                    l.stiffness_n_per_m = scale(l.stiffness_n_per_m, f);
                }
                (Parameter::SupportDamping, Some(l)) => {
                    l.damping_ns_per_m = scale(l.damping_ns_per_m, f);
                }
                _ => {}
            }
            match t.parameter {
                Parameter::SupportMass => m.supports[item].mass_kg *= f,
                Parameter::BearingStiffness => m.bearings[item].linear_stiffness_n_per_m *= f,
                Parameter::Eccentricity => m.disks[item].eccentricity_m *= f,
                _ => {}
            }
        }
        m
    }
}

fn scale(m: [[f64; 2]; 2], f: f64) -> [[f64; 2]; 2] {
    m.map(|r| r.map(|v| v * f))
}

/// The SplitMix64 generator (Steele, Lea and Flood 2014; Vigna's
/// splitmix64.c): a 64-bit counter advanced by the golden gamma and mixed.
/// Small, fast and statistically sound for sampling, and counter-based:
/// any sample's stream is found without drawing the ones before it.
#[derive(Debug, Clone)]
pub struct SplitMix64 {
    state: u64,
}

const GOLDEN_GAMMA: u64 = 0x9E37_79B9_7F4A_7C15;

fn mix64(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

impl SplitMix64 {
    /// The generator with this state.
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    /// The stream of sample `index` of `seed`: seeded by mixing both, so
    /// that neighbouring indices give unrelated streams.
    pub fn stream(seed: u64, index: u64) -> Self {
        Self::new(mix64(mix64(seed) ^ index.wrapping_mul(GOLDEN_GAMMA)))
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(GOLDEN_GAMMA);
        mix64(self.state)
    }

    /// Uniform in `[0, 1)`, 53 bits.
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box-Muller; the second value is not kept, so a
    /// draw always takes two words).
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.next_f64(); // (0, 1]
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// Normal with `mean` and `sigma`, truncated to `[low, high]` by
    /// rejection; after 10 000 rejections (a range far in a tail) the mean
    /// clamped to the range.
    pub fn truncated_normal(&mut self, mean: f64, sigma: f64, low: f64, high: f64) -> f64 {
        for _ in 0..10_000 {
            let v = mean + sigma * self.normal();
            if (low..=high).contains(&v) {
                return v;
            }
        }
        mean.clamp(low, high)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: the reference outputs of Vigna's splitmix64.c for seed
    // 1234567 (the values published with the C code and used by other
    // implementations' tests), not this implementation's own output.
    #[test]
    fn splitmix64_matches_the_reference_outputs() {
        let mut g = SplitMix64::new(1234567);
        let want: [u64; 5] = [
            6457827717110365317,
            3203168211198807973,
            9817491932198370423,
            4593380528125082431,
            16408922859458223821,
        ];
        for w in want {
            assert_eq!(g.next_u64(), w);
        }
    }

    // Truth: the moments of the uniform (mean 1/2, variance 1/12) and the
    // normal (0, 1) and of a normal truncated to [-1, 1] sigma (variance
    // 1 - 2 phi(1) / (2 Phi(1) - 1) = 0.2911), within 5 standard errors of
    // the estimates for 200 000 draws.
    #[test]
    fn the_distributions_have_their_moments() {
        let n = 200_000;
        let mut g = SplitMix64::new(42);
        let u: Vec<f64> = (0..n).map(|_| g.next_f64()).collect();
        let z: Vec<f64> = (0..n).map(|_| g.normal()).collect();
        let t: Vec<f64> = (0..n)
            .map(|_| g.truncated_normal(0.0, 1.0, -1.0, 1.0))
            .collect();
        let moments = |v: &[f64]| {
            let m = v.iter().sum::<f64>() / v.len() as f64;
            (
                m,
                v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len() as f64,
            )
        };
        let se = |var: f64| 5.0 * (var / n as f64).sqrt();
        let (mu, vu) = moments(&u);
        assert!((mu - 0.5).abs() < se(1.0 / 12.0), "{mu}");
        // the variance of a sample variance: (mu4 - sigma^4) / n
        assert!((vu - 1.0 / 12.0).abs() < 5.0 * ((1.0 / 80.0 - 1.0 / 144.0) / n as f64).sqrt());
        let (mz, vz) = moments(&z);
        assert!(mz.abs() < se(1.0), "{mz}");
        assert!((vz - 1.0).abs() < 5.0 * (2.0 / n as f64).sqrt(), "{vz}");
        let phi1 = (-0.5f64).exp() / (2.0 * std::f64::consts::PI).sqrt();
        let cdf_mass = 0.682_689_492_137_085_9; // 2 Phi(1) - 1
        let var_t = 1.0 - 2.0 * phi1 / cdf_mass;
        let (mt, vt) = moments(&t);
        assert!(mt.abs() < se(var_t), "{mt}");
        assert!((vt - var_t).abs() < 0.005, "{vt} vs {var_t}");
        assert!(t.iter().all(|v| v.abs() <= 1.0));
    }

    // Truth: a sample's stream depends on (seed, index) only, so drawing
    // the samples in any order gives the same scenarios.
    #[test]
    fn samples_do_not_depend_on_the_order_of_drawing() {
        let tol = Tolerances(vec![Tolerance {
            parameter: Parameter::SupportStiffness,
            items: vec![0, 1],
            item_names: vec!["a".into(), "b".into()],
            low: 0.8,
            high: 1.2,
            distribution: Distribution::Normal { sigma: 0.1 },
        }]);
        let forward: Vec<Scenario> = (0..50).map(|i| tol.sample(7, i)).collect();
        let backward: Vec<Scenario> = (0..50).rev().map(|i| tol.sample(7, i)).collect();
        for (i, s) in forward.iter().enumerate() {
            assert_eq!(s, &backward[49 - i]);
            assert!(s.0.iter().all(|f| (0.8..=1.2).contains(f)));
        }
        assert_ne!(forward[0], forward[1]);
    }
}
