//! CSV input: lab picks (and known points). The files written (`hits.csv`, `located.csv`) are
//! built by `crate::output::sensor_files`.
//!
//! Picks file (the form a lab AE system exports, one row per hit):
//!
//! ```text
//! event_id,sensor_id,arrival_s,amplitude_db
//! 1,S1,0.00012345,62.5
//! 1,S2,0.00012401,
//! ```
//!
//! `event_id` is a non-negative integer (the event identity used everywhere, `u64`); a row with
//! any other value is refused. Columns are found by header name, in any order; `amplitude_db` is optional (column or value);
//! other columns are ignored, except `recorded` (as written to `hits.csv`): rows with
//! `recorded = false` are skipped, so a `hits.csv` reads back as the picks it contains. Blank lines
//! and lines starting with `#` are skipped. Row numbers in messages are line numbers in the file
//! (the header is the first non-comment line).
//!
//! The file is split into records by the `csv` crate: quoted fields (`"S1"`, a quoted field may
//! hold the delimiter), CRLF line endings, a UTF-8 byte-order mark at the start, spaces around
//! fields. The delimiter is `,`, or `;` (or a tab) when the header line has no comma but holds
//! that character (what a spreadsheet set to a European locale exports; a decimal comma is not
//! read: such a value is refused by name). The fields are checked here, not by serde, so that
//! each message names the row, the field and the value.

use super::array::SensorArray;
use super::locate::{LocateStatus, Location};
use super::travel::Hit;
use nalgebra::Vector3;
use std::collections::HashMap;
use thiserror::Error;

/// A bad picks / points file; names the row (line number), the field and the value.
#[derive(Debug, Error, PartialEq)]
pub enum CsvError {
    #[error("{what}: no header line")]
    NoHeader { what: &'static str },
    #[error("{what}: header has no column `{column}` (header: `{header}`)")]
    MissingColumn {
        what: &'static str,
        column: &'static str,
        header: String,
    },
    /// A record the `csv` crate could not read.
    #[error("{what}: row {row}: {message}")]
    Syntax {
        what: &'static str,
        row: usize,
        message: String,
    },
    #[error("{what}: row {row}: expected {expected} fields as in the header, found {found}")]
    FieldCount {
        what: &'static str,
        row: usize,
        expected: usize,
        found: usize,
    },
    #[error("{what}: row {row}: field `{field}` = `{value}`: {why}")]
    BadField {
        what: &'static str,
        row: usize,
        field: &'static str,
        value: String,
        why: String,
    },
    #[error(
        "{what}: row {row}: event `{event}` already has a pick at sensor `{sensor}` (row {first})"
    )]
    DuplicatePick {
        what: &'static str,
        row: usize,
        first: usize,
        event: u64,
        sensor: String,
    },
}

/// The header (lower case) and the data rows, each with its line number in the file.
struct Table {
    header: Vec<String>,
    rows: Vec<(usize, csv::StringRecord)>,
}

/// The delimiter: `,` unless the header line (the first line neither blank nor a comment) has no
/// comma and holds a `;` or a tab.
fn delimiter(text: &str) -> u8 {
    let header = text
        .trim_start_matches('\u{feff}')
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty() && !l.starts_with('#'))
        .unwrap_or("");
    match (
        header.contains(','),
        header.contains(';'),
        header.contains('\t'),
    ) {
        (false, true, _) => b';',
        (false, false, true) => b'\t',
        _ => b',',
    }
}

/// The line numbers of the records, counted from the text itself. The `csv` crate's
/// `Position` of a record is where its reader stood when it began the record, before the line
/// breaks and comment lines it skipped (csv 1.4: in `h\n# c\n2\n` the record `2` is placed at
/// the comment, line 2; with CRLF endings one line earlier still, at the `\n` of the previous
/// line's `\r\n`): the record's first byte is found by skipping those here.
struct Lines<'a> {
    text: &'a [u8],
    byte: usize,
    line: usize,
}

impl Lines<'_> {
    /// The line of the record whose reading began at `pos`; records come in file order.
    fn at(&mut self, pos: Option<&csv::Position>) -> usize {
        let t = self.text;
        let mut i = pos.map_or(self.byte, |p| p.byte() as usize);
        if i == 0 && t.starts_with("\u{feff}".as_bytes()) {
            i = 3;
        }
        loop {
            while i < t.len() && (t[i] == b'\r' || t[i] == b'\n') {
                i += 1;
            }
            if i < t.len() && t[i] == b'#' {
                while i < t.len() && t[i] != b'\r' && t[i] != b'\n' {
                    i += 1;
                }
            } else {
                break;
            }
        }
        let i = i.max(self.byte).min(t.len());
        self.line += t[self.byte..i].iter().filter(|&&b| b == b'\n').count();
        self.byte = i;
        self.line
    }
}

fn read_table(text: &str, what: &'static str) -> Result<Table, CsvError> {
    let mut rd = csv::ReaderBuilder::new()
        .has_headers(false)
        .delimiter(delimiter(text))
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .flexible(true)
        .from_reader(text.as_bytes());
    let mut lines = Lines {
        text: text.as_bytes(),
        byte: 0,
        line: 1,
    };
    let mut header: Option<Vec<String>> = None;
    let mut rows = Vec::new();
    for rec in rd.records() {
        let rec = rec.map_err(|e| CsvError::Syntax {
            what,
            row: lines.at(e.position()),
            message: e.to_string(),
        })?;
        let row = lines.at(rec.position());
        // a line of spaces only, or a comment indented by spaces (the crate skips only `#` in
        // the first column and lines with nothing on them)
        let first = rec.get(0).unwrap_or("");
        if (rec.len() == 1 && first.is_empty()) || first.starts_with('#') {
            continue;
        }
        match &header {
            None => header = Some(rec.iter().map(str::to_lowercase).collect()),
            Some(h) => {
                if rec.len() != h.len() {
                    return Err(CsvError::FieldCount {
                        what,
                        row,
                        expected: h.len(),
                        found: rec.len(),
                    });
                }
                rows.push((row, rec));
            }
        }
    }
    let header = header.ok_or(CsvError::NoHeader { what })?;
    Ok(Table { header, rows })
}

impl Table {
    fn col(&self, what: &'static str, name: &'static str) -> Result<usize, CsvError> {
        self.opt_col(name).ok_or_else(|| CsvError::MissingColumn {
            what,
            column: name,
            header: self.header.join(","),
        })
    }
    fn opt_col(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

fn parse_f64(
    what: &'static str,
    row: usize,
    field: &'static str,
    value: &str,
) -> Result<f64, CsvError> {
    match value.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(CsvError::BadField {
            what,
            row,
            field,
            value: value.to_string(),
            why: "not a finite number".into(),
        }),
        Err(_) => Err(CsvError::BadField {
            what,
            row,
            field,
            value: value.to_string(),
            why: "not a number".into(),
        }),
    }
}

/// An event id field (`field`): a non-negative integer, else an error naming the row, field and
/// value.
fn parse_event_id(
    what: &'static str,
    row: usize,
    field: &'static str,
    value: &str,
) -> Result<u64, CsvError> {
    let why = if value.is_empty() {
        "empty"
    } else if value.bytes().all(|b| b.is_ascii_digit()) {
        match value.parse::<u64>() {
            Ok(id) => return Ok(id),
            Err(_) => "too large for a 64-bit event id",
        }
    } else {
        "not a non-negative integer"
    };
    Err(CsvError::BadField {
        what,
        row,
        field,
        value: value.to_string(),
        why: why.into(),
    })
}

/// Parse a picks file. Every sensor id must be in `array`; each (event, sensor) pair at most once.
/// The hits come back in file order with `recorded = true`.
pub fn parse_picks(text: &str, array: &SensorArray) -> Result<Vec<Hit>, CsvError> {
    const W: &str = "picks file";
    let t = read_table(text, W)?;
    let ce = t.col(W, "event_id")?;
    let cs = t.col(W, "sensor_id")?;
    let ct = t.col(W, "arrival_s")?;
    let ca = t.opt_col("amplitude_db");
    let cr = t.opt_col("recorded");
    let mut seen: HashMap<(u64, String), usize> = HashMap::new();
    let mut hits = Vec::with_capacity(t.rows.len());
    for (row, f) in &t.rows {
        let row = *row;
        if let Some(c) = cr {
            match f[c].to_lowercase().as_str() {
                "true" | "1" | "yes" => {}
                "false" | "0" | "no" => continue,
                other => {
                    return Err(CsvError::BadField {
                        what: W,
                        row,
                        field: "recorded",
                        value: other.to_string(),
                        why: "expected true or false".into(),
                    })
                }
            }
        }
        let event = parse_event_id(W, row, "event_id", &f[ce])?;
        let sensor = &f[cs];
        if array.index_of(sensor).is_none() {
            let ids: Vec<&str> = array.sensors.iter().map(|s| s.id.as_str()).collect();
            return Err(CsvError::BadField {
                what: W,
                row,
                field: "sensor_id",
                value: sensor.to_string(),
                why: format!(
                    "not a sensor of array `{}` ({})",
                    array.name,
                    ids.join(", ")
                ),
            });
        }
        let arrival = parse_f64(W, row, "arrival_s", &f[ct])?;
        let amplitude = match ca {
            Some(c) if !f[c].is_empty() => Some(parse_f64(W, row, "amplitude_db", &f[c])?),
            _ => None,
        };
        let key = (event, sensor.to_string());
        if let Some(&first) = seen.get(&key) {
            return Err(CsvError::DuplicatePick {
                what: W,
                row,
                first,
                event: key.0,
                sensor: key.1,
            });
        }
        seen.insert(key, row);
        hits.push(Hit {
            unclipped_db: None,
            event_id: event,
            sensor_id: sensor.to_string(),
            arrival_s: arrival,
            amplitude_db: amplitude,
            recorded: true,
        });
    }
    Ok(hits)
}

/// A point read from a CSV: its `event_id` (if the file has that column) and position \[m\].
pub type NamedPoint = (Option<u64>, Vector3<f64>);

/// Parse a CSV of points in mm (`x_mm,y_mm,z_mm`, optional `event_id`) into (id, position \[m\]).
/// Used for known-source positions (known origins: [`parse_origins_mm`]).
pub fn parse_points_mm(text: &str) -> Result<Vec<NamedPoint>, CsvError> {
    const W: &str = "points file";
    let t = read_table(text, W)?;
    let id = t.opt_col("event_id").map(|c| (c, "event_id"));
    points_mm(&t, W, id)
}

/// Parse a CSV of known (DEM) origins in mm: `x_mm,y_mm,z_mm` and the event's id, in an
/// `event_id` column (a lab's format) or, without one, an `id` column (demae's `events.csv`, whose
/// positions are the events' DEM origins, reads as it is). Returns (id, position \[m\]); an id
/// given twice is refused (which origin would it be?).
pub fn parse_origins_mm(text: &str) -> Result<Vec<(u64, Vector3<f64>)>, CsvError> {
    const W: &str = "origins file";
    let t = read_table(text, W)?;
    let id = match (t.opt_col("event_id"), t.opt_col("id")) {
        (Some(c), _) => (c, "event_id"),
        (None, Some(c)) => (c, "id"),
        (None, None) => {
            return Err(CsvError::MissingColumn {
                what: W,
                column: "event_id` or `id",
                header: t.header.join(","),
            })
        }
    };
    let pts = points_mm(&t, W, Some(id))?;
    let mut first_row: HashMap<u64, usize> = HashMap::new();
    let mut out = Vec::with_capacity(pts.len());
    for ((row, f), (k, x)) in t.rows.iter().zip(pts) {
        let k = k.expect("an id column was given");
        if let Some(r) = first_row.insert(k, *row) {
            return Err(CsvError::BadField {
                what: W,
                row: *row,
                field: id.1,
                value: f[id.0].to_string(),
                why: format!("the same id as row {r}"),
            });
        }
        out.push((k, x));
    }
    Ok(out)
}

/// The points of a table read by [`read_table`]: `x_mm,y_mm,z_mm` in mm and, when `id` names a
/// column (its index and name), each row's event id.
fn points_mm(
    t: &Table,
    what: &'static str,
    id: Option<(usize, &'static str)>,
) -> Result<Vec<NamedPoint>, CsvError> {
    let cx = t.col(what, "x_mm")?;
    let cy = t.col(what, "y_mm")?;
    let cz = t.col(what, "z_mm")?;
    let mut out = Vec::with_capacity(t.rows.len());
    for (row, f) in &t.rows {
        let x = parse_f64(what, *row, "x_mm", &f[cx])?;
        let y = parse_f64(what, *row, "y_mm", &f[cy])?;
        let z = parse_f64(what, *row, "z_mm", &f[cz])?;
        let k = match id {
            Some((c, name)) => Some(parse_event_id(what, *row, name, &f[c])?),
            None => None,
        };
        out.push((k, Vector3::new(x, y, z) * 1e-3));
    }
    Ok(out)
}

/// Group hits by event id, in order of first appearance.
pub fn group_by_event(hits: &[Hit]) -> Vec<(u64, Vec<Hit>)> {
    let mut index: HashMap<u64, usize> = HashMap::new();
    let mut groups: Vec<(u64, Vec<Hit>)> = Vec::new();
    for h in hits {
        let i = *index.entry(h.event_id).or_insert_with(|| {
            groups.push((h.event_id, Vec::new()));
            groups.len() - 1
        });
        groups[i].1.push(h.clone());
    }
    groups
}

/// A located event with, when known, its true (DEM) origin.
#[derive(Debug, Clone, PartialEq)]
pub struct LocatedEvent {
    pub event_id: u64,
    pub location: Location,
    /// The known origin \[m\] (DEM hypocentre), if any.
    pub origin: Option<Vector3<f64>>,
    /// |located − origin| \[m\], when both exist.
    pub distance_to_origin_m: Option<f64>,
}

impl LocatedEvent {
    /// Attach a known origin and compute the distance.
    pub fn new(event_id: u64, location: Location, origin: Option<Vector3<f64>>) -> Self {
        let distance_to_origin_m = match (location.position, origin) {
            (Some(p), Some(o)) => Some((p - o).norm()),
            _ => None,
        };
        LocatedEvent {
            event_id,
            location,
            origin,
            distance_to_origin_m,
        }
    }

    pub fn status(&self) -> LocateStatus {
        self.location.status
    }
}
