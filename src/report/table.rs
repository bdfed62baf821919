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

#[cfg(test)]
mod tests {
    use super::*;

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
