//! The names of the optimisers' samples and constraints as typed values:
//! made on every evaluation, read rarely (a report's binding constraints, a
//! scenario's kept constraints), so they hold their parts (a site, a case,
//! a limit, a speed) without an allocation and become text only where it
//! is shown ([`std::fmt::Display`]). The constraints are chosen by their
//! kind ([`Name::bound`], [`Name::site`]), never by their text.

use crate::units::rad_s_to_rpm;
use std::fmt;

/// Bytes a [`Label`] holds without an allocation.
const INLINE: usize = 22;

/// A site's, case's or disk's name, its bytes in place when short (every
/// name of the shipped problems is), else on the heap.
#[derive(Clone, PartialEq, Eq)]
pub struct Label(Repr);

#[derive(Clone, PartialEq, Eq)]
enum Repr {
    /// The first `len` bytes, the rest zero (so that equal texts are equal).
    Inline {
        len: u8,
        bytes: [u8; INLINE],
    },
    Heap(Box<str>),
}

impl Label {
    /// The label of `s`.
    pub fn new(s: &str) -> Label {
        match s.len() {
            n if n <= INLINE => {
                let mut bytes = [0; INLINE];
                bytes[..n].copy_from_slice(s.as_bytes());
                Label(Repr::Inline {
                    len: n as u8,
                    bytes,
                })
            }
            _ => Label(Repr::Heap(s.into())),
        }
    }

    /// Its text.
    pub fn as_str(&self) -> &str {
        match &self.0 {
            // whole characters copied from a `str`: always UTF-8
            Repr::Inline { len, bytes } => {
                std::str::from_utf8(&bytes[..*len as usize]).unwrap_or_default()
            }
            Repr::Heap(s) => s,
        }
    }
}

impl fmt::Display for Label {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl fmt::Debug for Label {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fmt::Debug::fmt(self.as_str(), f)
    }
}

/// What a damper's constraint bounds (its text the name's part after the
/// site's).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Bound {
    /// `k_m >= -k_EM (1 + margin)`.
    Stability,
    /// The coil's resistance from its turns and geometry.
    CoilResistance,
    /// The coil's current density.
    CurrentDensity,
    /// The gap's flux density.
    FluxDensity,
    /// The supply voltage.
    Voltage,
    /// The smallest gap.
    GapMin,
    /// The pole above the rule's band.
    PoleAboveBand,
    /// The per-support power budget.
    SupportPower,
    /// The zero below the rule's band.
    ZeroBelowBand,
    /// The support's orbit within its share of the gap.
    SupportOrbit,
    /// The run-up's pole above the damper's window.
    PoleAboveWindow,
    /// The run-up window's order (on below off by the least width).
    WindowOrder,
    /// The run-up's zero below the damper's window.
    ZeroBelowWindow,
}

impl Bound {
    /// Its text in a name.
    pub const fn text(self) -> &'static str {
        match self {
            Bound::Stability => "stability",
            Bound::CoilResistance => "coil_resistance",
            Bound::CurrentDensity => "current_density",
            Bound::FluxDensity => "flux_density",
            Bound::Voltage => "voltage",
            Bound::GapMin => "gap_min",
            Bound::PoleAboveBand => "pole_above_band",
            Bound::SupportPower => "support_power",
            Bound::ZeroBelowBand => "zero_below_band",
            Bound::SupportOrbit => "support_orbit",
            Bound::PoleAboveWindow => "pole_above_window",
            Bound::WindowOrder => "window_order",
            Bound::ZeroBelowWindow => "zero_below_window",
        }
    }
}

/// What a sample or constraint is, without the prefixes of the problems
/// built on others.
#[derive(Debug, Clone, PartialEq)]
pub enum What {
    /// A name of its own (`total_power`, `power`, `run_up_energy`).
    Text(Label),
    /// Damper `site`'s constraint: `{label}.{bound}`.
    Damper {
        /// The damper's index.
        site: usize,
        /// Its site's name.
        label: Label,
        /// What it bounds.
        bound: Bound,
    },
    /// A band peak of point `point` in a case at `omega` (rad/s):
    /// `{label}:{point}@{rpm:.1}rpm`.
    Peak {
        /// The case's name.
        label: Label,
        /// The point's index.
        point: usize,
        /// The peak's speed (rad/s).
        omega: f64,
    },
    /// A disk's run-up peak in a case: `{label}:{disk}`.
    Disk {
        /// The case's name.
        label: Label,
        /// The disk's name.
        disk: Label,
    },
}

/// A sample's or constraint's name: what it is, and the prefixes the
/// problems built on others add (`target:` of the least-power problem's
/// sample bounds, `s{k}:` of the robust problem's scenario `k`).
#[derive(Debug, Clone, PartialEq)]
pub struct Name {
    /// A least-power problem's bound on this sample (`target:`).
    pub target: bool,
    /// The robust problem's scenario (`s{k}:`).
    pub scenario: Option<usize>,
    /// What it is.
    pub what: What,
}

impl Name {
    /// A name without prefixes.
    pub fn of(what: What) -> Name {
        Name {
            target: false,
            scenario: None,
            what,
        }
    }

    /// A name of its own.
    pub fn text(s: &str) -> Name {
        Name::of(What::Text(Label::new(s)))
    }

    /// Damper `site`'s (named `label`) constraint on `bound`.
    pub fn damper(site: usize, label: &str, bound: Bound) -> Name {
        Name::of(What::Damper {
            site,
            label: Label::new(label),
            bound,
        })
    }

    /// What a damper's constraint bounds, `None` if it is not one.
    pub fn bound(&self) -> Option<Bound> {
        match self.what {
            What::Damper { bound, .. } => Some(bound),
            _ => None,
        }
    }

    /// The damper a constraint is of, `None` if it is not one.
    pub fn site(&self) -> Option<usize> {
        match self.what {
            What::Damper { site, .. } => Some(site),
            _ => None,
        }
    }
}

impl From<&str> for Name {
    fn from(s: &str) -> Name {
        Name::text(s)
    }
}

impl fmt::Display for Name {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.target {
            f.write_str("target:")?;
        }
        if let Some(k) = self.scenario {
            write!(f, "s{k}:")?;
        }
        match &self.what {
            What::Text(t) => f.write_str(t.as_str()),
            What::Damper { label, bound, .. } => write!(f, "{label}.{}", bound.text()),
            What::Peak {
                label,
                point,
                omega,
                ..
            } => write!(f, "{label}:{point}@{:.1}rpm", rad_s_to_rpm(*omega)),
            What::Disk { label, disk, .. } => write!(f, "{label}:{disk}"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: the texts the names had when they were made by `format!`
    // (design.rs, robust.rs, front.rs, run_up.rs before issue 17 session
    // 21), written out by hand.
    #[test]
    fn names_read_as_the_formatted_texts_did() {
        let peak = |case: &str, point, omega| {
            Name::of(What::Peak {
                label: Label::new(case),
                point,
                omega,
            })
        };
        // 1500 rpm is 50 pi rad/s; 1234.56 rpm rounds to one decimal
        let w = 1500.0 * std::f64::consts::PI / 30.0;
        assert_eq!(
            peak("worst_phase", 3, w).to_string(),
            "worst_phase:3@1500.0rpm"
        );
        let w2 = 1234.56 * std::f64::consts::PI / 30.0;
        assert_eq!(peak("static", 0, w2).to_string(), "static:0@1234.6rpm");
        let lpt = Name::damper(1, "LPT", Bound::SupportOrbit);
        assert_eq!(lpt.to_string(), "LPT.support_orbit");
        let mut tagged = Name::damper(0, "LPC", Bound::Stability);
        tagged.scenario = Some(12);
        assert_eq!(tagged.to_string(), "s12:LPC.stability");
        let mut target = peak("couple", 5, w);
        target.scenario = Some(0);
        target.target = true;
        assert_eq!(target.to_string(), "target:s0:couple:5@1500.0rpm");
        let disk = Name::of(What::Disk {
            label: Label::new("static"),
            disk: Label::new("LPT"),
        });
        assert_eq!(disk.to_string(), "static:LPT");
        assert_eq!(Name::text("total_power").to_string(), "total_power");
    }

    // Truth: a label is the text it was made of, short or long, in any
    // script (the long ones on the heap).
    #[test]
    fn labels_keep_their_text_at_any_length() {
        for s in [
            "",
            "a",
            "exactly_twenty_two_byt",
            "twenty-three bytes long",
            "räder über 22 Bytes lang",
        ] {
            assert_eq!(Label::new(s).as_str(), s);
            assert_eq!(Label::new(s), Label::new(s));
        }
        assert_ne!(Label::new("LPT"), Label::new("LPC"));
    }
}
