//! Rotors in ROSS's file format (petrobras/ross, `Rotor.save` / `Rotor.load`,
//! TOML or JSON): read one into a samd-opt problem, and write a problem as
//! one.
//!
//! The mapping (README, "ROSS files"): shaft elements (uniform, tapered,
//! layered, per-element material, shear / rotary-inertia / gyroscopic
//! flags, proportional damping) map one to one, with ROSS's node numbers
//! plus one; disks map to disks; linear bearings and seals map to linear
//! bearings with their full coefficient tables (speeds in rpm at the edge);
//! a point mass joined to the shaft by a bearing and to the ground by
//! another is a samd-opt support. ROSS's axial and torsional DOFs are
//! dropped (samd-opt's model is lateral). Anything else is refused, naming
//! the element.

use super::schema::*;
use crate::error::InputError;
use crate::input::Problem;
use crate::model::beam::{cowper_shear_factor, ross_hutchinson_shear_factor};
use crate::model::coefficients::TableEntry;
use serde_json::{Map, Value};
use std::collections::BTreeMap;

/// Eccentricity put on every disk of an imported rotor, whose file says
/// nothing about unbalance (um).
pub const ASSUMED_ECCENTRICITY_UM: f64 = 10.0;

/// Whether `text` is a rotor saved by ROSS (it carries `ross_version`).
pub fn is_ross(text: &str) -> bool {
    parse(text).is_some_and(|v| v.get("ross_version").is_some())
}

fn parse(text: &str) -> Option<Map<String, Value>> {
    if text.trim_start().starts_with('{') {
        serde_json::from_str::<Map<String, Value>>(text).ok()
    } else {
        let t: toml::Table = toml::from_str(text).ok()?;
        match serde_json::to_value(t).ok()? {
            Value::Object(m) => Some(m),
            _ => None,
        }
    }
}

/// A ROSS rotor as a samd-opt problem.
#[derive(Debug, Clone)]
pub struct Imported {
    /// The problem, as written to a problem file.
    pub raw: RawProblem,
    /// What was assumed or dropped, for the file's header and the user.
    pub notes: Vec<String>,
}

struct Reader<'a> {
    text: &'a str,
    file: &'a str,
}

impl Reader<'_> {
    fn error(&self, element: &str, message: impl Into<String>) -> InputError {
        let (line, column) = self
            .text
            .find(&format!("\"{element}\""))
            .map_or((0, 0), |o| super::spans::line_col(self.text, o));
        InputError {
            file: self.file.to_string(),
            line,
            column,
            key: element.to_string(),
            message: message.into(),
        }
    }

    fn number(&self, el: &str, data: &Map<String, Value>, key: &str) -> Result<f64, InputError> {
        match data.get(key) {
            Some(Value::Number(n)) => n
                .as_f64()
                .ok_or_else(|| self.error(el, format!("{key}: not a number"))),
            Some(Value::Array(a)) if a.len() == 1 => self.number_in(el, key, &a[0]),
            None | Some(Value::Null) => Err(self.error(el, format!("{key}: missing"))),
            Some(v) => Err(self.error(el, format!("{key} = {v}: expected a number"))),
        }
    }

    fn number_in(&self, el: &str, key: &str, v: &Value) -> Result<f64, InputError> {
        v.as_f64()
            .filter(|x| x.is_finite())
            .ok_or_else(|| self.error(el, format!("{key}: {v} is not a finite number")))
    }

    fn numbers(
        &self,
        el: &str,
        data: &Map<String, Value>,
        key: &str,
    ) -> Result<Vec<f64>, InputError> {
        match data.get(key) {
            None | Some(Value::Null) => Ok(Vec::new()),
            Some(Value::Array(a)) => a.iter().map(|v| self.number_in(el, key, v)).collect(),
            Some(v) => Ok(vec![self.number_in(el, key, v)?]),
        }
    }

    fn node(
        &self,
        el: &str,
        data: &Map<String, Value>,
        key: &str,
    ) -> Result<Option<usize>, InputError> {
        match data.get(key) {
            None | Some(Value::Null) => Ok(None),
            Some(v) => v
                .as_u64()
                .map(|n| Some(n as usize))
                .ok_or_else(|| self.error(el, format!("{key} = {v}: expected a node number"))),
        }
    }

    fn flag(&self, data: &Map<String, Value>, key: &str, default: bool) -> bool {
        data.get(key).and_then(Value::as_bool).unwrap_or(default)
    }
}

#[derive(Debug)]
struct Bearing {
    tag: String,
    n: usize,
    n_link: Option<usize>,
    coefficients: RawCoefficients,
}

fn values(v: &[f64]) -> Option<RawValues> {
    if v.iter().all(|&x| x == 0.0) {
        return None;
    }
    Some(if v.len() == 1 || v.iter().all(|&x| x == v[0]) {
        RawValues::One(v[0])
    } else {
        RawValues::Many(v.to_vec())
    })
}

fn rpm(rad_s: f64) -> f64 {
    crate::units::rad_s_to_rpm(rad_s)
}

/// What the user tells an import that the ROSS file does not hold.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImportOptions {
    /// Operating band (rpm); default from the file (see [`import`]).
    pub band_rpm: Option<[f64; 2]>,
    /// Eccentricity on every disk (um); default [`ASSUMED_ECCENTRICITY_UM`].
    pub eccentricity_um: Option<f64>,
}

/// Read a ROSS rotor (`text` from `file`) as a problem named `name`, with
/// the defaults for what ROSS does not save.
pub fn import(text: &str, file: &str, name: &str) -> Result<Imported, InputError> {
    import_with(text, file, name, &ImportOptions::default())
}

/// A ROSS file's elements, by class.
struct Elements<'a> {
    shafts: Vec<(usize, String, &'a Map<String, Value>)>,
    disks: Vec<(String, &'a Map<String, Value>)>,
    bearings: Vec<(String, &'a Map<String, Value>)>,
    masses: Vec<(String, &'a Map<String, Value>)>,
}

/// Sort a ROSS file's elements by class, refusing the unmappable ones.
fn classify<'a>(r: &Reader, doc: &'a Map<String, Value>) -> Result<Elements<'a>, InputError> {
    let mut shafts: Vec<(usize, String, &Map<String, Value>)> = Vec::new();
    let mut disks = Vec::new();
    let mut bearings = Vec::new();
    let mut masses = Vec::new();
    for (key, v) in doc {
        if key == "ross_version" || key == "parameters" || key.starts_with('_') {
            continue;
        }
        let Some(data) = v.as_object() else {
            return Err(r.error(key, "expected a table of element data"));
        };
        let class = key.split('_').next().unwrap_or("");
        match class {
            "ShaftElement" => {
                let n = r
                    .node(key, data, "n")?
                    .ok_or_else(|| r.error(key, "n: missing"))?;
                shafts.push((n, key.clone(), data));
            }
            "DiskElement" => disks.push((key.clone(), data)),
            "PointMass" => masses.push((key.clone(), data)),
            "BearingElement" | "SealElement" | "BallBearingElement" | "RollerBearingElement"
            | "BearingFluidFlow" | "CylindricalBearing" => bearings.push((key.clone(), data)),
            "MagneticBearingElement" => {
                return Err(r.error(
                    key,
                    "an active magnetic bearing (a controller in the loop) has no samd-opt equivalent; replace it by its linearised BearingElement",
                ))
            }
            other => {
                return Err(r.error(
                    key,
                    format!("{other}: this element type cannot be mapped to samd-opt's lateral model"),
                ))
            }
        }
    }
    Ok(Elements {
        shafts,
        disks,
        bearings,
        masses,
    })
}

/// The samd-opt material of a ROSS shaft element's material table: one per
/// distinct ROSS material; same names, other values get a suffix.
fn material(
    r: &Reader,
    key: &str,
    d: &Map<String, Value>,
    materials: &mut Vec<RawMaterial>,
) -> Result<String, InputError> {
    let m = d
        .get("material")
        .and_then(Value::as_object)
        .ok_or_else(|| {
            r.error(
                key,
                "material: missing (a material table with rho, E and G_s)",
            )
        })?;
    let mname = m
        .get("name")
        .and_then(Value::as_str)
        .unwrap_or("material")
        .to_string();
    let (rho, e, g) = (
        r.number(key, m, "rho")?,
        r.number(key, m, "E")?,
        r.number(key, m, "G_s")?,
    );
    let mat = RawMaterial {
        name: mname.clone(),
        youngs_modulus_gpa: e * 1e-9,
        density_kg_per_m3: rho,
        poisson_ratio: None,
        shear_modulus_gpa: Some(g * 1e-9),
    };
    let same_family =
        |x: &RawMaterial| x.name == mname || x.name.starts_with(&format!("{mname} ("));
    if let Some(x) = materials.iter().find(|x| {
        x.youngs_modulus_gpa == mat.youngs_modulus_gpa
            && x.density_kg_per_m3 == mat.density_kg_per_m3
            && x.shear_modulus_gpa == mat.shear_modulus_gpa
            && same_family(x)
    }) {
        return Ok(x.name.clone());
    }
    let count = materials.iter().filter(|x| same_family(x)).count();
    let name = if count == 0 {
        mname.clone()
    } else {
        format!("{mname} ({})", count + 1)
    };
    materials.push(RawMaterial {
        name: name.clone(),
        ..mat
    });
    Ok(name)
}

/// One shaft element (`layer`: alongside the previous one).
fn shaft_element(
    r: &Reader,
    key: &str,
    d: &Map<String, Value>,
    layer: bool,
    materials: &mut Vec<RawMaterial>,
) -> Result<RawElement, InputError> {
    for k in ["axial_force", "torque"] {
        if d.get(k).and_then(Value::as_f64).unwrap_or(0.0) != 0.0 {
            return Err(r.error(
                key,
                format!("{k} is not zero: samd-opt has no axial-force or torque stiffening"),
            ));
        }
    }
    let material = material(r, key, d, materials)?;
    let (odl, idl) = (r.number(key, d, "odl")?, r.number(key, d, "idl")?);
    let (odr, idr) = (r.number(key, d, "odr")?, r.number(key, d, "idr")?);
    let shear = r.flag(d, "shear_effects", true);
    let method = d
        .get("shear_method_calc")
        .and_then(Value::as_str)
        .unwrap_or("cowper");
    if shear && method != "cowper" && method != "hutchinson" {
        return Err(r.error(
            key,
            format!("shear_method_calc = \"{method}\": only cowper and hutchinson exist in ROSS"),
        ));
    }
    let tapered = odr != odl || idr != idl;
    Ok(RawElement {
        length_mm: r.number(key, d, "L")? * 1e3,
        material,
        outer_diameter_mm: odl * 1e3,
        inner_diameter_mm: idl * 1e3,
        outer_diameter_right_mm: tapered.then_some(odr * 1e3),
        inner_diameter_right_mm: tapered.then_some(idr * 1e3),
        shear_factor: None,
        // ROSS's "hutchinson" is its own formula, not the published one
        shear_method: Some(match (shear, method) {
            (false, _) => "none".into(),
            (true, "hutchinson") => "ross_hutchinson".into(),
            (true, m) => m.to_string(),
        }),
        rotary_inertia: r.flag(d, "rotary_inertia", true),
        gyroscopic: r.flag(d, "gyroscopic", true),
        damping_alpha_per_s: d.get("alpha").and_then(Value::as_f64).unwrap_or(0.0),
        damping_beta_s: d.get("beta").and_then(Value::as_f64).unwrap_or(0.0),
        layer,
    })
}

/// The shaft in ROSS's element order (its `n`; elements sharing an n are
/// layers): materials, elements, and the number of shaft nodes.
fn shaft(
    r: &Reader,
    shafts: &mut [(usize, String, &Map<String, Value>)],
) -> Result<(Vec<RawMaterial>, Vec<RawElement>, usize), InputError> {
    shafts.sort_by_key(|s| s.0);
    let mut materials: Vec<RawMaterial> = Vec::new();
    let mut elements = Vec::new();
    let mut last_n: Option<usize> = None;
    for (n, key, d) in shafts.iter() {
        let layer = last_n == Some(*n);
        if !layer && *n != last_n.map_or(0, |p| p + 1) {
            return Err(r.error(
                key,
                format!(
                    "n = {n}: shaft elements must follow one another (expected n = {})",
                    last_n.map_or(0, |p| p + 1)
                ),
            ));
        }
        last_n = Some(*n);
        elements.push(shaft_element(r, key, d, layer, &mut materials)?);
    }
    Ok((materials, elements, last_n.map_or(0, |n| n + 2)))
}

fn disks(
    r: &Reader,
    disks: &[(String, &Map<String, Value>)],
    shaft_nodes: usize,
    eccentricity_um: f64,
) -> Result<Vec<RawDisk>, InputError> {
    let mut raw_disks = Vec::new();
    for (key, d) in disks {
        let n = r
            .node(key, d, "n")?
            .ok_or_else(|| r.error(key, "n: missing"))?;
        if n >= shaft_nodes {
            return Err(r.error(
                key,
                format!(
                    "n = {n}: a disk must sit on a shaft node (0..{})",
                    shaft_nodes - 1
                ),
            ));
        }
        let (m, id, ip) = (
            r.number(key, d, "m")?,
            r.number(key, d, "Id")?,
            r.number(key, d, "Ip")?,
        );
        raw_disks.push(RawDisk {
            name: d
                .get("tag")
                .and_then(Value::as_str)
                .unwrap_or(key)
                .to_string(),
            node: n as i64 + 1,
            material: None,
            outer_diameter_mm: None,
            bore_mm: None,
            thickness_mm: None,
            mass_kg: Some(m),
            polar_inertia_kg_m2: Some(ip),
            diametral_inertia_kg_m2: Some(id),
            eccentricity_um,
        });
    }
    Ok(raw_disks)
}

/// One bearing or seal: its nodes and coefficient table.
fn bearing(
    r: &Reader,
    key: &str,
    d: &Map<String, Value>,
    notes: &mut Vec<String>,
) -> Result<Bearing, InputError> {
    let n = r
        .node(key, d, "n")?
        .ok_or_else(|| r.error(key, "n: missing"))?;
    for m in ["mxx", "mxy", "myx", "myy"] {
        if r.numbers(key, d, m)?.iter().any(|&x| x != 0.0) {
            return Err(r.error(
                key,
                format!("{m} is not zero: samd-opt has no added-mass coefficients"),
            ));
        }
    }
    let freq = r.numbers(key, d, "frequency")?;
    let get = |k: &str| -> Result<Vec<f64>, InputError> {
        let v = r.numbers(key, d, k)?;
        if !freq.is_empty() && v.len() != freq.len() && v.len() != 1 {
            return Err(r.error(
                key,
                format!("{k} has {} values for {} frequencies", v.len(), freq.len()),
            ));
        }
        Ok(v)
    };
    let (kxx, kyy) = (get("kxx")?, get("kyy")?);
    if kxx.is_empty() {
        return Err(r.error(key, "kxx: missing"));
    }
    let table = freq.len() > 1;
    let mut c = RawCoefficients {
        speeds_rpm: table.then(|| freq.iter().map(|&w| rpm(w)).collect()),
        kxx_n_per_m: Some(values(&kxx).unwrap_or(RawValues::One(0.0))),
        kxy_n_per_m: values(&get("kxy")?),
        kyx_n_per_m: values(&get("kyx")?),
        kyy_n_per_m: values(&kyy),
        cxx_ns_per_m: values(&get("cxx")?),
        cxy_ns_per_m: values(&get("cxy")?),
        cyx_ns_per_m: values(&get("cyx")?),
        cyy_ns_per_m: values(&get("cyy")?),
    };
    // kyy and cyy default to kxx and cxx: write them only where they differ
    if c.kyy_n_per_m == c.kxx_n_per_m {
        c.kyy_n_per_m = None;
    } else if c.kyy_n_per_m.is_none() {
        c.kyy_n_per_m = Some(RawValues::One(0.0));
    }
    if c.cyy_ns_per_m == c.cxx_ns_per_m {
        c.cyy_ns_per_m = None;
    } else if c.cyy_ns_per_m.is_none() {
        c.cyy_ns_per_m = Some(RawValues::One(0.0));
    }
    if !table && freq.len() == 1 {
        notes.push(format!(
            "{key}: coefficients given at one frequency only; taken as constant"
        ));
    }
    Ok(Bearing {
        tag: d
            .get("tag")
            .and_then(Value::as_str)
            .unwrap_or(key)
            .to_string(),
        n,
        n_link: r.node(key, d, "n_link")?,
        coefficients: c,
    })
}

/// Point masses off the shaft, each on its own node, are the supports;
/// those on the shaft are point masses.
fn supports(
    r: &Reader,
    masses: &[(String, &Map<String, Value>)],
    parsed: &[(String, Bearing)],
    shaft_nodes: usize,
) -> Result<(BTreeMap<usize, RawSupport>, Vec<RawPointMass>), InputError> {
    let mut supports: BTreeMap<usize, RawSupport> = BTreeMap::new();
    let mut point_masses = Vec::new();
    for (key, d) in masses {
        let n = r
            .node(key, d, "n")?
            .ok_or_else(|| r.error(key, "n: missing"))?;
        let m = r.number(key, d, "m").or_else(|_| r.number(key, d, "mx"))?;
        let (mx, my) = (
            d.get("mx").and_then(Value::as_f64).unwrap_or(m),
            d.get("my").and_then(Value::as_f64).unwrap_or(m),
        );
        if mx != my {
            return Err(r.error(
                key,
                format!(
                    "mx = {mx}, my = {my}: samd-opt's supports have one mass for both directions"
                ),
            ));
        }
        if n < shaft_nodes {
            point_masses.push(RawPointMass {
                node: n as i64 + 1,
                mass_kg: mx,
            });
            continue;
        }
        if supports.contains_key(&n) {
            return Err(r.error(key, format!("n = {n}: a second point mass on this node")));
        }
        let ground: Vec<&(String, Bearing)> = parsed
            .iter()
            .filter(|(_, b)| b.n == n && b.n_link.is_none())
            .collect();
        let tag = d
            .get("tag")
            .and_then(Value::as_str)
            .unwrap_or(key)
            .to_string();
        let coefficients = match ground.as_slice() {
            [(_, b)] => b.coefficients.clone(),
            [] => return Err(r.error(key, format!("n = {n}: no bearing joins this point mass to the ground; samd-opt's supports need one"))),
            _ => return Err(r.error(key, format!("n = {n}: {} bearings join this point mass to the ground; samd-opt takes one (merge them)", ground.len()))),
        };
        supports.insert(
            n,
            RawSupport {
                name: tag,
                mass_kg: mx,
                stiffness_n_per_m: None,
                damping_ns_per_m: 0.0,
                coefficients: Some(coefficients),
            },
        );
    }
    Ok((supports, point_masses))
}

/// The bearings on the shaft, each to the ground or to a support.
fn shaft_bearings(
    r: &Reader,
    parsed: &[(String, Bearing)],
    supports: &BTreeMap<usize, RawSupport>,
    shaft_nodes: usize,
) -> Result<Vec<RawBearing>, InputError> {
    let mut raw_bearings = Vec::new();
    for (key, b) in parsed {
        if b.n >= shaft_nodes {
            match (supports.get(&b.n), b.n_link) {
                (Some(_), None) => continue, // the support's own stiffness
                (None, _) => return Err(r.error(key, format!("n = {}: no shaft node and no point mass here", b.n))),
                (Some(_), Some(l)) => return Err(r.error(key, format!("n = {}, n_link = {l}: a bearing between two point masses (a chain of supports) is not supported", b.n))),
            }
        }
        let support = match b.n_link {
            None => None,
            Some(l) => match supports.get(&l) {
                Some(s) => Some(s.name.clone()),
                None => return Err(r.error(key, format!("n_link = {l}: samd-opt links a bearing to a point mass off the shaft (a support), not to node {l}"))),
            },
        };
        raw_bearings.push(RawBearing {
            name: b.tag.clone(),
            node: b.n as i64 + 1,
            support,
            kind: RawBearingKind::Linear,
            balls: None,
            clearance_um: None,
            contact_stiffness_n_per_m1_5: None,
            inner_race_radius_mm: None,
            outer_race_radius_mm: None,
            linear_stiffness_n_per_m: None,
            damping_ns_per_m: 0.0,
            coefficients: Some(b.coefficients.clone()),
        });
    }
    if raw_bearings.is_empty() {
        return Err(r.error("ross_version", "the rotor has no bearing on the shaft"));
    }
    Ok(raw_bearings)
}

/// The operating band (rpm), and where it comes from: ROSS keeps none.
fn band(
    options: &ImportOptions,
    doc: &Map<String, Value>,
    parsed: &[(String, Bearing)],
) -> ([f64; 2], &'static str) {
    // the rated range if saved, else the tables' range
    let params = doc.get("parameters").and_then(Value::as_object);
    let p = |k: &str| params.and_then(|m| m.get(k)).and_then(Value::as_f64);
    let table_speeds: Vec<f64> = parsed
        .iter()
        .filter_map(|(_, b)| b.coefficients.speeds_rpm.clone())
        .flatten()
        .collect();
    match (options.band_rpm, p("min_w"), p("max_w")) {
        (Some(b), _, _) => (b, "given with the import"),
        (None, Some(a), Some(b)) if b > a => ([rpm(a), rpm(b)], "the rotor's min_w and max_w"),
        _ if !table_speeds.is_empty() => (
            [
                table_speeds.iter().copied().fold(f64::INFINITY, f64::min),
                table_speeds.iter().copied().fold(0.0, f64::max),
            ],
            "the range of the bearing coefficient tables (ROSS saves no operating range)",
        ),
        _ => (
            [1000.0, 10000.0],
            "assumed (ROSS saves no operating range): edit operating.band_rpm",
        ),
    }
}

/// [`import`], with the operating band and the eccentricity given.
pub fn import_with(
    text: &str,
    file: &str,
    name: &str,
    options: &ImportOptions,
) -> Result<Imported, InputError> {
    let eccentricity_um = options.eccentricity_um.unwrap_or(ASSUMED_ECCENTRICITY_UM);
    let r = Reader { text, file };
    let doc = parse(text).ok_or_else(|| InputError {
        file: file.to_string(),
        line: 0,
        column: 0,
        key: "(document)".into(),
        message: "not a ROSS rotor file: expected TOML or JSON saved by ross.Rotor.save".into(),
    })?;
    let version = doc
        .get("ross_version")
        .and_then(Value::as_str)
        .ok_or_else(|| r.error("ross_version", "missing: not a rotor saved by ROSS"))?
        .to_string();
    let mut notes = vec![format!(
        "imported from {file} (saved by ROSS {version}); lateral model: ROSS's axial and torsional DOFs are dropped"
    )];
    let mut el = classify(&r, &doc)?;
    if el.shafts.is_empty() {
        return Err(r.error("ross_version", "the rotor has no shaft elements"));
    }
    let (materials, elements, shaft_nodes) = shaft(&r, &mut el.shafts)?;
    let raw_disks = disks(&r, &el.disks, shaft_nodes, eccentricity_um)?;
    let parsed = el
        .bearings
        .iter()
        .map(|(key, d)| Ok((key.clone(), bearing(&r, key, d, &mut notes)?)))
        .collect::<Result<Vec<_>, InputError>>()?;
    let (supports, point_masses) = supports(&r, &el.masses, &parsed, shaft_nodes)?;
    let raw_bearings = shaft_bearings(&r, &parsed, &supports, shaft_nodes)?;
    let (band, why) = band(options, &doc, &parsed);
    notes.push(format!(
        "operating band {:.0}..{:.0} rpm: {why}",
        band[0], band[1]
    ));
    let top = (band[1] * 1.5).max(6000.0);
    let unbalance = if raw_disks.is_empty() {
        Vec::new()
    } else {
        let how = if options.eccentricity_um.is_some() {
            "given with the import"
        } else {
            "assumed"
        };
        notes.push(format!("unbalance: ROSS saves none; {eccentricity_um} um eccentricity {how} on every disk, all in phase"));
        vec![RawCase {
            name: "in_phase".into(),
            kind: None,
            disk_phase_deg: Some(vec![0.0; raw_disks.len()]),
        }]
    };
    notes.push("no damper data: the optimiser and the transient checks do not run; add [[dampers]] with supports to design dampers".into());
    let step = ((top / 600.0) / 5.0).ceil() * 5.0;
    let raw = RawProblem {
        name: name.to_string(),
        description: format!("Imported from {file} (ROSS {version})."),
        materials,
        shaft: RawShaft {
            material: None,
            outer_diameter_mm: None,
            inner_diameter_mm: None,
            shear_factor: None,
            node_z_mm: None,
            elements: Some(elements),
        },
        // ROSS's own mesh: the same element matrices, the same numbers
        mesh: RawMesh { refine: 1 },
        disks: raw_disks,
        point_masses,
        supports: supports.into_values().collect(),
        bearings: raw_bearings,
        unbalance_cases: unbalance,
        operating: RawOperating {
            band_rpm: band.to_vec(),
        },
        analysis: RawAnalysis {
            campbell_rpm: vec![0.0, top],
            campbell_step_rpm: (top / 60.0).ceil(),
            response_rpm: vec![(top / 100.0).ceil(), top],
            response_step_rpm: step.max(1.0),
            ..RawAnalysis::default()
        },
        dampers: Vec::new(),
        optimizer: RawOptimizer::default(),
        design: Default::default(),
        run_up: None,
        uncertain: Vec::new(),
        robust: None,
        // the report states what the import assumed
        reference: Some(RawReference {
            source: format!("the ROSS file {file}"),
            forward_critical_speeds_rpm: Vec::new(),
            assumptions: notes.clone(),
        }),
    };
    Ok(Imported { raw, notes })
}

/// The problem file text of an import: a header saying where it came from
/// and what was assumed, then the problem.
pub fn problem_text(imported: &Imported) -> Result<String, String> {
    let body = toml::to_string(&imported.raw).map_err(|e| e.to_string())?;
    let mut out = String::from("# samd-opt problem file written by `samd-opt import-ross`.\n");
    for n in &imported.notes {
        out.push_str(&format!("# {n}\n"));
    }
    out.push('\n');
    out.push_str(&body);
    Ok(out)
}

/// A ROSS import as a validated problem (the same checks as a problem file).
pub fn problem(text: &str, file: &str, name: &str) -> Result<(Problem, Imported), InputError> {
    problem_with(text, file, name, &ImportOptions::default())
}

/// [`problem`], with the operating band and the eccentricity given.
pub fn problem_with(
    text: &str,
    file: &str,
    name: &str,
    options: &ImportOptions,
) -> Result<(Problem, Imported), InputError> {
    let imported = import_with(text, file, name, options)?;
    let src = problem_text(&imported).map_err(|e| InputError {
        file: file.to_string(),
        line: 0,
        column: 0,
        key: "(document)".into(),
        message: format!("cannot write the imported problem: {e}"),
    })?;
    let mut problem = Problem::from_toml(&src, file)?;
    problem.source = super::Source::RossRotor;
    Ok((problem, imported))
}

/// Why a problem cannot be written as a ROSS rotor.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("cannot export {element} to ROSS: {message}")]
pub struct ExportError {
    /// The element (problem file key).
    pub element: String,
    /// Why, and what to do.
    pub message: String,
}

/// The shear modulus that makes ROSS's shear-coefficient `rule` (`Cowper`
/// or Hutchinson, fed by nu = E / 2G - 1) give `G kappa` = `target`: ROSS
/// uses G only in the shear parameter of the lateral model (and in torsion,
/// which samd-opt does not model), so the lateral model is the same.
fn equivalent_shear_modulus(
    e: f64,
    ratio: f64,
    target: f64,
    rule: fn(f64, f64) -> f64,
) -> Option<f64> {
    let f = |g: f64| g * rule(ratio, e / (2.0 * g) - 1.0) - target;
    // G kappa(G) rises with G: bisect between nu = 0.49 and nu = -0.99
    let (mut lo, mut hi) = (e / (2.0 * 1.49), e / (2.0 * 0.01));
    if f(lo) > 0.0 || f(hi) < 0.0 {
        return None;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if f(mid) > 0.0 {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

use toml::Value as T;

fn float(v: f64) -> T {
    T::Float(v)
}

fn list(v: &[f64]) -> T {
    T::Array(v.iter().map(|&x| T::Float(x)).collect())
}

/// A ROSS disk element.
fn disk_table(tag: &str, n: usize, m: f64, id: f64, ip: f64) -> T {
    let mut t = toml::Table::new();
    t.insert("n".into(), T::Integer(n as i64));
    t.insert("m".into(), T::Float(m));
    t.insert("Id".into(), T::Float(id));
    t.insert("Ip".into(), T::Float(ip));
    t.insert("tag".into(), T::String(tag.into()));
    t.insert("scale_factor".into(), T::Float(1.0));
    t.insert("color".into(), T::String("Firebrick".into()));
    T::Table(t)
}

/// A ROSS bearing element with a coefficient table.
fn bearing_table(tag: &str, n: usize, n_link: Option<usize>, table: &[TableEntry]) -> T {
    let mut t = toml::Table::new();
    let pick = |f: &dyn Fn(&TableEntry) -> f64| list(&table.iter().map(f).collect::<Vec<_>>());
    t.insert("kxx".into(), pick(&|e| e.1[0][0]));
    t.insert("kxy".into(), pick(&|e| e.1[0][1]));
    t.insert("kyx".into(), pick(&|e| e.1[1][0]));
    t.insert("kyy".into(), pick(&|e| e.1[1][1]));
    t.insert("cxx".into(), pick(&|e| e.2[0][0]));
    t.insert("cxy".into(), pick(&|e| e.2[0][1]));
    t.insert("cyx".into(), pick(&|e| e.2[1][0]));
    t.insert("cyy".into(), pick(&|e| e.2[1][1]));
    let zeros = list(&vec![0.0; table.len()]);
    for z in ["kzz", "czz", "mxx", "mxy", "myx", "myy", "mzz"] {
        t.insert(z.into(), zeros.clone());
    }
    if table.len() > 1 {
        t.insert(
            "frequency".into(),
            list(&table.iter().map(|e| e.0).collect::<Vec<_>>()),
        );
    }
    t.insert("n".into(), T::Integer(n as i64));
    if let Some(l) = n_link {
        t.insert("n_link".into(), T::Integer(l as i64));
    }
    t.insert("tag".into(), T::String(tag.into()));
    t.insert("scale_factor".into(), T::Integer(1));
    t.insert("color".into(), T::String("#355d7a".into()));
    T::Table(t)
}

/// An isotropic constant coefficient table.
fn iso(k: f64, c: f64) -> Vec<TableEntry> {
    vec![(0.0, [[k, 0.0], [0.0, k]], [[c, 0.0], [0.0, c]])]
}

/// A ROSS rotor being written: its elements, notes, and the tags used.
struct Exporter {
    doc: toml::Table,
    notes: Vec<String>,
    /// ROSS wants every tag unique across element kinds.
    used: std::collections::HashSet<String>,
}

impl Exporter {
    fn tag_for(&mut self, name: &str, kind: &str) -> String {
        let mut t = name.to_string();
        if !self.used.insert(t.clone()) {
            t = format!("{name} ({kind})");
            let mut k = 2;
            while !self.used.insert(t.clone()) {
                t = format!("{name} ({kind} {k})");
                k += 1;
            }
        }
        t
    }

    /// The shaft elements of the refined mesh samd-opt analyses.
    fn shaft(&mut self, problem: &Problem) -> Result<(), ExportError> {
        let (doc, notes) = (&mut self.doc, &mut self.notes);
        let r = problem.refine;
        let elements = problem.refined_elements();
        if r > 1 {
            notes.push(format!("mesh.refine = {r}: the refined mesh is written ({} elements), so ROSS analyses the same model", elements.len()));
        }
        let mut shear_notes: Vec<String> = Vec::new();
        for (k, (i, e)) in elements.iter().enumerate() {
            let s = &e.section;
            let el = format!("shaft.elements[{i}]");
            let (odr, idr) = s
                .taper
                .map_or((s.outer_diameter_m, s.inner_diameter_m), |t| {
                    (t.outer_diameter_m, t.inner_diameter_m)
                });
            let ratio = 0.5 * (s.inner_diameter_m + idr) / (0.5 * (s.outer_diameter_m + odr));
            let nu = s.youngs_modulus_pa / (2.0 * s.shear_modulus_pa) - 1.0;
            let (method, shear, g) = if s.shear_factor.is_infinite() {
                ("cowper", false, s.shear_modulus_pa)
            } else if (cowper_shear_factor(ratio, nu) / s.shear_factor - 1.0).abs() < 1e-12 {
                ("cowper", true, s.shear_modulus_pa)
            } else if (ross_hutchinson_shear_factor(ratio, nu) / s.shear_factor - 1.0).abs() < 1e-12
            {
                // ROSS's "hutchinson" is samd-opt's ross_hutchinson; the published
                // Hutchinson factor goes through the equivalent shear modulus below
                ("hutchinson", true, s.shear_modulus_pa)
            } else {
                let g = equivalent_shear_modulus(s.youngs_modulus_pa, ratio, s.shear_modulus_pa * s.shear_factor, cowper_shear_factor)
                    .ok_or_else(|| ExportError {
                        element: el.clone(),
                        message: format!("shear factor {} cannot be reproduced by ROSS's Cowper rule with any shear modulus", s.shear_factor),
                    })?;
                ("cowper", true, g)
            };
            let mut mat = toml::Table::new();
            let mname = if g == s.shear_modulus_pa {
                format!(
                    "rho{:.0}_E{:.0}MPa_G{:.0}MPa",
                    s.density_kg_per_m3,
                    s.youngs_modulus_pa * 1e-6,
                    g * 1e-6
                )
            } else {
                let note = format!(
                    "shear factor {} is not Cowper's ({:.4}); ROSS's material has G_s = {:.4} GPa instead of {:.4} GPa so that its shear parameter is the same (only ROSS's torsional modes would see the difference)",
                    s.shear_factor,
                    cowper_shear_factor(ratio, nu),
                    g * 1e-9,
                    s.shear_modulus_pa * 1e-9
                );
                if !shear_notes.contains(&note) {
                    shear_notes.push(note);
                }
                format!(
                    "rho{:.0}_E{:.0}MPa_G{:.0}MPa_shear_equivalent",
                    s.density_kg_per_m3,
                    s.youngs_modulus_pa * 1e-6,
                    g * 1e-6
                )
            };
            mat.insert("name".into(), T::String(mname));
            mat.insert("rho".into(), float(s.density_kg_per_m3));
            mat.insert("E".into(), float(s.youngs_modulus_pa));
            mat.insert("G_s".into(), float(g));
            mat.insert("color".into(), T::String("#525252".into()));
            let position = e.left;
            let mut t = toml::Table::new();
            t.insert("L".into(), float(s.length_m));
            t.insert("idl".into(), float(s.inner_diameter_m));
            t.insert("odl".into(), float(s.outer_diameter_m));
            t.insert("idr".into(), float(idr));
            t.insert("odr".into(), float(odr));
            t.insert("material".into(), T::Table(mat));
            t.insert("n".into(), T::Integer(position as i64));
            t.insert("axial_force".into(), T::Integer(0));
            t.insert("torque".into(), T::Integer(0));
            t.insert("shear_effects".into(), T::Boolean(shear));
            t.insert("rotary_inertia".into(), T::Boolean(e.rotary_inertia));
            t.insert("gyroscopic".into(), T::Boolean(e.gyroscopic));
            t.insert("shear_method_calc".into(), T::String(method.into()));
            t.insert("tag".into(), T::String(format!("ShaftElement {k}")));
            t.insert("alpha".into(), float(e.proportional_damping.0));
            t.insert("beta".into(), float(e.proportional_damping.1));
            doc.insert(format!("ShaftElement_ShaftElement {k}"), T::Table(t));
        }
        notes.extend(
            shear_notes
                .into_iter()
                .map(|n| format!("shaft elements: {n}")),
        );
        Ok(())
    }

    fn disks(&mut self, problem: &Problem) {
        let r = problem.refine;
        for d in &problem.disks {
            let tag = self.tag_for(&d.name, "disk");
            self.doc.insert(
                format!("DiskElement_{tag}"),
                disk_table(
                    &tag,
                    d.node * r,
                    d.mass_kg,
                    d.diametral_inertia_kg_m2,
                    d.polar_inertia_kg_m2,
                ),
            );
            if d.eccentricity_m != 0.0 {
                self.notes.push(format!(
                    "disk {}: eccentricity {} um left out (ROSS keeps unbalance out of the rotor)",
                    d.name,
                    d.eccentricity_m * 1e6
                ));
            }
        }
        for (k, &(n, m)) in problem.point_masses.iter().enumerate() {
            // a point mass on the shaft is an inertia-less disk in ROSS
            let tag = self.tag_for(&format!("point mass {}", k + 1), "disk");
            self.doc.insert(
                format!("DiskElement_{tag}"),
                disk_table(&tag, n * r, m, 0.0, 0.0),
            );
        }
    }

    /// Each support: a point mass off the shaft and its bearing to the ground.
    fn supports(&mut self, problem: &Problem, shaft_nodes: usize) {
        for (j, s) in problem.supports.iter().enumerate() {
            let node = shaft_nodes + j;
            let mut t = toml::Table::new();
            t.insert("n".into(), T::Integer(node as i64));
            t.insert("m".into(), T::Float(s.mass_kg));
            t.insert("mx".into(), T::Float(s.mass_kg));
            t.insert("my".into(), T::Float(s.mass_kg));
            t.insert("mz".into(), T::Float(s.mass_kg));
            let pm_tag = self.tag_for(&s.name, "support");
            t.insert("tag".into(), T::String(pm_tag.clone()));
            t.insert("scale_factor".into(), T::Float(1.0));
            self.doc.insert(format!("PointMass_{pm_tag}"), T::Table(t));
            let table = s.coefficients.as_ref().map_or_else(
                || iso(s.stiffness_n_per_m, s.damping_ns_per_m),
                |t| t.entries(),
            );
            let tag = self.tag_for(&format!("{} to ground", s.name), "bearing");
            self.doc.insert(
                format!("BearingElement_{tag}"),
                bearing_table(&tag, node, None, &table),
            );
        }
    }

    fn bearings(&mut self, problem: &Problem, shaft_nodes: usize, stiffness_n_per_m: &[f64]) {
        let r = problem.refine;
        for (i, b) in problem.bearings.iter().enumerate() {
            let table = match (&b.coefficients, b.ball) {
                (Some(t), _) => t.entries(),
                (None, Some(_)) => {
                    let k = stiffness_n_per_m.get(i).copied().unwrap_or(0.0);
                    self.notes.push(format!(
                        "bearing {}: a ball bearing, written as its linear stiffness {k:.4e} N/m (the linear analyses' value; ROSS's linear model has no Hertz contact)",
                        b.name
                    ));
                    iso(k, b.damping_ns_per_m)
                }
                (None, None) => iso(
                    b.linear_stiffness_n_per_m.unwrap_or(0.0),
                    b.damping_ns_per_m,
                ),
            };
            let tag = self.tag_for(&b.name, "bearing");
            self.doc.insert(
                format!("BearingElement_{tag}"),
                bearing_table(&tag, b.node * r, b.support.map(|j| shaft_nodes + j), &table),
            );
        }
    }
}

/// Write `problem` as a ROSS rotor (TOML, loadable by `ross.Rotor.load`).
/// Ball bearings are written as their linearised stiffness (what the
/// linear analyses use, `bearing_stiffness_n_per_m` from the build);
/// dampers are refused unless `without_dampers`.
pub fn export(
    problem: &Problem,
    bearing_stiffness_n_per_m: &[f64],
    without_dampers: bool,
) -> Result<(String, Vec<String>), ExportError> {
    let mut notes = Vec::new();
    if !problem.dampers.is_empty() {
        if !without_dampers {
            return Err(ExportError {
                element: format!("dampers[0] ({})", problem.dampers[0].site.name),
                message: "ROSS has no semi-active magnetic damper; give --without-dampers to export the rotor without its dampers".into(),
            });
        }
        notes.push(format!(
            "{} damper(s) left out (--without-dampers)",
            problem.dampers.len()
        ));
    }
    let mut doc = toml::Table::new();
    doc.insert("ross_version".into(), T::String("2.3.0".into()));
    doc.insert("parameters".into(), T::Table(toml::Table::new()));
    let mut ex = Exporter {
        doc,
        notes,
        used: std::collections::HashSet::new(),
    };
    ex.shaft(problem)?;
    let shaft_nodes = (problem.node_z_m.len() - 1) * problem.refine + 1;
    ex.disks(problem);
    ex.supports(problem, shaft_nodes);
    ex.bearings(problem, shaft_nodes, bearing_stiffness_n_per_m);
    let body = toml::to_string(&ex.doc).map_err(|e| ExportError {
        element: "(document)".into(),
        message: e.to_string(),
    })?;
    let mut out = String::from(
        "# ROSS rotor written by `samd-opt export-ross` (load with ross.Rotor.load).\n",
    );
    out.push_str(&format!("# from samd-opt problem \"{}\"\n", problem.name));
    for n in &ex.notes {
        out.push_str(&format!("# {n}\n"));
    }
    out.push('\n');
    out.push_str(&body);
    Ok((out, ex.notes))
}
