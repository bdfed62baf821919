//! CSV tables, written through the `csv` crate from typed rows: a name
//! holding a comma or a quote is quoted, never split, and every column
//! header is built from its parts (the quantity, the element's name, the
//! unit), never by editing another header.

/// A table: a header and rows of cells, already formatted.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// Column names.
    pub header: Vec<String>,
    /// Rows, each as long as the header.
    pub rows: Vec<Vec<String>>,
}

/// A row of a table, formatted.
pub trait Row {
    /// The cells, in column order.
    fn cells(&self) -> Vec<String>;
}

impl Table {
    /// A table with `header` and the rows' cells.
    pub fn new<R: Row>(header: Vec<String>, rows: impl IntoIterator<Item = R>) -> Self {
        Table {
            header,
            rows: rows.into_iter().map(|r| r.cells()).collect(),
        }
    }

    /// The CSV text.
    pub fn to_csv(&self) -> Vec<u8> {
        let mut w = csv::WriterBuilder::new()
            .flexible(false)
            .from_writer(Vec::new());
        // writing to memory cannot fail; a row of another width is a bug
        w.write_record(&self.header).expect("in memory");
        for r in &self.rows {
            w.write_record(r).expect("rows are as wide as the header");
        }
        w.into_inner().expect("in memory")
    }
}

/// Append `v` with `decimals` digits after the point: the bytes of
/// `format!("{v:.decimals$}")`, without fmt's exact-decimal path where the
/// rounding is plain. `v 10^d` is then formed in floating point, within
/// `|v 10^d| 2^-53` of its exact value: its nearest integer is the exact
/// value's unless the product lies that near one half (a tie, or near one:
/// those, and the magnitudes past 2^52, go through fmt).
pub fn push_fixed(out: &mut String, v: f64, decimals: usize) {
    const SCALE: [f64; 10] = [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9];
    if let Some(&scale) = SCALE.get(decimals) {
        let a = (v * scale).abs();
        if a < 4.5e15 {
            let whole = a.floor();
            let frac = a - whole;
            if (frac - 0.5).abs() > a * f64::EPSILON {
                let n = (whole + f64::from(u8::from(frac > 0.5))) as u64;
                let unit = 10u64.pow(decimals as u32);
                if v.is_sign_negative() {
                    out.push('-');
                }
                push_digits(out, n / unit, 1);
                if decimals > 0 {
                    out.push('.');
                    push_digits(out, n % unit, decimals);
                }
                return;
            }
        }
    }
    use std::fmt::Write as _;
    let _ = write!(out, "{v:.decimals$}");
}

/// `n` in decimal, zero-padded to `width` digits.
fn push_digits(out: &mut String, mut n: u64, width: usize) {
    let mut buf = [0u8; 20];
    let mut i = buf.len();
    while n > 0 || buf.len() - i < width {
        i -= 1;
        buf[i] = b'0' + (n % 10) as u8;
        n /= 10;
    }
    out.push_str(std::str::from_utf8(&buf[i..]).expect("ASCII digits"));
}

#[cfg(test)]
mod tests {
    use super::*;

    // Truth: std's formatting of the same value at the same precision,
    // over magnitudes from 1e-12 to past 2^52, both signs, signed zeros,
    // exact ties (k / 64 at 5 decimals), their neighbours, and non-finite values.
    #[test]
    fn fixed_digits_are_std_s() {
        let mut values = vec![
            0.0,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            0.5,
            2.5,
            1e300,
        ];
        for k in 0..2000 {
            let tie = f64::from(k) / 64.0;
            values.extend([tie, -tie, tie.next_up(), tie.next_down()]);
        }
        // a fixed-seed LCG over mantissas and exponents
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        for _ in 0..400_000 {
            x = x
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let mantissa = (x >> 11) as f64 / (1u64 << 53) as f64;
            let exponent = ((x >> 3) % 70) as i32 - 40;
            let v = mantissa * 2f64.powi(exponent) * if x & 1 == 0 { 1.0 } else { -1.0 };
            values.push(v);
            values.push((v * 1e5).round() / 1e5 + 5e-6);
        }
        for v in values {
            for d in [0, 1, 3, 5, 6, 9, 12] {
                let mut s = String::new();
                push_fixed(&mut s, v, d);
                assert_eq!(s, format!("{v:.d$}"), "{v:e} at {d}");
            }
        }
    }

    struct R(&'static str, f64);
    impl Row for R {
        fn cells(&self) -> Vec<String> {
            vec![self.0.into(), format!("{:.3}", self.1)]
        }
    }

    // Truth: the CSV grammar (RFC 4180), read back by the csv crate's reader.
    #[test]
    fn names_with_commas_and_quotes_survive() {
        let t = Table::new(
            vec!["disk_LPT, turbine_x_um".into(), "say \"x\"".into()],
            [R("a,b", 1.0), R("m_rear", -2.5)],
        );
        let bytes = t.to_csv();
        let mut r = csv::Reader::from_reader(bytes.as_slice());
        let head: Vec<String> = r.headers().unwrap().iter().map(String::from).collect();
        assert_eq!(head, t.header);
        let rows: Vec<Vec<String>> = r
            .records()
            .map(|x| x.unwrap().iter().map(String::from).collect())
            .collect();
        assert_eq!(rows, t.rows);
    }
}
